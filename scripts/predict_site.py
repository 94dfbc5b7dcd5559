#!/usr/bin/env python
"""Predict the vibration of a train passage at a site: the main job of metrovib.

With no arguments it runs the Turin default (sites/turin.toml) end to end and writes
results/turin/. The chain (paper §2-3, docs/physics.md, docs/prediction.md):

  soil FRFs -> coupled vehicle-rail-pad-soil solve (eq. 1-3) -> force PSDs (eq. 4) -> response
  PSDs (eq. 5 and the coherent sum) -> moving-train time histories by Betti-Rayleigh
  reciprocity -> PPV, running RMS (1 s / 0.125 s), spectra, one-third-octave levels
  (dB re 1e-9 m/s and VdB re 2.54e-8 m/s)

Soil FRFs, in this order: --frf FILE (CSV frequency_hz,distance_m,receptance_re,receptance_im in
m/N, or a SoilFRF netCDF); the FEM FRFs of the site when already computed (the cache
results/cache/frf, or results/<site>/soil_frf.nc when its site hash matches; --recompute-frf runs
the FEM); otherwise the analytic Stokes full space with the site's first soil layer (a quick
look: no tunnel, no free surface), written as OUT/soil_frf.csv.

Outputs in OUT (default results/<site name>): forces.csv (header
frequency_hz,kind,index,position_m,force_re,force_im: kind wheel or pad, index from 0, position
along the rail in m, the leading axle the largest, N per metre of roughness at the leading
axle), psd.csv, pad_force_psd.csv, time_history.csv, band_levels.csv, metrics.csv,
spectrum_<receiver>.csv, prediction.nc, the PNG figures and report.md. With --sweep, the study
goes to OUT/sweep_<key>/; with --measured, the record is compared with the prediction.

Examples
--------
    python scripts/predict_site.py                                  # Turin -> results/turin/
    python scripts/predict_site.py --frf measured_invert.csv --out results/turin_measured
    python scripts/predict_site.py --sweep roughness.sncf_a=1e-6,2e-6,4e-6
    python scripts/predict_site.py --sweep operation.speed_m_s=8,10,12 --scheduler tcp://host:8786
    python scripts/predict_site.py --measured record.csv            # time_s,velocity_m_s
    python scripts/predict_site.py --measured floor.csv --measured-receiver building
    python scripts/predict_site.py --measured record.wav --measured-scale 1e-6
"""

from __future__ import annotations

import argparse
import functools
import logging
import sys
from pathlib import Path

import numpy as np

from coupling import CouplingSite, SoilFRF, load_site, stokes_soil_frf
from coupling import measured as measured_records
from coupling import prediction, sweep
from coupling._atomic import staged_folder, write_manifest
from coupling._console import configure_logging
from coupling.site import defaulted_sections
from coupling.soil_frf import plausibility as soil_frf_plausibility
from coupling.distributed import dask_client

REPO = Path(__file__).resolve().parent.parent
logger = logging.getLogger("predict_site")

#: Extra figures, each ``hook(result, out_dir) -> [(caption, path), ...]``
#: (`coupling.prediction.FigureHook`); ``--view-3d-hz`` adds the 3D view of the mesh.
FIGURE_HOOKS: list = []


def view_3d_hook(site: dict, frequency_hz: float):
    """A figure hook drawing the site's 3D mesh coloured by the response to a unit pad load at
    ``frequency_hz`` (`fem.fem3d.view`: one 3D solve, minutes for the Turin 60 Hz band), and writing
    the field for ParaView as ``response_3d.vtu`` beside the picture."""

    def hook(result, out_dir):
        from fem.fem3d.view import response_displacement, save_response_picture, write_response_file

        tm, u = response_displacement(site, frequency_hz)
        data = write_response_file(tm, [frequency_hz], u, Path(out_dir) / "response_3d.vtu")
        print(f"3D response field for ParaView: {data}")
        path = save_response_picture(tm, abs(u[0, :, 1]), frequency_hz, Path(out_dir) / "response_3d.png")
        return [(f"3D FEM mesh coloured by the vertical receptance to a unit pad load, {frequency_hz:g} Hz "
                 f"(the field for ParaView: {data.name})", path)]

    return hook


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__,
        epilog="Every site setting, with its unit, is documented in sites/turin.toml.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin.toml",
                        help="TOML site file (default: sites/turin.toml)")
    parser.add_argument("--frf", type=Path, default=None,
                        help="soil FRF file: CSV frequency_hz,distance_m,receptance_re,receptance_im "
                             "(m/N, invert only) or a SoilFRF netCDF (.nc, with receivers); the solve "
                             "runs at its frequencies")
    parser.add_argument("--soil", choices=("auto", "fem", "stokes"), default="auto",
                        help="soil model without --frf: 'fem' (the FEM FRFs of the site's [fem] model, "
                             "fem3d or fem2.5d, from the cache when present), 'stokes' (analytic full space), 'auto' (default): the FEM FRFs "
                             "if cached, else stokes")
    parser.add_argument("--recompute-frf", action="store_true",
                        help="recompute the FEM FRFs instead of reading the cache (implies --soil fem)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder, created if needed (default: results/<site name>)")
    parser.add_argument("--sweep", default=None, metavar="SECTION.KEY=V1,V2,...",
                        help="parameter study over one site setting, e.g. "
                             "roughness.sncf_a=1e-6,2e-6,4e-6; writes OUT/sweep_<key>/ with overlays and "
                             "the level change per third-octave band against the first value, dB")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|FILE",
                        help="--sweep: run the values on this Dask cluster, given by its scheduler's "
                             "address (tcp://host:8786) or scheduler file (docs/distributed.md); "
                             "default: a local cluster of one worker per core")
    parser.add_argument("--workers", type=int, default=None,
                        help="--sweep: worker processes of the local cluster (default: one per core); "
                             "0 runs the values one after another in this process, without Dask")
    parser.add_argument("--measured", type=Path, default=None,
                        help="measured vertical velocity to compare with: CSV time_s,velocity_m_s or WAV")
    parser.add_argument("--measured-receiver", default=None, metavar="NAME",
                        help="--measured: the site receiver the record was taken at, whose prediction the "
                             "figures draw beside it (default: invert_sensor if the site has it, else the "
                             "first receiver)")
    parser.add_argument("--measured-scale", type=float, default=None, metavar="M_S_PER_UNIT",
                        help="WAV only: velocity per stored sample unit, m/s")
    parser.add_argument("--measured-channel", type=int, default=None,
                        help="WAV only: channel of a multi-channel file")
    parser.add_argument("--duration-s", type=float, default=None,
                        help="record duration, s, centred on the passage (default: the whole passage, "
                             "while the train is within the modelled length of the soil FRFs)")
    parser.add_argument("--frequency-min-hz", type=float, default=1.0,
                        help="analytic soil only: lowest frequency, Hz (default 1)")
    parser.add_argument("--frequency-max-hz", type=float, default=300.0,
                        help="analytic soil only: highest frequency, Hz (default 300)")
    parser.add_argument("--frequency-step-hz", type=float, default=1.0,
                        help="analytic soil only: frequency step, Hz (default 1)")
    parser.add_argument("--distance-step-m", type=float, default=None,
                        help="analytic soil only: distance step of the dataset, m (default: the largest "
                             "pad_spacing_m / k below Vs / (16 f_max), so that linear interpolation in "
                             "distance stays within ~2 %% at f_max)")
    parser.add_argument("--no-figures", action="store_true", help="write data and report only")
    parser.add_argument("--view-3d-hz", type=float, default=None, metavar="F_HZ",
                        help="also draw the 3D FEM mesh coloured by the response to a unit pad load "
                             "at this frequency, OUT/response_3d.png, and write the field for ParaView, "
                             "OUT/response_3d.vtu (amplitude and phase of u; one 3D solve: minutes and "
                             "several GB)")
    parser.add_argument("--save-soil", type=Path, default=None,
                        help="also write the soil FRF dataset used: FILE.csv (invert receptances) or "
                             "FILE.nc (netCDF, with receivers)")
    parser.add_argument("--strict", action="store_true",
                        help="site-check warnings are errors (e.g. a pad window longer than the soil FRF "
                             "distances, whose farther pad pairs are then coupled through the rail only)")
    parser.add_argument("--memory-limit-gb", type=float, default=None,
                        help="memory a FEM solve may use, GB (default: $METROVIB_MEMORY_LIMIT_GB, else 80 %% "
                             "of the memory available now); a band that would need more is refused "
                             "before it starts")
    parser.add_argument("--quiet", action="store_true", help="no progress bars, warnings only")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="also log Dask's cluster messages (scheduler, workers)")
    _add_spread_options(parser)
    return parser


# ---- prediction bands and parameter uncertainty (issue 15: coupling.ensemble, .uncertainty)

def _add_spread_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("spread (docs/calibration.md)")
    group.add_argument("--passages", type=int, default=None, metavar="N",
                       help="also N passages over roughness realisations (seeds seed..seed+N-1) "
                            "sharing the coupled solve: 5/50/95 %% of every metric and band, the "
                            "UNI 9614 statistic, the expected level from the PSDs; in "
                            "OUT/ensemble/")
    group.add_argument("--uncertainty", type=Path, default=None, metavar="STUDY.toml",
                       help="parameter study instead of one prediction: site keys with "
                            "distributions, Latin hypercube samples (runs on Dask as --sweep); "
                            "percentile bands and a sensitivity ranking in OUT/uncertainty/")


def _read_spread_options(args: argparse.Namespace, site: dict):
    """Check --passages and read --uncertainty before any work; the study or None."""
    from coupling import uncertainty

    if args.passages is not None and args.passages < 2:
        raise ValueError(f"--passages must be an integer >= 2, got {args.passages}")
    if args.uncertainty is not None and args.sweep is not None:
        raise ValueError("--uncertainty and --sweep are two studies: run them one at a time")
    if args.uncertainty is None:
        return None
    return uncertainty.read_study(args.uncertainty, site,
                                  optional_keys=prediction.optional_site_keys())


def _run_uncertainty(args, site, study, soil, soil_for, out: Path) -> int:
    from coupling import uncertainty

    folder = out / "uncertainty"
    options = dict(soil_for=soil_for, base_dir=args.site.parent, duration_s=args.duration_s,
                   check=lambda variant: _check_sites(args, [variant]))
    if args.workers == 0 and args.scheduler is None:
        result = uncertainty.run_study(site, study, soil, **options)
    else:
        with dask_client(args.scheduler, workers=args.workers) as client:
            result = uncertainty.run_study(site, study, soil, client=client, **options)
    with staged_folder(folder) as stage:  # published as a whole, or not at all
        files = uncertainty.write_study(result, stage, figures=not args.no_figures)
        write_manifest(stage, [stage / name for _, name in files])
    for name, key, rho, _ in result.sensitivity():
        logger.info("%s: %s rho = %+.2f", name, key, rho)
    logger.info("wrote %s", folder)
    return 0


def _run_passages(args, result, out: Path) -> None:
    from coupling import ensemble

    folder = out / "ensemble"
    for name in result.receivers:
        setup = ensemble.ensemble_setup(result, name)
        run = ensemble.run_ensemble(setup, args.passages)
        target = folder if len(result.receivers) == 1 else folder / name
        with staged_folder(target) as stage:  # published as a whole, or not at all
            files = ensemble.write_ensemble(run, stage, figures=not args.no_figures)
            write_manifest(stage, [stage / n for _, n in files])
        s = run.scalar_statistics()["ppv_mm_s"]
        logger.info("%s: PPV over %d passages 5/50/95 %% = %.4g / %.4g / %.4g mm/s", name,
                    run.size, s["p5"], s["p50"], s["p95"])


def stokes_soil_for_site(site: dict, coupling: CouplingSite, frequency_hz: np.ndarray,
                         *, distance_step_m: float | None = None, progress: bool) -> SoilFRF:
    """The analytic full-space soil with the site's first soil layer, receivers included.

    Reads ``[[soil.layers]][0]`` (shear-wave speed, Poisson's ratio, density, damping ratio; loss
    factor = 2 x damping ratio) and ``[tunnel] inner_radius_m`` (the load point is the invert
    ``(0, -inner_radius_m)``). Distances from 0 to twice the pad window, ``distance_step_m``
    apart (default: the pad spacing divided by the smallest integer that brings the step below
    ``Vs / (16 f_max)``; pad-to-pad distances then fall on the grid, and linear interpolation
    between grid points errs by at most ``(k h)^2 / 8``, about 2 % at ``f_max``).
    """
    try:
        layer = site["soil"]["layers"][0]
        radius = float(site["tunnel"]["inner_radius_m"])
        medium = dict(shear_wave_speed_m_s=float(layer["shear_wave_speed_m_s"]),
                      poisson_ratio=float(layer["poisson_ratio"]),
                      density_kg_m3=float(layer["density_kg_m3"]),
                      loss_factor=2 * float(layer["damping_ratio"]))
    except (KeyError, IndexError, TypeError) as error:
        raise ValueError(f"the analytic soil needs [[soil.layers]] (shear_wave_speed_m_s, poisson_ratio, "
                         f"density_kg_m3, damping_ratio) and [tunnel] inner_radius_m: missing {error}") from None
    pads = coupling.pads
    span = pads.positions_m[-1] - pads.positions_m[0]
    if distance_step_m is None:
        target = medium["shear_wave_speed_m_s"] / (16 * float(np.max(frequency_hz)))
        distance_step_m = pads.pad_spacing_m / max(1, int(np.ceil(pads.pad_spacing_m / target)))
    if not distance_step_m > 0:
        raise ValueError(f"--distance-step-m must be > 0 m, got {distance_step_m} m")
    distance = np.arange(0.0, 2 * span + distance_step_m / 2, distance_step_m)
    return stokes_soil_frf(
        frequency_hz, distance, **medium,
        footprint_length_m=pads.pad_footprint_length_m, footprint_width_m=pads.pad_footprint_width_m,
        receivers={r.name: (r.x_m, r.y_m) for r in coupling.receivers}, load_xy_m=(0.0, -radius),
        progress=progress,
    )


def _reference_driving_point(site: dict, frequency_hz: np.ndarray, *, base_dir: Path) -> np.ndarray | None:
    """The analytic full-space driving-point receptance of the site's first soil layer at
    ``frequency_hz`` (m/N; a scale to check a user's FRF file against), or None without a soil."""
    try:
        return stokes_soil_for_site(site, CouplingSite.from_site(site, base_dir=base_dir), frequency_hz,
                                    distance_step_m=1.0, progress=False).invert_m_per_n[:, 0]
    except ValueError:
        return None


def _cached_fem_frf(site: dict) -> tuple[Path | None, str]:
    """``(path, why)``: the FEM FRFs of this site if already computed -- the FEM cache entry, or
    a dataset shipped as ``results/<site name>/soil_frf.nc`` whose ``site_hash`` matches the
    site -- else None and the reason none is usable (for the message). The site's ``[fem] model``
    says which FEM (`fem.soil_model`)."""
    try:
        from fem.soil_model import cached_soil_frf, request_key
        from fem.fem3d.sweep import DEFAULT_CACHE_DIR
    except ImportError as error:
        return None, f"the FEM packages cannot be imported ({error})"
    cached = cached_soil_frf(site, cache_dir=REPO / DEFAULT_CACHE_DIR)
    if cached is not None:
        return cached, f"cache entry {cached}"
    key = request_key(site)
    shipped = REPO / "results" / str(site.get("name", "site")) / "soil_frf.nc"
    if shipped.exists():
        try:
            found = SoilFRF.from_netcdf(shipped).attrs.get("site_hash")
        except (OSError, ValueError) as error:
            return None, f"the shipped dataset {shipped} is unreadable ({error})"
        if found == key:
            return shipped, f"shipped dataset {shipped}"
        return None, (f"the shipped dataset {shipped} was made for another site (site hash {found}; this "
                      f"site is {key}: a setting that changes the FRFs differs, e.g. [soil], [tunnel], "
                      "[[receivers]] or [fem])")
    return None, f"no FEM dataset of this site (site hash {key}) is cached or shipped"


def _fem_soil(site: dict, *, recompute: bool, progress: bool) -> SoilFRF:
    from fem.soil_model import compute_site_soil_frf
    from fem.fem3d.sweep import DEFAULT_CACHE_DIR

    cache = None if recompute else REPO / DEFAULT_CACHE_DIR
    return compute_site_soil_frf(site, cache_dir=cache, progress=progress)


def _fem_label(site: dict) -> str:
    from fem.soil_model import soil_model

    return {"fem3d": "3D FEM", "fem2.5d": "2.5D FEM"}[soil_model(site)]


@functools.lru_cache(maxsize=2)  # read once: the site check and the run both need it
def _read_frf(path: Path) -> SoilFRF:
    if path.suffix.lower() == ".nc":
        return SoilFRF.from_netcdf(path)
    return SoilFRF.from_csv(path)


def _soil_provider(args: argparse.Namespace, site: dict):
    """``(soil_for, label, recomputable, frequency_hz, notes, known)``: ``soil_for(site) ->
    SoilFRF``, what it is, whether it follows a changed site (False for a fixed FRF file), the
    frequencies it will have (known before any work), warnings for the report, and the dataset
    itself when it is already at hand (a file, a cached FEM dataset). Nothing is computed here;
    a user's FRF file is checked for plausibility (`coupling.soil_frf.plausibility`)."""
    progress = not args.quiet
    if args.frf is not None:
        soil = _read_frf(args.frf)
        notes = soil_frf_plausibility(soil, source=str(args.frf), reference_m_per_n=_reference_driving_point(
            site, soil.frequency_hz, base_dir=args.site.parent))
        for note in notes:
            logger.warning("%s", note)
        return (lambda _site: soil), f"file {args.frf}", False, soil.frequency_hz, notes, soil
    from fem.settings import FemSettings

    fem_frequency = FemSettings.from_site(site).frequencies_hz()
    if args.recompute_frf:
        logger.info("soil: recomputing the FEM FRFs (--recompute-frf: the cache and any shipped dataset "
                    "are not read)")
        return ((lambda s: _fem_soil(s, recompute=True, progress=progress)), _fem_label(site), True,
                fem_frequency, [], None)
    notes = []
    if args.soil in ("auto", "fem"):
        known, why = _cached_fem_frf(site)
        if known is not None:
            soil = SoilFRF.from_netcdf(known)
            ignored = [f"--{n.replace('_', '-')}" for n in ("frequency_min_hz", "frequency_max_hz",
                                                           "frequency_step_hz", "distance_step_m")
                       if getattr(args, n) != _parser().get_default(n)]
            if ignored:
                logger.warning("soil: %s ignored: they set the analytic soil, and the %s FRFs (%s) have "
                               "their own grid; add --soil stokes to use them", ", ".join(ignored),
                               _fem_label(site), why)
            return (lambda s: soil if s is site else _fem_soil(s, recompute=False, progress=progress),
                    f"{_fem_label(site)} ({why})", True, soil.frequency_hz, [], soil)
        if args.soil == "fem":
            logger.warning("soil: computing the %s FRFs: %s", _fem_label(site), why)
            return ((lambda s: _fem_soil(s, recompute=False, progress=progress)), _fem_label(site), True,
                    fem_frequency, [], None)
        # --soil auto without FEM FRFs: a fall-back to another soil model, said loudly
        note = (f"soil model fall-back: the site's {_fem_label(site)} FRFs are not available ({why}); the "
                "analytic Stokes full space with the first soil layer is used instead (no tunnel, no "
                "free surface, no layering). Run with --soil fem to compute the FEM FRFs, or --soil "
                "stokes to choose the analytic soil")
        logger.warning("%s", note)
        notes.append(note)
    lo, hi, step = args.frequency_min_hz, args.frequency_max_hz, args.frequency_step_hz
    frequency = np.arange(lo, hi + step / 2, step)

    def stokes(s: dict) -> SoilFRF:
        return stokes_soil_for_site(s, CouplingSite.from_site(s, base_dir=args.site.parent),
                                    frequency, distance_step_m=args.distance_step_m,
                                    progress=progress)

    return stokes, "analytic Stokes full space (first soil layer)", True, frequency, notes, None


def _check_arguments(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Refuse bad options before any file is read or any work starts (``parser.error``)."""
    import math

    def positive(option: str, value, unit: str) -> None:
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"{option} must be a finite number > 0 {unit}, got {value}")

    for option, unit in (("--duration-s", "s"), ("--memory-limit-gb", "GB"), ("--measured-scale", "m/s per unit"),
                         ("--view-3d-hz", "Hz"), ("--distance-step-m", "m"), ("--frequency-min-hz", "Hz"),
                         ("--frequency-max-hz", "Hz"), ("--frequency-step-hz", "Hz")):
        positive(option, getattr(args, option[2:].replace("-", "_")), unit)
    if not args.frequency_min_hz <= args.frequency_max_hz:
        parser.error(f"--frequency-min-hz ({args.frequency_min_hz} Hz) must not exceed --frequency-max-hz "
                     f"({args.frequency_max_hz} Hz)")
    if args.workers is not None and args.workers < 0:
        parser.error(f"--workers must be >= 0 (0: the sweep's values one after another, without Dask), "
                     f"got {args.workers}")
    if (args.workers is not None or args.scheduler is not None) and args.sweep is None \
            and args.uncertainty is None:  # --uncertainty: a study on Dask too (issue 15)
        parser.error("--workers and --scheduler apply to --sweep only (a single prediction runs in this "
                     "process); add --sweep or drop them")
    if args.measured_channel is not None and args.measured_channel < 0:
        parser.error(f"--measured-channel must be >= 0 (0 is the first channel), got {args.measured_channel}")
    if args.measured_receiver is not None and args.measured is None:
        parser.error("--measured-receiver applies with --measured only: add --measured FILE or drop it")
    wav = args.measured is not None and args.measured.suffix.lower() == ".wav"
    if (args.measured_scale is not None or args.measured_channel is not None) and not wav:
        parser.error("--measured-scale and --measured-channel apply to a WAV record (--measured FILE.wav) only")
    if args.frf is not None and (args.recompute_frf or args.soil != "auto"):
        parser.error("--frf excludes --soil and --recompute-frf")
    analytic = args.frf is None and not args.recompute_frf and args.soil != "fem"
    changed = [f"--{name.replace('_', '-')}" for name in ("frequency_min_hz", "frequency_max_hz",
                                                          "frequency_step_hz", "distance_step_m")
               if getattr(args, name) != parser.get_default(name)]
    if changed and not analytic:
        parser.error(f"{', '.join(changed)} set the analytic soil only; the FEM or --frf soil has its own "
                     "frequencies (the site's [fem] section, or the file)")


#: A passage estimated to take longer than this is refused (s), longer than `_PASSAGE_WARN_S` a
#: warning: the Turin passage takes a few seconds.
_PASSAGE_REFUSE_S, _PASSAGE_WARN_S = 3600.0, 120.0


def _check_synthesis(sites: list[dict], frequency_hz: np.ndarray, args: argparse.Namespace,
                     known: SoilFRF | None) -> None:
    """The sample rate and the record duration against the soil's frequencies, and the cost of
    the passage, before any work (`coupling.timehistory.synthesise_passage` would refuse the
    first two after the soil work; a long distance range would run for hours)."""
    f_lo, f_hi = float(np.min(frequency_hz)), float(np.max(frequency_hz))
    for site in sites:
        coupling = CouplingSite.from_site(site, base_dir=args.site.parent)
        rate = coupling.prediction.sample_rate_hz
        reach = None
        if known is not None:
            reach = known.max_distance_m
        elif args.frf is None and not args.recompute_frf and args.soil != "fem":  # the analytic soil
            reach = 2 * float(np.ptp(coupling.pads.positions_m))
        if reach is not None:
            cost = prediction.passage_cost(coupling, reach, frequency_hz, duration_s=args.duration_s)
            receivers = max(1, len(coupling.receivers))
            seconds, memory = receivers * cost.seconds, cost.memory_bytes
            what = (f"the passage: {cost.duration_s:.4g} s record ({reach:g} m of soil FRF either side of the "
                    f"train), {cost.samples:,} samples x {cost.harmonics:,} harmonics, {cost.offsets:,} observer "
                    f"offsets: about {seconds:.3g} s and {memory / 1e9:.2g} GB")
            if seconds > _PASSAGE_REFUSE_S or memory > _memory_limit(args):
                raise ValueError(f"{what}, too much to run (more than {_PASSAGE_REFUSE_S:g} s or the memory "
                                 "limit): shorten the soil FRF distances (are they in metres?) or give "
                                 "--duration-s")
            (logger.warning if seconds > _PASSAGE_WARN_S else logger.info)("estimate of %s", what)
        if rate <= 2 * f_hi:
            raise ValueError(f"[prediction] sample_rate_hz = {rate:g} Hz must exceed twice the highest soil "
                             f"frequency ({f_hi:g} Hz), i.e. be > {2 * f_hi:g} Hz: raise it (e.g. 1024 Hz), or "
                             "give soil FRFs that stop lower")
        if args.duration_s is not None:
            if args.duration_s * rate < 2:
                raise ValueError(f"--duration-s {args.duration_s:g} s holds fewer than 2 samples at "
                                 f"{rate:g} Hz: give at least {2 / rate:g} s")
            if np.floor(f_hi * args.duration_s) < np.ceil(f_lo * args.duration_s):
                raise ValueError(f"--duration-s {args.duration_s:g} s has no harmonic (k / {args.duration_s:g} s) "
                                 f"between {f_lo:g} and {f_hi:g} Hz: give a longer record, at least "
                                 f"{1 / f_hi:g} s")


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.quiet and args.verbose:
        parser.error("--quiet and --verbose exclude each other: choose one")
    configure_logging(logging.WARNING if args.quiet else logging.INFO, dask_info=args.verbose)
    try:
        return _run(args, parser)
    except (ValueError, TypeError, OSError) as error:  # bad site, FRF, record or sweep: named
        parser.error(str(error))
    except KeyboardInterrupt:  # the outputs are published as a whole: the folder is as it was
        print(f"{parser.prog}: interrupted; {_out_folder(args)} is left as it was", file=sys.stderr)
        return 130


def _out_folder(args: argparse.Namespace, name: str | None = None) -> Path:
    """``--out``, default ``results/<site name>``."""
    if args.out is not None:
        return args.out
    if name is None:
        try:
            name = CouplingSite.from_site(load_site(args.site)).name
        except (ValueError, TypeError, OSError):
            name = "<site name>"
    return REPO / "results" / name


def _memory_limit(args: argparse.Namespace) -> float:
    """The memory limit of this run, bytes: --memory-limit-gb, else `fem.memory.memory_limit_bytes`."""
    from fem.memory import memory_limit_bytes

    return memory_limit_bytes(None if args.memory_limit_gb is None else 1e9 * args.memory_limit_gb)


def _check_sites(args: argparse.Namespace, sites: list[dict]) -> None:
    """`fem.site_check.check_site` on the site (and every variant of a sweep) before any work."""
    from fem.site_check import check_site

    frf_reach = None
    if args.frf is not None:
        frf_reach = _read_frf(args.frf).max_distance_m
    runs_fem = args.recompute_frf or (args.soil == "fem" and args.frf is None)
    limit = None if args.memory_limit_gb is None else 1e9 * args.memory_limit_gb
    for site in sites:
        check_site(site, base_dir=args.site.parent, source=str(args.site), strict=args.strict,
                   fem=runs_fem and (args.recompute_frf or _cached_fem_frf(site)[0] is None),
                   frf_max_distance_m=frf_reach, memory_limit_bytes=limit)


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    _check_arguments(args, parser)
    site = load_site(args.site)
    study = None
    if args.sweep is not None:  # parse first: a bad sweep fails before any computation
        study = sweep.parse_sweep(args.sweep, site, optional_keys=prediction.optional_site_keys())
    sites = [site] if study is None else [sweep.apply(site, study.key, v) for v in study.values]
    _check_sites(args, sites)
    uncertain = _read_spread_options(args, site)
    coupling = CouplingSite.from_site(site, base_dir=args.site.parent)
    out = _out_folder(args, coupling.name)
    record = None
    if args.measured is not None:
        record = measured_records.read_record(args.measured, scale_m_s_per_unit=args.measured_scale,
                                              channel=args.measured_channel)
    for message in defaulted_sections(site):  # shown under --quiet too, and listed in the report
        logger.warning("%s: %s", args.site, message)
    soil_for, soil_label, recomputable, planned_hz, notes, known = _soil_provider(args, site)
    _check_synthesis(sites, planned_hz, args, known)
    logger.info("soil: %s", soil_label)
    soil = soil_for(site)
    if args.save_soil is not None:
        args.save_soil.parent.mkdir(parents=True, exist_ok=True)
        if args.save_soil.suffix.lower() == ".nc":
            soil.to_netcdf(args.save_soil)
        else:
            soil.to_csv(args.save_soil)
    progress = not args.quiet
    if uncertain is not None:
        return _run_uncertainty(args, site, uncertain, soil, soil_for if recomputable else None, out)
    if study is not None:
        folder = out / ("sweep_" + study.key.replace(".", "_").replace("[", "").replace("]", ""))
        options = dict(soil_for=soil_for if recomputable else None, base_dir=args.site.parent,
                       duration_s=args.duration_s, progress=progress, figures=not args.no_figures)
        with staged_folder(folder) as stage:  # published as a whole, or not at all
            if args.workers == 0 and args.scheduler is None:
                results = sweep.run_sweep(site, study, soil, stage, **options)
            else:
                with dask_client(args.scheduler, workers=args.workers) as client:
                    results = sweep.run_sweep(site, study, soil, stage, client=client, **options)
        for label, result in zip(study.labels(), results):
            m = result.metrics[result.receivers[0]]
            print(f"{label}: {result.receivers[0]}: PPV {1e3 * m.ppv_m_s:.4g} mm/s, max slow RMS "
                  f"{1e3 * m.max_rms_slow_m_s:.4g} mm/s")
        print(f"results in {folder} (report.md)")
        return 0
    result = prediction.run_prediction(site, soil, out, base_dir=args.site.parent, measured=record,
                                       measured_receiver=args.measured_receiver,
                                       duration_s=args.duration_s, figures=not args.no_figures,
                                       hooks=[*FIGURE_HOOKS, *([view_3d_hook(site, args.view_3d_hz)]
                                                                if args.view_3d_hz is not None else [])],
                                       progress=progress,
                                       soil_csv=soil.attrs.get("model") == "stokes" and args.frf is None,
                                       notes=notes)
    if args.passages is not None:
        _run_passages(args, result, out)
    for name in result.receivers:  # the summary on stdout, the log on stderr
        m = result.metrics[name]
        print(f"{name}: PPV {1e3 * m.ppv_m_s:.4g} mm/s, max running RMS {1e3 * m.max_rms_slow_m_s:.4g} "
              f"mm/s (slow) {1e3 * m.max_rms_fast_m_s:.4g} mm/s (fast), {m.max_rms_slow_vdb:.1f} VdB")
    print(f"results in {out} (report.md)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
