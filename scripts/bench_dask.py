#!/usr/bin/env python
"""Benchmark the FEM frequency sweep on Dask: the 1-60 Hz Turin band with 1 and 2 workers.

For each worker count a fresh local cluster (single-threaded workers) runs the same sweep
(`fem.fem3d.sweep.compute_soil_frf` with a client, no FRF cache, the mesh from the mesh cache, built
beforehand and not timed). Reported per run: wall time, speed-up against 1 worker, efficiency
(speed-up / workers), and where the time went from the tasks themselves: building the band's
model on each worker (assembly, constraints, solver analysis: paid once per worker, so it does not
shrink with more workers), solving the chunks, and the share of a core each task had (its CPU
time over its wall time: below 1 when the machine's cores are shared with other work). The results of all runs are compared: they must
agree to round-off.

``--reduced`` (default) uses a smaller model of the same site -- study area 2 m beyond the lining,
4 m long, 2 m absorbing zone -- because the full 60 Hz Turin model needs about 12 GB per worker
(fem.memory), which two workers cannot have on a shared 24 GB machine; ``--full`` runs the site as
it is. ``--frequency-step-hz`` thins the 1 Hz grid for a quicker run.

Output: a CSV (``--out``, default results/bench_dask.csv) with
workers,wall_s,speedup,efficiency,build_s_per_worker,solve_s_total,core_share,chunks,frequencies,dofs,
max_relative_difference and a
summary on stdout.

Example
-------
    python scripts/bench_dask.py --workers 1 2 --frequency-step-hz 2
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
import warnings
from pathlib import Path

from coupling.site import load_site_or_exit

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin_full_space.toml", help="site file (TOML)")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--reduced", dest="reduced", action="store_true", default=True,
                      help="smaller model of the site (default; see above)")
    size.add_argument("--full", dest="reduced", action="store_false", help="the site's model as it is")
    parser.add_argument("--f-max-hz", type=float, default=60.0, help="band edge, Hz (default 60)")
    parser.add_argument("--frequency-step-hz", type=float, default=1.0, help="frequency step, Hz (default 1)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    parser.add_argument("--chunk-frequencies", type=int, default=None,
                        help="frequencies per task (default: fem.fem3d.parallel.DEFAULT_CHUNK_FREQUENCIES of the site's [fem] sweep)")
    parser.add_argument("--mesh-cache-dir", type=Path, default=REPO / "results" / "cache" / "mesh",
                        help="mesh cache (default results/cache/mesh)")
    parser.add_argument("--out", type=Path, default=REPO / "results" / "bench_dask.csv", help="CSV written")
    return parser


def bench_site(site: dict, *, reduced: bool, f_max_hz: float, step_hz: float) -> dict:
    """The site of the benchmark: one band 1..f_max, every ``step_hz``."""
    site = {k: (dict(v) if isinstance(v, dict) else v) for k, v in site.items()}
    if reduced:
        site["model"] = {**site.get("model", {}), "study_radial_m": 2.0, "study_length_m": 4.0,
                         "absorbing_thickness_m": 2.0}
    site["fem"] = {**site.get("fem", {}), "frequency_min_hz": step_hz if step_hz > 1 else 1.0,
                   "frequency_max_hz": f_max_hz, "frequency_step_hz": step_hz, "bands_hz": [f_max_hz]}
    return site


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    import mesh
    from coupling.coupled import SoilRangeWarning
    from coupling.distributed import dask_client
    from fem.site_check import check_site
    from fem.fem3d.sweep import compute_soil_frf

    site = bench_site(load_site_or_exit(args.site, "bench_dask.py"), reduced=args.reduced, f_max_hz=args.f_max_hz,
                      step_hz=args.frequency_step_hz)
    with warnings.catch_warnings():  # the short reduced model: its FRF reach is not the question here
        warnings.simplefilter("ignore", SoilRangeWarning)
        check = check_site(site, fem=True)
    estimate = check.bands[0]
    print(f"band <= {estimate.f_max_hz:g} Hz: about {estimate.nodes:,} nodes, {estimate.dofs:,} dofs, "
          f"{estimate.memory_bytes / 1e9:.1f} GB per worker ({estimate.solver})", flush=True)
    domain, settings = mesh.TunnelDomain.from_site(site), mesh.MeshSettings.from_site(site)
    t0 = time.perf_counter()
    tm = mesh.build(domain, args.f_max_hz, settings=settings, band_min_hz=site["fem"]["frequency_min_hz"],
                    cache_dir=args.mesh_cache_dir)
    print(f"mesh: {tm.skfem.nvertices:,} nodes, {tm.skfem.nelements:,} tetrahedra "
          f"({time.perf_counter() - t0:.1f} s, not timed below)", flush=True)
    chunk = args.chunk_frequencies  # None: the default of the site's [fem] sweep
    rows, reference = [], None
    for workers in args.workers:
        with dask_client(workers=workers) as client:
            client.run(lambda: None)  # workers up before the clock starts
            t0 = time.perf_counter()
            frf = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=args.mesh_cache_dir, progress=False,
                                   client=client, chunk_frequencies=chunk)
            wall = time.perf_counter() - t0
        (timing,) = json.loads(frf.attrs["timings"]).values()  # the one band
        builds, solve = timing["build_s"], timing["solve_s"]
        core_share = timing["cpu_s"] / timing["wall_s"]  # of one core, per task
        if reference is None:
            reference, difference = frf, 0.0
        else:
            difference = float(np.max(np.abs(frf.invert_m_per_n - reference.invert_m_per_n))
                               / np.max(np.abs(reference.invert_m_per_n)))
        rows.append({"workers": workers, "wall_s": round(wall, 2), "build_s_per_worker": round(float(np.mean(builds)), 2),
                     "solve_s_total": round(solve, 2), "core_share": round(core_share, 3), "chunks": timing["chunks"],
                     "frequencies": frf.frequency_hz.size, "dofs": timing["dofs"],
                     "max_relative_difference": f"{difference:.2e}"})
        print(f"{workers} worker(s): {wall:.1f} s wall; model build {np.mean(builds):.1f} s on each of "
              f"{len(builds)} worker(s); {solve:.1f} s of chunk solves, each task on {100 * core_share:.0f} % of a core; max relative difference to the first run "
              f"{difference:.1e}", flush=True)
    base = rows[0]["wall_s"] * rows[0]["workers"]
    for row in rows:
        row["speedup"] = round(base / row["wall_s"], 3)
        row["efficiency"] = round(row["speedup"] / row["workers"], 3)
        print(f"workers {row['workers']}: speed-up {row['speedup']:.2f}, efficiency {row['efficiency']:.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as handle:
        fields = ["workers", "wall_s", "speedup", "efficiency", "build_s_per_worker", "solve_s_total", "core_share", "chunks",
                  "frequencies", "dofs", "max_relative_difference"]
        writer = csv.DictWriter(handle, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
