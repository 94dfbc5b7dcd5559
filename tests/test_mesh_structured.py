"""The structured quarter model (`mesh.structured`, ``[mesh] soil_mesh = "structured"``): a polar
grid whose spacings meet the size rule's bound itself, handed over as a Gmsh mesh is."""

import dataclasses
import math

import numpy as np
import pytest

import mesh
from mesh.build import plan_tunnel
from mesh.estimate import estimate_tunnel_mesh
from mesh.structured import graded_nodes, grid_axes

TUNNEL = mesh.Tunnel(1.0, 0.5, 30e9, 0.2, 2500.0, 0.03)
LAYER = mesh.SoilLayer("sand", 200.0, 0.3, 2000.0, 0.03)
DOMAIN = mesh.TunnelDomain(TUNNEL, mesh.Soil((LAYER,)), mesh.ModelExtent(2.0, 3.0, 1.5))
SETTINGS = mesh.MeshSettings(soil_mesh="structured")
F_MAX = 40.0


@pytest.fixture(scope="module")
def grid():
    return mesh.build(DOMAIN, F_MAX, settings=SETTINGS, cache_dir=None)


def test_graded_nodes_take_the_fewest_intervals_within_the_size():
    # constant size: equal spacing, ceil(length / size) intervals
    nodes = graded_nodes([0.0, 1.0], lambda x: np.full_like(x, 0.3))
    np.testing.assert_allclose(np.diff(nodes), 0.25)
    # a ramp h = 0.1 + x: int dx / h over [0, 2] = ln 21 = 3.04 -> 4 intervals, each within h
    ramp = lambda x: 0.1 + x  # noqa: E731
    nodes = graded_nodes([0.0, 0.5, 2.0], ramp)
    assert 0.5 in nodes and nodes[0] == 0.0 and nodes[-1] == 2.0
    spacing = np.diff(nodes)
    assert np.all(spacing <= ramp(nodes[1:]) * (1 + 1e-6))  # never more than the size at its far end
    assert len(spacing) == math.ceil(math.log(6.0) - 1e-9) + math.ceil(math.log(21 / 6) - 1e-9)
    with pytest.raises(ValueError, match="breakpoints must increase"):
        graded_nodes([0.0, 0.0, 1.0], ramp)


def test_every_grid_spacing_meets_the_bound_itself():
    layout, rule = plan_tunnel(DOMAIN, F_MAX, settings=SETTINGS)
    radii, angles, lengths = grid_axes(layout, rule)
    ro, rs, ls = layout.lining_outer_radius_m, layout.study_radius_m, layout.study_length_m
    for value, axis in ((layout.inner_radius_m, radii), (ro, radii), (rs, radii), (layout.outer_radius_m, radii),
                        (0.0, lengths), (layout.footprint_half_length_m, lengths), (ls, lengths),
                        (layout.outer_length_m, lengths), (-0.5 * math.pi, angles),
                        (-0.5 * math.pi + layout.footprint_half_angle_rad, angles), (0.5 * math.pi, angles)):
        assert np.min(np.abs(axis - value)) < 1e-12, value  # the model's surfaces are grid surfaces
    dr, dz = np.diff(radii), np.diff(lengths)
    soil = (radii[:-1] >= ro - 1e-12) & (radii[1:] <= rs + 1e-12)
    assert dr[soil].max() <= rule.bound_m * (1 + 1e-9)
    assert dz[lengths[1:] <= ls + 1e-12].max() <= rule.lining_bound_m * (1 + 1e-9)
    chord_at_study_radius = 2 * rs * np.sin(0.5 * np.diff(angles))
    assert chord_at_study_radius.max() <= rule.bound_m * (1 + 1e-9)
    assert dr[radii[1:] <= ro + 1e-12].max() <= rule.lining_thickness_bound_m * (1 + 1e-9)
    # absorbing zone: within its own bound
    assert dr[radii[:-1] >= rs - 1e-12].max() <= rule.absorbing_bound_m * (1 + 1e-9)
    assert (2 * layout.outer_radius_m * np.sin(0.5 * np.diff(angles))).max() <= rule.absorbing_bound_m


def test_where_the_rule_governs_the_spacing_is_the_bound_not_below_it():
    """Turin's 300 Hz band (P2): away from the load the soil's radial, circumferential (at the study
    radius) and axial spacings are the bound itself, to the rounding of a whole number of cells."""
    import tomllib
    from pathlib import Path

    site = tomllib.loads((Path(__file__).resolve().parents[1] / "sites" / "turin_full_space.toml").read_text())
    site["mesh"]["soil_mesh"] = "structured"
    layout, rule = plan_tunnel(mesh.TunnelDomain.from_site(site), 300.0,
                               settings=mesh.MeshSettings.from_site(site), band_min_hz=151.0)
    radii, angles, lengths = grid_axes(layout, rule)
    dr, dz = np.diff(radii), np.diff(lengths)
    chord = 2 * layout.study_radius_m * np.sin(0.5 * np.diff(angles))
    soil_r = dr[(radii[:-1] >= layout.lining_outer_radius_m) & (radii[1:] <= layout.study_radius_m + 1e-9)]
    soil_z = dz[lengths[1:] <= layout.study_length_m + 1e-9]
    for spacing in (soil_r, chord, soil_z):
        assert 0.95 * rule.bound_m <= spacing.max() <= rule.bound_m * (1 + 1e-9)


def test_groups_boundaries_and_volumes(grid):
    m, lay = grid.skfem, grid.layout
    assert set(grid.subdomain_names) == {"lining:study", "lining:absorbing", "layer0:study", "layer0:absorbing"}
    points = lambda name: m.p[:, m.facets[:, grid.boundaries[name]].ravel()]  # noqa: E731
    assert np.abs(points("symmetry_x")[0]).max() < 1e-12
    assert np.abs(points("symmetry_z")[2]).max() < 1e-12
    assert np.abs(points("outer_end")[2] - lay.outer_length_m).max() < 1e-12
    assert np.abs(np.hypot(*points("outer_cylinder")[:2]) - lay.outer_radius_m).max() < 1e-9
    assert np.abs(np.hypot(*points("tunnel_inner")[:2]) - lay.inner_radius_m).max() < 1e-9
    outer = np.concatenate([grid.boundaries[n] for n in ("symmetry_x", "symmetry_z", "outer_cylinder",
                                                          "outer_end", "tunnel_inner")])
    assert len(outer) == len(np.unique(outer)) == len(m.boundary_facets())
    # the quarter pad: its facets' area is the footprint's to the faceting of a 1 m circle
    pts = m.p[:, m.facets[:, grid.boundaries["footprint"]]]
    a, b, c = (pts[:, i].T for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    assert area == pytest.approx(lay.footprint_half_length_m * lay.footprint_half_width_m, rel=2e-3)
    for name, error in grid.report.volume_errors.items():  # chords of the polar grid
        assert abs(error) < 0.01, (name, error)
    inv = m.p[:, grid.invert_nodes]
    assert np.abs(inv[0]).max() < 1e-12 and np.abs(inv[1] + 1.0).max() < 1e-12 and np.all(np.diff(inv[2]) > 0)
    np.testing.assert_allclose(m.p[:, grid.load_node], (0.0, -1.0, 0.0), atol=1e-12)
    centroid = m.p[:, m.t].mean(axis=1)
    r = np.hypot(centroid[0], centroid[1])
    assert np.all((r[grid.material == 0] > 1.0) & (r[grid.material == 0] < 1.5))
    assert np.all(r[grid.material == 1] > 1.5)
    assert grid.report.quality_min > 0.1 and "structured grid" in grid.report.notes[0]


def test_tetrahedra_are_positively_oriented_and_fill_each_cell(grid):
    p, t = grid.skfem.p, grid.skfem.t
    a, b, c, d = (p[:, t[i]] for i in range(4))
    assert np.all(np.einsum("ij,ij->j", b - a, np.cross(c - a, d - a, axis=0)) > 0)
    radii, angles, lengths = grid_axes(grid.layout, grid.rule)
    assert grid.skfem.nelements == 6 * (len(radii) - 1) * (len(angles) - 1) * (len(lengths) - 1)
    assert grid.skfem.nvertices == len(radii) * len(angles) * len(lengths)


def test_the_estimate_is_the_built_node_count(grid):
    assert estimate_tunnel_mesh(DOMAIN, F_MAX, settings=SETTINGS)["nodes"] == grid.skfem.nvertices


def test_layered_sites_and_the_full_space_are_refused_with_the_fix():
    layered = dataclasses.replace(DOMAIN, soil=mesh.Soil((dataclasses.replace(LAYER, bottom_y_m=-1.2),
                                                           dataclasses.replace(LAYER, name="rock"))))
    with pytest.raises(ValueError, match=r"soil_mesh = \"structured\" meshes one soil layer, but 2 layers .*"
                                         r"set \[mesh\] soil_mesh = \"unstructured\""):
        mesh.build(layered, F_MAX, settings=SETTINGS, cache_dir=None)
    with pytest.raises(ValueError, match=r"mesh.soil_mesh = 'structured' is invalid for the no-tunnel"):
        mesh.build_full_space(mesh.FullSpaceDomain(LAYER.material, study_radius_m=2.0, absorbing_thickness_m=1.5),
                              40.0, settings=SETTINGS, cache_dir=None)
    with pytest.raises(ValueError, match=r"mesh.soil_mesh = 'hex' is invalid: must be one of"):
        mesh.MeshSettings(soil_mesh="hex")
