"""fem.fem25d.field: the 2.5D section field at chosen frequencies and distances, for ParaView.

Checked on the no-tunnel full space against the footprint-averaged Stokes solution (an
independent closed form, `coupling.greens`): the vertical field at section vertices 1-3 m from
the load, at distances 0-4 m along the axis."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_vertical_field_matches_stokes(field):
    from coupling.greens import stokes_soil_frf

    section, distance, u = field
    p = section.skfem.p
    radius = np.hypot(p[0], p[1])
    chosen = np.flatnonzero((radius > 1.0) & (radius < 3.0))[::7][:12]
    assert chosen.size >= 6
    exact = stokes_soil_frf([40.0], distance, shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                            density_kg_m3=2000.0, loss_factor=0.04, footprint_length_m=0.2,
                            footprint_width_m=0.3,
                            receivers={f"v{i}": (p[0, i], p[1, i]) for i in chosen}, progress=False)
    computed = u[0][:, chosen, 1].T  # (nr, nd), u_y
    reference = exact.receiver_m_per_n[0]
    error = np.abs(computed - reference) / np.abs(reference).max(axis=1, keepdims=True)
    assert error.max() < 0.02  # measured 0.19 % (8 vertices, 40 Hz, 0-4 m)
    # the transverse component is odd in x: zero on the symmetry line
    on_axis = np.abs(p[0]) < 1e-9
    assert np.abs(u[0][:, on_axis, 0]).max() < 1e-9 * np.abs(u).max()


def test_section_field_file_for_paraview(field, tmp_path):
    import meshio

    section, distance, u = field
    path = write_section_field(section, [40.0], distance, u, tmp_path / "section.vtu")
    back = meshio.read(path)
    np.testing.assert_allclose(back.point_data["u_amplitude_m_per_n_40Hz_2m"][:, :2], np.abs(u[0, 1]),
                               rtol=1e-12)
    np.testing.assert_allclose(np.radians(back.point_data["u_phase_deg_40Hz_4m"][:, 1]),
                               np.angle(u[0, 2, :, 1]), atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        write_section_field(section, [40.0, 50.0], distance, u, tmp_path / "bad.vtu")
    with pytest.raises(ValueError, match="distances_m"):
        section_field(SectionModel.full_space(SOIL), [40.0], [-1.0])
