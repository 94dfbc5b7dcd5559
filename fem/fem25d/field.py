"""The 2.5D response field over the cross-section, at chosen frequencies and distances, for ParaView.

`compute_soil_frf` keeps only the footprint average and the receivers; this solves the section of
one band again, one factorisation per sampled wavenumber (the reduced basis of the sweep keeps
no full vectors), expands each solution onto the whole section and transforms it to the chosen
longitudinal distances. The in-section components ``u_x`` and ``u_y`` are even in ``z``: the
same Filon cosine weights as the sweep (`cosine_transform_weights`). The axial component is odd
in ``z``: the section solves for ``w`` with ``u^_z = -i w`` (`fem.fem25d.operators`), ``w`` odd in
``k``, so ``u_z(d) = 1/(2 pi) int -i w(k) exp(-i k d) dk = -1/pi int_0^inf w(k) sin(k d) dk``,
by the Filon sine weights on the same samples (`sine_transform_weights`). All three are checked
against the footprint-averaged Stokes solution of the full space (`tests/test_fem25d_field.py`).
`write_section_field` writes the field through meshio (``.vtu`` / ``.xdmf``) on the section's
vertices, with the amplitude and phase of ``u_x``, ``u_y`` and ``u_z`` per frequency and distance
and the mesh regions.

Cost: a factorisation per wavenumber (about 200 per frequency for Turin, 40-60 ms each at 14k
unknowns): seconds to a minute per frequency; the memory of one band.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from .frf import _materials, band_pml, element_size_function, section_geometry
from .model import SectionModel
from .operators import assemble_operators, lagrange_element
from .settings import Fem25dSettings
from .solvers import make_solver
from .wavenumbers import cosine_transform_weights, sinc, sine_transform_weights, wavenumber_grid

__all__ = ["section_field", "write_section_field"]

logger = logging.getLogger(__name__)


def section_field(model: SectionModel, frequencies_hz, distances_m, *,
                  settings: Fem25dSettings | None = None):
    """``u_x``, ``u_y`` and ``u_z`` (m/N) at every vertex of the section mesh, per frequency and distance.

    Parameters
    ----------
    model : SectionModel
        The section (`SectionModel.from_site` or `SectionModel.full_space`).
    frequencies_hz : sequence of float
        Frequencies, Hz, > 0: one band, meshed for the highest, its PML stretched for the lowest.
    distances_m : sequence of float
        Longitudinal distances from the load, m, >= 0.
    settings : Fem25dSettings, optional
        Mesh, PML, sampling and solver settings (default ``Fem25dSettings()``).

    Returns
    -------
    (SectionMesh, ndarray)
        The section mesh and ``u`` of shape ``(nf, nd, nvertices, 3)``, complex, per newton of
        the unit vertical load spread over the pad footprint (FEM axes: x across, y up, z along
        the axis, positive towards the distance ``d``; time dependence ``exp(+i omega t)``).
    """
    import skfem

    from mesh.section import build_section

    settings = settings or Fem25dSettings()
    frequency = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    distance = np.atleast_1d(np.asarray(distances_m, dtype=float))
    if frequency.ndim != 1 or frequency.size == 0 or not np.all(np.isfinite(frequency) & (frequency > 0)):
        raise ValueError(f"frequencies_hz must be one or more finite frequencies > 0 Hz, got {frequencies_hz!r}")
    if distance.ndim != 1 or distance.size == 0 or not np.all(np.isfinite(distance) & (distance >= 0)):
        raise ValueError(f"distances_m must be one or more finite distances >= 0 m, got {distances_m!r}")
    lower, upper = float(frequency.min()), float(frequency.max())
    geometry = section_geometry(model, settings)
    materials = _materials(model, geometry)
    soil_s = [m.shear_wave_speed_m_s for m in model.layers]
    soil_p = [m.p_wave_speed_m_s for m in model.layers]
    damping = min(m.damping_ratio for m in model.layers)
    section = build_section(geometry, element_size_function(model, settings, upper))
    pml = band_pml(model, settings, geometry, lower)  # the sweep's own PML for this band
    operators = assemble_operators(section, materials, model, pml, order=settings.element_order)
    element = lagrange_element(settings.element_order)
    basis = skfem.Basis(section.skfem, element, intorder=2 * settings.element_order)
    n = basis.N
    vertices = basis.nodal_dofs[0]
    # the phase across the section moves with k as fast as at its farthest point from the load
    load_x, load_y = geometry.load_point_m
    points = section.skfem.p
    reach = float(np.max(np.hypot(points[0] - load_x, points[1] - load_y)))
    solver = make_solver(operators.pattern, settings.solver)
    out = np.empty((frequency.size, distance.size, vertices.size, 3), dtype=complex)
    try:
        for i, f in enumerate(frequency):
            omega = 2 * math.pi * f
            k = wavenumber_grid(omega, shear_speeds_m_s=soil_s, p_speeds_m_s=soil_p, damping_ratio=damping,
                                footprint_length_m=model.footprint_length_m, receiver_distance_m=reach,
                                sampling=settings.sampling)
            spectra = np.empty((k.size, vertices.size, 3), dtype=complex)
            full = np.zeros(3 * n, dtype=complex)
            for j, kj in enumerate(k):
                solver.factor(operators.values(kj, omega, upper=solver.takes_upper))
                full[operators.free_dofs] = solver.solve(operators.load)
                spectra[j, :, 0] = full[vertices]
                spectra[j, :, 1] = full[n + vertices]
                spectra[j, :, 2] = full[2 * n + vertices]  # w, with u^_z = -i w
            load = sinc(0.5 * k * model.footprint_length_m)
            even = cosine_transform_weights(k, distance) * load
            odd = -sine_transform_weights(k, distance) * load  # u_z(d) = -1/pi int w sin(kd) dk
            out[i, :, :, :2] = np.einsum("dk,kvc->dvc", even, spectra[:, :, :2])
            out[i, :, :, 2] = odd @ spectra[:, :, 2]
            logger.info("2.5D section field: %g Hz, %d wavenumbers, %d vertices", f, k.size, vertices.size)
    finally:
        solver.release()
    return section, out


def write_section_field(section, frequencies_hz, distances_m, field_m_per_n: np.ndarray, path) -> Path:
    """Write the section field of `section_field` for ParaView (meshio; ``.vtu`` or ``.xdmf``).

    Point fields ``u_amplitude_m_per_n_FHz_Dm`` and ``u_phase_deg_FHz_Dm`` (components x, y, z,
    FEM axes; phase of ``exp(+i omega t)``) for each frequency ``F`` and distance ``D`` (``%g``),
    on the section's vertices in the plane z = 0 (the section at distance ``D`` drawn in place);
    cell field ``region``.

    Returns
    -------
    Path
    """
    import meshio

    path = Path(path)
    if path.suffix not in (".vtu", ".xdmf"):
        raise ValueError(f"path suffix {path.suffix!r} is invalid for a section field: use .vtu or .xdmf")
    frequency = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    distance = np.atleast_1d(np.asarray(distances_m, dtype=float))
    mesh = section.skfem
    u = np.asarray(field_m_per_n)
    expected = (frequency.size, distance.size, mesh.p.shape[1], 3)
    if u.shape != expected:
        raise ValueError(f"field_m_per_n must have shape {expected} (frequencies, distances, vertices, "
                         f"components), got {u.shape}")
    points = np.column_stack([mesh.p.T, np.zeros(mesh.p.shape[1])])
    data = {}
    for i, f in enumerate(frequency):
        for j, d in enumerate(distance):
            tag = f"{f:g}Hz_{d:g}m"
            data[f"u_amplitude_m_per_n_{tag}"] = np.abs(u[i, j])
            data[f"u_phase_deg_{tag}"] = np.degrees(np.angle(u[i, j]))
    out = meshio.Mesh(points, [("triangle", mesh.t.T)], point_data=data,
                      cell_data={"region": [np.asarray(section.region, dtype=np.int32)]})
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, out, file_format={".vtu": "vtu", ".xdmf": "xdmf"}[path.suffix])
    return path
