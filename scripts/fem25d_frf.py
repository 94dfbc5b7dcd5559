#!/usr/bin/env python
"""Compute the 2.5D soil FRF dataset of a site (or the no-tunnel Stokes validation) and write it.

Site mode (default): the tunnel cross-section of the site file is solved per frequency and axial
wavenumber (``fem.fem25d``) and transformed to every longitudinal distance; the result is written
as ``OUT/fem25d_frf.nc`` (the FRF dataset, netCDF) and ``OUT/fem25d_invert.csv``
(``frequency_hz,distance_m,receptance_re,receptance_im``, invert, m/N).

Lined-tunnel mode (``--lined``): the site's 2.5D dataset against the semi-analytical pipe-in-pipe
solution of its lining in a full space (``coupling.lined_tunnel``; the site must have one soil
layer) at ``--reference-frequencies`` (default 1, 2, 5, 10, 20, 32, 50, 63, 80, 100, 125, 160,
200, 250, 300 Hz, each a frequency of the FE sweep; ``--dataset FILE`` compares an existing dataset instead), on the invert line and at every receiver:
``OUT/lined_tunnel.csv`` (``frequency_hz,output,distance_m,fem_re,fem_im,exact_re,exact_im``, m/N)
and a table of the level differences (dB) per frequency: median and 90th percentile over
0-``max_distance_m``, and the worst where the exact receptance is above 1e-5 of the driving point.

``--sampling fixed`` runs either mode with the settings before issue 12 (the fixed wavenumber grid
without error control, the PML stretched 1 P wavelength), for comparison.

Stokes mode (``--stokes``): the same solver on a homogeneous full space without a tunnel
(rho 2000 kg/m^3, Vs 400 m/s, nu 0.3, hysteretic damping ratio 0.02), load spread over the
site's pad footprint at the origin, at 31.5, 63 and 125 Hz unless frequencies are given; the
comparison with the footprint-averaged Stokes solution (``coupling.greens``) is written as
``OUT/stokes25d.csv`` (``frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im``, m/N) and
its error summary printed, for distances 1 m to 5 m and 5 m to 40 m.

The frequency bands run on Dask (docs/distributed.md): a local cluster of one single-threaded
worker per core by default, ``--scheduler ADDRESS|FILE`` for an existing one, ``--workers 0`` in
this process; the numbers are the same either way. Both modes print the wall time and the peak
memory (resident set) of this process and of the largest worker.

Examples::

    python scripts/fem25d_frf.py                                   # Turin, 1-300 Hz at 1 Hz
    python scripts/fem25d_frf.py --f-max-hz 60 --out /tmp/frf25d
    python scripts/fem25d_frf.py --frequencies 10,50,100 --out /tmp/frf25d
    python scripts/fem25d_frf.py --stokes --out /tmp/stokes25d
    python scripts/fem25d_frf.py --workers 0 --f-max-hz 30     # serial, in this process
    python scripts/fem25d_frf.py --scheduler tcp://host:8786   # on an existing Dask cluster
    python scripts/fem25d_frf.py --field-hz 20 60 --field-distances-m 0 5 10 --out /tmp/field  # ParaView

Field mode (``--field-hz``): the response over the whole cross-section at the given frequencies
and longitudinal distances, ``OUT/section_field.vtu`` (``fem.fem25d.field``; u_x, u_y and the
axial u_z), one factorisation per sampled wavenumber.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Details: docs/fem25d.md. Frequencies default to the site's [fem] "
               "frequency_min_hz..frequency_max_hz step frequency_step_hz.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--site", type=Path, default=Path(__file__).resolve().parent.parent / "sites" / "turin.toml",
                        help="site file (TOML); default: sites/turin.toml")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory; default: results/<site name>/fem25d (with --stokes: "
                             "results/<site name>/stokes25d)")
    parser.add_argument("--f-min-hz", type=float, default=None, help="lowest frequency, Hz")
    parser.add_argument("--f-max-hz", type=float, default=None, help="highest frequency, Hz")
    parser.add_argument("--f-step-hz", type=float, default=None, help="frequency step, Hz")
    parser.add_argument("--frequencies", type=str, default=None, help="explicit comma-separated frequencies, Hz (overrides the range)")
    parser.add_argument("--stokes", action="store_true", help="no-tunnel full-space validation against the Stokes solution (default "
                        "frequencies 31.5, 63, 125 Hz)")
    parser.add_argument("--lined", action="store_true",
                        help="lined-tunnel validation against the pipe-in-pipe solution (homogeneous soil)")
    parser.add_argument("--pml-check", action="store_true",
                        help="--lined: the top frequency of every band solved alone with the PML unchecked (8 "
                             "elements), unchecked with 16 elements, and checked (the defaults), against the "
                             "pipe-in-pipe solution; writes pml_check.csv")
    parser.add_argument("--reference-frequencies", type=str, default="1,2,5,10,20,32,50,63,80,100,125,160,200,250,300",
                        help="--lined: comma-separated frequencies (Hz) of the comparison, each in the sweep; "
                             "default: %(default)s")
    parser.add_argument("--dataset", type=Path, default=None,
                        help="--lined: compare this 2.5D dataset (netCDF, fem25d_frf.nc) instead of computing it")
    parser.add_argument("--sampling", choices=("controlled", "fixed"), default="controlled",
                        help="wavenumber sampling and PML: error-controlled (default) or the fixed grid and "
                             "1-wavelength PML stretch used before issue 12")
    parser.add_argument("--max-distance-m", type=float, default=40.0, help="largest longitudinal distance, m; default: %(default)s (this script's "
                        "own; soil_frf.py uses the site's [fem] settings)")
    parser.add_argument("--distance-step-m", type=float, default=0.25, help="distance step, m; default: %(default)s (soil_frf.py and predict_site.py use the "
                        "site's [fem] distance_step_m)")
    parser.add_argument("--study-margin-m", type=float, default=None,
                        help="soil between the lining and the PML, m; default: 2 m (6.5 m with --stokes)")
    parser.add_argument("--element-order", type=int, choices=(1, 2), default=2, help="triangle order; default: %(default)s")
    parser.add_argument("--nodes-per-wavelength", type=float, default=8.0, help="node spacing rule, per S wavelength; default: %(default)s")
    parser.add_argument("--solver", choices=("auto", "pardiso", "superlu"), default="auto", help="sparse solver; default: %(default)s")
    parser.add_argument("--wavenumber-solver", choices=("reduced", "direct"), default="reduced",
                        help="reduced basis over wavenumber and frequency, or one factorisation per wavenumber; default: %(default)s")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|FILE",
                        help="solve the bands on this Dask cluster: scheduler address (tcp://host:8786) or "
                             "scheduler file; default: a local cluster")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the local cluster (default: one per core); 0: no Dask, "
                             "the bands one after another in this process")
    parser.add_argument("--threads", type=int, default=1,
                        help="BLAS/MKL threads of each band, in this process or a worker (Fem25dSettings.threads); "
                             "1 is fastest for these small systems; default: %(default)s")
    parser.add_argument("--field-hz", type=float, nargs="+", default=None, metavar="F_HZ",
                        help="instead of the FRF sweep: the response field over the section at these "
                             "frequencies (one band), written for ParaView as OUT/section_field.vtu "
                             "(amplitude and phase of u_x, u_y, u_z per frequency and distance)")
    parser.add_argument("--field-distances-m", type=float, nargs="+", default=[0.0, 5.0, 10.0, 20.0],
                        metavar="D_M", help="--field-hz: longitudinal distances from the load, m "
                                            "(default: 0 5 10 20)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log progress, Dask's cluster messages included")
    return parser


def _frequencies(args, site: dict):
    import numpy as np

    if args.frequencies:
        try:
            values = [float(v) for v in args.frequencies.split(",") if v.strip()]
        except ValueError as error:
            raise SystemExit(f"--frequencies must be comma-separated numbers in Hz, got {args.frequencies!r}: {error}")
        return np.array(values)
    if args.stokes and args.f_min_hz is None and args.f_max_hz is None:
        return np.array([31.5, 63.0, 125.0])
    fem = site.get("fem", {})
    low = args.f_min_hz if args.f_min_hz is not None else float(fem.get("frequency_min_hz", 1.0))
    high = args.f_max_hz if args.f_max_hz is not None else float(fem.get("frequency_max_hz", 300.0))
    step = args.f_step_hz if args.f_step_hz is not None else float(fem.get("frequency_step_hz", 1.0))
    if not (0 < low <= high and step > 0):
        raise SystemExit(f"need 0 < f_min <= f_max and f_step > 0 Hz, got {low}, {high}, {step}")
    return low + step * np.arange(int(np.floor((high - low) / step + 1e-9)) + 1)


def _stokes(args, site: dict, frequency, settings_kw: dict, client) -> None:
    import numpy as np

    from coupling.greens import stokes_soil_frf
    from fem.fem25d import Fem25dSettings, Material, Receiver, SectionModel, compute_section_frf

    rail = site.get("rail", {})
    length = float(rail.get("pad_footprint_length_m", 0.2))
    width = float(rail.get("pad_footprint_width_m", 0.3))
    soil = Material("stokes validation soil", 400.0, 0.3, 2000.0, 0.02)
    receivers = tuple(Receiver(f"y{d:+g}", 0.0, float(d)) for d in (-5, -3, -2, -1, 1, 2, 3, 5)) + tuple(
        Receiver(f"x{d:g}", float(d), 0.0) for d in (1, 2, 3, 5))
    model = SectionModel.full_space(soil, footprint_length_m=length, footprint_width_m=width, receivers=receivers)
    settings_kw.setdefault("study_margin_m", 6.5)
    settings = Fem25dSettings(**settings_kw)
    result = compute_section_frf(model, frequency, settings=settings, client=client, progress=not args.no_progress)
    exact = stokes_soil_frf(frequency, result.distance_m, shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                            density_kg_m3=2000.0, loss_factor=0.04, footprint_length_m=length,
                            footprint_width_m=width, receivers={r.name: (r.x_m, r.y_m) for r in receivers},
                            progress=False)
    d = result.distance_m
    rows = []
    for i, f in enumerate(frequency):
        for j, z in enumerate(d):
            rows.append((f, 0.0, 0.0, z, result.invert_m_per_n[i, j], exact.invert_m_per_n[i, j]))
            for n, r in enumerate(receivers):
                rows.append((f, r.x_m, r.y_m, z, result.receiver_m_per_n[i, n, j], exact.receiver_m_per_n[i, n, j]))
    table = np.array([(f, x, y, z, u.real, u.imag, e.real, e.imag) for f, x, y, z, u, e in rows])
    args.out.mkdir(parents=True, exist_ok=True)
    np.savetxt(args.out / "stokes25d.csv", table, delimiter=",", fmt="%.10g", comments="",
               header="frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im")
    distance_3d = np.sqrt(table[:, 1] ** 2 + table[:, 2] ** 2 + table[:, 3] ** 2)
    error = np.abs((table[:, 4] + 1j * table[:, 5]) - (table[:, 6] + 1j * table[:, 7])) / np.abs(table[:, 6] + 1j * table[:, 7])
    # the same error relative to the local envelope: the largest |exact| on the same line within
    # one S wavelength along z (pointwise relative errors blow up at the field's interference nodes)
    envelope = np.empty(len(table))
    for f in frequency:
        window = 400.0 / f
        for x, y in {(row[1], row[2]) for row in table[table[:, 0] == f]}:
            line = np.flatnonzero((table[:, 0] == f) & (table[:, 1] == x) & (table[:, 2] == y))
            z, magnitude = table[line, 3], np.hypot(table[line, 6], table[line, 7])
            envelope[line] = [magnitude[np.abs(z - zi) <= window].max() for zi in z]
    error_envelope = np.abs((table[:, 4] + 1j * table[:, 5]) - (table[:, 6] + 1j * table[:, 7])) / envelope
    print("Stokes check (2.5D FEM vs footprint-averaged Stokes), max error of u_y/N, relative to |exact| "
          "(pointwise) and to its local envelope (in brackets):")
    print(f"{'f (Hz)':>8} {'0 m (driving pt)':>17} {'1-5 m':>17} {'5-40 m':>17}")
    for f in frequency:
        sel = table[:, 0] == f
        cells = []
        for mask in (sel & (distance_3d == 0), sel & (distance_3d >= 1) & (distance_3d <= 5),
                     sel & (distance_3d > 5) & (distance_3d <= 40)):
            cells.append(f"{error[mask].max():.4f} ({error_envelope[mask].max():.4f})")
        print(f"{f:8.1f} {cells[0]:>17} {cells[1]:>17} {cells[2]:>17}")
    print(f"solves per frequency: {result.stats['solves'].tolist()}; unknowns per band: "
          f"{[b['n_dofs'] for b in result.stats['bands']]}")
    print(f"wrote {args.out / 'stokes25d.csv'}")


def _levels(fem, exact, driving_point, distance_m):
    """Median, 90th percentile and worst (where ``|exact|`` > 1e-5 of the driving point) of
    ``|20 log10(|fem| / |exact|)|`` in dB, and where the worst is (m)."""
    import numpy as np

    level = np.abs(20 * np.log10(np.abs(fem) / np.abs(exact)))
    big = np.flatnonzero(np.abs(exact) > 1e-5 * abs(driving_point))
    worst = int(big[np.argmax(level[big])])
    return float(np.median(level)), float(np.percentile(level, 90)), float(level[worst]), float(distance_m[worst])


def _lined(args, site: dict, frequency, frf) -> None:
    """Compare the dataset ``frf`` with the pipe-in-pipe solution at the reference frequencies."""
    import numpy as np

    from coupling.lined_tunnel import LinedTunnel, lined_tunnel_soil_frf

    try:
        reference = np.array([float(v) for v in args.reference_frequencies.split(",") if v.strip()])
    except ValueError as error:
        raise SystemExit(f"--reference-frequencies must be comma-separated numbers in Hz, got "
                         f"{args.reference_frequencies!r}: {error}")
    index = [int(np.argmin(np.abs(frequency - f))) for f in reference]
    missing = [f for f, i in zip(reference, index) if abs(frequency[i] - f) > 1e-9 * f]
    if missing:
        raise SystemExit(f"--reference-frequencies {missing} Hz are not in the sweep "
                         f"({frequency[0]:g}-{frequency[-1]:g} Hz): add them or change the range")
    receivers = {name: tuple(xy) for name, xy in zip(frf.receiver_names, frf.receiver_xy_m)}
    exact = lined_tunnel_soil_frf(LinedTunnel.from_site(site), reference, frf.distance_m, receivers=receivers,
                                  progress=not args.no_progress)
    outputs = [("invert", frf.invert_m_per_n[index], exact.invert_m_per_n)] + [
        (name, frf.receiver_m_per_n[index, j], exact.receiver_m_per_n[:, j]) for j, name in enumerate(frf.receiver_names)]
    print("Lined tunnel: 2.5D FEM vs pipe-in-pipe, |20 log10(|H_fem| / |H_exact|)| in dB over "
          f"0-{frf.distance_m[-1]:g} m (worst: where |H_exact| > 1e-5 of the driving point)")
    print(f"{'f (Hz)':>8} {'output':>14} {'median':>8} {'p90':>8} {'worst':>8} {'at (m)':>8}")
    every = []
    for name, fem, ref in outputs:
        for i, f in enumerate(reference):
            every.append(np.abs(20 * np.log10(np.abs(fem[i]) / np.abs(ref[i]))))
            median, p90, worst, at = _levels(fem[i], ref[i], exact.invert_m_per_n[i, 0], frf.distance_m)
            print(f"{f:8g} {name:>14} {median:8.3f} {p90:8.3f} {worst:8.3f} {at:8.2f}")
    every = np.concatenate(every)
    print(f"all: median {np.median(every):.3f} dB, 90th percentile {np.percentile(every, 90):.3f} dB")
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "lined_tunnel.csv", "w") as handle:
        handle.write("frequency_hz,output,distance_m,fem_re,fem_im,exact_re,exact_im\n")
        for name, fem, ref in outputs:
            for i, f in enumerate(reference):
                for d, u, e in zip(frf.distance_m, fem[i], ref[i]):
                    handle.write(f"{f:g},{name},{d:g},{u.real:.8e},{u.imag:.8e},{e.real:.8e},{e.imag:.8e}\n")
    print(f"wrote {args.out / 'lined_tunnel.csv'}")


def _pml_check(args, site: dict, frequency, settings_kw: dict) -> None:
    """``--lined --pml-check``: every band's top frequency, PML unchecked / 16 elements / checked."""
    import csv

    import numpy as np

    from coupling.lined_tunnel import LinedTunnel, lined_tunnel_soil_frf
    from fem.fem25d import Fem25dSettings, SectionModel
    from fem.fem25d.frf import _solve_band

    model = SectionModel.from_site(site)
    tunnel = LinedTunnel.from_site(site)
    base = Fem25dSettings(**settings_kw)
    receivers = {r.name: (r.x_m, r.y_m) for r in model.receivers}
    variants = {"unchecked_8": dict(pml_max_refinements=0), "unchecked_16": dict(pml_max_refinements=0, pml_elements=16),
                "checked": {}}
    rows = []
    print("PML check: each band's top frequency alone, 2.5D FEM vs pipe-in-pipe, median / p90 / worst dB "
          "(worst where |H_exact| > 1e-5 of the driving point) over the distances, invert line")
    for lower, upper, indices in base.bands(frequency):
        top = float(frequency[indices].max())
        exact = lined_tunnel_soil_frf(tunnel, [top], base.distance_m, receivers=receivers, progress=False)
        driving = exact.invert_m_per_n[0, 0]
        for name, change in variants.items():
            invert, response, _, _, stats = _solve_band(model, Fem25dSettings(**{**settings_kw, **change}), lower,
                                                        upper, np.array([top]))
            outputs = [("invert", invert[0], exact.invert_m_per_n[0])] + [
                (r.name, response[0, j], exact.receiver_m_per_n[0, j]) for j, r in enumerate(model.receivers)]
            for output, fem, ref in outputs:
                median, p90, worst, at = _levels(fem, ref, driving, base.distance_m)
                rows.append(dict(band_hz=f"{lower:g}-{upper:g}", frequency_hz=top, variant=name, output=output,
                                 unknowns=stats["n_dofs"], pml_refinement=stats["pml_refinement"],
                                 pml_error_ratio=stats["pml_error_ratio"], median_db=median, p90_db=p90,
                                 worst_db=worst, worst_at_m=at, seconds=stats["seconds"]))
            first = rows[-len(outputs)]
            print(f"{lower:5g}-{upper:<5g} Hz at {top:5g} Hz {name:>13}: {first['unknowns']:7,} unknowns, PML x"
                  f"{first['pml_refinement']:.3g}, ratio {first['pml_error_ratio']:.2f}, invert "
                  f"{first['median_db']:.2f} / {first['p90_db']:.2f} / {first['worst_db']:.2f} dB at "
                  f"{first['worst_at_m']:g} m, {first['seconds']:.1f} s", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "pml_check.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out / 'pml_check.csv'}")


def _field(args, site: dict, settings_kw: dict, start: float) -> int:
    """``--field-hz``: the section field (`fem.fem25d.field`) written for ParaView."""
    import time

    from fem.fem25d import Fem25dSettings, SectionModel
    from fem.fem25d.field import section_field, write_section_field

    try:
        section, u = section_field(SectionModel.from_site(site), args.field_hz, args.field_distances_m,
                                   settings=Fem25dSettings(**settings_kw))
    except (ValueError, TypeError) as error:
        raise SystemExit(f"fem25d_frf.py: {error}") from None
    path = write_section_field(section, args.field_hz, args.field_distances_m, u, args.out / "section_field.vtu")
    print(f"section field, {len(args.field_hz)} frequencies x {len(args.field_distances_m)} distances on "
          f"{u.shape[2]} vertices: wrote {path} (open in ParaView)")
    print(f"wall time {time.perf_counter() - start:.1f} s, peak memory {_peak_rss_mib():.0f} MiB")
    return 0


def _peak_rss_mib() -> float:
    """Peak resident memory of the calling process, MiB (run on each Dask worker too)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _run(args, site: dict, frequency, settings_kw: dict, client) -> None:
    from fem.fem25d import Fem25dSettings, compute_soil_frf

    if args.stokes:
        settings_kw["band_upper_edges_hz"] = tuple(float(f) * (1 + 1e-9) for f in frequency)
        _stokes(args, site, frequency, settings_kw, client)
        return
    if args.lined and args.pml_check:
        _pml_check(args, site, frequency, settings_kw)
        return
    if args.lined and args.dataset is not None:
        from coupling.soil_frf import SoilFRF

        frf = SoilFRF.from_netcdf(args.dataset)
        _lined(args, site, frf.frequency_hz, frf)
        return
    frf = compute_soil_frf(site, frequency, settings=Fem25dSettings(**settings_kw), client=client,
                           progress=not args.no_progress)
    args.out.mkdir(parents=True, exist_ok=True)
    frf.to_netcdf(args.out / "fem25d_frf.nc")
    frf.to_csv(args.out / "fem25d_invert.csv")
    print(f"{frequency.size} frequencies {frequency[0]:g}-{frequency[-1]:g} Hz, distances 0-{frf.max_distance_m:g} m")
    print(f"mesh: {frf.attrs['mesh']}")
    print(f"wavenumbers per frequency: {frf.attrs['wavenumbers_per_frequency']}; sparse factorisations: "
          f"{frf.attrs['factorisations']} ({frf.attrs['wavenumber_solver']})")
    print(f"wrote {args.out / 'fem25d_frf.nc'} and {args.out / 'fem25d_invert.csv'}")
    if args.lined:
        _lined(args, site, frequency, frf)


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    if args.stokes and args.lined:
        parser.error("--stokes and --lined are two different validations: choose one")
    if args.pml_check and not args.lined:
        parser.error("--pml-check compares with the pipe-in-pipe solution: give --lined too")
    if args.pml_check and args.dataset is not None:
        parser.error("--pml-check solves each band's top frequency itself: drop --dataset")
    if args.workers is not None and args.workers < 0:
        parser.error(f"--workers must be >= 0 (0: no Dask), got {args.workers}")
    for variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ[variable] = str(args.threads)
    import logging

    from coupling._console import configure_logging

    configure_logging(logging.INFO if args.verbose else logging.WARNING, dask_info=args.verbose)

    import time

    from coupling.site import load_site_or_exit
    from fem.site_check import check_site

    site = load_site_or_exit(args.site, "fem25d_frf.py")
    try:  # the site check of every script: nu = 0.5 or a receiver in the bore never reach the solver
        check_site(site, base_dir=args.site.parent, source=str(args.site))
    except (ValueError, TypeError) as error:
        raise SystemExit(f"fem25d_frf.py: {error}") from None
    if args.out is None:
        args.out = Path("results") / str(site.get("name", args.site.stem)) / ("stokes25d" if args.stokes else "fem25d")
    frequency = _frequencies(args, site)
    settings_kw = dict(max_distance_m=args.max_distance_m, distance_step_m=args.distance_step_m,
                       element_order=args.element_order, nodes_per_wavelength=args.nodes_per_wavelength,
                       solver=args.solver, wavenumber_solver=args.wavenumber_solver, threads=args.threads)
    if args.study_margin_m is not None:
        settings_kw["study_margin_m"] = args.study_margin_m
    if args.sampling == "fixed":
        from fem.fem25d import Fem25dSettings

        fixed = Fem25dSettings.fixed_sampling()
        settings_kw.update(sampling=fixed.sampling, pml_stretch_wavelengths=fixed.pml_stretch_wavelengths,
                           pml_max_refinements=fixed.pml_max_refinements)
    from fem.fem25d import Fem25dSettings

    edges = Fem25dSettings().band_upper_edges_hz
    if float(frequency.max()) > edges[-1]:
        settings_kw["band_upper_edges_hz"] = edges + (float(frequency.max()),)

    start = time.perf_counter()
    if args.field_hz is not None:
        return _field(args, site, settings_kw, start)
    try:  # a sweep refused by its memory guard, or bad settings: one line, no traceback
        if args.workers == 0 and args.scheduler is None:
            _run(args, site, frequency, settings_kw, client=None)
            workers = {}
        else:
            from coupling.distributed import dask_client

            with dask_client(args.scheduler, workers=args.workers) as client:
                _run(args, site, frequency, settings_kw, client)
                workers = client.run(_peak_rss_mib)
    except (ValueError, TypeError) as error:
        raise SystemExit(f"fem25d_frf.py: {error}") from None
    wall = time.perf_counter() - start
    memory = f"peak memory {_peak_rss_mib():.0f} MiB"
    if workers:
        memory += (f" (this process) + {len(workers)} Dask workers of up to {max(workers.values()):.0f} MiB "
                   f"(sum {sum(workers.values()):.0f} MiB)")
    print(f"wall time {wall:.1f} s, {memory}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
