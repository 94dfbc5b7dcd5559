"""A site prediction end to end: coupled solve, PSDs, train passage, metrics, files, report.

The chain (docs/prediction.md):

1. the site's vehicle, train, rail, pads and roughness; the soil as a `SoilFRF`;
2. the coupled solve at the soil dataset's frequencies: wheel and pad forces per metre of
   roughness (`coupling.coupled`), force PSDs (eq. 4) and, at each receiver with the train
   centred at ``[prediction] receiver_distance_m``, the displacement and velocity PSDs by
   eq. 5 and by the coherent sum;
3. the passage at each receiver by the moving-observer composition (`coupling.timehistory`);
4. the metrics of each velocity history (`coupling.metrics`), and of a measured record if given.

`predict` computes; `write_data` writes ``forces.csv`` (the format of the generation issue),
CSVs with units in their headers and ``prediction.nc`` (xarray, h5netcdf; complex values as
real and imaginary parts), `write_figures` the PNG figures (plus any `FigureHook`),
`write_report` ``report.md``; `run_prediction` does all of it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import assessment as _assessment
from . import metrics as _metrics
from ._atomic import atomic_path, staged_folder, write_manifest, write_netcdf_bytes
from . import timehistory
from .coupled import CoupledResult, solve_coupled
from .measured import VelocityRecord, comparison_range_hz, record_plausibility
from .psd import force_psd, velocity_psd
from .rail import Pads, Rail
from .roughness import Roughness
from .site import CouplingSite, Operation, defaulted_sections, load_site
from .site import Prediction as PredictionSettings
from .soil_frf import SoilFRF
from .vehicle import Train, Vehicle

logger = logging.getLogger(__name__)

#: Name of the response line along the invert (footprint averaged), used when the soil dataset
#: has no receivers.
INVERT = "invert"
#: The receiver a measured record is compared with by default, when the site has it.
MEASURED_RECEIVER_DEFAULT = "invert_sensor"

#: A figure hook: ``hook(prediction, out_dir) -> [(caption, path), ...]``, e.g. a 3D view of the
#: mesh coloured by the response, added by the FEM side.
FigureHook = Callable[["PredictionResult", Path], Sequence[tuple[str, Path]]]


@dataclass(frozen=True, eq=False)
class PredictionResult:
    """Everything a site prediction computed.

    Attributes
    ----------
    site : dict
        The site settings used.
    coupling : CouplingSite
        Its coupling sections, parsed.
    settings : timehistory.PassageSettings
    receiver_distance_m : float
        Train-frame position of the receiver section for the stationary PSDs, m.
    roughness : Roughness
    coupled : CoupledResult
        Forces per metre of roughness at the leading axle.
    roughness_psd_m2_hz : ndarray, shape (nf,)
        ``G_D`` on the solve frequencies, m^2/Hz.
    receivers : tuple of str
        Receiver names (``"invert"`` when the dataset has none).
    displacement_psd_m2_hz : dict of (receiver, response_sum) to ndarray, shape (nf,)
        Stationary displacement PSDs with the train at ``receiver_distance_m``.
    passages : dict of receiver to timehistory.Passage
    metrics : dict of receiver to metrics.VibrationMetrics
    warnings : tuple of str
        Warnings raised during the run, for the report.
    assessment : coupling.assessment.Assessment or None
        Weighted metrics and criteria checks of the receivers (the site's ``[assessment]``).
    """

    site: dict
    coupling: CouplingSite
    settings: timehistory.PassageSettings
    receiver_distance_m: float
    roughness: Roughness
    coupled: CoupledResult
    roughness_psd_m2_hz: np.ndarray
    receivers: tuple[str, ...]
    displacement_psd_m2_hz: dict
    passages: dict
    metrics: dict
    warnings: tuple[str, ...] = ()
    assessment: object = None

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.coupled.frequency_hz

    @property
    def soil(self) -> SoilFRF:
        return self.coupled.soil

    def to_dataset(self):
        """Everything as one xarray Dataset (`prediction_dataset`; ``prediction.nc`` on disk)."""
        return prediction_dataset(self)

    def metrics_frame(self):
        """The scalar metrics per receiver as a pandas DataFrame (`metrics_frame`; ``metrics.csv``)."""
        return metrics_frame(self)


def optional_site_keys() -> tuple[str, ...]:
    """Dotted keys valid in a site although a file may omit them (dataclass defaults)."""
    sections = {"operation": (Operation,), "vehicle": (Vehicle,), "train": (Train,),
                "rail": (Rail, Pads), "prediction": (PredictionSettings,)}
    keys = [f"{section}.{f.name}" for section, classes in sections.items()
            for cls in classes for f in dataclasses.fields(cls) if f.name != "vehicle"]
    keys += [f"roughness.{k}" for k in ("model", "sncf_a", "sncf_b_rad_m", "fra_class",
                                         "table_file")]
    keys += [f"assessment.{f.name}" for f in dataclasses.fields(_assessment.AssessmentSettings)]
    return tuple(keys)


#: Multiply-adds per second of the passage synthesis, measured on the Turin run (12,186 samples
#: x 3,558 harmonics + 2,380 observer offsets x 300 frequencies x 40 pads in 9.4 s, one receiver,
#: on the project's shared two-core machine): a cautious rate for `passage_cost`.
PASSAGE_PRODUCTS_PER_S = 7.6e6


@dataclass(frozen=True)
class PassageCost:
    """Estimated size and cost of the passage synthesis at one receiver (`passage_cost`)."""

    duration_s: float
    samples: int
    harmonics: int
    offsets: int
    seconds: float
    memory_bytes: float


def passage_cost(coupling: CouplingSite, max_distance_m: float, frequency_hz, *,
                 duration_s: float | None = None, position_step_m: float = 0.05) -> PassageCost:
    """Estimate the passage synthesis before it runs, from the quantities that set its cost.

    The record spans the train's pads plus ``max_distance_m`` on either side
    (`coupling.timehistory.passage_window`), so its samples and its harmonics (``1 / T_record``
    apart) both grow with the distance range: the composition costs ``samples x harmonics``,
    the response spectra ``offsets x frequencies x pads`` multiply-adds, at
    `PASSAGE_PRODUCTS_PER_S`; the spectra table holds ``offsets x frequencies`` complex values
    (counted three times for the temporaries). A distance column in millimetres makes both
    grow a million-fold: this is what refuses it before the work.
    """
    f = np.asarray(frequency_hz, dtype=float)
    pads = coupling.pads.positions_m
    speed = coupling.operation.speed_m_s
    rate = coupling.prediction.sample_rate_hz
    span = float(pads.max() - pads.min()) + 2 * float(max_distance_m)
    duration = span / speed if duration_s is None else float(duration_s)
    samples = int(round(duration * rate))
    harmonics = int(max(1, duration * (f.max() - f.min())))
    offsets = int(np.ceil((span + speed * duration) / position_step_m)) + 1
    products = samples * harmonics + offsets * f.size * pads.size
    return PassageCost(duration, samples, harmonics, offsets, products / PASSAGE_PRODUCTS_PER_S,
                       3 * 16.0 * offsets * f.size)


def _receptance(soil: SoilFRF, receiver: str) -> Callable:
    if receiver == INVERT and INVERT not in soil.receiver_names:
        return soil.invert_at
    return functools.partial(soil.receiver_at, receiver)


def passage_table(coupled: CoupledResult, settings, receiver: str, *, progress: bool = False
                  ) -> tuple[np.ndarray, timehistory.ResponseSpectra]:
    """Sample times of the passage and the response spectra over the offsets it crosses.

    What every roughness realisation of a passage shares (`passage_at` synthesises one,
    `coupling.ensemble` many).

    Parameters
    ----------
    coupled : CoupledResult
        Forces per metre of roughness, solved with a soil dataset.
    settings : timehistory.PassageSettings
    receiver : str
        A receiver of the soil dataset, or ``"invert"``.
    progress : bool, default: False

    Returns
    -------
    time_s : ndarray
    spectra : timehistory.ResponseSpectra
    """
    if coupled.soil is None:
        raise ValueError("a passage needs a soil dataset; this result was solved on a rigid base")
    soil = coupled.soil
    t, x = timehistory.passage_window(coupled.pad_position_m, soil.max_distance_m, settings)
    step = settings.position_step_m
    lo = np.floor(x.min() / step) * step
    count = int(np.ceil((x.max() - lo) / step)) + 1
    offsets = lo + step * np.arange(count + 1)
    spectra = timehistory.pad_response_spectra(
        coupled.frequency_hz, coupled.pad_position_m, coupled.pad_force_n_per_m,
        _receptance(soil, receiver), offsets, response_sum=settings.response_sum,
        progress=progress)
    return t, spectra


def passage_at(coupled: CoupledResult, roughness_psd: Callable, settings, receiver: str, *,
               progress: bool = False) -> timehistory.Passage:
    """Synthesise the passage at one receiver from a coupled solution.

    Parameters
    ----------
    coupled : CoupledResult
        Forces per metre of roughness, solved with a soil dataset.
    roughness_psd : callable
        ``G_D(frequency_hz)`` in m^2/Hz at the train speed.
    settings : timehistory.PassageSettings
    receiver : str
        A receiver of the soil dataset, or ``"invert"``.
    progress : bool, default: False
    """
    return passages_at(coupled, roughness_psd, settings, [receiver], progress=progress)[receiver]


def passages_at(coupled: CoupledResult, roughness_psd: Callable, settings,
                receivers: Sequence[str], *, progress: bool = False) -> dict:
    """`passage_at` at several receivers, composed together: one pass over the samples for all
    of them (`timehistory.synthesise_passages`). Returns ``{receiver: Passage}``."""
    tables = [passage_table(coupled, settings, name, progress=progress) for name in receivers]
    passages = timehistory.synthesise_passages([spectra for _, spectra in tables], roughness_psd,
                                               settings, tables[0][0], progress=progress)
    return dict(zip(receivers, passages))


def predict(site: dict | str | os.PathLike, soil: SoilFRF, *, base_dir=".", frequency_hz=None,
            duration_s: float | None = None, position_step_m: float = 0.05,
            progress: bool = True) -> PredictionResult:
    """Run the chain for one site on a soil dataset (no files written).

    Parameters
    ----------
    site : dict, str or path-like
        Parsed site file (`load_site`), or the path of a TOML site file (then `base_dir` is its
        folder).
    soil : SoilFRF
        Invert and receiver receptances.
    base_dir : str or Path, default: "."
        Folder of the site file (roughness tables are read relative to it).
    frequency_hz : array_like, optional
        Solve frequencies, Hz; default the soil dataset's.
    duration_s : float, optional
        Record duration, s, centred on the passage; default the whole passage.
    position_step_m : float, default: 0.05
        Offset step of the tabulated response spectra, m (`timehistory.PassageSettings`).
    progress : bool, default: True

    Returns
    -------
    PredictionResult

    Notes
    -----
    The receivers are those of ``[[receivers]]`` found in the soil dataset; a site receiver
    missing from it is a warning, and with none the invert line (``"invert"``) is used.
    """
    if isinstance(site, (str, os.PathLike)):  # a site file: read it, tables relative to it
        base_dir = Path(site).parent
        site = load_site(site)
    if not isinstance(soil, SoilFRF):
        raise TypeError(f"soil must be a SoilFRF, got {type(soil).__name__}")
    coupling = CouplingSite.from_site(site, base_dir=base_dir)
    criteria = _assessment.AssessmentSettings.from_site(site)  # bad [assessment]: fail before work
    criteria.transfer(base_dir=base_dir)
    options = coupling.prediction
    settings = timehistory.PassageSettings(
        speed_m_s=coupling.operation.speed_m_s, sample_rate_hz=options.sample_rate_hz,
        seed=options.seed, response_sum=options.response_sum, duration_s=duration_s,
        position_step_m=position_step_m)
    frequency = soil.frequency_hz if frequency_hz is None else np.asarray(frequency_hz, float)
    speed = settings.speed_m_s
    caught: list[str] = []
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        receivers = predicted_receivers(coupling, soil)
        missing = [r.name for r in coupling.receivers if r.name not in soil.receiver_names]
        if missing:
            warnings.warn(f"receiver(s) {missing} of the site are not in the soil dataset "
                          f"({soil.attrs.get('model', '?')}): not predicted", stacklevel=2)
        coupled = solve_coupled(coupling.train, coupling.rail, coupling.pads, soil, frequency,
                                speed_m_s=speed, progress=progress)
        g_d = coupling.roughness.psd_m2_hz(frequency, speed)
        psd_fn = functools.partial(coupling.roughness.psd_m2_hz, speed_m_s=speed)
        psds, results = {}, {}
        for name in receivers:
            for kind in timehistory.RESPONSE_SUMS:
                psds[name, kind] = coupled.displacement_psd_m2_hz(
                    g_d, None if name == INVERT else name, options.receiver_distance_m,
                    response_sum=kind)
        passages = passages_at(coupled, psd_fn, settings, receivers, progress=progress)
        for name, passage in passages.items():
            results[name] = _metrics.vibration_metrics(
                passage.velocity_m_s, settings.sample_rate_hz,
                content_range_hz=(passage.frequency_hz[0], passage.frequency_hz[-1]))
            logger.info("%s: PPV %.3g mm/s, max slow RMS %.3g mm/s", name,
                        1e3 * results[name].ppv_m_s, 1e3 * results[name].max_rms_slow_m_s)
    for record in records:
        caught.append(str(record.message))
        warnings.warn_explicit(record.message, record.category, record.filename, record.lineno)
    assessed = _assessment.assess_passages(site, passages, settings.sample_rate_hz, criteria,
                                           base_dir=base_dir)
    return PredictionResult(site=site, coupling=coupling, settings=settings,
                            receiver_distance_m=float(options.receiver_distance_m),
                            roughness=coupling.roughness, coupled=coupled,
                            roughness_psd_m2_hz=g_d, receivers=receivers,
                            displacement_psd_m2_hz=psds, passages=passages, metrics=results,
                            warnings=tuple(dict.fromkeys(caught)), assessment=assessed)


# --------------------------------------------------------------------------- data files

def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    data = np.column_stack([np.asarray(c, dtype=float) for c in columns])
    with atomic_path(path) as temporary:
        np.savetxt(temporary, data, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    return path


def write_forces_csv(path, coupled: CoupledResult) -> Path:
    """``forces.csv``: ``frequency_hz,kind,index,position_m,force_re,force_im``.

    One row per frequency and contact point, wheels (contact force, tyre compression positive)
    then pads (force on the invert, downward positive); N per metre of roughness at the leading
    axle; the leading axle has the largest position.
    """
    path = Path(path)
    with atomic_path(path) as temporary, temporary.open("w") as handle:
        handle.write("frequency_hz,kind,index,position_m,force_re,force_im\n")
        for i, f in enumerate(coupled.frequency_hz):
            for kind, positions, forces in (("wheel", coupled.wheel_position_m,
                                             coupled.wheel_force_n_per_m[i]),
                                            ("pad", coupled.pad_position_m,
                                             coupled.pad_force_n_per_m[i])):
                for k, (x, force) in enumerate(zip(positions, forces)):
                    handle.write(f"{f:.10g},{kind},{k},{x:.10g},{force.real:.10g},"
                                 f"{force.imag:.10g}\n")
    return path


def _ref_suffixes() -> tuple[str, str]:
    return "db_re_1e-9_m_s", "vdb_re_2.54e-8_m_s"


def write_data(prediction: PredictionResult, out_dir, *,
               measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None
               ) -> list[tuple[str, Path]]:
    """Write the CSV files and ``prediction.nc``; return ``(description, path)`` pairs."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p, f = prediction, prediction.frequency_hz
    files = [("wheel and pad forces per metre of roughness at the leading axle (N/m)",
              write_forces_csv(out / "forces.csv", p.coupled))]
    # PSDs on the solve grid
    header = ["frequency_hz", "roughness_psd_m2_hz"]
    columns = [f, p.roughness_psd_m2_hz]
    for k, x in enumerate(p.coupled.wheel_position_m):
        header.append(f"wheel{k}_force_psd_n2_hz")
        columns.append(force_psd(p.coupled.wheel_force_n_per_m[:, k], p.roughness_psd_m2_hz))
    pad_psd = force_psd(p.coupled.pad_force_n_per_m, p.roughness_psd_m2_hz)
    header.append("pad_force_psd_sum_n2_hz")
    columns.append(pad_psd.sum(axis=1))
    for (name, kind), psd in p.displacement_psd_m2_hz.items():
        header += [f"{name}_displacement_psd_{kind}_m2_hz", f"{name}_velocity_psd_{kind}_m2_s2_hz"]
        columns += [psd, velocity_psd(f, psd)]
    files.append((f"roughness, force PSDs (eq. 4) and receiver PSDs (eq. 5 and coherent sum, "
                  f"train at {p.receiver_distance_m:g} m), one-sided",
                  _write_csv(out / "psd.csv", header, columns)))
    # pad force PSDs, long format
    rows = np.array([(fi, i, x, pad_psd[j, i]) for j, fi in enumerate(f)
                     for i, x in enumerate(p.coupled.pad_position_m)])
    files.append(("force PSD of every pad (eq. 4)", _write_csv(
        out / "pad_force_psd.csv", ["frequency_hz", "pad_index", "position_m", "force_psd_n2_hz"],
        rows.T)))
    # time histories
    first = p.passages[p.receivers[0]]
    header, columns = ["time_s", "observer_offset_m"], [first.time_s, first.offset_m]
    for name in p.receivers:
        header += [f"{name}_displacement_m", f"{name}_velocity_m_s", f"{name}_acceleration_m_s2"]
        columns += [p.passages[name].displacement_m, p.passages[name].velocity_m_s,
                    p.passages[name].acceleration_m_s2]
    files.append((f"passage at {p.settings.speed_m_s:g} m/s, seed {p.settings.seed}, "
                  f"{p.settings.response_sum} sum; displacement positive down, velocity and "
                  f"acceleration its exact time derivatives",
                  _write_csv(out / "time_history.csv", header, columns)))
    # metrics, spectra, bands
    records = {name: p.metrics[name] for name in p.receivers}
    if measured is not None:
        records["measured"] = measured[1]
    db, vdb = _ref_suffixes()
    bands = next(iter(records.values())).bands
    header = ["band_nominal_hz", "band_exact_hz", "band_lower_hz", "band_upper_hz"]
    columns = [bands.nominal_hz, bands.exact_hz, bands.lower_hz, bands.upper_hz]
    for label, m in records.items():
        header += [f"{label}_rms_m_s", f"{label}_{db}", f"{label}_{vdb}", f"{label}_complete"]
        columns += [m.bands.rms_m_s, m.bands.level_db, m.bands.level_vdb, m.bands.complete]
        for averaging in _metrics.BAND_AVERAGINGS[1:]:
            if averaging in m.band_sets:
                header.append(f"{label}_{averaging}_{db}")
                columns.append(m.band_sets[averaging].level_db)
    files.append(("one-third-octave band levels (IEC 61260-1), dB re 1e-9 m/s and VdB re "
                  "2.54e-8 m/s: record averages (L_eq over the record), then the passage "
                  "L_eq and the maximum slow and fast running band levels in dB; nan "
                  "where the band is outside the predicted range",
                  _write_csv(out / "band_levels.csv", header, columns)))
    with atomic_path(out / "metrics.csv") as temporary, temporary.open("w") as handle:
        names = list(next(iter(records.values())).summary())
        handle.write("record," + ",".join(names) + "\n")
        for label, m in records.items():
            handle.write(label + "," + ",".join(f"{v:.6g}" for v in m.summary().values()) + "\n")
    files.append(("PPV, RMS, maximum running RMS (1 s slow, 0.125 s fast), VdB",
                  out / "metrics.csv"))
    for name in p.receivers:
        m = p.metrics[name]
        files.append((f"{name}: one-sided velocity amplitude spectrum of the record (m/s)",
                      _write_csv(out / f"spectrum_{name}.csv",
                                 ["frequency_hz", "velocity_amplitude_m_s"],
                                 [m.spectrum_frequency_hz, m.spectrum_amplitude_m_s])))
        files.append((f"{name}: Welch PSD of the velocity record (1 s Hann segments)",
                      _write_csv(out / f"velocity_psd_{name}.csv",
                                 ["frequency_hz", "velocity_psd_m2_s2_hz"],
                                 [m.psd_frequency_hz, m.psd_m2_s2_hz])))
    if (out / "soil_frf.csv").exists() and p.soil.attrs.get("model") == "stokes":
        files.append(("analytic soil FRF dataset used (invert, m/N)", out / "soil_frf.csv"))
    if p.assessment is not None:
        files += _assessment.write_assessment(p.assessment, out)
    files.append(("all of the above as one dataset (xarray/netCDF, complex as re/im)",
                  write_netcdf(out / "prediction.nc", p, measured=measured)))
    return [(d, Path(os.path.relpath(path, out))) for d, path in files]


def write_netcdf(path, prediction: PredictionResult, *,
                 measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None) -> Path:
    """The prediction as one netCDF4/HDF5 dataset (xarray, h5netcdf engine): `prediction_dataset`."""
    ds = prediction_dataset(prediction, measured=measured)
    path = Path(path)
    return write_netcdf_bytes(path, ds, engine="h5netcdf")


def metrics_frame(prediction: PredictionResult, *,
                  measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None):
    """The scalar metrics of every receiver (and of a measured record) as a pandas DataFrame.

    One row per record (``"invert_sensor"``, ..., ``"measured"``), the columns of
    `metrics.VibrationMetrics.summary` with their units (``ppv_mm_s``, ``max_rms_slow_mm_s``,
    ...): the content of ``metrics.csv``.
    """
    import pandas as pd

    rows = {name: prediction.metrics[name].summary() for name in prediction.receivers}
    if measured is not None:
        rows["measured"] = measured[1].summary()
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "record"
    return frame


def prediction_dataset(prediction: PredictionResult, *,
                       measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None):
    """The prediction as one xarray Dataset (what ``prediction.nc`` holds).

    Forces and PSDs on ``frequency_hz``, histories on ``time_s`` per ``receiver``, band levels on
    ``band_nominal_hz``; complex values as real and imaginary parts; units in the names.
    """
    import xarray as xr

    p = prediction
    first = p.passages[p.receivers[0]]
    bands = p.metrics[p.receivers[0]].bands
    db_ref, vdb_ref = _metrics.REFERENCE_VELOCITY_DB_M_S, _metrics.REFERENCE_VELOCITY_VDB_M_S
    psd_inc = np.array([p.displacement_psd_m2_hz[n, "incoherent"] for n in p.receivers])
    psd_coh = np.array([p.displacement_psd_m2_hz[n, "coherent"] for n in p.receivers])
    data = {
        "wheel_force_re_n_per_m": (("frequency_hz", "wheel"), p.coupled.wheel_force_n_per_m.real),
        "wheel_force_im_n_per_m": (("frequency_hz", "wheel"), p.coupled.wheel_force_n_per_m.imag),
        "pad_force_re_n_per_m": (("frequency_hz", "pad"), p.coupled.pad_force_n_per_m.real),
        "pad_force_im_n_per_m": (("frequency_hz", "pad"), p.coupled.pad_force_n_per_m.imag),
        "roughness_psd_m2_hz": (("frequency_hz",), p.roughness_psd_m2_hz),
        "pad_force_psd_n2_hz": (("frequency_hz", "pad"),
                                force_psd(p.coupled.pad_force_n_per_m, p.roughness_psd_m2_hz)),
        "displacement_psd_incoherent_m2_hz": (("receiver", "frequency_hz"), psd_inc),
        "displacement_psd_coherent_m2_hz": (("receiver", "frequency_hz"), psd_coh),
        "displacement_m": (("receiver", "time_s"),
                           np.array([p.passages[n].displacement_m for n in p.receivers])),
        "velocity_m_s": (("receiver", "time_s"),
                         np.array([p.passages[n].velocity_m_s for n in p.receivers])),
        "acceleration_m_s2": (("receiver", "time_s"),
                              np.array([p.passages[n].acceleration_m_s2 for n in p.receivers])),
        "band_level_db": (("receiver", "band_nominal_hz"),
                          np.array([p.metrics[n].bands.level_db for n in p.receivers])),
        "band_level_vdb": (("receiver", "band_nominal_hz"),
                           np.array([p.metrics[n].bands.level_vdb for n in p.receivers])),
    }
    for averaging in _metrics.BAND_AVERAGINGS[1:]:
        if all(averaging in p.metrics[n].band_sets for n in p.receivers):
            data[f"band_level_{averaging}_db"] = (
                ("receiver", "band_nominal_hz"),
                np.array([p.metrics[n].band_sets[averaging].level_db for n in p.receivers]))
    coords = {
        "frequency_hz": p.frequency_hz,
        "wheel_position_m": ("wheel", p.coupled.wheel_position_m),
        "pad_position_m": ("pad", p.coupled.pad_position_m),
        "receiver": list(p.receivers),
        "time_s": first.time_s,
        "observer_offset_m": ("time_s", first.offset_m),
        "band_nominal_hz": bands.nominal_hz,
    }
    if measured is not None:
        record, m = measured
        data["measured_velocity_m_s"] = (("measured_time_s",), record.velocity_m_s)
        data["measured_band_level_db"] = (("band_nominal_hz",), m.bands.level_db)
        coords["measured_time_s"] = record.time_s
    ds = xr.Dataset(data, coords=coords, attrs={
        "site": str(p.site.get("name", "")),
        "speed_m_s": p.settings.speed_m_s,
        "sample_rate_hz": p.settings.sample_rate_hz,
        "seed": p.settings.seed,
        "response_sum": p.settings.response_sum,
        "receiver_distance_m": p.receiver_distance_m,
        "band_level_db_reference_m_s": db_ref,
        "band_level_vdb_reference_m_s": vdb_ref,
        "forces": "per metre of roughness at the leading axle; displacement positive down",
        "soil_model": p.soil.attrs.get("model", "unknown"),
    })
    ds["band_level_db"].attrs["reference_m_s"] = db_ref
    ds["band_level_db"].attrs["averaging"] = "record: L_eq over the whole record"
    ds["band_level_vdb"].attrs["reference_m_s"] = vdb_ref
    for averaging in _metrics.BAND_AVERAGINGS[1:]:
        if f"band_level_{averaging}_db" in ds:
            ds[f"band_level_{averaging}_db"].attrs.update(
                reference_m_s=db_ref, averaging=averaging,
                definition="docs/prediction.md, Band levels of a transient")
    return ds


def _band_limits(prediction: PredictionResult):
    """The assessment's criterion curves over the band-level figure (None without one)."""
    if prediction.assessment is None:
        return None
    return _assessment.band_limit_curves_db(prediction.assessment.settings,
                                            prediction.metrics[prediction.receivers[0]].bands.nominal_hz)


def _assessment_figures(prediction: PredictionResult, out: Path) -> list[tuple[str, Path]]:
    """The maximum 1 s band levels of every assessed receiver with the criterion curves."""
    from . import plots

    a = prediction.assessment
    if a is None or not a.metrics:
        return []
    shift = 20 * np.log10(_metrics.REFERENCE_VELOCITY_VDB_M_S / _metrics.REFERENCE_VELOCITY_DB_M_S)
    maxima = {f"{name}, max 1 s band level": m.band_lv_max_slow_vdb + shift
              for name, m in a.metrics.items()}
    nominal = next(iter(a.metrics.values())).band_nominal_hz
    return [("Assessment: maximum 1 s running RMS per one-third-octave band (FTA L_v) and the "
             "criterion curves (dashed; on the record-average figure too)", plots.plot_band_levels(
                 out / "assessment_band_levels.png", nominal, maxima,
                 title="Band velocity levels, maximum slow (1 s) running RMS",
                 limits=_band_limits(prediction)))]


# --------------------------------------------------------------------------- figures, report

def write_figures(prediction: PredictionResult, out_dir, *,
                  measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None,
                  receiver: str | None = None,
                  hooks: Sequence[FigureHook] = ()) -> list[tuple[str, Path]]:
    """Write the PNG figures; return ``(caption, path relative to out_dir)`` pairs.

    The receiver figures (response PSD, time history, spectrum, band levels) show ``receiver``
    (default: the first of ``prediction.receivers``), and a measured record is drawn beside it:
    pass the receiver the record was taken at (`measured_receiver_name`).
    With an assessment, the band-level figures draw its criterion curves.
    """
    from . import plots

    out = Path(out_dir)
    p, f = prediction, prediction.frequency_hz
    receiver = p.receivers[0] if receiver is None else measured_receiver_name(p.receivers, receiver)
    figs = []
    # The closed-form models on a fine grid of their own: the solve grid (1 Hz) misses the
    # 1.08 Hz bounce and 1.43 Hz pitch modes of the car body; 0.2 % steps resolve them.
    fine = np.geomspace(min(0.5, float(f[0])), float(f[-1]), 2400)
    wheel = p.coupling.train.vehicle.wheel_receptance(fine)
    figs.append(("Vehicle receptance at the leading wheel (tyre excluded), on a fine frequency grid "
                 "of its own (body bounce and pitch near 1.1 and 1.4 Hz, wheel hop near 13 Hz)",
                 plots.plot_frfs(out / "vehicle_frf.png", fine,
                                 {"H_v11 (leading axle)": wheel[:, 0, 0],
                                  "H_v12 (same car, other axle)": wheel[:, 0, 1]},
                                 title="Vehicle receptance (fine frequency grid)")))
    rail, pads = p.coupling.rail, p.coupling.pads
    figs.append(("Free rail and rail on continuous support, point receptance", plots.plot_frfs(
        out / "rail_frf.png", fine, {
            "free rail, x = 0": rail.free_receptance(fine, 0.0),
            "free rail, x = 1 m": rail.free_receptance(fine, 1.0),
            "on continuous pads, x = 0": rail.continuous_support_receptance(
                fine, 0.0, pads.support_per_length_n_m2(fine))},
        title="Rail receptance")))
    soil = p.soil
    distances = [d for d in (0.0, 1.0, 2.0, 5.0, 10.0, 20.0) if d <= soil.max_distance_m]
    curves = {f"invert, d = {d:g} m": soil.invert_at(f, d) for d in distances}
    if receiver != INVERT:
        curves.update({f"{receiver}, d = {d:g} m": soil.receiver_at(receiver, f, d)
                       for d in distances[:3]})
    figs.append((f"Soil/tunnel receptances ({soil.attrs.get('model', '?')} model)",
                 plots.plot_frfs(out / "soil_frf.png", f, curves, title="Soil receptance",
                                 phase="unwrapped", legend_outside=True)))
    pad_psd = force_psd(p.coupled.pad_force_n_per_m, p.roughness_psd_m2_hz)
    centre = np.argsort(np.abs(p.coupled.pad_position_m))[:1]
    wheel_psd = force_psd(p.coupled.wheel_force_n_per_m, p.roughness_psd_m2_hz)
    figs.append(("Force PSDs (eq. 4) for the site's roughness, and the roughness PSD", plots.plot_psds(
        out / "force_psd.png", f, {
            "leading wheel": wheel_psd[:, 0],
            f"pad at {p.coupled.pad_position_m[centre[0]]:g} m": pad_psd[:, centre[0]],
            "sum over pads": pad_psd.sum(axis=1)},
        title=f"Force PSDs (eq. 4) from the site's roughness at {p.settings.speed_m_s:g} m/s",
        ylabel="force PSD (N^2/Hz)",
        secondary={"roughness G_D": p.roughness_psd_m2_hz},
        secondary_ylabel="roughness PSD (m^2/Hz)")))
    figs.append((f"Velocity PSD at {receiver}, eq. 5 (incoherent) and the coherent sum",
                 plots.plot_psds(out / "response_psd.png", f, {
                     kind: velocity_psd(f, p.displacement_psd_m2_hz[receiver, kind])
                     for kind in timehistory.RESPONSE_SUMS},
                     title=f"Velocity PSD at {receiver}, train at {p.receiver_distance_m:g} m",
                     ylabel="velocity PSD ((m/s)^2/Hz)")))
    series = [(f"prediction, {receiver}", p.passages[receiver].time_s,
               p.passages[receiver].velocity_m_s)]
    spectra = [(f"prediction, {receiver}", p.metrics[receiver].spectrum_frequency_hz,
                p.metrics[receiver].spectrum_amplitude_m_s)]
    levels = {f"prediction, {receiver}": p.metrics[receiver].bands.level_db}
    rms = [("prediction", p.passages[receiver].time_s, p.metrics[receiver].running_rms_slow_m_s,
            p.metrics[receiver].running_rms_fast_m_s)]
    if measured is not None:
        record, m = measured
        # align the maxima of the slow running RMS: the record's clock is arbitrary
        predicted = p.passages[receiver].time_s[np.argmax(p.metrics[receiver].running_rms_slow_m_s)]
        shift = predicted - record.time_s[np.argmax(m.running_rms_slow_m_s)]
        series.append((f"measured, {Path(record.source).name} (shifted {shift:+.3g} s to align "
                       f"the running-RMS maxima)", record.time_s + shift, record.velocity_m_s))
        spectra.append(("measured", m.spectrum_frequency_hz, m.spectrum_amplitude_m_s))
        levels["measured"] = m.bands.level_db
        rms.append(("measured", series[-1][1], m.running_rms_slow_m_s, m.running_rms_fast_m_s))
    title = "Prediction" + (" and measurement" if measured is not None else "")
    figs.append(("Vertical velocity time history (paper Fig. 4a), peak (PPV) marked",
                 plots.plot_time_histories(out / "velocity_time_history.png", series,
                                           title=f"{title}: vertical velocity",
                                           share_y=measured is None)))
    figs.append(("Velocity amplitude spectrum (paper Fig. 4b)", plots.plot_spectra(
        out / "velocity_spectrum.png", spectra, title=f"{title}: velocity spectrum",
        f_max_hz=float(f[-1]))))
    bands = p.metrics[receiver].bands
    figs.append(("One-third-octave velocity levels (L_eq over the record; no bar where the "
                 "band lies outside the predicted frequency range, hatched where it reaches "
                 "beyond it)", plots.plot_band_levels(
                     out / "third_octave_levels.png", bands.nominal_hz, levels,
                     title=f"{title}: one-third-octave band levels (record averages)",
                     incomplete=~bands.complete & bands.resolved, limits=_band_limits(p),
                     vdb_axis=True)))
    figs.append(("Running RMS velocity", plots.plot_running_rms(
        out / "running_rms.png", rms, title="Exponential running RMS")))
    figs += surface_figures(p, out)
    figs += _assessment_figures(p, out)
    for hook in hooks:
        figs += [(c, Path(path)) for c, path in hook(p, out)]
    return [(c, Path(os.path.relpath(path, out))) for c, path in figs]


#: One-third-octave bands drawn against distance along the surface (nominal Hz).
SURFACE_BANDS_HZ = (8.0, 16.0, 31.5, 63.0, 125.0, 250.0)


def surface_receivers(prediction: PredictionResult) -> list[tuple[str, float]]:
    """``(name, horizontal offset m)`` of the predicted receivers on the ground surface, by offset
    (none for a full-space dataset: its ``attrs`` carry no ``surface_y_m``)."""
    soil = prediction.soil
    if "surface_y_m" not in soil.attrs:
        return []
    top = float(soil.attrs["surface_y_m"])
    xy = dict(zip(soil.receiver_names, map(tuple, soil.receiver_xy_m)))
    found = [(n, abs(xy[n][0])) for n in prediction.receivers if n in xy and abs(xy[n][1] - top) < 1e-6]
    return sorted(found, key=lambda item: item[1])


def surface_figures(prediction: PredictionResult, out_dir) -> list[tuple[str, Path]]:
    """With receivers on the ground surface: the level against horizontal distance (the maximum
    slow running RMS and selected one-third-octave bands, the invert sensor's level for reference),
    the map of the cross-section, and the surface receivers' FRFs."""
    from . import plots

    p, out = prediction, Path(out_dir)
    line = surface_receivers(p)
    if not line:
        return []
    names, offset = [n for n, _ in line], np.array([x for _, x in line])

    def overall_db(name: str) -> float:
        return float(20 * np.log10(p.metrics[name].max_rms_slow_m_s / _metrics.REFERENCE_VELOCITY_DB_M_S))

    bands = p.metrics[names[0]].bands
    series = {"max slow running RMS": np.array([overall_db(n) for n in names])}
    for nominal in SURFACE_BANDS_HZ:
        index = np.flatnonzero(np.isclose(bands.nominal_hz, nominal))
        if index.size and bands.resolved[index[0]]:
            series[f"{nominal:g} Hz band"] = np.array([p.metrics[n].bands.level_db[index[0]] for n in names])
    others = [n for n in p.receivers if n not in names]
    reference = {f"{n} (max slow RMS)": overall_db(n) for n in others}
    figs = [("Level against horizontal distance along the ground surface: the maximum slow running RMS "
             "and one-third-octave band levels (record averages); dashed: the other receivers",
             plots.plot_level_vs_distance(out / "surface_levels.png", offset, series, reference=reference,
                                          title="Vibration along the ground surface"))]
    soil = p.soil
    xy = dict(zip(soil.receiver_names, map(tuple, soil.receiver_xy_m)))
    inner = soil.attrs.get("tunnel_inner_radius_m")
    figs.append(("Cross-section: maximum slow running RMS at every receiver (dB re 1e-9 m/s), "
                 "interpolated between them, with the tunnel, the layer interfaces and the surface",
                 plots.plot_section_map(
                     out / "section_map.png", [xy[n] for n in p.receivers], [overall_db(n) for n in p.receivers],
                     title="Levels over the cross-section", surface_y_m=float(soil.attrs["surface_y_m"]),
                     inner_radius_m=None if inner is None else float(inner),
                     lining_thickness_m=float(soil.attrs.get("lining_thickness_m", 0.0)),
                     interfaces_y_m=[float(y) for y in soil.attrs.get("interfaces_y_m", "").split() if y],
                     labels={n: xy[n] for n in others})))
    f = p.frequency_hz
    picks = [names[i] for i in sorted({0, len(names) // 2, len(names) - 1})]
    curves = {"invert, d = 0 m": soil.invert_at(f, 0.0)}
    curves.update({f"{n}, d = 0 m": soil.receiver_at(n, f, 0.0) for n in others + picks})
    figs.append(("Soil receptances to the surface and building receivers, load in the receivers' section",
                 plots.plot_frfs(out / "soil_frf_surface.png", f, curves,
                                 title="Soil receptance, invert to the surface", phase="unwrapped",
                                 legend_outside=True)))
    return figs


def soil_tables(soil: SoilFRF) -> list[tuple[str, list[str], list[list]]]:
    """What the soil dataset of a run is, as report tables: ``(title, header, rows)``.

    The provenance attributes as key/value rows (the damping the model actually used among
    them); the per-band mesh and timing records (``mesh``, ``timings`` JSON) as one row per
    frequency band; a per-frequency list (``realised_soil_damping_ratio``) as its range.
    """
    attrs = dict(soil.attrs)
    rows = [["model", attrs.pop("model", "unknown")],
            ["damping used", attrs.pop("damping", "not recorded")],
            ["frequencies (Hz)", f"{soil.frequency_hz[0]:g}-{soil.frequency_hz[-1]:g} "
                                 f"({soil.frequency_hz.size})"],
            ["distances (m)", f"0-{soil.max_distance_m:g} ({soil.distance_m.size}); "
                              f"zero beyond (the modelled length)"],
            ["receivers", ", ".join(soil.receiver_names) or "-"]]
    per_band: dict[str, dict] = {}
    mesh = attrs.pop("mesh", "")
    for item in filter(None, (m.strip() for m in str(mesh).split(";"))):
        band, sep, text = item.partition(": ")
        if sep:
            per_band.setdefault(band, {})["mesh"] = text
        else:
            rows.append(["mesh", item])
    timings = attrs.pop("timings", None)
    timed = False
    if timings is not None:
        try:
            parsed = json.loads(timings)
        except (TypeError, ValueError):
            parsed = None
        if isinstance(parsed, dict) and all(isinstance(v, dict) for v in parsed.values()):
            timed = True
            for band, record in parsed.items():
                per_band.setdefault(band, {}).update(
                    {k: (float(np.sum(v)) if isinstance(v, list) else v)
                     for k, v in record.items()})
        else:
            rows.append(["timings", timings])
    for key, value in attrs.items():
        try:
            parsed = json.loads(value) if isinstance(value, str) else None
        except ValueError:
            parsed = None
        if isinstance(parsed, list) and parsed and all(isinstance(v, (int, float))
                                                       for v in parsed):
            value = f"{min(parsed):.4g} to {max(parsed):.4g} over {len(parsed)} frequencies"
        rows.append([key, value])
    tables = [(f"Soil dataset ({soil.attrs.get('model', 'unknown')})", ["key", "value"], rows)]
    if per_band:
        columns = list(dict.fromkeys(k for record in per_band.values() for k in record))
        title = "Per frequency band" + (" (timings in s as the FEM run recorded them; "
                                         "lists summed)" if timed else "")
        tables.append((title, ["band", *columns],
                       [[band, *(record.get(k, "") for k in columns)]
                        for band, record in per_band.items()]))
    return tables


def assumptions(prediction: PredictionResult) -> list[str]:
    """The modelling choices of this run that the paper leaves open, for the report."""
    p = prediction
    s = p.settings
    soil = p.soil
    model = soil.attrs.get("model", "unknown")
    stokes = ["The analytic Stokes soil is a homogeneous full space with the first soil "
              "layer: no tunnel lining, no free surface, no layering (a quick look until the "
              "FEM FRFs are used)."] if model == "stokes" else []
    damping = soil.attrs.get("damping")
    return stokes + [
        f"Soil model: {model}" + (f", damped {damping}ally" if damping in ("hysteretic",)
                                  else f", damping {damping}" if damping else "")
        + f" (dataset in 'Soil model used'). Receptances are zero beyond "
        f"{soil.max_distance_m:g} m (the modelled length).",
        f"Passage by Betti-Rayleigh reciprocity at {s.speed_m_s:g} m/s, {s.response_sum} pad sum, "
        f"one roughness realisation (seed {s.seed}) shared by all observer positions; "
        f"harmonics every 1/T_record Hz between {p.frequency_hz[0]:g} and "
        f"{p.frequency_hz[-1]:g} Hz; sampled at {s.sample_rate_hz:g} Hz.",
        "Velocity and acceleration are the exact time derivatives of the composed displacement, "
        "including the convective terms of the moving observer (-V dA/dx for the velocity).",
        "Response spectra are tabulated every "
        f"{s.position_step_m:g} m of observer offset and interpolated by a cubic spline.",
        "Band levels: IEC 61260-1 base-10 bands, ideal band edges on the untapered DFT of the "
        "record (Parseval: the bands add up to the record's mean square). 'record' is the L_eq "
        "over the whole record (compare records of like duration), 'passage' the L_eq over "
        f"the span where the fast running level is within {_metrics.PASSAGE_THRESHOLD_DB:g} dB "
        "of its maximum, 'max slow' the maximum 1 s running band level.",
        "Forces are per metre of roughness at the leading axle; the other axles see the same "
        "roughness delayed by their distance over the speed.",
    ]


def _inputs_as_used(p: PredictionResult) -> dict:
    """The site sections for the report, with a setting the soil model did not use marked."""
    inputs = {k: dict(v) for k, v in p.site.items() if isinstance(v, dict)}
    used = p.soil.attrs.get("damping")
    fem = inputs.get("fem", {})
    if used is not None and "damping" in fem and str(fem["damping"]) != str(used):
        fem["damping"] = (f"{fem['damping']} (not used: the {p.soil.attrs.get('model', '?')} "
                          f"soil model used {used} damping; see 'Soil model used')")
    return inputs


def write_report(prediction: PredictionResult, out_dir, *, figures, files,
                 measured: tuple[VelocityRecord, _metrics.VibrationMetrics] | None = None,
                 title: str | None = None) -> Path:
    """Write ``report.md`` for a prediction (with its "Assessment" section, if assessed)."""
    from .report import ReportContent, write_report as _write

    p = prediction
    metrics_rows = {f"prediction, {n}": p.metrics[n].summary() for n in p.receivers}
    records = {f"prediction, {n}": p.metrics[n] for n in p.receivers}
    if measured is not None:
        metrics_rows["measured"] = measured[1].summary()
        records["measured"] = measured[1]
    levels = {}
    for label, m in records.items():
        levels[label] = m.bands.level_db
        for averaging, name in (("passage", "passage"), ("max_slow", "max slow")):
            if averaging in m.band_sets:
                levels[f"{label}, {name}"] = m.band_sets[averaging].level_db
    notes = [f"Site `{p.site.get('name', '?')}`: vertical vibration at "
             f"{', '.join(p.receivers)} for one passage at {p.settings.speed_m_s:g} m/s."]
    notes += [f"> Warning during the run: {w}" for w in p.warnings]
    if measured is not None:
        notes.append(f"Measured record: `{measured[0].source}`, "
                     f"{measured[0].time_s.size} samples at {measured[0].sample_rate_hz:g} Hz.")
    bands = p.metrics[p.receivers[0]].bands
    passage = p.metrics[p.receivers[0]].band_sets.get("passage")
    band_note = (f"Columns: L_eq over the whole record ({bands.averaging_time_s:.3g} s); "
                 f"'passage', L_eq over the span where the fast running level is within "
                 f"{_metrics.PASSAGE_THRESHOLD_DB:g} dB of its maximum"
                 + (f" ({passage.averaging_time_s:.3g} s at {p.receivers[0]})"
                    if passage is not None else "")
                 + "; 'max slow', the maximum 1 s running band level")
    content = ReportContent(
        incomplete_bands_hz=tuple(bands.nominal_hz[~bands.complete & bands.resolved]),
        title=title or f"Vibration prediction: {p.site.get('name', 'site')}",
        inputs=_inputs_as_used(p), assumptions=assumptions(p), metrics=metrics_rows,
        bands_nominal_hz=bands.nominal_hz,
        band_levels_db=levels,
        figures=[(c, str(path)) for c, path in figures],
        files=[(d, str(path)) for d, path in files],
        notes=notes, soil_tables=soil_tables(p.soil), band_note=band_note,
        sections=_assessment_sections(p.assessment))
    return _write(Path(out_dir) / "report.md", content)


def _assessment_sections(assessment) -> tuple[tuple[str, str], ...]:
    if assessment is None:
        return ()
    return (("Assessment", _assessment.report_section(assessment)),)


def predicted_receivers(coupling: CouplingSite, soil: SoilFRF) -> tuple[str, ...]:
    """The receivers `predict` computes: the site's that the soil dataset has, else the invert."""
    return tuple(r.name for r in coupling.receivers if r.name in soil.receiver_names) or (INVERT,)


def measured_receiver_name(receivers: Sequence[str], name: str | None = None) -> str:
    """The receiver a measured record is compared with.

    ``name`` if given (it must be one of ``receivers``), else ``"invert_sensor"`` when the site
    has it (the lining sensor of the paper's record), else the first receiver.
    """
    if name is None:
        return MEASURED_RECEIVER_DEFAULT if MEASURED_RECEIVER_DEFAULT in receivers else receivers[0]
    if name not in receivers:
        raise ValueError(f"measured_receiver (--measured-receiver) = {name!r} is not a receiver of the site; "
                         f"allowed: {', '.join(receivers)} (the [[receivers]] names of the site file); "
                         f"give the name of the receiver the record was taken at")
    return name


def run_prediction(site: dict, soil: SoilFRF, out_dir, *, base_dir=".", measured=None,
                   measured_receiver: str | None = None, frequency_hz=None, duration_s: float | None = None,
                   position_step_m: float = 0.05, figures: bool = True,
                   hooks: Sequence[FigureHook] = (), progress: bool = True,
                   soil_csv: bool = False, notes: Sequence[str] = ()) -> PredictionResult:
    """Predict and write everything to ``out_dir``, published as a whole.

    The files are written into a fresh folder beside ``out_dir`` and renamed into it only when
    all of them are whole (`coupling._atomic.staged_folder`): an interrupted or failed run (Ctrl-C,
    a full disk) leaves ``out_dir`` as it was, and files of an earlier run that this run does not
    write are removed, so the folder holds one run's outputs and its ``SHA256SUMS``.

    Parameters
    ----------
    site : dict
    soil : SoilFRF
    out_dir : str or Path
    base_dir : str or Path, default: "."
        Folder of the site file.
    measured : VelocityRecord, optional
        A measured record to compare with (same metrics, plotted beside the prediction).
    measured_receiver : str, optional
        The receiver the record was taken at, whose prediction the figures draw beside it
        (default: ``"invert_sensor"`` if the site has it, else the first receiver). An unknown
        name is refused (ValueError) before any computation.
    frequency_hz : array_like, optional
        Solve frequencies (default: the soil dataset's).
    duration_s, position_step_m
        As for `predict`.
    figures : bool, default: True
        Write the PNG figures.
    hooks : sequence of FigureHook, default: ()
        Extra figures, e.g. the 3D view of the mesh coloured by the response.
    progress : bool, default: True
    soil_csv : bool, default: False
        Also write the soil dataset as ``soil_frf.csv`` (the analytic soil of a quick look).
    notes : sequence of str, default: ()
        Warnings of the caller for the report (e.g. why a cached FEM dataset was not used). The
        report also lists every site section replaced by its defaults
        (`coupling.site.defaulted_sections`).

    Returns
    -------
    PredictionResult
    """
    if measured_receiver is not None:
        if measured is None:
            raise ValueError("measured_receiver applies with a measured record only: pass measured= too, "
                             "or drop measured_receiver")
        measured_receiver_name(predicted_receivers(CouplingSite.from_site(site, base_dir=base_dir), soil),
                               measured_receiver)
    prediction = predict(site, soil, base_dir=base_dir, frequency_hz=frequency_hz,
                         duration_s=duration_s, position_step_m=position_step_m,
                         progress=progress)
    extra = [*notes, *defaulted_sections(site)]
    pair = None
    if measured is not None:
        if not isinstance(measured, VelocityRecord):
            raise TypeError(f"measured must be a VelocityRecord, got {type(measured).__name__}")
        band = (float(prediction.frequency_hz[0]), float(prediction.frequency_hz[-1]))
        measured_receiver = measured_receiver_name(prediction.receivers, measured_receiver)
        ppv = prediction.metrics[measured_receiver].ppv_m_s
        for note in record_plausibility(measured, prediction_range_hz=band, predicted_ppv_m_s=ppv):
            logger.warning("%s", note)
            extra.append(note)
        pair = (measured, _metrics.vibration_metrics(measured.velocity_m_s, measured.sample_rate_hz,
                                                     content_range_hz=comparison_range_hz(measured, band)))
    if extra:
        prediction = dataclasses.replace(prediction, warnings=tuple(dict.fromkeys([*extra, *prediction.warnings])))
    with staged_folder(out_dir) as out:  # published as a whole, or not at all
        if soil_csv:
            soil.to_csv(out / "soil_frf.csv")
        files = write_data(prediction, out, measured=pair)
        figs = (write_figures(prediction, out, measured=pair, receiver=measured_receiver, hooks=hooks)
                if figures else [])
        report = write_report(prediction, out, figures=figs, files=files, measured=pair)
        write_manifest(out, [out / rel for _, rel in files] + [out / rel for _, rel in figs] + [report])
    return prediction
