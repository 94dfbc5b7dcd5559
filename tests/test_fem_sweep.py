"""The FEM frequency sweep: SoilFRF output, physics sanity, cache hit and resume."""

import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gmsh", reason="the tunnel mesh needs gmsh")

from fem.fem3d.sweep import compute_soil_frf, request_key  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def tiny_site():
    """Turin's file on a small tunnel (1 m radius, 2 m study area, 3 m long), 20-60 Hz in 2 bands."""
    text = (ROOT / "sites" / "turin_full_space.toml").read_text()
    for old, new in (("inner_radius_m = 3.4", "inner_radius_m = 1.0"),
                     ("element_order = 2 ", "element_order = 1 "), ("lining_thickness_m = 0.30", "lining_thickness_m = 0.5"),
                     ("study_radial_m = 5.0", "study_radial_m = 2.0"), ("study_length_m = 10.0", "study_length_m = 3.0"),
                     ('absorbing_thickness_m = "auto"', "absorbing_thickness_m = 1.5"), ("y_m = -3.3467", "y_m = -0.8")):
        assert old in text, old
        text = text.replace(old, new)
    site = tomllib.loads(text)
    site["fem"].update(frequency_min_hz=20.0, frequency_max_hz=60.0, frequency_step_hz=10.0, bands_hz=[40.0, 60.0])
    return site


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    cache = tmp_path_factory.mktemp("frf")
    mesh_cache = tmp_path_factory.mktemp("mesh")
    site = tiny_site()
    frf = compute_soil_frf(site, cache_dir=cache, mesh_cache_dir=mesh_cache, progress=False)
    return site, frf, cache, mesh_cache


def test_dataset_shapes_and_provenance(sweep):
    site, frf, *_ = sweep
    np.testing.assert_array_equal(frf.frequency_hz, [20, 30, 40, 50, 60])
    assert frf.distance_m[0] == 0 and frf.distance_m[-1] == pytest.approx(3.0)
    assert frf.receiver_names == ("invert_sensor",)
    assert frf.receiver_m_per_n.shape == (5, 1, frf.distance_m.size)
    assert frf.attrs["model"] == "fem3d" and frf.attrs["site_hash"] == request_key(site)
    assert "40 Hz" in frf.attrs["mesh"] and "60 Hz" in frf.attrs["mesh"]


def test_receptances_are_dissipative_and_decay_with_distance(sweep):
    _, frf, *_ = sweep
    # exp(+i w t) with damping: the driving-point receptance loses energy, Im H(0) < 0; it pushes
    # the invert down under a downward load at these frequencies (well below the lining modes).
    assert np.all(frf.invert_m_per_n[:, 0].imag < 0)
    assert np.all(frf.invert_m_per_n[:, 0].real > 0)
    amplitude = np.abs(frf.invert_m_per_n)
    assert np.all(amplitude[:, 0] > 3 * amplitude[:, -1])
    # the driving point is the largest response
    assert np.all(amplitude[:, 0] >= amplitude.max(axis=1) * (1 - 1e-9))
    # static order of magnitude: a 1 N load on a few 0.1 m^2 of a 3e8 Pa soil -> ~1e-10..1e-9 m
    assert 1e-11 < amplitude[0, 0] < 1e-8


def test_identical_request_is_a_cache_hit_and_an_interrupted_sweep_resumes(sweep):
    site, frf, cache, mesh_cache = sweep
    t0 = time.perf_counter()
    again = compute_soil_frf(site, cache_dir=cache, mesh_cache_dir=mesh_cache, progress=False)
    assert time.perf_counter() - t0 < 2.0
    np.testing.assert_array_equal(again.invert_m_per_n, frf.invert_m_per_n)
    folder = cache / request_key(site)
    (folder / "frf.nc").unlink()
    (folder / "f_60.000000.npz").unlink()  # as if interrupted before the last frequency
    done = {p.name: p.stat().st_mtime_ns for p in folder.glob("f_*.npz")}
    resumed = compute_soil_frf(site, cache_dir=cache, mesh_cache_dir=mesh_cache, progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in folder.glob("f_*.npz") if p.name in done} == done
    # The chunk that lost its 60 Hz file is solved again whole: the same reduced sweep, to round-off.
    scale = np.abs(frf.invert_m_per_n).max()
    np.testing.assert_allclose(resumed.invert_m_per_n, frf.invert_m_per_n, rtol=0, atol=1e-10 * scale)


def test_cache_key_changes_with_the_physics_but_not_with_coupling_sections():
    site = tiny_site()
    base = request_key(site)
    other = tiny_site()
    other["soil"]["layers"][0]["shear_wave_speed_m_s"] = 300.0
    assert request_key(other) != base
    other = tiny_site()
    other["vehicle"]["wheel_mass_kg"] = 300.0
    assert request_key(other) == base


def test_bad_fem_section_is_rejected_before_meshing(tmp_path):
    site = tiny_site()
    site["fem"]["solver"] = "mumps"
    with pytest.raises(ValueError, match="fem.solver"):
        compute_soil_frf(site, cache_dir=tmp_path, progress=False)


def test_reduced_sweep_equals_the_per_frequency_sweep_with_fewer_factorisations(sweep, tmp_path):
    site, frf, _, mesh_cache = sweep
    assert "reduced sweep" in frf.attrs["mesh"]
    direct_site = tiny_site()
    direct_site["fem"].update(sweep="per_frequency", reuse_iterations=0)
    direct = compute_soil_frf(direct_site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False)
    scale = np.abs(direct.invert_m_per_n).max()
    np.testing.assert_allclose(frf.invert_m_per_n, direct.invert_m_per_n, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(frf.receiver_m_per_n, direct.receiver_m_per_n, rtol=0, atol=1e-7 * scale)

    def factorisations(attrs):
        return sum(int(part.split(" factorisations")[0].split()[-1]) for part in attrs["mesh"].split("; "))

    assert factorisations(direct.attrs) == 5 and factorisations(frf.attrs) < 5
    assert request_key(direct_site) != request_key(site)
