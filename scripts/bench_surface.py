"""Surface receivers of the 2.5D model: validation against the layered half-space Green's function,
the limits, and the cost of a site with receivers out to the buildings.

Modes (each prints its figures and writes a CSV into ``--out``):

``--validate``
    No tunnel: a homogeneous half-space (Vs 400 m/s, nu 0.3, rho 2000 kg/m^3, xi 0.02) with the
    vertical footprint load 5 m below the free surface; receivers on the surface at 0-50 m from the
    load line and buried (2 m under the surface at 3 m, and 10 m down at 5 m), every longitudinal
    distance 0-50 m. The reference is `coupling.halfspace.layered_halfspace_receptance` (stiffness
    matrices, Hankel transform: an independent method). Prints the error in dB,
    ``20 log10(|H_2.5D| / |H_ref|)``: median and 90th percentile of its magnitude per frequency
    and over all, where ``|H_ref|`` is within 40 dB of the largest at that frequency (deeper
    interference nodes and the damped-out far field carry no level anyone reads).
``--two-layer``
    The same with a 3 m soft layer (Vs 200 m/s, xi 0.03) over the half-space.
    With one layer it also fits the decay of the surface receivers 20-50 m away against a
    Rayleigh wave's ``1/sqrt(r) exp(-xi k_R r)``.
``--limits``
    (a) the invert FRFs of the Turin tunnel (homogeneous soil) as the depth grows, against the
    full space; (b) the surface FRFs with the section margin and the PML doubled.
``--turin`` / ``--soft``
    The Turin default with the surface line out to 50 m (and, with ``--soft``, its top layer at
    Vs 150 m/s), 1-300 Hz: wall time and peak memory (of this process and of the Dask workers).
    With ``--frequencies`` only those (a sample, e.g. ``299,300``: the top band's size and memory
    within minutes), its time beside `fem.fem25d.cost`'s estimate, which scales the whole sweep's.
``--pencil``
    The reduced model's evaluation through the eigen-decomposition of its quadratic pencil
    against batched dense solves, in one run on the same frequencies (``--frequencies``, default
    100,101,102) of the Turin surface site, in this process: CPU time of each and the largest
    difference of the results (they should agree to round-off).
``--basis-sizes 160,320``
    The reduced basis' largest size (a full basis restarts empty), in one run on the same
    frequencies (``--frequencies``, default 61-80 Hz) of the Turin surface site: CPU time and
    factorisations per frequency for each size.

    python scripts/bench_surface.py --validate --out results/surface
    python scripts/bench_surface.py --turin --soft --out /tmp/bench_surface
    python scripts/bench_surface.py --pencil --frequencies 100,101,102
    python scripts/bench_surface.py --basis-sizes 160,320
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import resource
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from coupling.halfspace import Layer, layered_halfspace_receptance  # noqa: E402
from fem.fem25d import Fem25dSettings  # noqa: E402
from fem.fem25d.frf import compute_section_frf  # noqa: E402
from fem.fem25d.model import Material, Receiver, SectionModel  # noqa: E402

logger = logging.getLogger("bench_surface")

VALIDATION_FREQUENCIES_HZ = (2.0, 5.0, 10.0, 20.0, 40.0, 63.0, 100.0, 160.0, 250.0, 300.0)
SOURCE_DEPTH_M = 5.0
SURFACE_OFFSETS_M = (0.0, 2.5, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0)
BURIED = ((3.0, 2.0), (5.0, 10.0))  # (offset m, depth m)
DYNAMIC_RANGE_DB = 40.0


def _percentiles(error_db: np.ndarray) -> tuple[float, float, float]:
    e = np.abs(error_db[np.isfinite(error_db)])
    return float(np.median(e)), float(np.percentile(e, 90)), float(e.max())


def validate(profile: list[tuple[float | None, float, float, float, float]], label: str, out: Path,
             frequencies_hz=VALIDATION_FREQUENCIES_HZ) -> dict:
    """2.5D half-space (no tunnel) against the stiffness-matrix reference; prints and returns errors.

    ``profile``: ``(thickness_m or None, Vs m/s, nu, rho kg/m^3, xi)`` from the surface down.
    """
    depth = SOURCE_DEPTH_M
    receivers = [Receiver(f"surface_{x:g}m", x, depth) for x in SURFACE_OFFSETS_M]
    receivers += [Receiver(f"buried_{x:g}m_{d:g}m", x, depth - d) for x, d in BURIED]
    model = SectionModel.half_space([(t, Material(f"layer {i}", vs, nu, rho, xi))
                                     for i, (t, vs, nu, rho, xi) in enumerate(profile)],
                                    depth_m=depth, receivers=tuple(receivers))
    settings = Fem25dSettings(band_upper_edges_hz=tuple(frequencies_hz), max_distance_m=50.0, distance_step_m=1.0)
    start = time.perf_counter()
    fe = compute_section_frf(model, frequencies_hz, settings=settings, progress=False)
    fe_seconds = time.perf_counter() - start
    start = time.perf_counter()
    reference_layers = [Layer(t, vs, nu, rho, xi) for t, vs, nu, rho, xi in profile]
    offsets = np.array([r.x_m for r in receivers] + [0.0])
    depths = np.array([depth - r.y_m for r in receivers] + [depth])
    ref = layered_halfspace_receptance(reference_layers, source_depth_m=depth, frequency_hz=frequencies_hz,
                                       receiver_offset_m=offsets, receiver_depth_m=depths, distance_m=fe.distance_m,
                                       footprint_width_m=model.footprint_width_m,
                                       footprint_length_m=model.footprint_length_m)
    ref_seconds = time.perf_counter() - start
    h = np.concatenate([fe.receiver_m_per_n, fe.invert_m_per_n[:, None, :]], axis=1)
    error = 20 * np.log10(np.abs(h) / np.abs(ref))
    level = 20 * np.log10(np.abs(ref) / np.abs(ref).max(axis=(1, 2), keepdims=True))
    kept = np.where(level > -DYNAMIC_RANGE_DB, error, np.nan)
    print(f"\n{label}: load {depth:g} m deep, receivers {len(receivers)} + driving point, "
          f"distances 0-50 m every 1 m; 2.5D {fe_seconds:.0f} s, reference {ref_seconds:.0f} s")
    print(f"{'f (Hz)':>7} {'dofs':>7} {'k samples':>9} {'median dB':>9} {'p90 dB':>7} {'max dB':>7}"
          f" {'driving pt dB':>13} {'surface 50 m, d=0 dB':>20}")
    rows = []
    for i, f in enumerate(frequencies_hz):
        median, p90, worst = _percentiles(kept[i])
        band = fe.stats["bands"][i]
        rows.append({"frequency_hz": f, "dofs": band["n_dofs"], "wavenumbers": int(fe.stats["wavenumbers"][i]),
                     "median_abs_error_db": median, "p90_abs_error_db": p90, "max_abs_error_db": worst,
                     "driving_point_error_db": float(error[i, -1, 0]),
                     "surface_50m_d0_error_db": float(error[i, len(SURFACE_OFFSETS_M) - 1, 0]),
                     "seconds": band["seconds"]})
        print(f"{f:7g} {band['n_dofs']:7d} {rows[-1]['wavenumbers']:9d} {median:9.3f} {p90:7.3f} {worst:7.2f}"
              f" {rows[-1]['driving_point_error_db']:13.3f} {rows[-1]['surface_50m_d0_error_db']:20.3f}")
    median, p90, worst = _percentiles(kept)
    print(f"{'all':>7} {'':7} {'':9} {median:9.3f} {p90:7.3f} {worst:7.2f}   (goal: median < 0.5, p90 < 1 dB)")
    if len(profile) == 1:
        rayleigh_decay(fe, profile[0], receivers)
    out.mkdir(parents=True, exist_ok=True)
    name = label.lower().replace(" ", "_").replace("-", "_")
    with open(out / f"{name}.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return {"median_db": median, "p90_db": p90, "max_db": worst, "rows": rows}


def rayleigh_decay(fe, material, receivers) -> None:
    """Far surface receivers in the load's section against a Rayleigh wave, ``|H| ~ r^-1/2 exp(-a r)``.

    ``a = xi k_R``: with hysteretic moduli ``(1 + 2i xi)`` every wave speed is ``c sqrt(1 + 2i xi)``,
    so the Rayleigh wavenumber is ``k_R (1 - i xi)`` to first order. Fit ``log(|H| sqrt(r))`` against
    ``r`` over the surface receivers 20-50 m from the load line (``d = 0``) and compare the slope.
    """
    from coupling.halfspace import rayleigh_wave_speed_m_s

    _, vs, nu, _, xi = material
    c_r = rayleigh_wave_speed_m_s(vs, nu)
    names = [r.name for r in receivers]
    far = [(r.x_m, i) for i, r in enumerate(receivers) if r.name.startswith("surface_") and r.x_m >= 20.0]
    r = np.hypot([x for x, _ in far], SOURCE_DEPTH_M)
    print(f"Rayleigh decay, surface receivers {[names[i] for _, i in far]} at d = 0 (c_R = {c_r:.1f} m/s):")
    print(f"{'f (Hz)':>7} {'fitted a (1/m)':>15} {'xi k_R (1/m)':>13} {'ratio':>6}")
    for j, f in enumerate(fe.frequency_hz):
        amplitude = np.abs(fe.receiver_m_per_n[j, [i for _, i in far], 0]) * np.sqrt(r)
        slope = -np.polyfit(r, np.log(amplitude), 1)[0]
        expected = xi * 2 * math.pi * f / c_r
        print(f"{f:7g} {slope:15.4f} {expected:13.4f} {slope / expected:6.2f}")


def limits(out: Path) -> None:
    """(a) invert FRFs as the depth grows, against the full space; (b) surface FRFs with the margin
    and the PML doubled."""
    material = Material("soil", 400.0, 0.3, 2000.0, 0.02)
    site = tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text())
    tunnel = SectionModel.from_site(site)
    frequencies = [10.0, 40.0]
    settings = Fem25dSettings(band_upper_edges_hz=tuple(frequencies), max_distance_m=20.0, distance_step_m=1.0)
    full = compute_section_frf(tunnel, frequencies, settings=settings, progress=False).invert_m_per_n
    print("\n(a) invert FRF of the Turin tunnel in a half-space against the full space "
          "(max over 0-20 m of |H - H_full| / max |H_full|):")
    import dataclasses

    for depth in (10.0, 20.0, 40.0):
        model = dataclasses.replace(tunnel, surface_y_m=depth)
        h = compute_section_frf(model, frequencies, settings=settings, progress=False).invert_m_per_n
        diff = np.abs(h - full).max(axis=1) / np.abs(full).max(axis=1)
        print(f"  axis depth {depth:4g} m: " + ", ".join(f"{f:g} Hz {100 * d:.2f} %" for f, d in zip(frequencies, diff)))
    print("(b) surface FRFs (half-space, load 5 m deep, receivers 0-20 m) with the margin and the PML doubled:")
    receivers = tuple(Receiver(f"s{x:g}", x, SOURCE_DEPTH_M) for x in (0.0, 5.0, 10.0, 20.0))
    base = SectionModel.half_space([(None, material)], depth_m=SOURCE_DEPTH_M, receivers=receivers)
    runs = []
    for margin, pml in ((2.0, 4.0), (4.0, 8.0)):
        st = dataclasses.replace(settings, study_margin_m=margin, pml_thickness_m=pml, pml_elements=int(2 * pml))
        runs.append(compute_section_frf(base, frequencies, settings=st, progress=False).receiver_m_per_n)
    change = np.abs(20 * np.log10(np.abs(runs[1]) / np.abs(runs[0])))
    for j, f in enumerate(frequencies):
        print(f"  {f:g} Hz: largest change {change[j].max():.3f} dB, median {np.median(change[j]):.3f} dB")


def _turin(soft: bool, x_to_m: float = 50.0) -> dict:
    site = tomllib.loads((REPO / "sites" / "turin.toml").read_text())
    for entry in site["receivers"]:
        if "x_to_m" in entry:
            entry["x_to_m"] = x_to_m
    if soft:
        site["soil"]["layers"][0]["shear_wave_speed_m_s"] = 150.0
    return site


def cost(soft: bool, out: Path, workers: int, frequencies=None) -> dict:
    """Time and memory of the Turin default with surface receivers to 50 m, 1-300 Hz, or at the
    given ``frequencies`` only (a sample: its time beside the estimate of the sample and of the
    whole sweep, `fem.fem25d.cost`, which scales the whole sweep's estimate)."""
    from coupling.distributed import dask_client
    from fem.fem25d import compute_soil_frf
    from fem.fem25d.cost import estimate_sweep
    from fem.settings import FemSettings
    from fem.soil_model import settings_25d

    site = _turin(soft)
    fem = FemSettings.from_site(site)
    settings = settings_25d(fem)
    full = fem.frequencies_hz()
    chosen = full if frequencies is None else np.asarray(frequencies, dtype=float)
    label = "Turin, surface to 50 m" + (", top layer Vs 150 m/s" if soft else "")
    model = SectionModel.from_site(site)
    estimate = estimate_sweep(model, chosen, settings, workers=workers)
    print(f"\n{label}, {chosen.size} frequencies: {estimate.summary()}", flush=True)
    start = time.perf_counter()
    with dask_client(None, workers=workers) as client:
        frf = compute_soil_frf(site, chosen, settings=settings, client=client, progress=False)
        worker_peak = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    wall = time.perf_counter() - start
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    peak = max(worker_peak.values()) / 2**20
    total = sum(worker_peak.values()) / 2**20 + own
    timings = json.loads(frf.attrs["timings"])
    print(f"{label}: {frf.frequency_hz.size} frequencies, {len(frf.receiver_names)} receivers, "
          f"wall {wall / 60:.1f} min (estimated {estimate.seconds / 60:.1f}), peak memory {peak:.2f} GiB per "
          f"worker, {total:.2f} GiB in all (goal for 1-300 Hz: 15 min, 12 GiB); {frf.attrs['mesh']}; "
          f"factorisations {frf.attrs['factorisations']}; bands: "
          + ", ".join(f"{name} {band['seconds']:.0f} s" for name, band in timings.items()))
    result = {"wall_s": wall, "estimated_s": estimate.seconds, "peak_gib": peak, "total_gib": total}
    if chosen.size < full.size:
        whole = estimate_sweep(model, full, settings, workers=workers)
        result["projected_full_s"] = whole.seconds * wall / estimate.seconds
        print(f"the whole sweep 1-300 Hz: estimated {whole.seconds / 60:.0f} min, {whole.peak_bytes / 1e9:.1f} GB "
              f"per worker; scaled by this sample's measured / estimated time ({wall / estimate.seconds:.2f}): "
              f"about {result['projected_full_s'] / 60:.0f} min (a sample of a band's first frequencies runs "
              f"high: they need the most factorisations)")
    out.mkdir(parents=True, exist_ok=True)
    frf.to_netcdf(out / ("turin_soft.nc" if soft else "turin_50m.nc"), single_precision=True)
    return result


def pencil(frequencies) -> None:
    """CPU time of the sweep with the pencil evaluation against batched dense solves (one run)."""
    from fem._threads import limited_threads
    from fem.fem25d import reduced

    site = tomllib.loads((REPO / "sites" / "turin.toml").read_text())
    model = SectionModel.from_site(site)
    settings = Fem25dSettings(distance_step_m=float(site["fem"]["distance_step_m"]))
    pencil_solutions = reduced.ReducedBasis._reduced_solutions
    dense_solutions = reduced.ReducedBasis._dense_solutions

    results, seconds = {}, {}
    try:
        for name, evaluate in (("pencil", pencil_solutions), ("dense", dense_solutions)):
            reduced.ReducedBasis._reduced_solutions = evaluate
            start = time.process_time()
            with limited_threads(1):
                results[name] = compute_section_frf(model, np.asarray(frequencies), settings=settings, progress=False)
            seconds[name] = time.process_time() - start
    finally:
        reduced.ReducedBasis._reduced_solutions = pencil_solutions
    a, b = results["pencil"], results["dense"]
    invert = np.abs(a.invert_m_per_n - b.invert_m_per_n).max() / np.abs(b.invert_m_per_n).max()
    level = np.abs(b.receiver_m_per_n)
    shown = level > 1e-5 * level.max(axis=2, keepdims=True)
    receivers = (np.abs(a.receiver_m_per_n - b.receiver_m_per_n)[shown] / level[shown]).max()
    print(f"pencil evaluation, Turin surface site, {', '.join(f'{f:g}' for f in frequencies)} Hz: "
          f"wavenumbers {a.stats['wavenumbers'].tolist()}, factorisations {a.stats['solves'].tolist()}")
    print(f"  CPU: pencil {seconds['pencil']:.1f} s, dense {seconds['dense']:.1f} s, "
          f"ratio {seconds['pencil'] / seconds['dense']:.2f}")
    print(f"  largest difference: invert {invert:.1e} of its largest value, receivers {receivers:.1e} of their own level")


def basis_sizes(frequencies, sizes) -> None:
    """The reduced basis' largest size (``reduced_max_size``; a full basis restarts empty): CPU
    time and factorisations of the same frequencies with each size, in one run."""
    from fem._threads import limited_threads

    site = tomllib.loads((REPO / "sites" / "turin.toml").read_text())
    model = SectionModel.from_site(site)
    results, seconds = {}, {}
    for size in sizes:
        settings = Fem25dSettings(distance_step_m=float(site["fem"]["distance_step_m"]), reduced_max_size=size)
        start = time.process_time()
        with limited_threads(1):
            results[size] = compute_section_frf(model, np.asarray(frequencies), settings=settings, progress=False)
        seconds[size] = time.process_time() - start
        solves = results[size].stats["solves"]
        print(f"reduced_max_size {size}: CPU {seconds[size]:.1f} s, {int(solves.sum())} factorisations, "
              f"per frequency {solves.tolist()}", flush=True)
    first = sizes[0]
    for size in sizes[1:]:
        a, b = results[size], results[first]
        level = np.abs(b.receiver_m_per_n)
        shown = level > 1e-5 * level.max(axis=2, keepdims=True)
        receivers = np.median(np.abs(a.receiver_m_per_n - b.receiver_m_per_n)[shown] / level[shown])
        print(f"  {size} against {first}: CPU ratio {seconds[size] / seconds[first]:.2f}, median difference of "
              f"the receivers {receivers:.1e} of their own level")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--validate", action="store_true", help="homogeneous half-space against the reference")
    parser.add_argument("--two-layer", action="store_true", help="a soft layer over the half-space")
    parser.add_argument("--limits", action="store_true", help="depth -> full space; margin and PML doubled")
    parser.add_argument("--turin", action="store_true", help="cost of Turin with the surface line to 50 m")
    parser.add_argument("--soft", action="store_true", help="cost of Turin with a Vs 150 m/s top layer")
    parser.add_argument("--basis-sizes", type=str, default=None,
                        help="comma-separated reduced_max_size values to compare (CPU time, factorisations)")
    parser.add_argument("--pencil", action="store_true",
                        help="the reduced model's pencil evaluation against dense solves (CPU time, differences)")
    parser.add_argument("--frequencies", type=str, default=None,
                        help="comma-separated frequencies (Hz) of the validation, default "
                             + ",".join(f"{f:g}" for f in VALIDATION_FREQUENCIES_HZ))
    parser.add_argument("--workers", type=int, default=2, help="Dask workers of the cost runs (default 2)")
    parser.add_argument("--out", type=Path, default=Path("/tmp/bench_surface"), help="output folder")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    frequencies = (VALIDATION_FREQUENCIES_HZ if args.frequencies is None
                   else tuple(float(f) for f in args.frequencies.split(",")))
    if not any((args.validate, args.two_layer, args.limits, args.turin, args.soft, args.pencil, args.basis_sizes)):
        parser.error("choose at least one of --validate, --two-layer, --limits, --turin, --soft, --pencil, --basis-sizes")
    if args.validate:
        validate([(None, 400.0, 0.3, 2000.0, 0.02)], "homogeneous half-space", args.out, frequencies)
    if args.two_layer:
        validate([(3.0, 200.0, 0.3, 1900.0, 0.03), (None, 400.0, 0.3, 2000.0, 0.02)], "two-layer half-space",
                 args.out, frequencies)
    if args.limits:
        limits(args.out)
    sample = None if args.frequencies is None else frequencies
    if args.turin:
        cost(False, args.out, args.workers, sample)
    if args.soft:
        cost(True, args.out, args.workers, sample)
    if args.pencil:
        pencil(frequencies if args.frequencies is not None else (100.0, 101.0, 102.0))
    if args.basis_sizes:
        basis_sizes(frequencies if args.frequencies is not None else tuple(np.arange(61.0, 81.0)),
                    [int(n) for n in args.basis_sizes.split(",")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
