#!/usr/bin/env python
"""Benchmark the main job (predict_site.py on the Turin default) stage by stage.

Runs the stages of ``scripts/predict_site.py`` as the script does, on the shipped soil FRF
dataset ``results/turin/soil_frf.nc``, into a scratch folder (``--out``, default a temporary
folder: the tracked reference run is not touched), and prints the wall time of each stage:
imports, reading the soil dataset, the prediction (coupled solve, PSDs, passage, metrics), the
data files, each figure, and the report. ``--profile N`` also prints the N costliest functions of
the figures under cProfile (cumulative time).

Timings depend on the load of the machine: compare stages of one run, or two runs taken minutes
apart, as ratios.

Example
-------
    python scripts/bench_main_job.py
    python scripts/bench_main_job.py --profile 25
"""

from __future__ import annotations

import time

_START = time.perf_counter()

import argparse  # noqa: E402
import functools  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from coupling import SoilFRF, load_site, plots, prediction  # noqa: E402

_IMPORTS_S = time.perf_counter() - _START
REPO = Path(__file__).resolve().parent.parent


def _timed_plots(timings: list) -> None:
    """Wrap every public plot function of `coupling.plots` to record its wall time."""
    for name in [n for n in dir(plots) if n.startswith("plot_")]:
        original = getattr(plots, name)

        @functools.wraps(original)
        def wrapper(path, *args, _original=original, **kwargs):
            start = time.perf_counter()
            out = _original(path, *args, **kwargs)
            timings.append((f"figure {Path(path).name}", time.perf_counter() - start))
            return out

        setattr(plots, name, wrapper)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin.toml",
                        help="site file (default: sites/turin.toml)")
    parser.add_argument("--soil", type=Path, default=REPO / "results" / "turin" / "soil_frf.nc",
                        help="soil FRF dataset, netCDF (default: results/turin/soil_frf.nc)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: a temporary folder, removed afterwards)")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="also print the N costliest functions of the figures (cProfile)")
    args = parser.parse_args(argv)
    if args.profile < 0:
        parser.error(f"--profile must be >= 0 (functions to print), got {args.profile}")

    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or Path(scratch)
        stages: list[tuple[str, float]] = [("imports (coupling, numpy, scipy)", _IMPORTS_S)]
        start = time.perf_counter()
        site = load_site(args.site)
        soil = SoilFRF.from_netcdf(args.soil)
        stages.append(("read site and soil dataset", time.perf_counter() - start))
        start = time.perf_counter()
        result = prediction.predict(site, soil, base_dir=args.site.parent, progress=False)
        stages.append(("predict (coupled solve, PSDs, passage, metrics)",
                       time.perf_counter() - start))
        start = time.perf_counter()
        files = prediction.write_data(result, out)
        stages.append(("data files (CSV, prediction.nc)", time.perf_counter() - start))
        figure_times: list = []
        _timed_plots(figure_times)
        profiler = None
        if args.profile:
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        start = time.perf_counter()
        figures = prediction.write_figures(result, out)
        figures_s = time.perf_counter() - start
        if profiler is not None:
            profiler.disable()
        stages += figure_times
        stages.append(("all figures (matplotlib import included)", figures_s))
        start = time.perf_counter()
        prediction.write_report(result, out, figures=figures, files=files)
        stages.append(("report.md", time.perf_counter() - start))

    total = time.perf_counter() - _START
    width = max(len(name) for name, _ in stages)
    print(f"{'stage':<{width}}  {'wall_s':>7}")
    for name, seconds in stages:
        print(f"{name:<{width}}  {seconds:7.2f}")
    print(f"{'total (this process)':<{width}}  {total:7.2f}")
    if profiler is not None:
        import pstats

        pstats.Stats(profiler, stream=sys.stdout).sort_stats("cumulative").print_stats(args.profile)
    return 0


if __name__ == "__main__":
    sys.exit(main())
