"""Meshes of ``mesh``: groups, volumes, the size rule, the hand-over, the cache, the export.

The meshes are small (low f_max, a small tunnel) so that the module runs in seconds.
"""

import math

import meshio
import numpy as np
import pytest

import mesh
from mesh.geometry import half_annulus_area
from mesh.lining import bending_wavelength_m, lining_grid
from mesh.sizing import SizeField, arc_spacing_m

VS = 200.0
TUNNEL = mesh.Tunnel(1.0, 0.5, 30e9, 0.2, 2500.0, 0.03)
LAYERS = (mesh.SoilLayer("top", 300.0, 0.3, 1900.0, 0.03, bottom_y_m=2.0),
          mesh.SoilLayer("middle", VS, 0.3, 2000.0, 0.03, bottom_y_m=-1.2),
          mesh.SoilLayer("bottom", 500.0, 0.3, 2100.0, 0.02))
DOMAIN = mesh.TunnelDomain(TUNNEL, mesh.Soil(LAYERS), mesh.ModelExtent(2.0, 3.0, 1.5))
F_MAX = 25.0


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("mesh-cache")


@pytest.fixture(scope="module")
def tunnel(cache_dir):
    return mesh.build(DOMAIN, F_MAX, cache_dir=cache_dir)


@pytest.fixture(scope="module")
def full_space(tmp_path_factory):
    material = LAYERS[1].material
    return mesh.build_full_space(mesh.FullSpaceDomain(material, study_radius_m=2.0,
                                                      absorbing_thickness_m=1.5), 160.0,
                                 cache_dir=None)


def radius(points):
    return np.hypot(points[0], points[1])


def test_half_annulus_area_closed_form():
    assert half_annulus_area(1.0, 2.0, -np.inf, np.inf) == pytest.approx(0.5 * math.pi * 3.0)
    # upper half of a half disc is a quarter disc
    assert half_annulus_area(0.0, 2.0, 0.0, 5.0) == pytest.approx(math.pi)
    # a thin strip at height y has width sqrt(R^2 - y^2)
    y, dy = 0.6, 1e-6
    assert half_annulus_area(0.0, 1.0, y, y + dy) / dy == pytest.approx(math.sqrt(1 - y**2),
                                                                         rel=1e-5)


def test_groups_present_and_non_empty(tunnel):
    assert set(tunnel.boundaries) == {"symmetry_x", "symmetry_z", "outer_cylinder", "outer_end",
                                      "tunnel_inner", "footprint"}
    assert all(len(f) > 0 for f in tunnel.boundaries.values())
    assert set(tunnel.subdomain_names) == {f"{m}:{z}" for m in ("lining", "layer0", "layer1",
                                                                 "layer2")
                                           for z in ("study", "absorbing")}
    assert all(len(tunnel.skfem.subdomains[n]) > 0 for n in tunnel.subdomain_names)
    assert np.array_equal(np.unique(tunnel.material), [0, 1, 2, 3])
    assert [m.name for m in tunnel.materials] == ["lining", "top", "middle", "bottom"]


def test_boundaries_lie_on_their_surfaces(tunnel):
    m, lay = tunnel.skfem, tunnel.layout
    tol = 1e-9
    def facet_points(name):
        return m.p[:, m.facets[:, tunnel.boundaries[name]].ravel()]
    assert np.abs(facet_points("symmetry_x")[0]).max() < tol
    assert np.abs(facet_points("symmetry_z")[2]).max() < tol
    assert np.abs(facet_points("outer_end")[2] - lay.outer_length_m).max() < tol
    assert np.abs(radius(facet_points("outer_cylinder")) - lay.outer_radius_m).max() < 1e-6
    assert np.abs(radius(facet_points("tunnel_inner")) - lay.inner_radius_m).max() < 1e-6
    assert set(tunnel.boundaries["footprint"]) <= set(tunnel.boundaries["tunnel_inner"])
    # every facet on the boundary of the domain belongs to exactly one named outer group
    outer = np.concatenate([tunnel.boundaries[n] for n in ("symmetry_x", "symmetry_z",
                                                           "outer_cylinder", "outer_end",
                                                           "tunnel_inner")])
    assert len(outer) == len(np.unique(outer)) == len(m.boundary_facets())


def test_footprint_is_the_quarter_pad(tunnel):
    m, lay = tunnel.skfem, tunnel.layout
    pts = m.p[:, m.facets[:, tunnel.boundaries["footprint"]]]  # (3, 3, nf)
    assert pts[2].max() == pytest.approx(lay.footprint_half_length_m, abs=1e-9)
    arc = lay.inner_radius_m * np.arctan2(pts[0], -pts[1])
    assert arc.max() == pytest.approx(lay.footprint_half_width_m, abs=1e-9)
    a, b, c = (pts[:, i].T for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    exact = lay.footprint_half_length_m * lay.footprint_half_width_m
    assert area == pytest.approx(exact, rel=2e-3)  # flat facets on a 1 m radius
    assert len(tunnel.boundaries["footprint"]) >= 2 * 2 * 2  # >= 2 elements per half-side


def test_invert_line_and_load_node(tunnel):
    p = tunnel.skfem.p
    inv = p[:, tunnel.invert_nodes]
    assert np.abs(inv[0]).max() < 1e-9 and np.abs(inv[1] + 1.0).max() < 1e-9
    assert np.all(np.diff(inv[2]) > 0)
    assert inv[2, 0] == 0.0 and inv[2, -1] == pytest.approx(tunnel.layout.outer_length_m)
    # the footprint's end z = 0.1 m is a node of the invert line
    assert np.min(np.abs(inv[2] - 0.1)) < 1e-9
    np.testing.assert_allclose(p[:, tunnel.load_node], (0.0, -1.0, 0.0), atol=1e-12)
    # the invert nodes are vertices of the tunnel_inner facets
    inner = np.unique(tunnel.skfem.facets[:, tunnel.boundaries["tunnel_inner"]])
    assert np.isin(tunnel.invert_nodes, inner).all()


def test_volumes_match_the_analytic_quarter_geometry(tunnel):
    analytic = tunnel.layout.analytic_volumes_m3()
    assert set(analytic) == set(tunnel.subdomain_names)
    for name, error in tunnel.report.volume_errors.items():
        assert abs(error) < 0.01, (name, error)
    total = sum(tunnel.report.volumes_m3.values())
    exact = 0.5 * math.pi * (5.0**2 - 1.0**2) * 4.5
    assert total == pytest.approx(exact, rel=0.005)


def test_materials_follow_the_layers(tunnel):
    m = tunnel.skfem
    centroid = m.p[:, m.t].mean(axis=1)
    r = radius(centroid)
    lining = tunnel.material == 0
    assert np.all((r[lining] > 1.0) & (r[lining] < 1.5))
    soil_layer = np.where(centroid[1] > 2.0, 0, np.where(centroid[1] > -1.2, 1, 2))
    np.testing.assert_array_equal(tunnel.material[~lining], soil_layer[~lining] + 1)


def test_absorbing_depth(tunnel):
    lay = tunnel.layout
    study = np.zeros(tunnel.skfem.nelements, dtype=bool)
    for name in tunnel.subdomain_names:
        if name.endswith(":study"):
            study[tunnel.skfem.subdomains[name]] = True
    assert np.all(tunnel.absorbing_depth_m[study] == 0.0)
    depth = tunnel.absorbing_depth_m[~study]
    assert depth.min() > 0.0 and depth.max() <= lay.absorbing_thickness_m
    assert tunnel.absorbing_thickness_m == pytest.approx(1.5)
    corner = np.array([[0.0], [-5.0], [4.5]])
    assert tunnel.absorbing_depth_at(corner)[0] == pytest.approx(1.5)
    assert tunnel.absorbing_depth_at(np.array([[1.0], [2.0], [3.2]]))[0] == pytest.approx(0.2)


def test_size_rule_holds_or_is_explained(tunnel):
    rep = tunnel.report
    assert rep.bound_m == pytest.approx(VS / (8 * F_MAX))
    study = {r.name: r for r in rep.regions}
    assert study["study soil"].bound_m == pytest.approx(1.0)
    bending = bending_wavelength_m(TUNNEL.lining_material, TUNNEL.lining_thickness_m, F_MAX)
    assert study["study lining"].bound_m == pytest.approx(min(1.0, bending / 8))  # in-plane
    for region in rep.regions[:-1]:
        # Gmsh followed the field: edges scatter about the target, mean 1.0-1.5 x target
        assert 0.5 < region.mean_over_target < 1.5, region
        assert region.fraction_within > 0.85, region
        assert region.max_ratio < 1.8, region
        if region.over_count:
            note = next(n for n in rep.notes if f"{region.name} edges" in n)
            assert f"{region.over_count} of {region.edge_count}" in note
    assert rep.study_fraction_within > 0.9
    assert 0.1 < rep.quality_min <= rep.quality_mean < 1.0


def test_halving_f_max_multiplies_p1_nodes_by_about_8(full_space):
    """Node density scales as f_max^3: counted inside the study area, away from its faces
    (near faces it scales as f_max^2, which dominates small meshes)."""
    material = LAYERS[1].material
    coarse = mesh.build_full_space(mesh.FullSpaceDomain(material, study_radius_m=2.0,
                                                        absorbing_thickness_m=1.5), 80.0,
                                   cache_dir=None)

    def interior_nodes(tm):
        x, y, z = tm.skfem.p
        return np.count_nonzero((x > 0.3) & (z > 0.3) & (np.hypot(x, y) < 1.7) & (z < 1.7))

    ratio = interior_nodes(full_space) / interior_nodes(coarse)
    assert 7.0 < ratio < 9.0, ratio
    assert full_space.skfem.nvertices / coarse.skfem.nvertices > 4.0


def test_full_space_geometry(full_space):
    assert full_space.kind == "full_space"
    assert set(full_space.boundaries) == {"symmetry_x", "symmetry_z", "outer_cylinder",
                                          "outer_end"}
    np.testing.assert_allclose(full_space.skfem.p[:, full_space.load_node], 0.0, atol=1e-12)
    axis = full_space.skfem.p[:, full_space.invert_nodes]
    assert np.abs(axis[:2]).max() < 1e-9 and np.all(np.diff(axis[2]) > 0)
    for error in full_space.report.volume_errors.values():
        assert abs(error) < 0.01
    assert full_space.materials == (LAYERS[1].material,)
    assert np.all(full_space.material == 0)


def test_cache_returns_the_stored_mesh(tunnel, cache_dir):
    again = mesh.build(DOMAIN, F_MAX, cache_dir=cache_dir)
    assert again.report.cached and not tunnel.report.cached
    assert again.report.key == tunnel.report.key
    np.testing.assert_array_equal(again.skfem.t, tunnel.skfem.t)
    np.testing.assert_array_equal(again.material, tunnel.material)
    for name, facets in tunnel.boundaries.items():
        np.testing.assert_array_equal(again.boundaries[name], facets)
    other = mesh.build(DOMAIN, F_MAX, cache_dir=cache_dir,
                       settings=mesh.MeshSettings(size_factor=0.6))
    assert other.report.key != tunnel.report.key and not other.report.cached
    assert len(list(cache_dir.iterdir())) == 2


@pytest.mark.parametrize("suffix", [".msh", ".vtu", ".xdmf"])
def test_export_round_trip(tunnel, tmp_path, suffix):
    if suffix == ".xdmf":
        pytest.importorskip("h5py", reason="meshio's XDMF writer needs h5py")
    path = mesh.write(tunnel, tmp_path / f"tunnel{suffix}")
    back = meshio.read(path)
    np.testing.assert_allclose(back.points, tunnel.skfem.p.T)
    np.testing.assert_array_equal(back.cells_dict["tetra"], tunnel.skfem.t.T)
    if suffix != ".msh":
        np.testing.assert_array_equal(back.cell_data["material"][0], tunnel.material)
    with pytest.raises(ValueError, match="suffix '.stl' is invalid"):
        mesh.write(tunnel, tmp_path / "tunnel.stl")


def test_report_round_trip_and_text(tunnel, tmp_path):
    tunnel.report.write_json(tmp_path / "r.json")
    back = mesh.MeshReport.read_json(tmp_path / "r.json")
    assert back == tunnel.report
    text = str(tunnel.report)
    assert f"{tunnel.skfem.nvertices} nodes" in text and "study soil" in text


def test_skfem_assembles_on_the_hand_over(tunnel):
    """The hand-over works as a scikit-fem mesh: mass of the lining from a P1 mass matrix."""
    from skfem import Basis, ElementTetP1, Functional
    basis = Basis(tunnel.skfem, ElementTetP1(), elements=tunnel.skfem.subdomains["lining:study"])
    volume = Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(basis)
    # faceting the arcs into chords of at most 2 pi / 64 loses at most 0.16 % of the area
    assert volume == pytest.approx(0.5 * math.pi * (1.5**2 - 1.0**2) * 3.0, rel=2e-3)


def test_structured_lining_has_its_layers_through_the_thickness(tunnel):
    """Away from the load the lining's nodes lie on n_r + 1 equally spaced radii, n_r >= 2,
    and its in-plane edges respect the in-plane bound."""
    grid = lining_grid(tunnel.layout, tunnel.rule)
    assert grid.radial_count >= 2
    lining = np.concatenate([tunnel.skfem.subdomains[n] for n in ("lining:study",
                                                                  "lining:absorbing")])
    nodes = np.unique(tunnel.skfem.t[:, lining])
    x, y, z = tunnel.skfem.p[:, nodes]
    r, angle = np.hypot(x, y), np.arctan2(y, x)
    far = (z > grid.near_length_m + 1e-9) | (angle > grid.near_angle_rad + 1e-9)
    levels = 1.0 + 0.5 * np.arange(grid.radial_count + 1) / grid.radial_count
    distance = np.min(np.abs(r[far, None] - levels[None, :]), axis=1)
    assert distance.max() < 1e-6
    assert all(np.any(np.abs(r[far] - level) < 1e-6) for level in levels)


def test_fast_entities_match_scikit_fem(tunnel):
    """The hand-over's facets and edges are scikit-fem's, only built faster."""
    from skfem import MeshTet
    reference = MeshTet(tunnel.skfem.p, tunnel.skfem.t)
    assert isinstance(tunnel.skfem, MeshTet)
    for name in ("facets", "t2f", "edges", "t2e", "f2t"):
        np.testing.assert_array_equal(getattr(tunnel.skfem, name), getattr(reference, name))


@pytest.mark.slow
def test_turin_default_at_60_hz(tmp_path):
    """The Turin site file's mesh for its first band (about 0.8M tetrahedra, a minute)."""
    import tomllib
    from pathlib import Path
    site = tomllib.loads((Path(__file__).parents[1] / "sites" / "turin_full_space.toml").read_text())
    tm = mesh.build(mesh.TunnelDomain.from_site(site), 60.0,
                    settings=mesh.MeshSettings.from_site(site), band_min_hz=1.0,
                    cache_dir=tmp_path)
    assert tm.layout.absorbing_thickness_m == 5.0  # one wavelength at 1 Hz, capped
    assert all(len(f) for f in tm.boundaries.values()) and len(tm.boundaries) == 6
    for error in tm.report.volume_errors.values():
        assert abs(error) < 0.01
    assert tm.report.study_fraction_within > 0.9
    np.testing.assert_allclose(tm.skfem.p[:, tm.load_node], (0.0, -3.4, 0.0), atol=1e-12)
    m = tm.skfem
    pts = m.p[:, m.facets[:, tm.boundaries["footprint"]]]
    a, b, c = (pts[:, i].T for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    assert area == pytest.approx(0.10 * 0.15, rel=1e-3)


def test_the_lining_is_refined_isotropically_near_the_load(tunnel):
    """Within lining_refined_radius_m of the footprint the field asks for the near-lining size
    (t / n_t elements through the thickness); well beyond it, for coarser elements."""
    rule, layout = tunnel.rule, tunnel.layout
    field = SizeField(rule, layout)
    r = 0.5 * (layout.inner_radius_m + layout.lining_outer_radius_m)
    zf = layout.footprint_half_length_m
    near = field(np.array([[0.0, -r, zf + 0.8 * rule.lining_refined_radius_m]]))[0]
    far = field(np.array([[0.0, -r, zf + rule.lining_refined_radius_m + 2.0]]))[0]
    assert rule.near_lining_target_m == pytest.approx(
        rule.size_factor * min(TUNNEL.lining_thickness_m / 2, rule.lining_bound_m))
    assert near <= rule.near_lining_target_m + 1e-12
    # beyond it only the soil's target and the lining's curvature limit the size
    assert far == pytest.approx(min(rule.target_m, arc_spacing_m(layout.lining_outer_radius_m)))
    assert far > near
