#!/usr/bin/env python
"""Calibrate a site's roughness against a measurement and write the calibrated site file.

The roughness is fitted in one-third-octave bands, in dB (docs/calibration.md): either the SNCF
level A of eq. 6 (``--fit sncf_a``, the paper's parameter) or a correction spectrum of the
roughness, an effective roughness in dB re 1 um per band (``--fit spectrum``, ISO 3095 form). The
reference is an ensemble of passages over roughness realisations (``--passages``) sharing one
coupled solve; the confidence interval comes from their spread (``--method passages``) or from the
residual of the fit (``--method residual``).

The measurement: a record (``--measured``, CSV time_s,velocity_m_s or WAV with
``--measured-scale``, as predict_site.py), predicted over the same duration; or a band spectrum
(``--measured-spectrum``, CSV band_nominal_hz,level_db_re_1e-9_m_s in dB re 1e-9 m/s, averaged
over a record of ``--duration-s`` that contains the passage, default the whole predicted passage).

Outputs in OUT (default results/<site name>/calibration): calibration.csv (per band: measured,
predicted before and after, residual, correction and its interval), calibration.png,
calibration_residual.png, the reference ensemble (ensemble_*.csv, ensemble_*.png), report.md, and
the calibrated site (default OUT/<site file stem>_calibrated.toml: the input file with the fitted
value and the user's comments; with --fit spectrum also roughness_calibrated.csv, the table it
names). Every later ``predict_site.py --site OUT/<stem>_calibrated.toml --out DIR`` uses the fit.

Examples
--------
    python scripts/calibrate.py --measured record.csv
    python scripts/calibrate.py --measured record.csv --fit spectrum --bands 4,160
    python scripts/calibrate.py --measured-spectrum levels.csv --duration-s 8 --method residual
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import sys
from pathlib import Path

from coupling import calibration, ensemble, load_site, metrics, prediction
from coupling import measured as measured_records
from coupling._atomic import atomic_path, write_manifest
from coupling.distributed import dask_client
from coupling.roughness import SNCFRoughness
from coupling.site import CouplingSite

REPO = Path(__file__).resolve().parent.parent
logger = logging.getLogger("calibrate")

_spec = importlib.util.spec_from_file_location("predict_site", Path(__file__).with_name(
    "predict_site.py"))
predict_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predict_site)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin.toml",
                        help="site file (TOML); default sites/turin.toml")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--measured", type=Path,
                        help="measured vertical velocity: CSV time_s,velocity_m_s or WAV")
    source.add_argument("--measured-spectrum", type=Path,
                        help="measured one-third-octave levels: CSV "
                             "band_nominal_hz,level_db_re_1e-9_m_s (dB re 1e-9 m/s)")
    parser.add_argument("--measured-scale", type=float, default=None, metavar="M_S_PER_UNIT",
                        help="WAV only: velocity per stored sample unit, m/s")
    parser.add_argument("--measured-channel", type=int, default=None,
                        help="WAV only: channel of a multi-channel file")
    parser.add_argument("--duration-s", type=float, default=None,
                        help="--measured-spectrum: duration of the record the levels average, s "
                             "(default: the whole predicted passage); a --measured record sets "
                             "its own duration")
    parser.add_argument("--fit", choices=calibration.FITS, default=None,
                        help="sncf_a: the level A of eq. 6 (default for model = 'sncf'); "
                             "spectrum: a roughness correction per band (default otherwise)")
    parser.add_argument("--method", choices=calibration.METHODS, default="passages",
                        help="confidence interval from the spread over passages (default) or "
                             "from the residual of the fit (sncf_a only)")
    parser.add_argument("--confidence", type=float, default=0.9,
                        help="two-sided level of the intervals, a fraction (default 0.9)")
    parser.add_argument("--bands", default=None, metavar="LOW_HZ,HIGH_HZ",
                        help="nominal centres of the first and last band fitted, Hz (default: "
                             "every band inside the predicted range and in the measurement)")
    parser.add_argument("--passages", type=int, default=100,
                        help="roughness realisations of the reference ensemble (default 100)")
    parser.add_argument("--receiver", default=None,
                        help="receiver the measurement was taken at (default: the first)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: results/<site name>/calibration)")
    parser.add_argument("--site-out", type=Path, default=None,
                        help="calibrated site file to write (default: "
                             "OUT/<site file stem>_calibrated.toml)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|FILE",
                        help="run the ensemble's chunks on this Dask cluster (docs/distributed.md)")
    parser.add_argument("--workers", type=int, default=0,
                        help="worker processes of a local Dask cluster; 0 (default) runs in "
                             "this process")
    soil = parser.add_argument_group("soil FRFs (as predict_site.py)")
    soil.add_argument("--frf", type=Path, default=None,
                      help="soil FRF file, CSV or SoilFRF netCDF")
    soil.add_argument("--soil", choices=("auto", "fem", "stokes"), default="auto",
                      help="without --frf: cached FEM FRFs ('auto' falls back to 'stokes')")
    soil.add_argument("--frequency-min-hz", type=float, default=1.0,
                      help="analytic soil: lowest frequency, Hz")
    soil.add_argument("--frequency-max-hz", type=float, default=300.0,
                      help="analytic soil: highest frequency, Hz")
    soil.add_argument("--frequency-step-hz", type=float, default=1.0,
                      help="analytic soil: frequency step, Hz")
    soil.add_argument("--distance-step-m", type=float, default=None,
                      help="analytic soil: distance step, m")
    parser.add_argument("--no-figures", action="store_true", help="data and report only")
    parser.add_argument("--quiet", action="store_true", help="no progress, warnings only")
    return parser


def _band_range(text: str | None):
    if text is None:
        return None
    parts = text.split(",")
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--bands must read LOW_HZ,HIGH_HZ (nominal band centres), got "
                         f"{text!r}") from None
    for value in (low, high):  # before any work (calibration.calibrate checks it again)
        if value not in metrics.NOMINAL_BAND_CENTRES_HZ:
            raise ValueError(f"--bands {value:g} Hz must be a nominal one-third-octave centre "
                             f"{metrics.NOMINAL_BAND_CENTRES_HZ}")
    if low > high:
        raise ValueError(f"--bands LOW_HZ,HIGH_HZ = {text}: the low band is above the high one; swap them")
    return low, high


def _check_options(args: argparse.Namespace, coupling: CouplingSite) -> None:
    """The options used after the prediction, checked before it (a late refusal wastes the work)."""
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0 (0: in this process, N: a local Dask cluster of N "
                         f"workers), got {args.workers}")
    if args.scheduler is not None and args.workers > 0:
        raise ValueError(f"--workers {args.workers} sizes a local cluster and cannot be combined with "
                         f"--scheduler {args.scheduler}: drop one of them")
    if not 0.0 < args.confidence < 1.0:
        raise ValueError(f"--confidence must be a two-sided level in (0, 1), e.g. 0.9 for 90 %, "
                         f"got {args.confidence:g}")
    names = [r.name for r in coupling.receivers] or [prediction.INVERT]
    if args.receiver is not None and args.receiver not in names:
        raise ValueError(f"--receiver {args.receiver!r} is not a receiver of the site; allowed: "
                         f"{', '.join(names)} (the [[receivers]] names of the site file)")


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    args.recompute_frf = False
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(message)s")
    try:
        return _run(args, parser)
    except (ValueError, TypeError, OSError) as error:
        parser.error(str(error))


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    site = load_site(args.site)
    band_range = _band_range(args.bands)
    if args.passages < 2:
        raise ValueError(f"--passages must be an integer >= 2, got {args.passages}")
    coupling = CouplingSite.from_site(site, base_dir=args.site.parent)
    _check_options(args, coupling)
    if args.measured is not None:
        if args.duration_s is not None:
            raise ValueError("--duration-s applies to --measured-spectrum; a --measured record "
                             "is predicted over its own duration")
        record = measured_records.read_record(args.measured, scale_m_s_per_unit=args.measured_scale,
                                              channel=args.measured_channel)
        measured = calibration.spectrum_of_record(record)
        duration = record.time_s.size / record.sample_rate_hz
    else:
        measured = calibration.read_band_spectrum(args.measured_spectrum)
        duration = args.duration_s
    fit = args.fit or ("sncf_a" if isinstance(coupling.roughness, SNCFRoughness) else "spectrum")
    out = args.out if args.out is not None else REPO / "results" / coupling.name / "calibration"
    site_out = args.site_out if args.site_out is not None else \
        out / f"{args.site.stem}_calibrated.toml"
    soil_for, soil_label, *_ = predict_site._soil_provider(args, site)
    logger.info("soil: %s", soil_label)
    progress = not args.quiet
    result = prediction.predict(site, soil_for(site), base_dir=args.site.parent,
                                duration_s=duration, progress=progress)
    setup = ensemble.ensemble_setup(result, args.receiver)
    if args.workers == 0 and args.scheduler is None:
        reference = ensemble.run_ensemble(setup, args.passages)
    else:
        with dask_client(args.scheduler, workers=args.workers or None) as client:
            reference = ensemble.run_ensemble(setup, args.passages, client=client)
    fitted = calibration.calibrate(reference, measured, coupling.roughness, fit=fit,
                                   method=args.method, confidence=args.confidence,
                                   band_range_hz=band_range)
    out.mkdir(parents=True, exist_ok=True)
    figures = not args.no_figures
    files = calibration.write_calibration(fitted, out, figures=figures)
    files += ensemble.write_ensemble(reference, out, figures=figures)
    table_file = None
    if fit == "spectrum":
        wavelength, level = calibration.effective_roughness_table(
            fitted, coupling.roughness, coupling.operation.speed_m_s)
        table = site_out.parent / "roughness_calibrated.csv"
        table.parent.mkdir(parents=True, exist_ok=True)
        ensemble.write_csv(table, ["wavelength_m", "level_db_re_1um"], [wavelength, level])
        table_file = table.name
    text = calibration.calibrated_site_text(args.site.read_text(), fitted, table_file=table_file)
    site_out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(site_out) as temporary:
        temporary.write_text(text)
    CouplingSite.from_file(site_out)  # the written site parses (and its table reads)
    written = [out / name for _, name in files]
    if site_out.parent == out:
        files.append(("the calibrated site file", site_out.name))
        written.append(site_out)
        if table_file is not None:
            files.append(("calibrated roughness table (wavelength_m,level_db_re_1um)",
                          table_file))
            written.append(out / table_file)
    report = _report(out, fitted, reference, files, site_out, soil_label, measured.source)
    write_manifest(out, written + [report])
    logger.info("%s", fitted.summary())
    logger.info("wrote %s and %s", report, site_out)
    return 0


def _report(out: Path, fitted: calibration.Calibration, reference: ensemble.Ensemble, files,
            site_out: Path, soil_label: str, source: str) -> Path:
    from coupling.report import ReportContent, write_report

    stats = reference.scalar_statistics()
    content = ReportContent(
        title=f"Roughness calibration against {Path(source).name}",
        inputs={},
        assumptions=[
            f"Fit: {fitted.fit}; {fitted.summary()}.",
            "Levels are fitted in dB; every band level scales exactly with the roughness "
            "level of its band (10 log10 A for the SNCF level).",
            {"passages": "Interval from the spread over passages: each passage against the "
                         "mean of the others gives the error distribution of the fit "
                         "(measurement noise and model error are not in it).",
             "residual": "Interval from the residual of the weighted fit (Student t, bands "
                         "taken as independent)."}[fitted.method],
            "Outside the fitted bands the correction is 0 dB.",
            f"Soil: {soil_label}.",
        ],
        metrics={f"reference ensemble, {k}": {"p5": v["p5"], "p50": v["p50"], "p95": v["p95"]}
                 for k, v in stats.items()},
        bands_nominal_hz=fitted.nominal_hz,
        band_levels_db={"measured": fitted.measured_db, "before the fit": fitted.before_db,
                        "after the fit": fitted.after_db,
                        "residual, measured - after (dB difference)": fitted.residual_db},
        figures=[(d, n) for d, n in files if n.endswith(".png")],
        files=[(d, n) for d, n in files if not n.endswith(".png")],
        notes=[f"**Fitted: {fitted.summary()}.**",
               f"Calibrated site written to `{site_out}`: run `predict_site.py --site "
               f"{site_out} --out DIR` to predict with it."])
    return write_report(out / "report.md", content)


if __name__ == "__main__":
    sys.exit(main())
