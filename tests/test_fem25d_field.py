"""fem.fem25d.field: the 2.5D section field at chosen frequencies and distances, for ParaView.

Checked on the no-tunnel full space against the Stokes solution (an independent closed form,
`coupling.greens`): all three components at section vertices 1-3 m from the load, at distances
0-4 m along the axis. The vertical one against the footprint-averaged `stokes_soil_frf`; the
axial one, odd in z and transformed by the Filon sine weights, and the transverse one against
the Stokes tensor averaged over the loaded footprint by Gauss-Legendre quadrature. The sine
weights themselves against a closed-form transform and their second-order convergence."""

from __future__ import annotations

import numpy as np
import pytest

from fem.fem25d.wavenumbers import sine_transform_weights

SOIL_SPEEDS = dict(shear_wave_speed_m_s=400.0, poisson_ratio=0.3, density_kg_m3=2000.0)
FOOTPRINT_LENGTH_M, FOOTPRINT_WIDTH_M = 0.2, 0.3  # the SectionModel.full_space defaults


def test_sine_weights_closed_form_and_second_order():
    """int_0^inf k exp(-k) sin(kd) dk = 2 d / (1 + d^2)^2; the piecewise-linear Filon rule errs
    as h^2 (an independent check of the exact interval integrals: halving h quarters the error)."""
    d = np.array([0.0, 0.01, 0.5, 1.0, 3.0, 10.0])
    exact = 2 * d / (1 + d**2) ** 2
    errors = []
    for n in (300, 600, 1200):
        k = np.linspace(0.0, 60.0, n + 1)  # exp(-60) truncation: negligible
        computed = np.pi * sine_transform_weights(k, d) @ (k * np.exp(-k))
        assert computed[0] == 0.0  # sin(0) = 0 exactly
        errors.append(np.abs(computed - exact).max())
    assert errors[0] < 3e-3
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, 2.0, atol=0.1)
    with pytest.raises(ValueError, match="strictly increasing from 0"):
        sine_transform_weights(np.array([0.1, 0.2]), d)


pytest.importorskip("skfem", reason="the 2.5D model needs scikit-fem")
pytest.importorskip("gmsh", reason="the section mesh needs gmsh")

from fem.fem25d import Fem25dSettings, Material, SectionModel  # noqa: E402
from fem.fem25d.field import section_field, write_section_field  # noqa: E402

SOIL = Material("validation soil", 400.0, 0.3, 2000.0, 0.02)


@pytest.fixture(scope="module")
def field():
    model = SectionModel.full_space(SOIL)
    settings = Fem25dSettings(study_margin_m=3.0, pml_thickness_m=3.0)
    distance = np.array([0.0, 2.0, 4.0])
    section, u = section_field(model, [40.0], distance, settings=settings)
    return section, distance, u


def _chosen(section):
    p = section.skfem.p
    radius = np.hypot(p[0], p[1])
    chosen = np.flatnonzero((radius > 1.0) & (radius < 3.0) & (p[0] > 0.3))[::7][:12]
    assert chosen.size >= 6
    return chosen


def _footprint_averaged_stokes(frequency_hz, points_xy, distance):
    """``G[., ., :, 1]`` (m/N per unit vertical force): the Stokes tensor averaged over the
    loaded footprint (|x| <= W/2, |z| <= L/2 in the plane y = 0) by 8 x 8 Gauss-Legendre points,
    receivers at ``(x, y, d)``; shape (nd, npoints, 3), components (x, y, z)."""
    from coupling.greens import FullSpace, stokes_green

    medium = FullSpace(**SOIL_SPEEDS, loss_factor=0.04)  # loss factor = 2 x damping ratio 0.02
    nodes, weights = np.polynomial.legendre.leggauss(8)
    xs, zs = 0.5 * FOOTPRINT_WIDTH_M * nodes, 0.5 * FOOTPRINT_LENGTH_M * nodes
    w = np.outer(weights, weights).ravel() / 4  # mean over the footprint
    source_x, source_z = (a.ravel() for a in np.meshgrid(xs, zs, indexing="ij"))
    out = np.empty((distance.size, len(points_xy), 3), dtype=complex)
    for j, d in enumerate(distance):
        for i, (x, y) in enumerate(points_xy):
            rel = np.column_stack([x - source_x, np.full(source_x.size, y), d - source_z])
            g = stokes_green(frequency_hz, rel, medium)[:, :, 1]  # (nq, 3): response to F_y
            out[j, i] = w @ g
    return out


def test_vertical_field_matches_stokes(field):
    from coupling.greens import stokes_soil_frf

    section, distance, u = field
    p = section.skfem.p
    chosen = _chosen(section)
    exact = stokes_soil_frf([40.0], distance, loss_factor=0.04, footprint_length_m=FOOTPRINT_LENGTH_M,
                            footprint_width_m=FOOTPRINT_WIDTH_M, **SOIL_SPEEDS,
                            receivers={f"v{i}": (p[0, i], p[1, i]) for i in chosen}, progress=False)
    computed = u[0][:, chosen, 1].T  # (nr, nd), u_y
    reference = exact.receiver_m_per_n[0]
    error = np.abs(computed - reference) / np.abs(reference).max(axis=1, keepdims=True)
    assert error.max() < 0.02  # measured 0.19 % (8 vertices, 40 Hz, 0-4 m)
    # the transverse component is odd in x: zero on the symmetry line
    on_axis = np.abs(p[0]) < 1e-9
    assert np.abs(u[0][:, on_axis, 0]).max() < 1e-9 * np.abs(u).max()


def test_all_three_components_match_stokes(field):
    """u_x, u_y and the axial u_z (sine transform) against the footprint-averaged Stokes tensor.

    u_z is odd in the distance: zero at d = 0, and at 2 and 4 m comparable to u_y at these
    vertices (1-3 m from the load, so the axial components are of the same order)."""
    section, distance, u = field
    p = section.skfem.p
    chosen = _chosen(section)
    exact = _footprint_averaged_stokes(40.0, p[:, chosen].T, distance)  # (nd, nr, 3)
    computed = u[0][:, chosen, :]
    scale = np.abs(exact).max(axis=(0, 2))  # per vertex: its largest component over distance
    error = np.abs(computed - exact) / scale[None, :, None]
    # measured (40 Hz, 12 vertices, 0-4 m): 0.17 %, 0.25 %, 0.0075 % for x, y, z
    assert error[..., 0].max() < 0.01 and error[..., 1].max() < 0.01 and error[..., 2].max() < 0.01
    # odd in z: no axial motion in the loaded plane; a real axial motion at 2 and 4 m
    assert np.abs(computed[0, :, 2]).max() < 1e-12 * np.abs(computed).max()
    assert np.abs(computed[1:, :, 2]).max() > 0.2 * np.abs(computed[1:, :, 1]).max()


def test_section_field_file_for_paraview(field, tmp_path):
    import meshio

    section, distance, u = field
    path = write_section_field(section, [40.0], distance, u, tmp_path / "section.vtu")
    back = meshio.read(path)
    np.testing.assert_allclose(back.point_data["u_amplitude_m_per_n_40Hz_2m"], np.abs(u[0, 1]), rtol=1e-12)
    np.testing.assert_allclose(np.radians(back.point_data["u_phase_deg_40Hz_4m"][:, 1]),
                               np.angle(u[0, 2, :, 1]), atol=1e-9)
    np.testing.assert_allclose(np.radians(back.point_data["u_phase_deg_40Hz_4m"][:, 2]),
                               np.angle(u[0, 2, :, 2]), atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        write_section_field(section, [40.0, 50.0], distance, u, tmp_path / "bad.vtu")
    with pytest.raises(ValueError, match="shape"):
        write_section_field(section, [40.0], distance, u[..., :2], tmp_path / "bad.vtu")
    with pytest.raises(ValueError, match="distances_m"):
        section_field(SectionModel.full_space(SOIL), [40.0], [-1.0])
