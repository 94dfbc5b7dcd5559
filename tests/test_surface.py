"""The ground surface: site keys, the half-space section, its checks, and the 2.5D model against the
independent layered half-space solution (`coupling.halfspace`)."""

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mesh
from coupling.halfspace import Layer, layered_halfspace_receptance
from coupling.site import expand_receivers
from fem.fem25d import Fem25dSettings
from fem.fem25d.frf import compute_section_frf, section_geometry, section_pml
from fem.fem25d.model import Material, Receiver, SectionModel
from fem.site_check import SiteError, check_site

REPO = Path(__file__).resolve().parents[1]
TURIN = tomllib.loads((REPO / "sites" / "turin.toml").read_text())


def _turin():
    return copy.deepcopy(TURIN)


# ---------------------------------------------------------------- site keys


def test_receiver_forms_expand_to_points():
    points = {p["name"]: (p["x_m"], p["y_m"]) for p in expand_receivers(TURIN)}
    depth = TURIN["tunnel"]["axis_depth_m"]
    assert points["invert_sensor"] == (0.6, -3.3467)
    assert points["building"] == (20.0, depth - 1.5)
    line = [n for n in points if n.startswith("surface_")]
    assert line == [f"surface_{x:g}m" for x in np.arange(0.0, 20.1, 2.5)]
    assert all(points[n][1] == depth for n in line)
    assert list(points)[0] == "building"  # the site's order: the building leads the report


@pytest.mark.parametrize("entry, message", [
    (dict(name="r", x_m=1.0, depth_m=-0.5), r"depth_m = -0.5 m is above the ground surface"),
    (dict(name="r", x_m=1.0, y_m=1.0, depth_m=1.0), "exactly one of y_m"),
    (dict(name="r", x_m=1.0), "exactly one of y_m"),
    (dict(name="r", depth_m=0.0), r"lacks \['x_m'\]"),
    (dict(name="r", x_from_m=0.0, x_to_m=10.0, depth_m=0.0), "needs all of"),
    (dict(name="r", x_from_m=0.0, x_to_m=10.0, x_step_m=0.0, depth_m=0.0), "x_step_m > 0"),
    (dict(name="r", x_m=1.0, x_from_m=0.0, x_to_m=10.0, x_step_m=1.0, depth_m=0.0), "not both"),
    (dict(name="r", x_from_m=0.0, x_to_m=1000.0, x_step_m=1.0, depth_m=0.0), "at most 200"),
    (dict(name="r", x_m=1.0, dpeth_m=1.0), r"unknown key\(s\) \['dpeth_m'\]"),
])
def test_bad_receiver_entries_are_named(entry, message):
    site = _turin()
    site["receivers"] = [entry]
    with pytest.raises(ValueError, match=message):
        expand_receivers(site)


def test_depth_needs_the_surface():
    site = _turin()
    del site["tunnel"]["axis_depth_m"]
    site["receivers"] = [dict(name="r", x_m=1.0, depth_m=0.0)]
    with pytest.raises(ValueError, match="set \\[tunnel\\] axis_depth_m"):
        expand_receivers(site)


def test_layers_by_thickness_stack_from_the_surface():
    soil = mesh.Soil.from_site(TURIN)
    assert soil.interfaces_y_m == (15.0 - 4.0, 15.0 - 10.0)


@pytest.mark.parametrize("change, message", [
    (lambda s: s["tunnel"].pop("axis_depth_m"), "thickness_m needs the ground surface"),
    (lambda s: s["soil"]["layers"][0].update(bottom_y_m=11.0), "both thickness_m and bottom_y_m"),
    (lambda s: s["soil"]["layers"][2].update(thickness_m=5.0), "last layer, the half-space"),
    (lambda s: s["soil"]["layers"][1].pop("thickness_m"), r"soil.layers\[1\] needs thickness_m"),
    (lambda s: s["soil"]["layers"][0].update(thickness_m=-1.0), r"thickness_m = -1.0 is invalid"),
])
def test_bad_layer_thickness_is_named(change, message):
    site = _turin()
    change(site)
    with pytest.raises(ValueError, match=message):
        mesh.Soil.from_site(site)


def test_tunnel_above_ground_is_refused():
    site = _turin()
    site["tunnel"]["axis_depth_m"] = 3.0
    with pytest.raises(ValueError, match="axis_depth_m = 3.0 m is invalid: the lining .* above the ground"):
        mesh.Tunnel.from_site(site)
    with pytest.raises(ValueError, match="puts the tunnel above ground"):
        SectionModel.from_site(site)


@pytest.mark.parametrize("change, message", [
    (lambda s: s["soil"]["layers"][1].update(thickness_m=9.0), "cuts the tunnel lining"),
    (lambda s: s["soil"]["layers"][0].update(thickness_m=0.05), "cannot be meshed"),
    (lambda s: s["receivers"].append(dict(name="roof", x_m=5.0, y_m=16.0)), "above the ground surface"),
    (lambda s: s["receivers"].append(dict(name="bore", x_m=0.0, y_m=0.0)), "inside the tunnel bore"),
])
def test_bad_half_space_sections_are_refused_with_the_key(change, message):
    site = _turin()
    change(site)
    with pytest.raises(ValueError, match=message):
        SectionModel.from_site(site)
    with pytest.raises(SiteError, match=message):
        check_site(site)


def test_turin_default_and_full_space_pass_the_site_check():
    check_site(_turin())
    check_site(tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text()))


def test_the_3d_model_refuses_surface_receivers_and_a_surface_through_its_domain():
    site = _turin()
    site["fem"]["model"] = "fem3d"
    with pytest.raises(SiteError, match=r"receiver 'building' .* set \[fem\] model = \"fem2.5d\""):
        check_site(site)
    near = _turin()
    near["fem"]["model"] = "fem3d"
    near["receivers"] = [r for r in near["receivers"] if r["name"] == "invert_sensor"]
    near["tunnel"]["axis_depth_m"] = 10.0
    near["soil"]["layers"] = near["soil"]["layers"][2:]
    with pytest.raises(SiteError, match="the ground surface cuts the 3D model's domain .*fem2.5d"):
        check_site(near)


# ---------------------------------------------------------------- the section


def test_half_space_section_has_a_free_top_and_reaches_the_receivers():
    from mesh.section import build_section, uniform_size

    model = SectionModel.from_site(TURIN)
    settings = Fem25dSettings()
    g = section_geometry(model, settings)
    assert g.free_surface and g.top_y_m == g.y_max_m == 15.0
    assert g.half_width_m == 20.0 + 2.0  # the farthest receiver plus the margin
    pml = section_pml(g, 10.0)
    sx, sy = pml.stretch(np.array([1.0, 1.0]), np.array([15.0, g.bottom_y_m - 1.0]))
    assert sy[0] == 1 and sy[1] != 1  # no stretch under the surface, stretched below the bottom
    small = SectionModel.half_space([(None, Material("s", 400.0, 0.3, 2000.0, 0.02))], depth_m=3.0,
                                    receivers=(Receiver("r", 4.0, 3.0),))
    section = build_section(section_geometry(small, settings), uniform_size(0.5))
    p = section.skfem.p
    top_facets = section.boundaries["surface"]
    assert top_facets.size > 0 and np.allclose(p[1, section.skfem.facets[:, top_facets]], 3.0)
    outer_y = p[1, section.skfem.facets[:, section.boundaries["outer"]]]
    assert not np.any(np.isclose(outer_y, 3.0).all(axis=0))  # the surface is not fixed


def _compare(profile, depth_m, receivers, frequency_hz):
    """2.5D against `coupling.halfspace` on a small case: the dB error at every receiver and distance."""
    model = SectionModel.half_space([(t, Material(f"layer {i}", *constants)) for i, (t, *constants) in enumerate(profile)],
                                    depth_m=depth_m,
                                    receivers=tuple(Receiver(f"r{i}", x, depth_m - d) for i, (x, d) in enumerate(receivers)))
    settings = Fem25dSettings(band_upper_edges_hz=(frequency_hz,), max_distance_m=10.0, distance_step_m=1.0)
    fe = compute_section_frf(model, [frequency_hz], settings=settings, progress=False)
    ref = layered_halfspace_receptance([Layer(*layer) for layer in profile], source_depth_m=depth_m,
                                       frequency_hz=[frequency_hz],
                                       receiver_offset_m=[x for x, _ in receivers] + [0.0],
                                       receiver_depth_m=[d for _, d in receivers] + [depth_m],
                                       distance_m=fe.distance_m, footprint_width_m=0.3, footprint_length_m=0.2)
    h = np.concatenate([fe.receiver_m_per_n, fe.invert_m_per_n[:, None, :]], axis=1)
    return 20 * np.log10(np.abs(h[0]) / np.abs(ref[0]))


def test_homogeneous_half_space_matches_the_stiffness_matrix_solution():
    """Buried footprint load 3 m deep; surface receivers at 0 and 5 m, one 1.5 m deep, and the
    driving point, 0-10 m along the axis, 30 Hz: within 0.3 dB everywhere (the full validation,
    2-300 Hz and 0-50 m, is `scripts/bench_surface.py --validate`, docs/fem25d.md)."""
    error = _compare([(None, 400.0, 0.3, 2000.0, 0.02)], 3.0, [(0.0, 0.0), (5.0, 0.0), (2.0, 1.5)], 30.0)
    assert np.abs(error).max() < 0.3, error


def test_a_soft_top_layer_matches_the_stiffness_matrix_solution():
    error = _compare([(1.5, 200.0, 0.3, 1900.0, 0.03), (None, 400.0, 0.3, 2000.0, 0.02)], 3.0,
                     [(0.0, 0.0), (5.0, 0.0)], 30.0)
    assert np.abs(error).max() < 0.3, error


def test_surface_figures_are_drawn(tmp_path):
    from coupling import plots

    offset = np.arange(0.0, 20.1, 2.5)
    path = plots.plot_level_vs_distance(tmp_path / "levels.png", offset, {"overall": 80 - offset, "63 Hz": 70 - 2 * offset},
                                        reference={"invert_sensor": 95.0}, title="t")
    assert path.stat().st_size > 10_000
    xy = np.c_[np.r_[offset, 20.0, 0.6], np.r_[np.full(offset.size, 15.0), 13.5, -3.35]]
    path = plots.plot_section_map(tmp_path / "map.png", xy, np.linspace(60, 90, xy.shape[0]), title="t",
                                  surface_y_m=15.0, inner_radius_m=3.4, lining_thickness_m=0.3,
                                  interfaces_y_m=(11.0, 5.0), labels={"building": (20.0, 13.5)})
    assert path.stat().st_size > 10_000
