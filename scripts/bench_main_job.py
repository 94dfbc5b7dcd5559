#!/usr/bin/env python
"""Benchmark the main job (predict_site.py on the Turin default) stage by stage.

Runs the stages of ``scripts/predict_site.py`` as the script does, on the shipped soil FRF
dataset ``results/turin/soil_frf.nc``, into a scratch folder (``--out``, default a temporary
folder: the tracked reference run is not touched), and prints the wall time of each stage:
imports, reading the soil dataset, the prediction (coupled solve, PSDs, passage, metrics), the
data files, each figure, and the report: its wall time and the CPU time of this process (all
its threads). ``--profile N`` also prints the N costliest functions of the figures under cProfile
(cumulative time). ``--baseline REV`` runs the same stages on the package of git revision REV
(``git archive`` of ``coupling/`` into a scratch folder, in a child process, right after this
one) and prints the ratios old / new.

Timings depend on the load of the machine: compare stages of one run as ratios; on a shared
machine the CPU seconds are steadier than the wall seconds.

Example
-------
    python scripts/bench_main_job.py
    python scripts/bench_main_job.py --profile 25
    python scripts/bench_main_job.py --site sites/turin_surface.toml --soil FRF.nc --baseline main
"""

from __future__ import annotations

import time

_START = time.perf_counter()

import argparse  # noqa: E402
import functools  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from coupling import SoilFRF, load_site, plots, prediction  # noqa: E402

_IMPORTS_S = time.perf_counter() - _START
_IMPORTS_CPU_S = time.process_time()
REPO = Path(__file__).resolve().parent.parent


def _timed_plots(timings: list) -> None:
    """Wrap every public plot function of `coupling.plots` to record its wall time."""
    for name in [n for n in dir(plots) if n.startswith("plot_")]:
        original = getattr(plots, name)

        @functools.wraps(original)
        def wrapper(path, *args, _original=original, **kwargs):
            start, cpu = time.perf_counter(), time.process_time()
            out = _original(path, *args, **kwargs)
            timings.append((f"figure {Path(path).name}", time.perf_counter() - start,
                            time.process_time() - cpu))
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
    parser.add_argument("--baseline", metavar="REV", default=None,
                        help="also run the stages on the coupling package of git revision REV "
                             "(e.g. main) and print the ratios old / new")
    parser.add_argument("--csv", action="store_true", help=argparse.SUPPRESS)  # child output
    args = parser.parse_args(argv)
    if args.profile < 0:
        parser.error(f"--profile must be >= 0 (functions to print), got {args.profile}")

    stages = _stages(args)
    total = (time.perf_counter() - _START, time.process_time())
    if args.csv:
        for name, wall, cpu in stages + [("total (this process)", *total)]:
            print(f"{name}\t{wall:.4f}\t{cpu:.4f}")
        return 0
    old = _baseline(args) if args.baseline else None
    rows = stages + [("total (this process)", *total)]
    width = max(len(name) for name, *_ in rows)
    head = f"{'stage':<{width}}  {'wall_s':>7}  {'cpu_s':>7}"
    if old is not None:
        head += f"  {'old_wall_s':>10}  {'old_cpu_s':>9}  {'cpu_old/new':>11}"
    print(head)
    for name, wall, cpu in rows:
        line = f"{name:<{width}}  {wall:7.2f}  {cpu:7.2f}"
        if old is not None and name in old:
            o_wall, o_cpu = old[name]
            line += f"  {o_wall:10.2f}  {o_cpu:9.2f}  {o_cpu / max(cpu, 1e-9):11.2f}"
        print(line)
    if old is not None:
        print(f"baseline: coupling/ of {args.baseline} (same stages, same inputs, child process "
              f"started after this one)")
    return 0


def _stages(args) -> list[tuple[str, float, float]]:
    """Run the main job's stages; ``(name, wall s, cpu s)`` of each."""
    def timed(name, work):
        start, cpu = time.perf_counter(), time.process_time()
        out = work()
        stages.append((name, time.perf_counter() - start, time.process_time() - cpu))
        return out

    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or Path(scratch)
        stages = [("imports (coupling, numpy, scipy)", _IMPORTS_S, _IMPORTS_CPU_S)]
        site, soil = timed("read site and soil dataset",
                           lambda: (load_site(args.site), SoilFRF.from_netcdf(args.soil)))
        result = timed("predict (coupled solve, PSDs, passage, metrics)",
                       lambda: prediction.predict(site, soil, base_dir=args.site.parent,
                                                  progress=False))
        files = timed("data files (CSV, prediction.nc)", lambda: prediction.write_data(result, out))
        figure_times: list = []
        _timed_plots(figure_times)
        profiler = None
        if args.profile:
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        start, cpu = time.perf_counter(), time.process_time()
        figures = prediction.write_figures(result, out)
        figures_s = (time.perf_counter() - start, time.process_time() - cpu)
        if profiler is not None:
            profiler.disable()
        stages += figure_times
        stages.append(("all figures (matplotlib import included)", *figures_s))
        timed("report.md", lambda: prediction.write_report(result, out, figures=figures,
                                                           files=files))
    if profiler is not None:
        import pstats

        pstats.Stats(profiler, stream=sys.stdout).sort_stats("cumulative").print_stats(args.profile)
    return stages


def _baseline(args) -> dict[str, tuple[float, float]]:
    """The stages on the ``coupling`` package of ``args.baseline``, in a child process."""
    with tempfile.TemporaryDirectory() as scratch:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", args.baseline, "coupling"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", scratch], input=archive, check=True)
        env = dict(os.environ, PYTHONPATH=scratch)
        child = subprocess.run([sys.executable, __file__, "--site", str(args.site), "--soil",
                                str(args.soil), "--csv"], env=env, check=True,
                               capture_output=True, text=True)
    out = {}
    for line in child.stdout.splitlines():
        parts = line.split("\t")
        if len(parts) == 3:
            out[parts[0]] = (float(parts[1]), float(parts[2]))
    return out


if __name__ == "__main__":
    sys.exit(main())
