"""Benchmark the soil FRF computation: the obvious way against the 3D default, and the 3D path
against the 2.5D path.

Part 1, over ``1 .. --f-max-hz`` at 1 Hz on the site's tunnel, 3D model (``[fem] model`` is set
to ``"fem3d"`` whatever the site file says):

* **obvious**: one mesh for f_max for every frequency, P1, and per frequency
  ``scipy.sparse.linalg.spsolve`` (SuperLU, default COLAMD ordering) of the full constrained
  system. It is far too slow to run at every frequency, so it is timed on ``--obvious-sample``
  frequencies spread over the range and its time **scaled by the number of frequencies** (said in
  the output). It runs under an address-space limit (``--obvious-memory-gb``) so that a fill-in
  explosion fails cleanly instead of swamping a shared machine; a failure is reported as such.
* **default**: ``fem.fem3d.sweep.compute_soil_frf`` with the site's settings (bands, element order,
  solver "auto" = PARDISO with the analysis once per mesh and factorisations reused across
  frequencies), every frequency.

It prints both times, their ratio, each one's peak memory (max RSS of its own process) and the
largest difference between the two FRF sets at the sampled frequencies (relative to the largest
receptance).

Part 2 (``--full``), the site's full frequency grid (Turin: 1-300 Hz at 1 Hz) by each path:

* **2.5D** (``fem.fem25d.compute_soil_frf``, the settings `fem.soil_model` uses): the whole grid,
  its bands on a local Dask cluster of ``--workers`` single-threaded workers (0: in the variant's
  own process); timed against the 5-minute goal of issue 7. Then the same sweep with the fixed
  wavenumber grid and PML used before issue 12 (``Fem25dSettings.fixed_sampling``; skip with
  ``--skip-fixed-sampling``), and the ratio error-controlled / fixed of wall time, CPU time and
  factorisations, from the same run.
* **3D** (``fem.fem3d.sweep.compute_soil_frf``, serial in its process, every band meshed afresh): for
  each band of ``[fem] bands_hz`` the nodes, dofs and peak memory are first estimated from its
  size rule (`mesh.estimate`, `fem.memory`); a band over ``--memory-limit-gb`` is **not run**
  (the memory guard would refuse it), the others run one process each (``--timeout-3d-s``
  bounds each; a band stopped by it is reported and left out of the ratio).
* the 2.5D path once more on exactly the frequencies the 3D bands computed, so that the ratio
  3D / 2.5D of wall time, CPU time and peak memory is taken on the same frequencies, in one run.

Every variant runs in its own process; its peak memory is the largest resident set of that
process (2.5D on Dask: the variant's process plus the sum of its workers' peaks). A summary
table is printed; with ``--out DIR`` it is written as ``DIR/bench_summary.csv`` together with
``DIR/bench.json`` (every figure) and the FRFs of part 1 (``default.npz``, ``obvious.npz``).

Examples
--------
python scripts/bench_frf.py                                  # part 1 on sites/turin_full_space.toml, to 60 Hz
python scripts/bench_frf.py --full --skip-part1 --out results/bench    # part 2: 2.5D, 3D bands that fit
python scripts/bench_frf.py --full --skip-part1 --skip-3d    # part 2, 2.5D only (3D bands estimated)
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from coupling.site import load_site_or_exit

import numpy as np

#: The 2.5D full-sweep goal of issue 7, s.
GOAL_SECONDS = 300.0

#: Columns of the summary table, units in the names.
SUMMARY_COLUMNS = ("path", "variant", "frequencies", "f_min_hz", "f_max_hz", "estimated_nodes", "estimated_dofs",
                   "estimated_memory_gb", "run", "wall_s", "cpu_s", "peak_memory_gib", "model")


# ------------------------------------------------------------------------------ site variants

def with_model(site: dict, model: str) -> dict:
    """A copy of ``site`` whose ``[fem] model`` is ``model`` (the bench never trusts the file's)."""
    site = json.loads(json.dumps(site))
    site.setdefault("fem", {})["model"] = model
    return site


def _limited_site(site: dict, f_max: float) -> dict:
    site = with_model(site, "fem3d")
    fem = site["fem"]
    fem.update(frequency_min_hz=1.0, frequency_step_hz=1.0, frequency_max_hz=f_max)
    fem["bands_hz"] = [b for b in fem.get("bands_hz", [f_max]) if b < f_max] + [f_max]
    return site


def _peak_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _usage() -> tuple[float, float]:
    """``(peak resident GiB, CPU s)`` of the calling process (run on Dask workers too)."""
    return _peak_gib(), _cpu_s()


# ------------------------------------------------------------------------------ part 1 workers

def worker_default(site: dict, out: Path, f_max: float) -> dict:
    from fem.fem3d.sweep import compute_soil_frf

    t0 = time.perf_counter()
    frf = compute_soil_frf(_limited_site(site, f_max), cache_dir=None)
    seconds = time.perf_counter() - t0
    np.savez(out, frequency_hz=frf.frequency_hz, invert=frf.invert_m_per_n)
    return {"seconds": seconds, "peak_gb": _peak_gib(), "frequencies": int(frf.frequency_hz.size),
            "mesh": frf.attrs["mesh"], "solver": frf.attrs["solver"]}


def worker_obvious(site: dict, out: Path, f_max: float, sample: int, memory_gb: float) -> dict:
    import scipy.sparse.linalg as spla

    import mesh as mesh_pkg
    from fem.fem3d.frf import invert_operator
    from fem.fem3d.loads import footprint_load
    from fem.fem3d.model import HarmonicModel
    from fem.settings import FemSettings

    limit = int(memory_gb * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    site = _limited_site(site, f_max)
    settings = FemSettings.from_site(site)
    domain = mesh_pkg.TunnelDomain.from_site(site)
    mesh_settings = mesh_pkg.MeshSettings(**{**site.get("mesh", {}), "element_order": 1})
    frequencies = settings.frequencies_hz()
    chosen = frequencies[np.unique(np.linspace(0, frequencies.size - 1, sample).round().astype(int))]
    t0 = time.perf_counter()
    tm = mesh_pkg.build(domain, f_max, settings=mesh_settings, band_min_hz=float(frequencies[0]))
    model = HarmonicModel.from_mesh(tm, order=1, damping=settings.damping_model, solver="superlu")
    load = model.problem.restrict(footprint_load(tm.skfem, model.element, model.dofs, tm.boundaries["footprint"]))
    distance = np.arange(0.0, domain.extent.study_length_m + 1e-9, settings.distance_step_m)
    observe = invert_operator(tm.skfem, model.element, model.dofs, tm.boundaries["tunnel_inner"], distance,
                              length_m=domain.footprint.length_m, width_m=domain.footprint.width_m)
    setup = time.perf_counter() - t0
    rows, per_frequency = [], []
    status = "ok"
    for f in chosen:
        t1 = time.perf_counter()
        try:
            u = spla.spsolve(model.problem.matrix(f).tocsc(), load.astype(complex))
        except MemoryError:
            status = f"spsolve ran out of the {memory_gb:g} GiB limit at {f:g} Hz ({model.problem.size} dofs)"
            break
        per_frequency.append(time.perf_counter() - t1)
        rows.append(observe @ model.problem.expand(u))
    if rows:
        np.savez(out, frequency_hz=chosen[:len(rows)], invert=np.array(rows))
    mean = float(np.mean(per_frequency)) if per_frequency else float("nan")
    return {"status": status, "setup_seconds": setup, "seconds_per_frequency": mean,
            "sampled": [float(f) for f in chosen[:len(rows)]], "frequencies": int(frequencies.size),
            "scaled_seconds": setup + mean * frequencies.size, "peak_gb": _peak_gib(),
            "dofs": int(model.problem.size), "tetrahedra": int(tm.skfem.nelements)}


# ------------------------------------------------------------------------------ part 2 workers

def worker_fem25d(site: dict, frequencies_hz: np.ndarray, workers: int, sampling: str = "controlled") -> dict:
    """The 2.5D path on ``frequencies_hz``; ``workers`` Dask workers (0: in this process).

    ``sampling="fixed"``: the wavenumber grid and PML before issue 12
    (`Fem25dSettings.fixed_sampling`), to time the error control against it in the same run.
    """
    from dataclasses import replace

    from fem.fem25d import Fem25dSettings, compute_soil_frf
    from fem.settings import FemSettings
    from fem.soil_model import settings_25d

    site = with_model(site, "fem2.5d")
    fem = FemSettings.from_site(site)
    # what the site's run computes (fem.soil_model), in this process or on this many workers
    settings = (Fem25dSettings.fixed_sampling(distance_step_m=fem.distance_step_m) if sampling == "fixed"
                else replace(settings_25d(fem), workers=1))
    t0 = time.perf_counter()
    if workers == 0:
        frf = compute_soil_frf(site, frequencies_hz, settings=settings, progress=False)
        usage = {}
    else:
        from coupling.distributed import dask_client

        with dask_client(workers=workers) as client:
            frf = compute_soil_frf(site, frequencies_hz, settings=settings, client=client, progress=False)
            usage = client.run(_usage)
    seconds = time.perf_counter() - t0
    peak, cpu = _usage()
    return {"status": "ok", "seconds": seconds, "cpu_s": cpu + sum(c for _, c in usage.values()),
            "peak_gib": peak + sum(p for p, _ in usage.values()), "peak_gib_this_process": peak,
            "peak_gib_workers": sorted(p for p, _ in usage.values()), "workers": workers,
            "frequencies": int(frf.frequency_hz.size), "f_min_hz": float(frf.frequency_hz[0]),
            "f_max_hz": float(frf.frequency_hz[-1]), "bands": json.loads(frf.attrs["timings"]),
            "model": f"fem2.5d ({sampling} sampling); {frf.attrs['mesh']}; {frf.attrs['factorisations']} "
                     f"factorisations; {frf.attrs['wavenumbers_per_frequency']} wavenumbers per frequency; "
                     f"distances 0-{frf.max_distance_m:g} m",
            "factorisations": int(frf.attrs["factorisations"]), "sampling": sampling}


def worker_fem3d_band(site: dict, band_hz: float, memory_limit_bytes: float) -> dict:
    """One band of the 3D sweep (``[fem] bands_hz`` edge ``band_hz``), meshed afresh, serial."""
    from fem.memory import InsufficientMemoryError
    from fem.settings import FemSettings
    from fem.fem3d.sweep import compute_soil_frf

    site = with_model(site, "fem3d")
    frequencies = dict(FemSettings.from_site(site).bands())[band_hz]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_mesh_") as mesh_cache:
        try:
            frf = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, frequencies_hz=frequencies,
                                   memory_limit_bytes=memory_limit_bytes, progress=False)
        except InsufficientMemoryError as error:
            return {"status": f"refused by the memory guard after meshing: {error}"}
    seconds = time.perf_counter() - t0
    peak, cpu = _usage()
    return {"status": "ok", "seconds": seconds, "cpu_s": cpu, "peak_gib": peak,
            "frequencies": int(frf.frequency_hz.size), "f_min_hz": float(frf.frequency_hz[0]),
            "f_max_hz": float(frf.frequency_hz[-1]),
            "model": f"fem3d; {frf.attrs['mesh']}; solver {frf.attrs['solver']}; damping {frf.attrs['damping']}"}


# ------------------------------------------------------------------------------ the 3D band plan

def plan_3d_bands(site: dict, memory_limit_bytes: float) -> list[dict]:
    """Estimated size and memory of each 3D band, and whether it fits under the limit.

    The estimate the site check and the memory guard make (`mesh.estimate`, `fem.memory`), before
    anything is meshed.
    """
    import mesh as mesh_pkg
    from fem.memory import dofs_from_nodes, solve_memory_bytes
    from fem.settings import FemSettings
    from mesh.estimate import estimate_tunnel_mesh

    site = with_model(site, "fem3d")
    fem = FemSettings.from_site(site)
    domain = mesh_pkg.TunnelDomain.from_site(site)
    mesh_settings = mesh_pkg.MeshSettings.from_site(site)
    plan = []
    for edge, frequencies in fem.bands():
        band = {"band_hz": float(edge), "f_min_hz": float(frequencies[0]), "f_max_hz": float(frequencies[-1]),
                "frequencies": int(frequencies.size), "frequency_hz": frequencies.tolist()}
        try:
            nodes = estimate_tunnel_mesh(domain, edge, settings=mesh_settings,
                                         band_min_hz=float(frequencies[0]))["nodes"]
        except ValueError as error:  # the mesh rules admit no mesh for this band
            plan.append({**band, "estimated_nodes": "", "estimated_dofs": "", "solver": "",
                         "estimated_memory_gb": math.nan, "fits": False, "why_not": f"not run: {error}"})
            continue
        dofs = dofs_from_nodes(nodes, order=mesh_settings.element_order)
        solver, memory = solve_memory_bytes(dofs, solver=fem.solver, precision=fem.precision,
                                            order=mesh_settings.element_order, limit_bytes=memory_limit_bytes,
                                            sweep=fem.sweep, absorbing=domain.extent.absorbing)
        plan.append({**band, "estimated_nodes": int(nodes), "estimated_dofs": int(dofs), "solver": solver,
                     "estimated_memory_gb": memory / 1e9, "fits": bool(memory <= memory_limit_bytes)})
    return plan


# ------------------------------------------------------------------------------ summary

def compare_paths(bands_3d: list[dict], common_25d: dict) -> dict | None:
    """Ratios 3D / 2.5D on the frequencies both paths computed.

    Parameters
    ----------
    bands_3d : list of dict
        The 3D bands, each with ``"result"`` (a `worker_fem3d_band` answer, or absent when not run).
    common_25d : dict
        `worker_fem25d` on the frequencies of the 3D bands that ran.

    Returns
    -------
    dict or None
        ``frequencies``, ``wall``, ``cpu`` and ``peak_memory`` ratios (3D wall and CPU time summed
        over its bands, its peak memory the largest band's), or None if nothing is common.
    """
    done = [b["result"] for b in bands_3d if b.get("result", {}).get("status") == "ok"]
    if not done or common_25d.get("status") != "ok":
        return None
    frequencies = sum(r["frequencies"] for r in done)
    if frequencies != common_25d["frequencies"]:
        raise ValueError(f"the 2.5D comparison run has {common_25d['frequencies']} frequencies, the 3D bands "
                         f"{frequencies}: not the same frequencies")
    wall = sum(r["seconds"] for r in done)
    cpu = sum(r["cpu_s"] for r in done)
    peak = max(r["peak_gib"] for r in done)
    return {"frequencies": frequencies, "wall_3d_s": wall, "wall_25d_s": common_25d["seconds"],
            "wall": wall / common_25d["seconds"], "cpu": cpu / common_25d["cpu_s"],
            "peak_memory": peak / common_25d["peak_gib"]}


def summary_rows(full_25d: dict | None, bands_3d: list[dict], common_25d: dict | None,
                 fixed_25d: dict | None = None) -> list[dict]:
    """Rows of the part-2 summary table (`SUMMARY_COLUMNS`; empty cells where nothing applies)."""
    def measured(path: str, variant: str, result: dict, **extra) -> dict:
        ok = result.get("status") == "ok"
        row = dict.fromkeys(SUMMARY_COLUMNS, "")
        row.update(path=path, variant=variant, run="yes" if ok else "failed", model=result.get("model",
                   result.get("status", "")), **extra)
        if ok:
            row.update(frequencies=result["frequencies"], f_min_hz=result["f_min_hz"], f_max_hz=result["f_max_hz"],
                       wall_s=round(result["seconds"], 2), cpu_s=round(result["cpu_s"], 2),
                       peak_memory_gib=round(result["peak_gib"], 3))
        return row

    rows = []
    if full_25d is not None:
        rows.append(measured("2.5D", "full sweep", full_25d))
    if fixed_25d is not None:
        rows.append(measured("2.5D", "full sweep, fixed sampling (before issue 12)", fixed_25d))
    for band in bands_3d:
        memory = band["estimated_memory_gb"]
        estimate = dict(frequencies=band["frequencies"], f_min_hz=band["f_min_hz"], f_max_hz=band["f_max_hz"],
                        estimated_nodes=band["estimated_nodes"], estimated_dofs=band["estimated_dofs"],
                        estimated_memory_gb=round(memory, 2) if math.isfinite(memory) else "")
        variant = f"band <= {band['band_hz']:g} Hz"
        if "result" in band:
            rows.append(measured("3D", variant, band["result"], **estimate))
        else:
            row = dict.fromkeys(SUMMARY_COLUMNS, "")
            row.update(path="3D", variant=variant, run="no", model=band["why_not"], **estimate)
            rows.append(row)
    if common_25d is not None:
        rows.append(measured("2.5D", "3D's frequencies", common_25d))
    return rows


def format_table(rows: list[dict], columns=SUMMARY_COLUMNS) -> str:
    """A fixed-width text table of ``rows`` (the last column left unpadded)."""
    cells = [[str(c) for c in columns]] + [[_cell(row[c]) for c in columns] for row in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns) - 1)]
    return "\n".join("  ".join([cell.rjust(w) if i > 1 else cell.ljust(w) for i, (cell, w) in
                                enumerate(zip(line, widths))] + [line[-1]]) for line in cells)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def write_csv(rows: list[dict], path: Path, columns=SUMMARY_COLUMNS) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)


# ------------------------------------------------------------------------------ driver

def _run_worker(kind: str, args: argparse.Namespace, out: Path | None = None, *, timeout_s: float | None = None,
                **options) -> dict:
    command = [sys.executable, __file__, "--worker", kind, "--site", str(args.site), "--f-max-hz", str(args.f_max_hz),
               "--obvious-sample", str(args.obvious_sample), "--obvious-memory-gb", str(args.obvious_memory_gb),
               "--worker-out", str(out), "--worker-options", json.dumps(options)]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"status": f"did not finish within {timeout_s:g} s"}
    if result.returncode != 0:
        return {"status": f"worker failed: {result.stderr.strip().splitlines()[-1] if result.stderr else result.returncode}"}
    return json.loads(result.stdout.strip().splitlines()[-1])


def _worker_main(args: argparse.Namespace, site: dict) -> int:
    logging.basicConfig(level=logging.WARNING)
    options = json.loads(args.worker_options)
    if args.worker == "obvious":
        info = worker_obvious(site, args.worker_out, args.f_max_hz, args.obvious_sample, args.obvious_memory_gb)
    elif args.worker == "default":
        info = worker_default(site, args.worker_out, args.f_max_hz)
    elif args.worker == "fem25d":
        info = worker_fem25d(site, np.asarray(options["frequency_hz"], dtype=float), options["workers"],
                             options.get("sampling", "controlled"))
    else:
        info = worker_fem3d_band(site, options["band_hz"], options["memory_limit_bytes"])
    print(json.dumps(info))
    return 0


def part1(args: argparse.Namespace, out: Path, report: dict) -> None:
    default = _run_worker("default", args, out / "default.npz")
    print(f"default  ({default.get('solver')}): {default.get('seconds', float('nan')):.1f} s for "
          f"{default.get('frequencies')} frequencies, peak {default.get('peak_gb', float('nan')):.2f} GiB; "
          f"{default.get('mesh', default.get('status'))}", flush=True)
    obvious = _run_worker("obvious", args, out / "obvious.npz", timeout_s=args.obvious_timeout_s)
    print(f"obvious  (spsolve, P1, one mesh): {obvious.get('status')}; setup "
          f"{obvious.get('setup_seconds', float('nan')):.1f} s, {obvious.get('seconds_per_frequency', float('nan')):.1f} s "
          f"per frequency at {obvious.get('sampled')} Hz, scaled to {obvious.get('frequencies')} frequencies: "
          f"{obvious.get('scaled_seconds', float('nan')):.0f} s; peak {obvious.get('peak_gb', float('nan')):.2f} GiB; "
          f"{obvious.get('dofs')} dofs", flush=True)
    report.update(default=default, obvious=obvious)
    if "seconds" in default and np.isfinite(obvious.get("scaled_seconds", np.nan)):
        ratio = obvious["scaled_seconds"] / default["seconds"]
        with np.load(out / "default.npz") as d, np.load(out / "obvious.npz") as o:
            index = np.searchsorted(d["frequency_hz"], o["frequency_hz"])
            difference = float(np.abs(d["invert"][index] - o["invert"]).max() / np.abs(o["invert"]).max())
        print(f"ratio obvious / default: {ratio:.1f}x; largest FRF difference at the sampled frequencies: "
              f"{difference:.2e} of the largest receptance", flush=True)
        report.update(ratio=ratio, largest_difference=difference)


def part2(args: argparse.Namespace, site: dict, report: dict) -> list[dict]:
    from fem.memory import memory_limit_bytes
    from fem.settings import FemSettings

    limit = memory_limit_bytes(None if args.memory_limit_gb is None else 1e9 * args.memory_limit_gb)
    frequencies = FemSettings.from_site(with_model(site, "fem2.5d")).frequencies_hz()
    where = "in its process" if args.workers == 0 else f"on {args.workers} Dask workers"
    print(f"part 2: the full sweep, {frequencies.size} frequencies {frequencies[0]:g}-{frequencies[-1]:g} Hz",
          flush=True)
    full = _run_worker("fem25d", args, frequency_hz=frequencies.tolist(), workers=args.workers)
    if full.get("status") == "ok":
        verdict = "meets" if full["seconds"] < GOAL_SECONDS else "misses"
        parts = (f" ({full['peak_gib_this_process']:.2f} GiB this process + workers "
                 f"{', '.join(f'{p:.2f}' for p in full['peak_gib_workers'])} GiB)" if full["peak_gib_workers"] else "")
        print(f"2.5D full sweep ({where}): {full['seconds']:.1f} s wall, {full['cpu_s']:.0f} s CPU, peak "
              f"{full['peak_gib']:.2f} GiB{parts}; {verdict} the {GOAL_SECONDS:g} s goal "
              f"({full['seconds'] / GOAL_SECONDS:.2f} of it)", flush=True)
    else:
        print(f"2.5D full sweep: {full.get('status')}", flush=True)
    fixed = None
    if not args.skip_fixed_sampling:
        fixed = _run_worker("fem25d", args, frequency_hz=frequencies.tolist(), workers=args.workers, sampling="fixed")
        if fixed.get("status") == "ok" and full.get("status") == "ok":
            print(f"2.5D full sweep, fixed sampling before issue 12 ({where}): {fixed['seconds']:.1f} s wall, "
                  f"{fixed['cpu_s']:.0f} s CPU, {fixed['factorisations']} factorisations; error-controlled / fixed: "
                  f"wall {full['seconds'] / fixed['seconds']:.2f}x, CPU {full['cpu_s'] / fixed['cpu_s']:.2f}x, "
                  f"factorisations {full['factorisations'] / fixed['factorisations']:.2f}x", flush=True)
            report["ratio_controlled_over_fixed"] = {"wall": full["seconds"] / fixed["seconds"],
                                                     "cpu": full["cpu_s"] / fixed["cpu_s"],
                                                     "factorisations": full["factorisations"] / fixed["factorisations"]}
        else:
            print(f"2.5D full sweep, fixed sampling: {fixed.get('status')}", flush=True)

    bands = plan_3d_bands(site, limit)
    print(f"3D bands (estimated before meshing; memory limit {limit / 1e9:.1f} GB):", flush=True)
    for band in bands:
        if "why_not" in band:
            pass
        elif not band["fits"]:
            band["why_not"] = f"not run: needs about {band['estimated_memory_gb']:.1f} GB > {limit / 1e9:.1f} GB"
        elif args.skip_3d:
            band["why_not"] = "not run: --skip-3d"
        else:
            band["result"] = _run_worker("fem3d-band", args, timeout_s=args.timeout_3d_s, band_hz=band["band_hz"],
                                         memory_limit_bytes=limit)
        state = band.get("why_not") or (
            f"ran: {band['result']['seconds']:.1f} s, peak {band['result']['peak_gib']:.2f} GiB"
            if band["result"].get("status") == "ok" else band["result"]["status"])
        size = ("no estimate" if band["estimated_nodes"] == "" else
                f"about {band['estimated_nodes']:,} nodes, {band['estimated_dofs']:,} dofs, {band['solver']}, "
                f"{band['estimated_memory_gb']:.1f} GB")
        print(f"  band <= {band['band_hz']:g} Hz ({band['frequencies']} frequencies): {size}; {state}", flush=True)

    done = [b for b in bands if b.get("result", {}).get("status") == "ok"]
    common = None
    if done:
        shared = np.concatenate([b["frequency_hz"] for b in done])
        common = _run_worker("fem25d", args, frequency_hz=shared.tolist(), workers=args.workers)
        ratios = compare_paths(bands, common)
        if ratios is not None:
            ranges = ", ".join(f"{b['f_min_hz']:g}-{b['f_max_hz']:g} Hz" for b in done)
            print(f"ratio 3D / 2.5D on the {ratios['frequencies']} frequencies both computed "
                  f"({ranges}; not the full sweep): "
                  f"wall {ratios['wall']:.1f}x ({ratios['wall_3d_s']:.0f} s / {ratios['wall_25d_s']:.0f} s), "
                  f"CPU {ratios['cpu']:.1f}x, peak memory {ratios['peak_memory']:.1f}x", flush=True)
            report["ratio_3d_over_25d"] = ratios
    else:
        print("ratio 3D / 2.5D: no 3D band ran, so no frequency was computed by both", flush=True)
    report.update(full_25d=full, fixed_25d=fixed, bands_3d=bands, common_25d=common, memory_limit_gb=limit / 1e9,
                  goal_s=GOAL_SECONDS)
    return summary_rows(full, bands, common, fixed)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=Path("sites/turin_full_space.toml"), help="site file (default: %(default)s)")
    parser.add_argument("--f-max-hz", type=float, default=60.0, help="upper frequency of part 1, Hz (default: %(default)s)")
    parser.add_argument("--obvious-sample", type=int, default=2,
                        help="frequencies at which the obvious way is timed (default: %(default)s)")
    parser.add_argument("--obvious-memory-gb", type=float, default=12.0,
                        help="address-space limit of the obvious way's process, GiB (default: %(default)s)")
    parser.add_argument("--obvious-timeout-s", type=float, default=1800.0,
                        help="wall-time limit of the obvious way's process, s (default: %(default)s)")
    parser.add_argument("--full", action="store_true", help="part 2: the full sweep by the 2.5D and 3D paths")
    parser.add_argument("--skip-part1", action="store_true", help="only part 2")
    parser.add_argument("--skip-fixed-sampling", action="store_true",
                        help="part 2: do not run the 2.5D sweep a second time with the fixed wavenumber grid and "
                             "PML of before issue 12 (the cost comparison of the error control)")
    parser.add_argument("--skip-3d", action="store_true",
                        help="part 2: estimate the 3D bands but run none of them (and so no ratio)")
    parser.add_argument("--workers", type=int, default=None,
                        help="part 2: Dask workers of the 2.5D path (default: one per core; 0: in its process)")
    parser.add_argument("--timeout-3d-s", type=float, default=None,
                        help="part 2: wall-time limit of each 3D band's process, s; a band stopped by it is "
                             "reported and left out of the ratio (default: none)")
    parser.add_argument("--memory-limit-gb", type=float, default=None,
                        help="part 2: memory a 3D band may use, GB (default: $METROVIB_MEMORY_LIMIT_GB, else 80 %% "
                             "of the memory available at the start)")
    parser.add_argument("--out", type=Path, default=None,
                        help="write bench_summary.csv, bench.json and part 1's FRFs here (default: nothing written)")
    parser.add_argument("--worker", choices=("default", "obvious", "fem25d", "fem3d-band"), help=argparse.SUPPRESS)
    parser.add_argument("--worker-out", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--worker-options", default="{}", help=argparse.SUPPRESS)
    return parser


def check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """Reject bad values (``parser.error``, naming the option, the value and the allowed range)."""
    positive = {"--f-max-hz": args.f_max_hz, "--obvious-memory-gb": args.obvious_memory_gb,
                "--obvious-timeout-s": args.obvious_timeout_s, "--memory-limit-gb": args.memory_limit_gb,
                "--timeout-3d-s": args.timeout_3d_s}
    for name, value in positive.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"{name} must be a finite number > 0, got {value}")
    if args.f_max_hz < 1.0:
        parser.error(f"--f-max-hz must be >= 1 Hz (part 1 runs from 1 Hz), got {args.f_max_hz}")
    if args.obvious_sample < 1:
        parser.error(f"--obvious-sample must be >= 1 frequency, got {args.obvious_sample}")
    if args.workers is not None and args.workers < 0:
        parser.error(f"--workers must be >= 0 (0: the 2.5D bands in the variant's own process), got {args.workers}")
    if args.skip_part1 and not args.full:
        parser.error("--skip-part1 without --full leaves nothing to run")
    if args.skip_3d and not args.full:
        parser.error("--skip-3d applies to part 2: add --full")
    if args.workers is None:
        from coupling.distributed import local_workers

        args.workers = local_workers()
    return args


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    site = load_site_or_exit(args.site, "bench_frf.py")
    if args.worker:
        return _worker_main(args, site)
    args = check_args(parser, args)

    report = {"command": " ".join([Path(sys.argv[0]).name] + (sys.argv[1:] if argv is None else list(argv)))}
    with tempfile.TemporaryDirectory(prefix="bench_frf_") as scratch:
        out = Path(scratch) if args.out is None else args.out
        out.mkdir(parents=True, exist_ok=True)
        if not args.skip_part1:
            part1(args, out, report)
        rows = part2(args, site, report) if args.full else []
        if rows:
            print("\nsummary (part 2):\n" + format_table(rows), flush=True)
        if args.out is not None:
            (args.out / "bench.json").write_text(json.dumps(report, indent=2))
            written = [args.out / "bench.json"]
            if rows:
                write_csv(rows, args.out / "bench_summary.csv")
                written.append(args.out / "bench_summary.csv")
            print(f"wrote {', '.join(map(str, written))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
