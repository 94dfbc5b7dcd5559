"""fem.fem3d.view: the 3D response field of a site at one frequency, and its off-screen picture."""

import numpy as np
import pytest

pytest.importorskip("gmsh", reason="the tunnel mesh needs gmsh")

from test_fem_sweep import tiny_site  # noqa: E402

from fem.fem3d.view import response_field, save_response_picture  # noqa: E402


@pytest.fixture(scope="module")
def field(tmp_path_factory):
    site = tiny_site()
    site["fem"]["model"] = "fem3d"
    tm, amplitude = response_field(site, 20.0, mesh_cache_dir=tmp_path_factory.mktemp("mesh"))
    return site, tm, amplitude


def test_field_peaks_at_the_load_and_decays(field):
    _, tm, amplitude = field
    p = tm.skfem.p
    assert amplitude.shape == (tm.skfem.nvertices,) and np.all(np.isfinite(amplitude))
    load_point = np.array([0.0, -1.0, 0.0])  # the invert of the 1 m tunnel
    distance = np.linalg.norm(p - load_point[:, None], axis=0)
    assert distance[np.argmax(amplitude)] < 0.3  # the peak sits on the footprint
    near, far = amplitude[distance < 0.5].mean(), amplitude[(distance > 2.5) & (distance < 3.5)].mean()
    assert far < 0.3 * near
    # the fixed outer boundary does not move
    outer = np.unique(tm.skfem.facets[:, tm.boundaries["outer_cylinder"]])
    assert amplitude[outer].max() < 1e-6 * amplitude.max()


def test_picture_is_written(field, tmp_path):
    pytest.importorskip("pyvista")
    _, tm, amplitude = field
    path = save_response_picture(tm, amplitude, 20.0, tmp_path / "view.png", window_size=(400, 300))
    assert path.stat().st_size > 5_000
    with pytest.raises(ValueError, match="one value per vertex"):
        save_response_picture(tm, amplitude[:-1], 20.0, tmp_path / "bad.png")


def test_frequency_outside_the_site_range_is_named(field):
    site, *_ = field
    with pytest.raises(ValueError, match=r"frequency_hz must lie in the site's \[fem\] range \[20, 60\] Hz"):
        response_field(site, 100.0)


def test_response_file_for_paraview_holds_amplitude_and_phase(field, tmp_path):
    import meshio

    from fem.fem3d.view import response_displacement, write_response_file

    site, tm, amplitude = field
    tm2, u = response_displacement(site, [20.0, 30.0], mesh_cache_dir=tmp_path / "mesh")
    assert u.shape == (2, tm2.skfem.nvertices, 3)
    # the one-frequency amplitude is the vertical component of the field
    np.testing.assert_allclose(np.abs(u[0, :, 1]), amplitude, rtol=1e-8, atol=1e-8 * amplitude.max())
    path = write_response_file(tm2, [20.0, 30.0], u, tmp_path / "response.vtu")
    back = meshio.read(path)
    np.testing.assert_allclose(back.point_data["u_amplitude_m_per_n_30Hz"], np.abs(u[1]), rtol=1e-12)
    np.testing.assert_allclose(np.radians(back.point_data["u_phase_deg_20Hz"]), np.angle(u[0]), atol=1e-9)
    assert "material" in back.cell_data
    with pytest.raises(ValueError, match="shape"):
        write_response_file(tm2, [20.0], u, tmp_path / "bad.vtu")
    with pytest.raises(ValueError, match="bands"):
        response_displacement(site, [20.0, 50.0])
