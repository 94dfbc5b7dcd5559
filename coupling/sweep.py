"""Parameter studies over any site setting (paper Fig. 3: the roughness level A).

A sweep is written ``section.key=v1,v2,...`` with the site file's own names, e.g.
``roughness.sncf_a=1e-6,2e-6,4e-6``, ``operation.speed_m_s=8,10,12``,
``rail.pad_stiffness_per_length_n_m2=75e6,150e6`` or, for an array of tables,
``soil.layers[0].shear_wave_speed_m_s=300,400``. Values are TOML literals (a bare word is a
string), checked against the type of the value they replace. An unknown key is an error that
names the nearest valid key.

Each value reruns the prediction on a copy of the site; the results are compared with the first
value by the **insertion gain** per one-third-octave band,
``IG_j(band) = L_j(band) - L_0(band)`` in dB: positive where value j gives more vibration than
the reference value (the first). Only the settings that the soil FRF depends on (``tunnel``,
``soil``, ``model``, ``mesh``, ``fem``, ``receivers``) require new soil FRFs; all the others
rerun the cheap part of the chain (coupled solve, PSDs, passage, metrics).

Given a Dask ``client`` (`coupling.distributed.dask_client`), each value is one task: the base
soil dataset is scattered to every worker once and the tasks reference it, so it is not sent
once per value; the results are gathered in the order of the values and are the same numbers
as a serial run (the same deterministic computation, seed included). The files are written
atomically, with a ``SHA256SUMS`` manifest of the folder.
"""

from __future__ import annotations

import copy
import difflib
import logging
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import assessment
from ._atomic import atomic_path, write_manifest

logger = logging.getLogger(__name__)

#: Site sections whose settings change the soil FRF dataset.
SOIL_SECTIONS = ("tunnel", "soil", "model", "mesh", "fem", "receivers")

_TOKEN = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Sweep:
    """One parameter study.

    Attributes
    ----------
    key : str
        Dotted site key, e.g. ``"roughness.sncf_a"``.
    values : tuple
        The values, the first being the reference of the insertion gains.
    """

    key: str
    values: tuple

    @property
    def needs_soil_frf(self) -> bool:
        """True when the swept setting changes the soil FRF dataset."""
        return self.key.split(".")[0].split("[")[0] in SOIL_SECTIONS

    def labels(self) -> list[str]:
        """``key = value`` for each value, for legends and file names."""
        return [f"{self.key} = {value}" for value in self.values]


def site_keys(site: dict, prefix: str = "") -> list[str]:
    """All dotted keys of scalar or list settings in a site dict (arrays of tables indexed)."""
    keys = []
    for name, value in site.items():
        path = f"{prefix}{name}"
        if isinstance(value, dict):
            keys += site_keys(value, path + ".")
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, item in enumerate(value):
                keys += site_keys(item, f"{path}[{i}].")
        else:
            keys.append(path)
    return keys


def _split_values(text: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    parts, depth, quote, current = [], 0, None, ""
    for char in text:
        if quote:
            quote = None if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(current.strip())
            current = ""
            continue
        current += char
    parts.append(current.strip())
    return parts


def _literal(token: str) -> Any:
    try:
        return tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token  # a bare word: a string choice such as hysteretic


def _coerce(key: str, value: Any, current: Any) -> Any:
    if current is None:
        return value
    if isinstance(current, bool) or isinstance(value, bool):
        if type(value) is not type(current):
            raise TypeError(f"sweep value {value!r} for {key} must be a boolean like {current!r}")
        return value
    if isinstance(current, float) and isinstance(value, int):
        return float(value)
    if isinstance(current, (int, float)) and isinstance(value, (int, float)):
        if isinstance(current, int) and not float(value).is_integer():
            raise TypeError(f"sweep value {value!r} for {key} must be an integer like {current!r}")
        return type(current)(value)
    if type(value) is not type(current):
        raise TypeError(f"sweep value {value!r} for {key} must be a {type(current).__name__} "
                        f"like the site's {current!r}")
    return value


def _locate(site: dict, key: str, *, create: bool):
    """The container and the final name of a dotted key, or None if absent."""
    node = site
    parts = key.split(".")
    for part in parts[:-1]:
        match = _TOKEN.match(part)
        if match is None:
            return None
        name, index = match.group(1), match.group(2)
        if not isinstance(node, dict) or name not in node:
            if create and isinstance(node, dict) and index is None:
                node = node.setdefault(name, {})
                continue
            return None
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or int(index) >= len(node):
                return None
            node = node[int(index)]
    return node, parts[-1]


def nearest_key(key: str, valid: list[str]) -> str | None:
    """The valid key closest to ``key``: same section first, then by name similarity.

    Within the section the last name is compared case-insensitively, and a name equal to one of
    a key's underscore-separated words wins (``roughness.A`` -> ``roughness.sncf_a``).
    """
    section, _, name = key.lower().rpartition(".")
    same = [k for k in valid if k.lower().rpartition(".")[0] == section]
    if not same:
        near = difflib.get_close_matches(key, valid, n=1, cutoff=0.0)
        return near[0] if near else None

    def score(candidate: str) -> float:
        last = candidate.lower().rpartition(".")[2]
        return (name in last.split("_")) + difflib.SequenceMatcher(None, name, last).ratio()

    return max(same, key=score)


def parse_sweep(spec: str, site: dict, *, optional_keys: tuple[str, ...] = ()) -> Sweep:
    """Parse ``section.key=v1,v2,...`` against a site.

    Parameters
    ----------
    spec : str
        The sweep specification.
    site : dict
        The site (parsed TOML) whose keys are valid.
    optional_keys : tuple of str, default: ()
        Dotted keys that are valid although absent from this site file (settings with
        defaults, such as ``vehicle.pitch_inertia_kg_m2``).

    Returns
    -------
    Sweep

    Raises
    ------
    ValueError
        Malformed spec, unknown key (with the nearest valid key), fewer than 2 values.
    TypeError
        A value of another type than the setting it replaces.
    """
    if not isinstance(spec, str) or "=" not in spec:
        raise ValueError(f"sweep must read 'section.key=v1,v2,...', got {spec!r}")
    key, _, text = spec.partition("=")
    key = key.strip()
    valid = site_keys(site) + [k for k in optional_keys if k not in site_keys(site)]
    if key not in valid:
        near = nearest_key(key, valid)
        hint = f"; nearest valid key: {near}" if near else ""
        raise ValueError(f"sweep key {key!r} is not a setting of this site{hint}")
    tokens = [t for t in _split_values(text)]
    if len(tokens) < 2 or any(t == "" for t in tokens):
        raise ValueError(f"sweep {key} needs at least 2 comma-separated values, got {text!r}")
    located = _locate(site, key, create=False)
    current = located[0].get(located[1]) if located else None
    values = tuple(_coerce(key, _literal(t), current) for t in tokens)
    return Sweep(key, values)


def apply(site: dict, key: str, value: Any) -> dict:
    """A deep copy of ``site`` with ``key`` set to ``value``."""
    updated = copy.deepcopy(site)
    located = _locate(updated, key, create=True)
    if located is None:
        raise ValueError(f"cannot set {key!r} in this site")
    node, name = located
    node[name] = value
    return updated


def insertion_gains(levels_db) -> np.ndarray:
    """Insertion gain of each run against the first, per band, dB.

    Parameters
    ----------
    levels_db : array_like, shape (nruns, nbands)
        Band levels, dB (any common reference).

    Returns
    -------
    ndarray, shape (nruns, nbands)
        ``levels_db[j] - levels_db[0]``; the first row is zero.
    """
    levels = np.asarray(levels_db, dtype=float)
    if levels.ndim != 2 or levels.shape[0] < 1:
        raise ValueError(f"levels_db must have shape (nruns, nbands), got {levels.shape}")
    return levels - levels[0]


def assessment_columns(result, receiver: str, *, base_dir=".") -> dict[str, float]:
    """The assessment metrics of ``receiver`` and the margin of each check, for ``sweep.csv``.

    Keys: the metric names of `coupling.assessment.ReceiverMetrics.summary` and
    ``margin_db_<check key>_<period>`` (dB, positive: below the limit), so a mitigation
    study reads as a change in margin.
    """
    assessed = result.assessment
    if assessed is None:
        assessed = assessment.assess(result, base_dir=base_dir)
    if receiver not in assessed.metrics:
        return {}
    columns = dict(assessed.metrics[receiver].summary())
    for c in assessed.checks:
        if c.receiver == receiver:
            columns[f"margin_db_{c.key}_{c.period}"] = c.margin_db
    return columns


def run_sweep(site: dict, study: Sweep, soil, out_dir, *, soil_for=None, base_dir=".",
              duration_s: float | None = None, progress: bool = True, figures: bool = True,
              client=None):
    """Rerun the prediction for each value of a sweep; overlay and compare the results.

    Parameters
    ----------
    site : dict
        The base site.
    study : Sweep
    soil : SoilFRF
        Soil dataset of the base site, reused by every value that does not change it.
    out_dir : str or Path
        Folder for ``sweep.csv``, ``band_levels.csv``, ``insertion_gain.csv``, the overlay
        figures and ``report.md``.
    soil_for : callable, optional
        ``soil_for(site) -> SoilFRF`` for sweeps of a soil setting (`Sweep.needs_soil_frf`);
        without it such a sweep is an error.
    base_dir : str or Path, default: "."
    duration_s : float, optional
    progress : bool, default: True
    figures : bool, default: True
    client : distributed.Client, optional
        Run the values as Dask tasks on this client's cluster; default: one after another in
        this process.

    Returns
    -------
    list of coupling.prediction.PredictionResult
        One per value, in order; all share the seed, i.e. the same roughness realisation.
    """
    if study.needs_soil_frf and soil_for is None:
        raise ValueError(f"sweeping {study.key} changes the soil FRFs: give a soil model that "
                         f"can be recomputed (the analytic or FEM soil), not a fixed FRF file")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    variants = [apply(site, study.key, value) for value in study.values]
    results = predict_variants(variants, soil, soil_for if study.needs_soil_frf else None,
                               labels=study.labels(), base_dir=base_dir, duration_s=duration_s,
                               progress=progress, client=client)
    receiver = results[0].receivers[0]
    labels = study.labels()
    metrics = [r.metrics[receiver] for r in results]
    bands = metrics[0].bands
    levels = np.array([m.bands.level_db for m in metrics])
    gains = insertion_gains(levels)
    header = ["band_nominal_hz", "band_exact_hz"]
    columns = [bands.nominal_hz, bands.exact_hz]
    for value, row in zip(study.values, levels):
        header.append(f"{study.key}={value}_db_re_1e-9_m_s")
        columns.append(row)
    _write(out / "band_levels.csv", header, columns)
    header = ["band_nominal_hz"] + [f"{study.key}={v}_insertion_gain_db" for v in study.values]
    _write(out / "insertion_gain.csv", header, [bands.nominal_hz, *gains])
    rows = [{**m.summary(), **assessment_columns(r, receiver, base_dir=base_dir)}
            for r, m in zip(results, metrics)]
    with atomic_path(out / "sweep.csv") as temporary, temporary.open("w") as handle:
        names = list(dict.fromkeys(k for row in rows for k in row))
        handle.write(f"{study.key}," + ",".join(names) + "\n")
        for value, row in zip(study.values, rows):
            handle.write(f"{value}," + ",".join(f"{row.get(n, float('nan')):.6g}" for n in names)
                         + "\n")
    figs = []
    if figures:
        from . import plots

        figs.append(("Velocity time histories (paper Fig. 3a)", plots.plot_time_histories(
            out / "sweep_time_histories.png",
            [(label, r.passages[receiver].time_s, r.passages[receiver].velocity_m_s)
             for label, r in zip(labels, results)], title=f"{receiver}: sweep of {study.key}")))
        figs.append(("Velocity amplitude spectra (paper Fig. 3b)", plots.plot_spectra(
            out / "sweep_spectra.png", [(label, m.spectrum_frequency_hz, m.spectrum_amplitude_m_s)
                                        for label, m in zip(labels, metrics)],
            title=f"{receiver}: sweep of {study.key}",
            f_max_hz=float(results[0].frequency_hz[-1]))))
        figs.append(("One-third-octave levels", plots.plot_band_levels(
            out / "sweep_third_octave_levels.png", bands.nominal_hz,
            dict(zip(labels, levels)), title=f"{receiver}: band levels")))
        figs.append((f"Level change against {labels[0]}", plots.plot_band_levels(
            out / "sweep_insertion_gain.png", bands.nominal_hz, dict(zip(labels[1:], gains[1:])),
            title=f"Level change per band against {labels[0]} (positive: more vibration)",
            ylabel="level change L - L_0 (dB)")))
    report = _sweep_report(out, study, results, receiver, levels, figs)
    write_manifest(out, [out / name for name in ("band_levels.csv", "insertion_gain.csv", "sweep.csv")]
                   + [path for _, path in figs] + [report])
    return results


def predict_variants(variants, soil, soil_for=None, *, labels=None, base_dir=".",
                     duration_s: float | None = None, progress: bool = True, client=None):
    """The prediction of each site variant, in order, in this process or as Dask tasks.

    Parameters
    ----------
    variants : sequence of dict
        Sites (e.g. from `apply`).
    soil : SoilFRF
        Soil dataset shared by every variant when ``soil_for`` is None (scattered once to each
        Dask worker).
    soil_for : callable, optional
        ``soil_for(site) -> SoilFRF`` for variants whose soil FRFs differ (called in the task).
    labels : sequence of str, optional
        For the log.
    base_dir, duration_s, progress
        As for `coupling.prediction.predict` (no progress bars in Dask tasks).
    client : distributed.Client, optional

    Returns
    -------
    list of coupling.prediction.PredictionResult
    """
    labels = [f"variant {k}" for k in range(len(variants))] if labels is None else labels
    if client is None:
        results = []
        for variant, label in zip(variants, labels):
            logger.info("sweep: %s", label)
            results.append(_predict_value(variant, soil, soil_for, base_dir=base_dir,
                                          duration_s=duration_s, progress=progress))
        return results
    shared = None if soil_for is not None else client.scatter(soil, broadcast=True)
    futures = [client.submit(_predict_value, variant, shared, soil_for, base_dir=base_dir,
                             duration_s=duration_s, progress=False)
               for variant in variants]
    logger.info("sweep: %d values as Dask tasks on %d workers", len(futures),
                len(client.scheduler_info()["workers"]))
    return client.gather(futures)


def _predict_value(variant: dict, soil, soil_for, *, base_dir, duration_s, progress):
    """One value of a sweep: the prediction for ``variant`` (one task)."""
    from . import prediction  # the pipeline imports nothing from here: no cycle, lazily

    return prediction.predict(variant, soil if soil_for is None else soil_for(variant),
                              base_dir=base_dir, duration_s=duration_s, progress=progress)


def _write(path, header, columns) -> None:
    with atomic_path(path) as temporary:
        np.savetxt(temporary, np.column_stack(columns), delimiter=",", header=",".join(header),
                   comments="", fmt="%.9g")


def _sweep_report(out, study: Sweep, results, receiver: str, levels, figs) -> Path:
    from .report import ReportContent, write_report

    first = results[0]
    content = ReportContent(
        title=f"Parameter study: {study.key} at {receiver}",
        inputs={k: v for k, v in first.site.items() if isinstance(v, dict)},
        assumptions=[f"Every run uses seed {first.settings.seed}: the same roughness "
                     "realisation, so the differences come from the swept setting only.",
                     "Insertion gain = band level of a value minus that of the first value, dB; "
                     "positive where the value gives more vibration."],
        metrics={label: {**r.metrics[receiver].summary(), **assessment_columns(r, receiver)}
                 for label, r in zip(study.labels(), results)},
        bands_nominal_hz=first.metrics[receiver].bands.nominal_hz,
        band_levels_db=dict(zip(study.labels(), levels)),
        figures=[(c, os.path.relpath(p, out)) for c, p in figs],
        files=[("scalar metrics, assessment metrics and margins (dB) per value", "sweep.csv"),
               ("band levels per value, dB re 1e-9 m/s", "band_levels.csv"),
               ("insertion gain per band against the first value, dB", "insertion_gain.csv")],
        notes=[f"Base site `{first.site.get('name', '?')}`; values {list(study.values)}; the "
               f"inputs below are those of the first value."])
    return write_report(out / "report.md", content)
