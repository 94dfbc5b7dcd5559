"""One mesh made ready to solve: properties, operators, constraints and the frequency solver.

The chain is the scikit-fem one, each step a plain call: element properties from the mesh's
materials and absorbing-zone depths -> `fem.fem3d.assembly.assemble_operators` (once) ->
`fem.fem3d.harmonic.HarmonicProblem` (constraints) -> `fem.fem3d.solvers.make_solver` (the symbolic analysis
once) -> ``solve(frequency, load)`` per frequency.

The mesh is any object with the attributes of ``mesh.TunnelMesh`` (`docs/interfaces.md`):
``skfem`` (P1 ``MeshTet``), ``material`` (index per element), ``materials``,
``absorbing_depth_m`` (per element), ``absorbing_thickness_m`` and ``boundaries``; where its
``layout.absorbing`` is ``"pml"`` (``[model] absorbing``), the zone is the perfectly matched
layer of `fem.damping.CylindricalPML`, stretched for the band's design frequency (`band_pml`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..damping import (ABSORBING_KINDS, CylindricalPML, DampingModel, absorbing_zone_ratio, pml_design_frequency_hz,
                       pml_stretch_length_m)
from .assembly import Operators, assemble_operators, dof_components, dof_locations, vector_element
from .harmonic import HarmonicProblem, constrained_dofs
from .materials import as_elastic_material
from .solvers import make_solver

__all__ = ["HarmonicModel", "absorbing_kind", "band_pml", "element_properties"]

logger = logging.getLogger(__name__)


def absorbing_kind(mesh) -> str:
    """``"graded"`` or ``"pml"``: what the mesh's absorbing zone is (``mesh.layout.absorbing``;
    a mesh without a layout has the paper's graded zone)."""
    layout = getattr(mesh, "layout", None)
    kind = getattr(layout, "absorbing", "graded")
    if kind not in ABSORBING_KINDS:
        raise ValueError(f"mesh.layout.absorbing = {kind!r} is invalid: must be one of {ABSORBING_KINDS} "
                         "([model] absorbing)")
    return kind


def band_pml(mesh, damping: DampingModel) -> CylindricalPML:
    """The PML of a mesh whose ``layout.absorbing`` is ``"pml"``: its zone, stretched so that the P
    wave of the fastest soil at the band's design frequency comes back with
    ``damping.pml_reflection_tolerance`` (`fem.damping.pml_stretch_length_m`). The design frequency
    is ``layout.pml_design_frequency`` of the band from ``layout.band_min_hz`` to the mesh's
    ``rule.f_max_hz`` (`fem.damping.pml_design_frequency_hz`)."""
    layout = mesh.layout
    if layout.band_min_hz is None:
        raise ValueError("a PML needs the band's lowest frequency: build the mesh with band_min_hz "
                         "(mesh.build(..., band_min_hz=F)), or set [model] absorbing = \"graded\"")
    soil = [as_elastic_material(m) for m in mesh.materials[1 if layout.has_tunnel else 0:]]
    design_hz = pml_design_frequency_hz(layout.pml_design_frequency, band_min_hz=layout.band_min_hz,
                                        band_max_hz=mesh.rule.f_max_hz)
    stretch = pml_stretch_length_m(damping.pml_reflection_tolerance, design_frequency_hz=design_hz,
                                   fastest_p_wave_speed_m_s=max(m.pressure_wave_speed_m_s for m in soil))
    return CylindricalPML(layout.study_radius_m, layout.study_length_m, layout.absorbing_thickness_m, stretch)


def element_properties(mesh, damping: DampingModel) -> dict[str, np.ndarray]:
    """Lame constants (Pa), density (kg/m^3) and damping ratio of every element.

    The damping ratio is the material's in the study area and, in a graded zone, rises into it
    (`fem.damping.absorbing_zone_ratio`); a PML keeps the material's ratio.
    """
    materials = [as_elastic_material(m) for m in mesh.materials]
    index = np.asarray(mesh.material, dtype=int)
    if index.shape != (mesh.skfem.nelements,):
        raise ValueError(f"mesh.material must hold one index per element ({mesh.skfem.nelements}), got {index.shape}")
    if index.min() < 0 or index.max() >= len(materials):
        raise ValueError(f"mesh.material indices must lie in [0, {len(materials)}), got [{index.min()}, {index.max()}]")

    def table(attr):
        return np.array([getattr(m, attr) for m in materials])[index]

    depth = np.asarray(mesh.absorbing_depth_m, dtype=float)
    xi = table("damping_ratio")
    if np.any(depth > 0) and absorbing_kind(mesh) == "graded":
        xi = absorbing_zone_ratio(xi, depth, mesh.absorbing_thickness_m, maximum_ratio=damping.absorbing_damping_ratio,
                                  power=damping.absorbing_profile_power)
    return {"lame_lambda_pa": table("lame_lambda_pa"), "shear_modulus_pa": table("shear_modulus_pa"),
            "density_kg_m3": table("density_kg_m3"), "damping_ratio": xi}


@dataclass(eq=False)
class HarmonicModel:
    """Operators, constraints and solver of one mesh.

    Build with `HarmonicModel.from_mesh`.
    """

    mesh: object
    element: object
    operators: Operators
    problem: HarmonicProblem
    solver: object
    timings_s: dict = field(default_factory=dict)

    @classmethod
    def from_mesh(cls, mesh, *, order: int = 1, damping: DampingModel | None = None, solver: str = "auto",
                  precision: str = "double", reuse_iterations: int = 0,
                  chunk_memory_bytes: int = 256 * 2**20) -> "HarmonicModel":
        """Assemble and prepare the solver for a ``TunnelMesh``-like mesh.

        Parameters
        ----------
        mesh : TunnelMesh-like
        order : {1, 2}, default: 1
        damping : DampingModel, optional
            Default `DampingModel()` (Rayleigh over 5-300 Hz).
        solver : {"auto", "pardiso", "amg", "superlu"}, default: "auto"
        precision : {"double", "single"}, default: "double"
        reuse_iterations : int, default: 0
            PARDISO factorisation reuse across frequencies (`fem.fem3d.solvers.PardisoSolver`).
        chunk_memory_bytes : int, default: 256 MiB
        """
        damping = DampingModel() if damping is None else damping
        element = vector_element(order)
        t0 = time.perf_counter()
        pml = band_pml(mesh, damping) if absorbing_kind(mesh) == "pml" else None
        operators = assemble_operators(mesh.skfem, order=order, chunk_memory_bytes=chunk_memory_bytes, pml=pml,
                                       **element_properties(mesh, damping))
        t1 = time.perf_counter()
        fixed = constrained_dofs(operators.dofs, mesh.boundaries)
        problem = HarmonicProblem(operators, damping, fixed, dof_locations(mesh.skfem, operators.dofs),
                                  dof_components(operators.dofs))
        t2 = time.perf_counter()
        linear = make_solver(problem, solver=solver, precision=precision, reuse_iterations=reuse_iterations)
        t3 = time.perf_counter()
        logger.info("mesh ready: %d tetrahedra, P%d, %d free dofs, solver %s (assembly %.1f s, analysis %.1f s)%s",
                    mesh.skfem.nelements, order, problem.size, linear.name, t1 - t0, t3 - t2,
                    "" if pml is None else f", PML stretch length {pml.stretch_length_m:.3g} m")
        return cls(mesh, element, operators, problem, linear,
                   {"assembly": t1 - t0, "constraints": t2 - t1, "analysis": t3 - t2})

    @property
    def dofs(self):
        """The skfem dof numbering."""
        return self.operators.dofs

    def solve(self, frequency_hz: float, load: np.ndarray) -> np.ndarray:
        """Displacement (all dofs, complex) for load vector(s) of shape (N,) or (N, k)."""
        return self.problem.expand(self.solver.solve(frequency_hz, self.problem.restrict(load)))

    def close(self) -> None:
        """Release the solver's memory."""
        self.solver.close()
