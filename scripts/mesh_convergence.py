"""Mesh convergence of the soil FRFs around a site's default mesh, with the cost of each level.

The soil model is the site's ``[fem] model`` (``--model`` overrides it). Each level rebuilds the
mesh with its element sizes scaled by a size factor ``h`` (``--size-factors``, smaller is finer)
and solves at ``--frequencies-hz`` (default: f_max / 8, f_max / 4, f_max / 2 and f_max, so that
the band is spanned up to its top). Every FRF line of the dataset is compared, complex: the
footprint-averaged invert receptance along the invert and each receiver of ``[[receivers]]``
(the error of a level is the largest over the lines of ``max_d |H(d) - H_ref(d)| / max_d
|H_ref(d)|``).

The reference is Richardson-extrapolated: from the three finest levels the observed order ``p``
solves ``|H_1 - H_2| / |H_2 - H_3| = (h_1^p - h_2^p) / (h_2^p - h_3^p)`` per frequency and line,
and ``H_ref = H_3 + (H_3 - H_2) / ((h_2 / h_3)^p - 1)``. Where the three levels do not converge
monotonically for a line (no order in 0.2-8), its finest level is its reference; the table gives
the slowest line's order and how many lines were extrapolated. Levels whose element counts
round (2.5D factors other than 2, 1, 1/2, ...) scale the mesh unevenly and blur the order.

``fem3d``: the band mesh (f_max = ``--f-max-hz``, default the site's first ``[fem] bands_hz``
edge) with the Gmsh target size scaled (the site's ``[mesh] size_factor`` is the default level),
distances 0 to the study length. Cost per level: tetrahedra, free dofs, assembly, solver analysis
and per-frequency time, PARDISO's memory estimate and the process's peak memory so far.

``fem2.5d``: the site's 2.5D job (`fem.soil_model`: band edges, distance step, solver), each
frequency on the mesh and PML of its own band as in a production sweep (the band edges of
``Fem25dSettings`` below ``--f-max-hz``, then f_max; a band's PML is stretched for the lowest
frequency compared in it), with every element size of the cross-section scaled by the factor
(1 = the defaults of ``Fem25dSettings``): node spacing per S wavelength, the largest element and
the grading; elements through the lining, across the half footprint and through the PML are the
defaults divided by the factor, to the nearest integer (exactly for 2, 1, 2/3, 1/2, 2/5: other
factors are warned about, since they scale the mesh unevenly and blur the order). What the mesh
does not control is held tighter than the mesh error at every level: the wavenumber sampling's
transform tolerance, the PML's reflection tolerance and the reduced basis' residual tolerance
are the defaults divided by ``--tolerance-divisor`` (10), and the wavenumber range reaches
1.5 x further, the same at every level, so the level-to-level differences are the mesh's alone.
Two sub-studies on the default mesh then put back, one at a time, the default sampling (transform
tolerance and range) and the default PML; their differences to the default mesh's level, beside
the default level's mesh error against the extrapolated reference, say which of the three limits
the accuracy of the default settings at each frequency. Distances 0 to ``--max-distance-m``; the
CSV adds the pointwise error ``max_d |H(d) - H_ref(d)| / |H_ref(d)|``, which weighs the far
invert as much as the driving point. Cost per level: triangles and unknowns of the top band's
mesh, set-up (mesh, assembly, analysis), seconds per frequency, wavenumbers and factorisations
per frequency, peak memory of the process so far.

Writes ``convergence.csv`` (one row per level, units in the headers), ``accuracy.csv`` (one row
per frequency: observed order, the default level's error against the reference and, for 2.5D,
the sampling and PML differences and which limits), ``convergence.png`` (error against size
factor with reference slopes and the default level marked; the error budget of the default
against frequency) and prints the tables.

Example
-------
python scripts/mesh_convergence.py --model fem2.5d --out results/turin_full_space/convergence_25d
python scripts/mesh_convergence.py --model fem2.5d --site sites/turin.toml --size-factors 2 1 0.667 --out results/convergence_25d_turin_surface
python scripts/mesh_convergence.py --model fem3d --f-max-hz 30 --frequencies-hz 10 20 30 --size-factors 1.2 0.9 0.7 0.57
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
from dataclasses import replace
from pathlib import Path

from coupling.site import load_site_or_exit

import numpy as np

from coupling._console import configure_logging

logger = logging.getLogger(__name__)

#: Default levels of the 2.5D study, multiples of the default element sizes (coarse to fine):
#: they divide the default element counts (2, 2, 8) exactly, so every size scales alike.
SIZE_FACTORS_25D = (2.0, 1.0, 0.5)


def observed_order(h: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Observed convergence order from the three finest levels, per frequency and FRF line.

    Parameters
    ----------
    h : (nl,) array, coarse to fine
        Size factors of the levels.
    lines : (nl, nf, nlines, nd) complex array
        The FRF lines (invert, receivers) of each level against distance.

    Returns
    -------
    (nf, nlines) ndarray
        ``p`` with ``|H_1 - H_2| / |H_2 - H_3| = (h_1^p - h_2^p) / (h_2^p - h_3^p)`` (max norms
        over distance), solved by bisection on [0.2, 8]; NaN where the ratio lies outside that
        range (the three levels do not converge monotonically for that line).
    """
    h1, h2, h3 = (float(x) for x in h[-3:])
    a, b, c = lines[-3], lines[-2], lines[-1]
    ratio = np.abs(a - b).max(axis=-1) / np.maximum(np.abs(b - c).max(axis=-1), 1e-300)

    def g(p):
        return (h1 ** p - h2 ** p) / (h2 ** p - h3 ** p)

    out = np.full(ratio.shape, np.nan)
    low, high = 0.2, 8.0
    for index, r in np.ndenumerate(ratio):
        if not g(low) <= r <= g(high):
            continue
        lo, hi = low, high
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g(mid) < r else (lo, mid)
        out[index] = 0.5 * (lo + hi)
    return out


def extrapolated_reference(h: np.ndarray, lines: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Richardson reference from the two finest levels, per frequency and line (the finest
    level where the order is NaN): ``H_3 + (H_3 - H_2) / ((h_2 / h_3)^p - 1)``."""
    h2, h3 = float(h[-2]), float(h[-1])
    b, c = lines[-2], lines[-1]
    reference = c.copy()
    for index, p in np.ndenumerate(order):
        if np.isfinite(p):
            reference[index] = c[index] + (c[index] - b[index]) / ((h2 / h3) ** p - 1.0)
    return reference


def line_error(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``max`` over lines of ``max_d |H - H_ref| / max_d |H_ref|``, per frequency.

    ``values`` and ``reference``: (nf, nlines, nd) complex."""
    scale = np.maximum(np.abs(reference).max(axis=-1), 1e-300)
    return (np.abs(values - reference).max(axis=-1) / scale).max(axis=-1)


def pointwise_error(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``max`` over lines and distances of ``|H - H_ref| / |H_ref|``, per frequency."""
    return (np.abs(values - reference) / np.maximum(np.abs(reference), 1e-300)).max(axis=(-1, -2))


def _analyse(levels: list[dict], frequencies: np.ndarray, default_factor: float) -> dict:
    """Order, reference and the errors of every level against it (fills ``level["error"]``)."""
    h = np.array([lv["size_factor"] for lv in levels])
    lines = np.array([lv["lines"] for lv in levels])
    order = observed_order(h, lines) if len(levels) >= 3 else np.full(lines.shape[1:3], np.nan)
    reference = extrapolated_reference(h, lines, order)
    for level in levels:
        level["error"] = line_error(level["lines"], reference)
        level["pointwise_error"] = pointwise_error(level["lines"], reference)
    default = min(levels, key=lambda lv: abs(lv["size_factor"] - default_factor))
    return {"order": order, "reference": reference, "default": default,
            # per frequency: the slowest line's order (NaN if no line converges monotonically)
            "slowest_order": np.array([np.nanmin(o) if np.any(np.isfinite(o)) else np.nan for o in order])}


def _write_accuracy(out: Path, frequencies, analysis: dict, extra: dict[str, np.ndarray]) -> None:
    """``accuracy.csv`` and its table on stdout: the error budget of the default level."""
    default = analysis["default"]
    budget = {"mesh": default["error"], **extra}
    names = list(budget)
    limit = [names[int(np.nanargmax([budget[n][i] for n in names]))] for i in range(frequencies.size)]
    header = (["frequency_hz", "observed_order", "lines_extrapolated"] + [f"{n}_error" for n in names]
              + ["limited_by"])
    with open(out / "accuracy.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for i, f in enumerate(frequencies):
            order = analysis["order"][i]
            writer.writerow([f"{f:g}", f"{analysis['slowest_order'][i]:.3g}",
                             f"{int(np.isfinite(order).sum())} of {order.size}"]
                            + [f"{budget[n][i]:.4g}" for n in names] + [limit[i]])
    print(f"default level (size factor {default['size_factor']:.3g}): error budget per frequency "
          "(max over lines of max_d |dH| / max_d |H_ref|)")
    print(f"{'f (Hz)':>8} {'order':>6} " + " ".join(f"{n + ' err':>12}" for n in names) + "  limited by")
    for i, f in enumerate(frequencies):
        print(f"{f:8g} {analysis['slowest_order'][i]:6.2f} " + " ".join(f"{budget[n][i]:12.2e}" for n in names)
              + f"  {limit[i]}")


def _default_frequencies(f_max_hz: float) -> list[float]:
    """f_max / 8, / 4, / 2 and f_max: the band spanned up to its top."""
    return [f_max_hz / 8, f_max_hz / 4, f_max_hz / 2, f_max_hz]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=Path(__file__).resolve().parent.parent / "sites" / "turin_full_space.toml",
                        help="site file (default: sites/turin_full_space.toml)")
    parser.add_argument("--model", choices=("fem3d", "fem2.5d"), default=None,
                        help="soil model studied (default: the site's [fem] model)")
    parser.add_argument("--f-max-hz", type=float, default=None,
                        help="f_max the meshes are sized for, Hz (default: fem2.5d the site's [fem] "
                             "frequency_max_hz; fem3d its first [fem] bands_hz edge)")
    parser.add_argument("--frequencies-hz", type=float, nargs="+", default=None,
                        help="frequencies compared, Hz, <= f_max (default: f_max / 8, / 4, / 2 and f_max)")
    parser.add_argument("--size-factors", type=float, nargs="+", default=None,
                        help="size factors of the levels. fem3d: Gmsh size factors (default: 1.5, 1.2, 1 and 0.8 "
                             "times the site's [mesh] size_factor: two coarser levels, the default, one finer as "
                             "the reference); fem2.5d: multiples of the default element sizes (default: "
                             + ", ".join(f"{s:g}" for s in SIZE_FACTORS_25D) + ")")
    parser.add_argument("--max-distance-m", type=float, default=None,
                        help="fem2.5d only: largest distance along the invert compared, m (default: 20)")
    parser.add_argument("--tolerance-divisor", type=float, default=None,
                        help="fem2.5d only: the mesh levels run with the transform, PML reflection and reduced-basis "
                             "tolerances of the defaults divided by this (default 10), so that the sampling and the "
                             "PML err less than the mesh; the sub-studies put the defaults back one at a time")
    parser.add_argument("--out", type=Path, default=Path("results/convergence"),
                        help="output directory (default: results/convergence, relative to the current folder)")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    configure_logging(logging.INFO if args.verbose else logging.WARNING, dask_info=args.verbose)

    from fem.soil_model import soil_model

    site = load_site_or_exit(args.site, "mesh_convergence.py")
    try:
        model = args.model or soil_model(site)
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
    fem_section = site.get("fem", {})
    if args.f_max_hz is None:
        if model == "fem3d":
            args.f_max_hz = float(min(fem_section.get("bands_hz", [60.0])))
        else:
            args.f_max_hz = float(fem_section.get("frequency_max_hz", 300.0))
    if args.frequencies_hz is None:
        args.frequencies_hz = _default_frequencies(args.f_max_hz)
    if model == "fem3d":
        if args.max_distance_m is not None:
            sys.exit("mesh_convergence.py: --max-distance-m applies to --model fem2.5d only; the 3D FRFs end at "
                     "the site's study length")
        if args.tolerance_divisor is not None:
            sys.exit("mesh_convergence.py: --tolerance-divisor applies to --model fem2.5d only (the 3D model has "
                     "no wavenumber sampling or PML tolerance)")
        return _study_3d(args, site)
    return _study_25d(args, site)


def _study_3d(args, site: dict) -> int:
    """The 3D study (`fem.fem3d.model.HarmonicModel` on the band mesh of `mesh.build`)."""
    import mesh as mesh_pkg
    from fem.fem3d.frf import invert_operator, receiver_operator
    from fem.fem3d.loads import footprint_load
    from fem.fem3d.model import HarmonicModel
    from fem.plots import plot_mesh_convergence
    from fem.settings import FemSettings

    try:
        settings = FemSettings.from_site(site)
        domain = mesh_pkg.TunnelDomain.from_site(site)
        base = mesh_pkg.MeshSettings.from_site(site)
        if any(f <= 0 or f > args.f_max_hz for f in args.frequencies_hz):
            raise ValueError(f"--frequencies-hz must lie in (0, --f-max-hz = {args.f_max_hz:g}] Hz, "
                             f"got {args.frequencies_hz}")
        if base.soil_mesh != "unstructured":  # the levels scale Gmsh's size_factor, which the grid ignores
            raise ValueError(f"mesh.soil_mesh = {base.soil_mesh!r}: this study scales Gmsh's size_factor, which "
                             "the structured grid does not use; set mesh.soil_mesh = \"unstructured\" or study the "
                             "grid through mesh.elements_per_wavelength")
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
    receiver_names = [r["name"] for r in site.get("receivers", [])]
    receiver_xy = np.array([(r["x_m"], r["y_m"]) for r in site.get("receivers", [])], dtype=float).reshape(-1, 2)
    factors = args.size_factors or [base.size_factor * s for s in (1.5, 1.2, 1.0, 0.8)]
    factors = sorted(set(factors), reverse=True)  # coarse to fine
    frequencies = np.array(sorted(args.frequencies_hz))
    distance = np.arange(0.0, domain.extent.study_length_m + 1e-9, settings.distance_step_m)
    levels = []
    for factor in factors:
        mesh_settings = mesh_pkg.MeshSettings(**{**site.get("mesh", {}), "size_factor": factor})
        t0 = time.perf_counter()
        tm = mesh_pkg.build(domain, args.f_max_hz, settings=mesh_settings, band_min_hz=float(frequencies[0]))
        t_mesh = time.perf_counter() - t0
        model = HarmonicModel.from_mesh(tm, order=mesh_settings.element_order, damping=settings.damping_model,
                                        solver=settings.solver, precision=settings.precision)
        load = footprint_load(tm.skfem, model.element, model.dofs, tm.boundaries["footprint"])
        observe = invert_operator(tm.skfem, model.element, model.dofs, tm.boundaries["tunnel_inner"], distance,
                                  length_m=domain.footprint.length_m, width_m=domain.footprint.width_m)
        receivers = receiver_operator(tm.skfem, model.element, model.dofs, receiver_xy, distance) \
            if len(receiver_xy) else None
        t1 = time.perf_counter()
        lines = []
        for f in frequencies:
            u = model.solve(f, load)
            rows = [observe @ u]
            if receivers is not None:
                rows += list((receivers @ u).reshape(len(receiver_xy), distance.size))
            lines.append(rows)
        lines = np.array(lines)  # (nf, 1 + nr, nd): the invert line, then each receiver
        invert = lines[:, 0]
        per_frequency = (time.perf_counter() - t1) / frequencies.size
        estimate = getattr(model.solver, "peak_memory_estimate_bytes", float("nan"))
        model.close()
        levels.append({"label": f"size_factor {factor:.3g}: {tm.skfem.nelements} tets, {model.problem.size} dofs",
                       "size_factor": factor, "tetrahedra": tm.skfem.nelements, "dofs": model.problem.size,
                       "mesh_s": t_mesh, "assembly_s": model.timings_s["assembly"],
                       "analysis_s": model.timings_s["analysis"], "solve_s_per_frequency": per_frequency,
                       "solver": model.solver.name, "solver_memory_estimate_gb": estimate / 2**30,
                       "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, "invert": invert,
                       "lines": lines})
        print(f"level {factor:.3g}: {tm.skfem.nelements} tets, {model.problem.size} dofs, "
              f"{per_frequency:.1f} s per frequency", flush=True)
    analysis = _analyse(levels, frequencies, base.size_factor)

    args.out.mkdir(parents=True, exist_ok=True)
    columns = ["size_factor", "tetrahedra", "dofs", "mesh_s", "assembly_s", "analysis_s", "solve_s_per_frequency",
               "solver", "solver_memory_estimate_gb", "peak_gb"]
    with open(args.out / "convergence.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns + [f"error_{f:g}hz" for f in frequencies] + [f"h0_{f:g}hz_m_per_n" for f in frequencies])
        for level in levels:
            writer.writerow([level[c] for c in columns] + list(level["error"]) + list(np.abs(level["invert"][:, 0])))
    _write_accuracy(args.out, frequencies, analysis, {})
    plot_mesh_convergence(args.out / "convergence.png", frequency_hz=frequencies, levels=levels,
                          default_size_factor=analysis["default"]["size_factor"], order=analysis["slowest_order"],
                          title=f"fem3d, f_max {args.f_max_hz:g} Hz, lines: invert"
                                + "".join(f", {n}" for n in receiver_names))
    print(f"f_max {args.f_max_hz:g} Hz; error = max over the invert line and the receivers of "
          "max_d |H - H_ref| / max_d |H_ref| (H_ref Richardson-extrapolated, accuracy.csv)")
    print("size_factor  tetrahedra     dofs  assembly_s  s/freq  mem_est_GB  " + "  ".join(f"err@{f:g}Hz" for f in frequencies))
    for level in levels:
        print(f"{level['size_factor']:11.3g}  {level['tetrahedra']:10d}  {level['dofs']:7d}  {level['assembly_s']:10.1f}  "
              f"{level['solve_s_per_frequency']:6.1f}  {level['solver_memory_estimate_gb']:10.2f}  "
              + "  ".join(f"{e:9.2e}" for e in level["error"]))
    (args.out / "command.json").write_text(json.dumps({"argv": sys.argv}))
    print(f"wrote {args.out / 'convergence.csv'} and {args.out / 'convergence.png'}")
    return 0


def scaled_settings(base, size_factor: float):
    """`base` (a `fem.fem25d.Fem25dSettings`) with every element size scaled by ``size_factor``.

    The section's size function is the smallest of ``h_load + grading * r``, the wavelength rule
    ``order * Vs / (nodes_per_wavelength * f)`` capped at ``max_element_size_m``, the lining
    thickness over ``lining_elements`` and the PML thickness over ``pml_elements``
    (`fem.fem25d.frf.element_size_function`); scaling the continuous parameters and dividing the
    element counts by the factor (to the nearest integer, at least one) scales all of it, exactly
    where the counts divide (factors 2, 1, 2/3, 1/2, 1/4 for the defaults 2, 2, 8).
    """
    def count(n: int) -> int:
        return max(1, math.floor(n / size_factor + 0.5))

    return replace(base, nodes_per_wavelength=base.nodes_per_wavelength / size_factor,
                   max_element_size_m=base.max_element_size_m * size_factor, grading=base.grading * size_factor,
                   lining_elements=count(base.lining_elements), footprint_elements=count(base.footprint_elements),
                   pml_elements=count(base.pml_elements))


def counts_scale_exactly(base, size_factor: float) -> bool:
    """True if ``size_factor`` divides the element counts of ``base`` (lining, half footprint,
    PML) to integers (within 0.01, so that 0.667 passes for 2/3), so that `scaled_settings`
    scales every element size alike."""
    return all(abs(n / size_factor - round(n / size_factor)) < 0.01
               for n in (base.lining_elements, base.footprint_elements, base.pml_elements))


def tightened(settings, divisor: float):
    """`settings` with what the mesh does not control held tighter: the transform tolerance of the
    wavenumber sampling, the PML's reflection tolerance and the reduced basis' residual tolerance
    divided by ``divisor``, and the wavenumber range ``k_max`` 1.5 x further (the error control
    refines inside the range only). The PML's estimated reflection ``exp(-2 q ell)`` is the
    tolerance, so its error falls by about ``divisor``; the transform's estimated error by the
    same (`fem.fem25d.wavenumbers.refine_for_transform`)."""
    sampling = settings.sampling
    return replace(settings, sampling=replace(sampling, transform_tolerance=sampling.transform_tolerance / divisor,
                                              footprint_periods=1.5 * sampling.footprint_periods),
                   pml_reflection_tolerance=settings.pml_reflection_tolerance / divisor,
                   reduced_tolerance=settings.reduced_tolerance / divisor)


def sub_study_settings(tight, default) -> dict:
    """The two sub-studies on the default mesh: the mesh level's settings ``tight`` with the
    default's wavenumber sampling (``"sampling"``) or the default's PML (``"pml"``) put back."""
    return {"sampling": replace(tight, sampling=default.sampling),
            "pml": replace(tight, pml_reflection_tolerance=default.pml_reflection_tolerance,
                           pml_stretch_wavelengths=default.pml_stretch_wavelengths)}


def band_edges(f_max_hz: float) -> tuple[float, ...]:
    """The 2.5D job's band edges (``Fem25dSettings``) below ``f_max_hz``, then ``f_max_hz``."""
    from fem.fem25d import Fem25dSettings

    edges = Fem25dSettings().band_upper_edges_hz
    return tuple(e for e in edges if e < f_max_hz * (1 - 1e-9)) + (float(f_max_hz),)


def _lines_25d(result) -> np.ndarray:
    """(nf, 1 + nr, nd): the invert line, then each receiver."""
    return np.concatenate([result.invert_m_per_n[:, None, :], result.receiver_m_per_n], axis=1)


def _study_25d(args, site: dict) -> int:
    """The 2.5D study (`fem.fem25d.compute_section_frf` on the site's cross-section)."""
    from fem.fem25d import Fem25dSettings, SectionModel, compute_section_frf
    from fem.plots import plot_mesh_convergence
    from fem.settings import FemSettings

    max_distance = 20.0 if args.max_distance_m is None else args.max_distance_m
    divisor = 10.0 if args.tolerance_divisor is None else args.tolerance_divisor
    factors = sorted(set(args.size_factors or SIZE_FACTORS_25D), reverse=True)  # coarse to fine
    try:
        fem = FemSettings.from_site(site)
        section = SectionModel.from_site(site)
        if not (math.isfinite(args.f_max_hz) and args.f_max_hz > 0):
            raise ValueError(f"--f-max-hz must be a finite number > 0 Hz, got {args.f_max_hz}")
        if any(not (0 < f <= args.f_max_hz) for f in args.frequencies_hz):
            raise ValueError(f"--frequencies-hz must lie in (0, --f-max-hz = {args.f_max_hz:g}] Hz, "
                             f"got {args.frequencies_hz}")
        if not (math.isfinite(max_distance) and max_distance > 0):
            raise ValueError(f"--max-distance-m must be a finite number > 0 m, got {max_distance}")
        if any(not (math.isfinite(s) and s > 0) for s in factors) or len(factors) < 2:
            raise ValueError(f"--size-factors must be at least two distinct finite numbers > 0 (1 = the default "
                             f"2.5D element sizes), got {args.size_factors}")
        if not (math.isfinite(divisor) and divisor >= 1):
            raise ValueError(f"--tolerance-divisor must be a finite number >= 1 (1: the mesh levels at the default "
                             f"tolerances), got {divisor}; use e.g. 10")
        # The site's 2.5D settings (as `fem.soil_model` makes them), with its bands up to f_max
        # solved in this process so that the timings are of one core; without the PML check,
        # which would refine the PML of some levels and not of others: the levels are uniform
        # scalings of one mesh, and the study measures the PML's share of the error itself.
        default = Fem25dSettings(distance_step_m=fem.distance_step_m, max_distance_m=max_distance,
                                 band_upper_edges_hz=band_edges(args.f_max_hz), workers=1, pml_max_refinements=0)
        tight = tightened(default, divisor)
        levels_settings = [scaled_settings(tight, s) for s in factors]
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
    uneven = [s for s in factors if not counts_scale_exactly(default, s)]
    if uneven:
        logger.warning("size factors %s do not divide the element counts (lining %d, footprint %d, PML %d): those "
                       "levels scale the mesh unevenly and blur the observed order; 2, 1, 2/3, 1/2 divide them",
                       ", ".join(f"{s:g}" for s in uneven), default.lining_elements, default.footprint_elements,
                       default.pml_elements)
    frequencies = np.unique(args.frequencies_hz)
    levels = []
    for factor, settings in zip(factors, levels_settings):
        result = compute_section_frf(section, frequencies, settings=settings, progress=args.verbose)
        bands = result.stats["bands"]
        top = bands[-1]
        setup = sum(band["setup_s"] for band in bands)
        per_frequency = (sum(band["seconds"] for band in bands) - setup) / frequencies.size
        levels.append({"label": f"size_factor {factor:.3g}: {top['n_elements']} triangles, {top['n_dofs']} dofs",
                       "size_factor": factor, "counts_exact": counts_scale_exactly(default, factor),
                       "nodes_per_wavelength": settings.nodes_per_wavelength,
                       "lining_elements": settings.lining_elements, "footprint_elements": settings.footprint_elements,
                       "pml_elements": settings.pml_elements, "triangles_top_band": top["n_elements"],
                       "dofs_top_band": top["n_dofs"], "setup_s": setup,
                       "solve_s_per_frequency": per_frequency,
                       "wavenumbers_per_frequency": float(result.stats["wavenumbers"].mean()),
                       "factorisations_per_frequency": float(result.stats["solves"].mean()),
                       "solver": top["solver"],
                       "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                       "invert": result.invert_m_per_n, "lines": _lines_25d(result)})
        print(f"level {factor:.3g}: {top['n_elements']} triangles, {top['n_dofs']} dofs in the top band, "
              f"{per_frequency:.1f} s per frequency", flush=True)
    distance = result.distance_m
    analysis = _analyse(levels, frequencies, 1.0)
    # What the mesh does not control, on the default mesh: the default sampling, then the
    # default PML put back into the mesh level's settings.
    default_level = analysis["default"]
    default_mesh = scaled_settings(tight, default_level["size_factor"])
    budget = {}
    for name, settings in sub_study_settings(default_mesh, default).items():
        varied = compute_section_frf(section, frequencies, settings=settings, progress=args.verbose)
        budget[name] = line_error(_lines_25d(varied), default_level["lines"])
        print(f"sub-study {name} (the default {name} on the default mesh): difference to the mesh level "
              f"{budget[name].max():.2e} (largest over the frequencies)", flush=True)

    args.out.mkdir(parents=True, exist_ok=True)
    columns = ["size_factor", "counts_exact", "nodes_per_wavelength", "lining_elements", "footprint_elements",
               "pml_elements", "triangles_top_band", "dofs_top_band", "setup_s", "solve_s_per_frequency", "wavenumbers_per_frequency",
               "factorisations_per_frequency", "solver", "peak_gb"]
    with open(args.out / "convergence.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns + [f"error_{f:g}hz" for f in frequencies] + [f"h0_{f:g}hz_m_per_n" for f in frequencies]
                        + [f"pointwise_error_{f:g}hz" for f in frequencies])
        for level in levels:
            writer.writerow([level[c] for c in columns] + list(level["error"]) + list(np.abs(level["invert"][:, 0]))
                            + list(level["pointwise_error"]))
    _write_accuracy(args.out, frequencies, analysis, budget)
    names = ["invert", *(r.name for r in section.receivers)]
    # the figure's title names up to four lines, else counts them (a surface line has many)
    names = ", ".join(names) if len(names) <= 4 else f"{len(names)} ({', '.join(names[:3])}, ...)"
    plot_mesh_convergence(args.out / "convergence.png", frequency_hz=frequencies, levels=levels,
                          default_size_factor=default_level["size_factor"], order=analysis["slowest_order"],
                          budget={"mesh": default_level["error"], **budget},
                          title=f"fem2.5d, P{levels_settings[0].element_order}, bands to {args.f_max_hz:g} Hz, "
                                f"tolerances / {divisor:g}, "
                                f"0-{distance[-1]:g} m, lines: {names}")
    print(f"fem2.5d, P{levels_settings[0].element_order}, bands to "
          + ", ".join(f"{e:g}" for e in default.band_upper_edges_hz) + f" Hz, distances "
          f"0-{distance[-1]:g} m; mesh levels at the default tolerances / {divisor:g}; error = max over the invert line and the receivers of max_d |H - H_ref| / "
          "max_d |H_ref| (H_ref Richardson-extrapolated, accuracy.csv);\n"
          "pointwise = max_d |H(d) - H_ref(d)| / |H_ref(d)|, the largest over the frequencies")
    print("size_factor  triangles*    dofs*  setup_s  s/freq  solves/freq  peak_GB  "
          + "  ".join(f"err@{f:g}Hz" for f in frequencies) + "  pointwise   (* top band)")
    for level in levels:
        print(f"{level['size_factor']:11.3g}  {level['triangles_top_band']:9d}  {level['dofs_top_band']:7d}  {level['setup_s']:7.1f}  "
              f"{level['solve_s_per_frequency']:6.2f}  {level['factorisations_per_frequency']:11.1f}  "
              f"{level['peak_gb']:7.2f}  " + "  ".join(f"{e:9.2e}" for e in level["error"])
              + f"  {level['pointwise_error'].max():9.2e}")
    (args.out / "command.json").write_text(json.dumps({"argv": sys.argv}))
    print(f"wrote {args.out / 'convergence.csv'} and {args.out / 'convergence.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
