"""Reflection of the 3D model's absorbing zone: the PML against the paper's graded damping zone.

The no-tunnel full space of Turin's soil (Vs 400 m/s, Poisson 0.3, 2000 kg/m^3, hysteretic damping
0.03), meshed as the quarter model (`mesh.build_full_space`), is loaded by a vertical point force
at the origin, and the vertical displacement at points 1 m to the edge of the study area along
+y, -y, +z and +x is compared with the exact Stokes solution (`coupling.greens.stokes_green`), at
the lowest and the highest frequency of each band. For every band two zone thicknesses are
meshed, the ``"auto"`` zone (one P wavelength at the band's lowest frequency, capped at 5 m) and
a thin layer of `THIN_ELEMENTS` elements of the band's size bound (the PML's "auto" before it
was measured here), and
on each mesh the graded zone and the PML with each design frequency of its stretch (``[model]
pml_design_frequency``: the band's lowest, its geometric centre) are solved: the same mesh, the
same dofs, the same cost.

Printed and written to ``OUT/absorbing_reflection.csv``, per band, thickness, kind, design and frequency:
the largest and RMS relative error, the reflection bound (the largest error anywhere over the
incident amplitude at the edge of the study area, `fem.fem3d.validation`), the free dofs and the wall
time of the model (assembly, analysis, two solves).

    python scripts/absorbing_reflection.py --out results/absorbing_reflection
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

import mesh as mesh_pkg
from coupling.greens import FullSpace, stokes_green
from fem.damping import DampingModel, pml_design_frequency_hz
from fem.fem3d.frf import point_operator
from fem.fem3d.loads import point_load
from fem.fem3d.model import HarmonicModel, band_pml
from fem.fem3d.validation import comparison_points
from mesh.build import plan_full_space
from mesh.params import ABSORBING_KINDS, PML_DESIGN_FREQUENCIES, FullSpaceDomain, Material, MeshSettings

logger = logging.getLogger("absorbing_reflection")

SOIL = {"shear_wave_speed_m_s": 400.0, "poisson_ratio": 0.3, "density_kg_m3": 2000.0}
DAMPING_RATIO = 0.03
#: The thin layer compared with the "auto" zone, in elements of the band's size bound.
THIN_ELEMENTS = 2
COLUMNS = ("band_hz", "frequency_hz", "thickness_m", "absorbing", "pml_design_frequency", "pml_design_hz",
           "pml_stretch_length_m", "pml_reflection_tolerance", "free_dofs", "max_relative_error",
           "rms_relative_error", "reflection_bound", "model_wall_s")


def _band(text: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a band is LOW:HIGH in Hz (e.g. 61:150), got {text!r}") from None
    if not 0 < low < high:
        raise argparse.ArgumentTypeError(f"a band needs 0 < LOW < HIGH (Hz), got {text!r}")
    return low, high


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for absorbing_reflection.csv")
    parser.add_argument("--bands", type=_band, nargs="+", default=[(1.0, 60.0), (61.0, 150.0)],
                        help="bands LOW:HIGH in Hz (default: Turin's 1:60 61:150)")
    parser.add_argument("--study-radius-m", type=float, default=5.0, help="study radius and length, m (default 5)")
    parser.add_argument("--element-order", type=int, choices=(1, 2), default=2)
    parser.add_argument("--max-element-size-m", type=float, default=1.0,
                        help="cap of the size bound, m (default 1: the points at 1 m are in the near field)")
    parser.add_argument("--thicknesses-m", type=float, nargs="*", default=None,
                        help=f"zone thicknesses to mesh, m (default: the \"auto\" zone and {THIN_ELEMENTS} "
                             "elements of the band's size bound)")
    parser.add_argument("--pml-reflection-tolerance", type=float, default=DampingModel().pml_reflection_tolerance,
                        help="the PML's design reflection at its design frequency (default 0.01)")
    parser.add_argument("--absorbing", nargs="+", choices=ABSORBING_KINDS, default=list(ABSORBING_KINDS),
                        help="the kinds to solve (default: both; one per process measures its peak memory)")
    parser.add_argument("--pml-design-frequencies", nargs="+", choices=PML_DESIGN_FREQUENCIES,
                        default=list(PML_DESIGN_FREQUENCIES),
                        help="the PML designs to solve: at the band's lowest frequency, at its geometric centre "
                             "(default: both)")
    args = parser.parse_args(argv)
    if not args.study_radius_m > 0 or not args.max_element_size_m > 0:
        parser.error("--study-radius-m and --max-element-size-m must be > 0 (m)")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)

    material = Material.from_shear_wave_speed("soil", damping_ratio=DAMPING_RATIO, **SOIL)
    medium = FullSpace(loss_factor=2 * DAMPING_RATIO, **SOIL)
    damping = DampingModel(kind="hysteretic", pml_reflection_tolerance=args.pml_reflection_tolerance)
    points = comparison_points(args.study_radius_m, 1.0, 0.5)
    edge = np.array([[0.0, 0.0, args.study_radius_m]])
    rows = []
    for low, high in args.bands:
        p = args.element_order
        settings = MeshSettings(element_order=p, absorbing_elements_per_wavelength=3.0,
                                elements_per_wavelength=max(8.0, p * SOIL["shear_wave_speed_m_s"]
                                                            / (high * args.max_element_size_m)))
        layout, rule = plan_full_space(FullSpaceDomain(material=material, study_radius_m=args.study_radius_m),
                                       high, settings=settings, band_min_hz=low)
        thicknesses = args.thicknesses_m or [layout.absorbing_thickness_m, THIN_ELEMENTS * rule.bound_m]
        for thickness in thicknesses:
            domain = FullSpaceDomain(material=material, study_radius_m=args.study_radius_m,
                                     absorbing_thickness_m=float(thickness))
            tm = mesh_pkg.build_full_space(domain, high, settings=settings, band_min_hz=low, cache_dir=None)
            variants = ([("graded", "")] if "graded" in args.absorbing else []) + (
                [("pml", design) for design in args.pml_design_frequencies] if "pml" in args.absorbing else [])
            for kind, design in variants:  # the same mesh: the same dofs
                same = dataclasses.replace(tm, layout=dataclasses.replace(
                    tm.layout, absorbing=kind, pml_design_frequency=design or tm.layout.pml_design_frequency))
                pml = band_pml(same, damping) if kind == "pml" else None
                t0 = time.perf_counter()
                model = HarmonicModel.from_mesh(same, order=p, damping=damping, solver="auto")
                load = point_load(tm.skfem, model.dofs, tm.load_point_m, (0.0, -0.25, 0.0))  # a quarter of 1 N
                observe = point_operator(tm.skfem, model.element, model.dofs, points.T, component=1)
                results = []
                for f in (low, high):
                    fem = -(observe @ model.solve(f, load))
                    exact = stokes_green(f, points, medium)[..., 1, 1]
                    incident = abs(stokes_green(f, edge, medium)[0, 1, 1])
                    error = np.abs(fem - exact)
                    results.append((f, float((error / np.abs(exact)).max()),
                                    float(np.sqrt(np.mean((error / np.abs(exact)) ** 2))),
                                    float(error.max() / incident)))
                wall = time.perf_counter() - t0
                dofs = model.problem.size
                model.close()
                for f, largest, rms, bound in results:
                    design_hz = "" if pml is None else pml_design_frequency_hz(design, band_min_hz=low, band_max_hz=high)
                    row = dict(zip(COLUMNS, (f"{low:g}-{high:g}", f, float(thickness), kind, design, design_hz,
                                             "" if pml is None else pml.stretch_length_m,
                                             args.pml_reflection_tolerance, dofs, largest, rms, bound, wall)))
                    rows.append(row)
                    logger.info("%s", row)
                with open(args.out / "absorbing_reflection.csv", "w", newline="") as handle:
                    writer = csv.DictWriter(handle, fieldnames=COLUMNS)
                    writer.writeheader()
                    writer.writerows(rows)
    print("| band (Hz) | f (Hz) | zone (m) | absorbing | PML design | free dofs | max rel. error | RMS rel. error "
          "| reflection bound | model wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['band_hz']} | {r['frequency_hz']:g} | {r['thickness_m']:.3g} | {r['absorbing']} "
              f"| {r['pml_design_frequency'] or '-'} | {r['free_dofs']} "
              f"| {r['max_relative_error']:.3f} | {r['rms_relative_error']:.3f} | {r['reflection_bound']:.3f} "
              f"| {r['model_wall_s']:.0f} |")
    return rows


if __name__ == "__main__":
    main()
