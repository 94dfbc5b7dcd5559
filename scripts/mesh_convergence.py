"""Mesh convergence of the invert FRFs around a site's default mesh, with the cost of each level.

The soil model is the site's ``[fem] model`` (``--model`` overrides it). Each level rebuilds the
mesh with its element sizes scaled by a size factor (``--size-factors``, smaller is finer), solves
at ``--frequencies-hz`` and compares the footprint-averaged invert receptance along the invert
line with the finest level: ``max_d |H(d) - H_finest(d)| / max_d |H_finest(d)|``. Writes
``convergence.csv`` (units in the headers), ``convergence.png`` and prints the table.

``fem3d``: the band mesh (f_max = ``--f-max-hz``) with the Gmsh target size scaled (the site's
``[mesh] size_factor`` is the default level), distances 0 to the study length. Cost per level:
tetrahedra, free dofs, assembly, solver analysis and per-frequency time, PARDISO's memory
estimate and the process's peak memory so far.

``fem2.5d``: one band (0, f_max] (mesh sized for f_max, PML stretched for the lowest frequency
compared), with every element size of the cross-section scaled by the factor (1 = the defaults
of ``Fem25dSettings``): node spacing per S wavelength, the largest element and the grading;
elements through the lining, across the half footprint and through the PML are the defaults
divided by the factor, to the nearest integer. Wavenumber sampling, reduced-basis solver and
distance step are those of the site's 2.5D job (`fem.soil_model`) at every level, so only the
mesh changes. Distances 0 to ``--max-distance-m``; since the FRFs fall by two decades over
20 m, the CSV adds the pointwise error ``max_d |H(d) - H_finest(d)| / |H_finest(d)|``, which
weighs the far invert as much as the driving point. Cost per level: triangles, unknowns, set-up
(mesh, assembly, analysis), seconds per frequency, wavenumbers and factorisations per frequency,
peak memory of the process so far.

Example
-------
python scripts/mesh_convergence.py --model fem3d --out results/turin/convergence
python scripts/mesh_convergence.py --model fem3d --f-max-hz 30 --frequencies-hz 10 25 --size-factors 1.2 0.9 0.57
python scripts/mesh_convergence.py --model fem2.5d --f-max-hz 60 --frequencies-hz 20 40 60 --size-factors 2 1.5 1 0.75 0.5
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

#: Default levels of the 2.5D study, multiples of the default element sizes (coarse to fine).
SIZE_FACTORS_25D = (2.0, 1.5, 1.0, 0.75, 0.5)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=Path("sites/turin.toml"), help="site file (default: %(default)s)")
    parser.add_argument("--model", choices=("fem3d", "fem2.5d"), default=None,
                        help="soil model studied (default: the site's [fem] model)")
    parser.add_argument("--f-max-hz", type=float, default=30.0, help="f_max the meshes are sized for, Hz (default: %(default)s)")
    parser.add_argument("--frequencies-hz", type=float, nargs="+", default=[10.0, 25.0],
                        help="frequencies compared, Hz, <= f_max (default: %(default)s)")
    parser.add_argument("--size-factors", type=float, nargs="+", default=None,
                        help="size factors of the levels. fem3d: Gmsh size factors (default: 1.5, 1.2, 1 and 0.8 "
                             "times the site's [mesh] size_factor: two coarser levels, the default, one finer as "
                             "the reference); fem2.5d: multiples of the default element sizes (default: "
                             + ", ".join(f"{s:g}" for s in SIZE_FACTORS_25D) + ")")
    parser.add_argument("--max-distance-m", type=float, default=None,
                        help="fem2.5d only: largest distance along the invert compared, m (default: 20)")
    parser.add_argument("--out", type=Path, default=Path("results/convergence"), help="output directory")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)

    from fem.soil_model import soil_model

    site = load_site_or_exit(args.site, "mesh_convergence.py")
    try:
        model = args.model or soil_model(site)
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
    if model == "fem3d":
        if args.max_distance_m is not None:
            sys.exit("mesh_convergence.py: --max-distance-m applies to --model fem2.5d only; the 3D FRFs end at "
                     "the site's study length")
        return _study_3d(args, site)
    return _study_25d(args, site)


def _study_3d(args, site: dict) -> int:
    """The 3D study (`fem.model.HarmonicModel` on the band mesh of `mesh.build`)."""
    import mesh as mesh_pkg
    from fem.frf import invert_operator
    from fem.loads import footprint_load
    from fem.model import HarmonicModel
    from fem.plots import plot_mesh_convergence
    from fem.settings import FemSettings

    try:
        settings = FemSettings.from_site(site)
        domain = mesh_pkg.TunnelDomain.from_site(site)
        base = mesh_pkg.MeshSettings.from_site(site)
        if any(f <= 0 or f > args.f_max_hz for f in args.frequencies_hz):
            raise ValueError(f"--frequencies-hz must lie in (0, --f-max-hz = {args.f_max_hz:g}] Hz, "
                             f"got {args.frequencies_hz}")
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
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
        t1 = time.perf_counter()
        invert = np.array([observe @ model.solve(f, load) for f in frequencies])
        per_frequency = (time.perf_counter() - t1) / frequencies.size
        estimate = getattr(model.solver, "peak_memory_estimate_bytes", float("nan"))
        model.close()
        levels.append({"label": f"size_factor {factor:.3g}: {tm.skfem.nelements} tets, {model.problem.size} dofs",
                       "size_factor": factor, "tetrahedra": tm.skfem.nelements, "dofs": model.problem.size,
                       "mesh_s": t_mesh, "assembly_s": model.timings_s["assembly"],
                       "analysis_s": model.timings_s["analysis"], "solve_s_per_frequency": per_frequency,
                       "solver": model.solver.name, "solver_memory_estimate_gb": estimate / 2**30,
                       "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, "invert": invert})
        print(f"level {factor:.3g}: {tm.skfem.nelements} tets, {model.problem.size} dofs, "
              f"{per_frequency:.1f} s per frequency", flush=True)
    finest = levels[-1]["invert"]
    for level in levels:
        level["error"] = np.abs(level["invert"] - finest).max(axis=1) / np.abs(finest).max(axis=1)
    levels[-1]["error"] = np.full(frequencies.size, np.nan)

    args.out.mkdir(parents=True, exist_ok=True)
    columns = ["size_factor", "tetrahedra", "dofs", "mesh_s", "assembly_s", "analysis_s", "solve_s_per_frequency",
               "solver", "solver_memory_estimate_gb", "peak_gb"]
    with open(args.out / "convergence.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns + [f"error_{f:g}hz" for f in frequencies] + [f"h0_{f:g}hz_m_per_n" for f in frequencies])
        for level in levels:
            writer.writerow([level[c] for c in columns] + list(level["error"]) + list(np.abs(level["invert"][:, 0])))
    plot_mesh_convergence(args.out / "convergence.png", distance_m=distance, frequency_hz=frequencies, levels=levels)
    print(f"f_max {args.f_max_hz:g} Hz; error = max |H - H_finest| / max |H_finest| along the invert")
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


def _study_25d(args, site: dict) -> int:
    """The 2.5D study (`fem.fem25d.compute_section_frf` on the site's cross-section)."""
    from fem.fem25d import Fem25dSettings, SectionModel, compute_section_frf
    from fem.plots import plot_mesh_convergence
    from fem.settings import FemSettings

    max_distance = 20.0 if args.max_distance_m is None else args.max_distance_m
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
        # The site's 2.5D settings (as `fem.soil_model` makes them), one band sized for f_max,
        # the bands solved in this process so that the timings are of one core.
        base = Fem25dSettings(distance_step_m=fem.distance_step_m, max_distance_m=max_distance,
                              band_upper_edges_hz=(args.f_max_hz,), workers=1)
        levels_settings = [scaled_settings(base, s) for s in factors]
    except (ValueError, TypeError) as err:
        sys.exit(f"mesh_convergence.py: {err}")
    frequencies = np.unique(args.frequencies_hz)
    levels = []
    for factor, settings in zip(factors, levels_settings):
        result = compute_section_frf(section, frequencies, settings=settings, progress=args.verbose)
        (band,) = result.stats["bands"]
        per_frequency = (band["seconds"] - band["setup_s"]) / frequencies.size
        levels.append({"label": f"size_factor {factor:.3g}: {band['n_elements']} triangles, {band['n_dofs']} dofs",
                       "size_factor": factor, "nodes_per_wavelength": settings.nodes_per_wavelength,
                       "lining_elements": settings.lining_elements, "footprint_elements": settings.footprint_elements,
                       "pml_elements": settings.pml_elements, "triangles": band["n_elements"],
                       "dofs": band["n_dofs"], "setup_s": band["setup_s"], "solve_s_per_frequency": per_frequency,
                       "wavenumbers_per_frequency": float(result.stats["wavenumbers"].mean()),
                       "factorisations_per_frequency": float(result.stats["solves"].mean()),
                       "solver": band["solver"],
                       "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                       "invert": result.invert_m_per_n})
        print(f"level {factor:.3g}: {band['n_elements']} triangles, {band['n_dofs']} dofs, "
              f"{per_frequency:.1f} s per frequency", flush=True)
    distance = result.distance_m
    finest = levels[-1]["invert"]
    for level in levels:
        difference = np.abs(level["invert"] - finest)
        level["error"] = difference.max(axis=1) / np.abs(finest).max(axis=1)
        # the FRFs fall by two decades over 20 m: the pointwise error shows the far invert too
        level["pointwise_error"] = (difference / np.abs(finest)).max(axis=1)
    levels[-1]["error"] = levels[-1]["pointwise_error"] = np.full(frequencies.size, np.nan)

    args.out.mkdir(parents=True, exist_ok=True)
    columns = ["size_factor", "nodes_per_wavelength", "lining_elements", "footprint_elements", "pml_elements",
               "triangles", "dofs", "setup_s", "solve_s_per_frequency", "wavenumbers_per_frequency",
               "factorisations_per_frequency", "solver", "peak_gb"]
    with open(args.out / "convergence.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns + [f"error_{f:g}hz" for f in frequencies] + [f"h0_{f:g}hz_m_per_n" for f in frequencies]
                        + [f"pointwise_error_{f:g}hz" for f in frequencies])
        for level in levels:
            writer.writerow([level[c] for c in columns] + list(level["error"]) + list(np.abs(level["invert"][:, 0]))
                            + list(level["pointwise_error"]))
    plot_mesh_convergence(args.out / "convergence.png", distance_m=distance, frequency_hz=frequencies, levels=levels)
    print(f"fem2.5d, P{levels_settings[0].element_order}, one band to f_max {args.f_max_hz:g} Hz, distances "
          f"0-{distance[-1]:g} m; error = max |H - H_finest| / max |H_finest| along the invert;\n"
          "pointwise = max_d |H(d) - H_finest(d)| / |H_finest(d)|, the largest over the frequencies")
    print("size_factor  triangles     dofs  setup_s  s/freq  solves/freq  peak_GB  "
          + "  ".join(f"err@{f:g}Hz" for f in frequencies) + "  pointwise")
    for level in levels:
        print(f"{level['size_factor']:11.3g}  {level['triangles']:9d}  {level['dofs']:7d}  {level['setup_s']:7.1f}  "
              f"{level['solve_s_per_frequency']:6.2f}  {level['factorisations_per_frequency']:11.1f}  "
              f"{level['peak_gb']:7.2f}  " + "  ".join(f"{e:9.2e}" for e in level["error"])
              + f"  {level['pointwise_error'].max():9.2e}")
    (args.out / "command.json").write_text(json.dumps({"argv": sys.argv}))
    print(f"wrote {args.out / 'convergence.csv'} and {args.out / 'convergence.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
