"""Validation of the FEM against the Stokes dynamic Green's function of a damped full space.

A homogeneous full space without a tunnel, meshed as the same quarter model (symmetry planes
``x = 0`` and ``z = 0`` as rollers, absorbing zone, fixed outer faces), is loaded by a vertical
point force at the origin (a quarter of it on the node where both planes meet). Away from the
load the vertical displacement must match ``G_yy`` (`coupling.greens.stokes_green`), time
dependence ``exp(+i omega t)``, hysteretic damping ``mu (1 + 2 i xi)``.

What the comparison measures, at points from ``r_min`` to the edge of the study area along the
vertical (up and down), the tunnel axis (``z``) and the transverse axis (``x``):

* the relative error ``|u_fem - G_yy| / |G_yy|`` per point (dispersion of the discretisation plus
  waves reflected by the absorbing zone);
* an upper bound of the absorbing zone's **reflection**: the largest error magnitude anywhere in
  the study area divided by the incident amplitude ``|G_yy|`` at the edge of the study area. A
  wave reflected with coefficient ``R`` at the zone comes back with amplitude about
  ``R |G_yy(edge)|``; the discretisation error counts in the bound as well.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from ..damping import DampingModel
from .frf import point_operator
from .loads import point_load
from .model import HarmonicModel

__all__ = ["StokesCase", "StokesResult", "run_stokes", "comparison_points"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StokesCase:
    """The full-space validation case (defaults: issue 4).

    Parameters
    ----------
    frequencies_hz : tuple of float, default: (31.5, 63.0, 125.0)
    density_kg_m3, shear_wave_speed_m_s, poisson_ratio, damping_ratio : float
        Defaults 2000 kg/m^3, 400 m/s, 0.3, 0.02 (hysteretic).
    study_radius_m : float, default: 5.0
        Radius (and length) of the study area, m.
    min_distance_m, distance_step_m : float, default: 1.0, 0.5
        Comparison points from ``min_distance_m`` to the edge, m.
    elements_per_wavelength : float, default: 8.0
    element_order : int, default: 2
    solver : str, default: "auto"
    absorbing_damping_ratio : float, default: 1.0
    absorbing_p_wavelengths : float, default: 1.0
        Absorbing-zone thickness in P wavelengths at the frequency (the P wave is the longest;
        one shear wavelength reflects it visibly at 125 Hz).
    max_element_size_m : float, default: 1.0
        Upper bound of the element size bound, m: the points nearest the load (1 m) sit in the
        static near field ``1/r``, which the wavelength rule alone does not resolve at low
        frequency.
    """

    frequencies_hz: tuple[float, ...] = (31.5, 63.0, 125.0)
    density_kg_m3: float = 2000.0
    shear_wave_speed_m_s: float = 400.0
    poisson_ratio: float = 0.3
    damping_ratio: float = 0.02
    study_radius_m: float = 5.0
    min_distance_m: float = 1.0
    distance_step_m: float = 0.5
    elements_per_wavelength: float = 8.0
    element_order: int = 2
    solver: str = "auto"
    absorbing_damping_ratio: float = 1.0
    absorbing_p_wavelengths: float = 1.0
    max_element_size_m: float = 1.0


@dataclass(frozen=True)
class StokesResult:
    """Rows of the comparison, one per frequency and point."""

    frequency_hz: np.ndarray
    points_m: np.ndarray  # (n, 3)
    fem_m_per_n: np.ndarray
    exact_m_per_n: np.ndarray
    reflection_bound: dict  # frequency -> bound
    cost: dict  # frequency -> dict(tetrahedra, dofs, seconds)

    @property
    def relative_error(self) -> np.ndarray:
        """``|fem - exact| / |exact|`` per row."""
        return np.abs(self.fem_m_per_n - self.exact_m_per_n) / np.abs(self.exact_m_per_n)

    def summary(self) -> list[dict]:
        """Per frequency: max and RMS relative error, reflection bound, cost."""
        out = []
        err = self.relative_error
        for f in np.unique(self.frequency_hz):
            sel = self.frequency_hz == f
            out.append({"frequency_hz": float(f), "max_relative_error": float(err[sel].max()),
                        "rms_relative_error": float(np.sqrt(np.mean(err[sel] ** 2))),
                        "reflection_bound": self.reflection_bound[float(f)], **self.cost[float(f)]})
        return out

    def write_csv(self, path) -> None:
        """Write ``frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im`` (m/N)."""
        table = np.column_stack([self.frequency_hz, self.points_m, self.fem_m_per_n.real, self.fem_m_per_n.imag,
                                 self.exact_m_per_n.real, self.exact_m_per_n.imag])
        np.savetxt(path, table, delimiter=",", header="frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im",
                   comments="", fmt="%.10g")


def comparison_points(radius_m: float, min_distance_m: float, step_m: float) -> np.ndarray:
    """Points along +y, -y, +z and +x from ``min_distance_m`` to ``radius_m``, ``(n, 3)``."""
    r = np.arange(min_distance_m, radius_m + 1e-9, step_m)
    zero = np.zeros_like(r)
    return np.concatenate([np.column_stack([zero, r, zero]), np.column_stack([zero, -r, zero]),
                           np.column_stack([zero, zero, r]), np.column_stack([r, zero, zero])])


def run_stokes(case: StokesCase = StokesCase(), *, cache_dir=None, progress: bool = True) -> StokesResult:
    """Mesh, solve and compare every frequency of the case (one mesh per frequency, sized for it)."""
    import mesh as mesh_pkg
    from coupling.greens import FullSpace, stokes_green
    from mesh.params import FullSpaceDomain, Material, MeshSettings

    material = Material.from_shear_wave_speed("full space", shear_wave_speed_m_s=case.shear_wave_speed_m_s,
                                              poisson_ratio=case.poisson_ratio, density_kg_m3=case.density_kg_m3,
                                              damping_ratio=case.damping_ratio)
    medium = FullSpace(shear_wave_speed_m_s=case.shear_wave_speed_m_s, poisson_ratio=case.poisson_ratio,
                       density_kg_m3=case.density_kg_m3, loss_factor=2 * case.damping_ratio)
    damping = DampingModel(kind="hysteretic", absorbing_damping_ratio=case.absorbing_damping_ratio)
    points = comparison_points(case.study_radius_m, case.min_distance_m, case.distance_step_m)
    edge = np.array([[0.0, 0.0, case.study_radius_m]])
    rows_f, rows_fem, rows_exact, reflection, cost = [], [], [], {}, {}
    for f in tqdm(case.frequencies_hz, desc="Stokes check", unit="freq", disable=not progress):
        t0 = time.perf_counter()
        thickness = case.absorbing_p_wavelengths * material.pressure_wave_speed_m_s / f
        domain = FullSpaceDomain(material=material, study_radius_m=case.study_radius_m,
                                 absorbing_thickness_m=thickness)
        per_wavelength = max(case.elements_per_wavelength,
                             case.element_order * case.shear_wave_speed_m_s / (f * case.max_element_size_m))
        settings = MeshSettings(elements_per_wavelength=per_wavelength, element_order=case.element_order,
                                absorbing_elements_per_wavelength=min(3.0, per_wavelength))
        tm = mesh_pkg.build_full_space(domain, f, settings=settings, band_min_hz=f, cache_dir=cache_dir)
        model = HarmonicModel.from_mesh(tm, order=case.element_order, damping=damping, solver=case.solver)
        load = point_load(tm.skfem, model.dofs, tm.load_point_m, (0.0, -0.25, 0.0))  # quarter of 1 N, down
        u = model.solve(f, load)
        observe = point_operator(tm.skfem, model.element, model.dofs, points.T, component=1)
        fem = -(observe @ u)  # downward displacement per downward newton
        exact = stokes_green(f, points, medium)[..., 1, 1]
        model.close()
        incident = abs(stokes_green(f, edge, medium)[0, 1, 1])
        reflection[float(f)] = float(np.abs(fem - exact).max() / incident)
        cost[float(f)] = {"tetrahedra": int(tm.skfem.nelements), "dofs": int(model.problem.size),
                          "seconds": time.perf_counter() - t0, "solver": model.solver.name}
        rows_f.append(np.full(len(points), f))
        rows_fem.append(fem)
        rows_exact.append(exact)
        logger.info("Stokes %g Hz: max rel. error %.3f, reflection bound %.3f (%d tets)", f,
                    np.max(np.abs(fem - exact) / np.abs(exact)), reflection[float(f)], tm.skfem.nelements)
    return StokesResult(np.concatenate(rows_f), np.tile(points, (len(case.frequencies_hz), 1)),
                        np.concatenate(rows_fem), np.concatenate(rows_exact), reflection, cost)
