"""Parameter checks of ``mesh``: every bad input is rejected, naming itself, before Gmsh runs."""

import copy
import math
import importlib
import tomllib
from pathlib import Path

import pytest

import mesh
from mesh.lining import bending_wavelength_m

build_module = importlib.import_module("mesh.build")  # the module, not mesh.build()

SITE = tomllib.loads((Path(__file__).parents[1] / "sites" / "turin_full_space.toml").read_text())


@pytest.fixture
def no_gmsh(monkeypatch):
    """Fail the test if Gmsh would be started."""
    def forbidden(*args, **kwargs):
        raise AssertionError("Gmsh was started before the inputs were checked")
    monkeypatch.setattr(build_module, "_gmsh_model", forbidden)


def small_domain(**extent):
    layers = (mesh.SoilLayer("sand", 200.0, 0.3, 2000.0, 0.03),)
    return mesh.TunnelDomain(mesh.Tunnel(1.0, 0.3, 30e9, 0.2, 2500.0, 0.03), mesh.Soil(layers),
                             mesh.ModelExtent(**{"study_radial_m": 2.0, "study_length_m": 3.0,
                                                 "absorbing_thickness_m": 1.5, **extent}))


def test_turin_site_reads():
    domain = mesh.TunnelDomain.from_site(SITE)
    assert domain.tunnel.outer_radius_m == pytest.approx(3.7)
    assert domain.soil.layers[0].shear_wave_speed_m_s == 400.0
    assert domain.footprint == mesh.Footprint(0.20, 0.30)
    assert mesh.MeshSettings.from_site(SITE).size_factor == 1.0
    assert domain.extent.absorbing == "pml"
    (receiver,) = mesh.receivers_from_site(SITE)
    assert receiver.name == "invert_sensor" and receiver.x_m == 0.6
    # lining E = 30 GPa, nu = 0.2, rho = 2500: Vs = sqrt(E / (2 (1 + nu) rho))
    assert domain.materials[0].shear_wave_speed_m_s == pytest.approx((30e9 / 2.4 / 2500) ** 0.5)
    assert domain.materials[1].youngs_modulus_pa == pytest.approx(2 * 2000 * 400**2 * 1.3)


@pytest.mark.parametrize("section, key", [("tunnel", "radius_m"), ("model", "study_m"),
                                          ("mesh", "order")])
def test_unknown_key_rejected(section, key):
    site = copy.deepcopy(SITE)
    site[section][key] = 1.0
    with pytest.raises(ValueError, match=rf"unknown key.*'{key}'.*\[{section}\]"):
        (mesh.TunnelDomain if section != "mesh" else mesh.MeshSettings).from_site(site)


@pytest.mark.parametrize("key", ["inner_radius_m", "lining_thickness_m"])
def test_negative_radii_rejected(key):
    site = copy.deepcopy(SITE)
    site["tunnel"][key] = -1.0
    with pytest.raises(ValueError, match=rf"tunnel\.{key} = -1\.0 is invalid: must be > 0 \(m\)"):
        mesh.TunnelDomain.from_site(site)


def test_non_number_rejected():
    with pytest.raises(TypeError, match="tunnel.inner_radius_m must be a real number in m"):
        mesh.Tunnel("3.4", 0.3, 30e9, 0.2, 2500.0, 0.03)


@pytest.mark.parametrize("f_max", [0.0, -10.0])
def test_f_max_rejected(no_gmsh, f_max):
    with pytest.raises(ValueError, match=rf"f_max_hz = {f_max} is invalid: must be > 0 \(Hz\)"):
        mesh.build(small_domain(), f_max, cache_dir=None)
    with pytest.raises(ValueError, match="f_max_hz"):
        mesh.build_full_space(mesh.FullSpaceDomain(small_domain().materials[1]), f_max,
                              cache_dir=None)


def test_band_min_above_f_max_rejected(no_gmsh):
    with pytest.raises(ValueError, match=r"band_min_hz = 30\.0 is invalid: must lie in \(0, 20\]"):
        mesh.build(small_domain(), 20.0, band_min_hz=30.0, cache_dir=None)


def test_absorbing_zone_thinner_than_one_element(no_gmsh):
    # bound at 20 Hz: 200 / (8 * 20) = 1.25 m
    with pytest.raises(ValueError, match=r"absorbing_thickness_m = 1 m is invalid: thinner than "
                                         r"one element; must be >= .* 1\.25 m"):
        mesh.build(small_domain(absorbing_thickness_m=1.0), 20.0, cache_dir=None)
    with pytest.raises(ValueError, match="thinner than one element"):
        mesh.build_full_space(mesh.FullSpaceDomain(small_domain().materials[1],
                                                   absorbing_thickness_m=0.5), 20.0,
                              cache_dir=None)


def test_overlapping_layers_rejected():
    upper = mesh.SoilLayer("a", 300.0, 0.3, 2000.0, 0.03, bottom_y_m=-2.0)
    lower = mesh.SoilLayer("b", 300.0, 0.3, 2000.0, 0.03, bottom_y_m=1.0)
    last = mesh.SoilLayer("c", 300.0, 0.3, 2000.0, 0.03)
    with pytest.raises(ValueError, match=r"soil\.layers\[1\]\.bottom_y_m = 1\.0 m is invalid: "
                                         r"layers overlap; it must be < -2\.0 m"):
        mesh.Soil((upper, lower, last))
    with pytest.raises(ValueError, match="must not set bottom_y_m"):
        mesh.Soil((upper,))
    with pytest.raises(ValueError, match=r"soil\.layers\[0\].*needs bottom_y_m"):
        mesh.Soil((last, last))


def test_interface_touching_a_surface_rejected(no_gmsh):
    layers = (mesh.SoilLayer("a", 300.0, 0.3, 2000.0, 0.03, bottom_y_m=-1.3),
              mesh.SoilLayer("b", 300.0, 0.3, 2000.0, 0.03))
    with pytest.raises(ValueError, match="touches a lining surface"):
        mesh.TunnelDomain(mesh.Tunnel(1.0, 0.3, 30e9, 0.2, 2500.0, 0.03), mesh.Soil(layers))
    layers = (mesh.SoilLayer("a", 300.0, 0.3, 2000.0, 0.03, bottom_y_m=3.3),
              mesh.SoilLayer("b", 300.0, 0.3, 2000.0, 0.03))
    domain = mesh.TunnelDomain(small_domain().tunnel, mesh.Soil(layers),
                               mesh.ModelExtent(2.0, 3.0, 1.5))
    with pytest.raises(ValueError, match="touches the study-area boundary"):
        mesh.build(domain, 20.0, cache_dir=None)


@pytest.mark.parametrize("kwargs, match", [
    ({"element_order": 3}, r"mesh\.element_order = 3 is invalid: must be one of \(1, 2\)"),
    ({"size_factor": 0.0}, r"mesh\.size_factor = 0\.0 is invalid: must lie in \(0, 1\]"),
    ({"algorithm_3d": "fast"}, r"mesh\.algorithm_3d = 'fast' is invalid"),
    ({"elements_per_wavelength": -8.0}, r"mesh\.elements_per_wavelength = -8\.0"),
    ({"absorbing_elements_per_wavelength": 10.0}, "never finer"),
])
def test_bad_mesh_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        mesh.MeshSettings(**kwargs)


def test_bad_material_and_footprint():
    with pytest.raises(ValueError,
                       match=r"poisson_ratio = 0\.5 is invalid: must lie in \(-1, 0\.5\)"):
        mesh.SoilLayer("a", 300.0, 0.5, 2000.0, 0.03)
    with pytest.raises(ValueError, match="pad_footprint_width_m = 2.0 m is invalid"):
        mesh.TunnelDomain(small_domain().tunnel, small_domain().soil,
                          footprint=mesh.Footprint(0.2, 2.0))
    with pytest.raises(ValueError, match=r"x_m = -0\.5 is invalid: must be >= 0"):
        mesh.Receiver("r", -0.5, 0.0)


def test_size_rule_order_ratio_and_auto_thickness(no_gmsh):
    """d <= p Vs_min / (n f_max); the auto absorbing zone is min(Vp_max / f_low, cap)."""
    layers = (mesh.SoilLayer("fast", 600.0, 0.3, 2000.0, 0.03, bottom_y_m=2.0),
              mesh.SoilLayer("slow", 150.0, 0.3, 2000.0, 0.03))
    domain = mesh.TunnelDomain(small_domain().tunnel, mesh.Soil(layers),
                               mesh.ModelExtent(2.0, 3.0, "auto", absorbing_thickness_cap_m=4.0))
    p1 = mesh.MeshSettings()
    layout, rule = mesh.plan_tunnel(domain, 50.0, settings=p1, band_min_hz=40.0)
    assert rule.bound_m == pytest.approx(150.0 / (8 * 50.0))
    tunnel = domain.tunnel
    bending = bending_wavelength_m(tunnel.lining_material, tunnel.lining_thickness_m, 50.0)
    # E t^3 / 12 (1 - nu^2) over rho t omega^2, by hand
    d = tunnel.lining_youngs_modulus_pa * tunnel.lining_thickness_m**3 / (
        12 * (1 - tunnel.lining_poisson_ratio**2))
    omega = 2 * math.pi * 50.0
    assert bending == pytest.approx(
        2 * math.pi * (d / (tunnel.lining_density_kg_m3 * tunnel.lining_thickness_m
                            * omega**2)) ** 0.25)
    # in-plane: the soil's wavelength bound or the lining's bending wavelength / 8
    assert rule.lining_bound_m == pytest.approx(min(150.0 / (8 * 50.0), bending / 8))
    assert rule.lining_thickness_bound_m == pytest.approx(tunnel.lining_thickness_m / 2)
    vp = layers[0].material.pressure_wave_speed_m_s  # the fastest body wave sets "auto"
    assert layout.absorbing_thickness_m == 4.0  # Vp / 40 = 28 m, capped
    layout, rule = mesh.plan_tunnel(domain, 500.0, settings=p1, band_min_hz=400.0)
    assert layout.absorbing_thickness_m == pytest.approx(vp / 400.0)
    assert rule.lining_bound_m == pytest.approx(150.0 / (8 * 500.0))  # soil wavelength governs
    _, rule2 = mesh.plan_tunnel(domain, 50.0, settings=mesh.MeshSettings(
        element_order=2, elements_per_wavelength=6.0), band_min_hz=40.0)
    assert rule2.bound_m == pytest.approx(2 * 150.0 / (6 * 50.0))
    # n_t counts node spacings: one P2 element through the lining has two
    assert rule2.lining_thickness_bound_m == pytest.approx(tunnel.lining_thickness_m)
    layout, _ = mesh.plan_tunnel(domain, 50.0, settings=p1)
    assert layout.absorbing_thickness_m == 4.0  # no band given: the cap
    # a layer entirely above the model is not present: its Vs does not set the bound
    layers = (mesh.SoilLayer("air-ish", 50.0, 0.3, 2000.0, 0.03, bottom_y_m=40.0),
              mesh.SoilLayer("sand", 300.0, 0.3, 2000.0, 0.03))
    domain = mesh.TunnelDomain(small_domain().tunnel, mesh.Soil(layers),
                               mesh.ModelExtent(2.0, 3.0, 1.5))
    layout, rule = mesh.plan_tunnel(domain, 50.0, settings=p1)
    assert layout.layer_index == (1,) and rule.slowest_shear_wave_speed_m_s == 300.0
