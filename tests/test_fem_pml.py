"""The 3D model's perfectly matched layer (`fem.damping.CylindricalPML`, ``[model] absorbing``)."""

import dataclasses
import re

import numpy as np
import pytest
from skfem import BilinearForm, CellBasis, FacetBasis, LinearForm, MeshTet, asm
from skfem.helpers import dot

from fem.fem3d.assembly import assemble_operators, dof_components, dof_locations, vector_element
from fem.damping import CylindricalPML, DampingModel, pml_design_frequency_hz, pml_stretch_length_m
from fem.fem3d.harmonic import HarmonicProblem, constrained_dofs
from fem.fem3d.materials import ElasticMaterial
from fem.fem3d.model import band_pml, element_properties
from fem.fem3d.solvers import make_solver

SAND = ElasticMaterial(density_kg_m3=2000.0, shear_wave_speed_m_s=400.0, poisson_ratio=0.3, damping_ratio=0.02)


def operators(mesh, order, pml=None):
    return assemble_operators(mesh, order=order, lame_lambda_pa=SAND.lame_lambda_pa,
                              shear_modulus_pa=SAND.shear_modulus_pa, density_kg_m3=SAND.density_kg_m3,
                              damping_ratio=SAND.damping_ratio, pml=pml)


def mapping(pml, points):
    """The stretched coordinates ``x~(x)`` written from the definition: ``r~ = r + (1 - i) ell (d_r / L)^3``
    along ``e_r`` and ``z~ = z + (1 - i) ell (d_z / L)^3``."""
    x, y, z = points
    r = np.hypot(x, y)
    d_r = np.clip(r - pml.study_radius_m, 0, None) / pml.thickness_m
    d_z = np.clip(z - pml.study_length_m, 0, None) / pml.thickness_m
    r_new = r + (1 - 1j) * pml.stretch_length_m * d_r**3
    return np.array([x * r_new / r, y * r_new / r, z + (1 - 1j) * pml.stretch_length_m * d_z**3])


def test_jacobian_is_the_derivative_of_the_stretch_and_the_identity_in_the_study_area():
    pml = CylindricalPML(study_radius_m=2.0, study_length_m=3.0, thickness_m=1.5, stretch_length_m=4.0)
    rng = np.random.default_rng(1)
    points = np.array([[0.3, -1.1, 1.0], [2.6, 0.4, 1.0], [0.5, -2.9, 4.1], [1.2, 2.5, 4.3], [0.1, 0.2, 3.9]]).T
    points = np.concatenate([points, rng.uniform([0, -3.4, 0], [3.4, 3.4, 4.5], (20, 3)).T], axis=1)
    inverse, det = pml.jacobian(points)
    h = 1e-6
    for n in range(points.shape[1]):
        jac = np.column_stack([(mapping(pml, points[:, n] + h * e) - mapping(pml, points[:, n] - h * e)) / (2 * h)
                               for e in np.eye(3)])
        assert np.allclose(inverse[..., n] @ jac, np.eye(3), atol=1e-6)
        assert det[n] == pytest.approx(np.linalg.det(jac), rel=1e-6)
    inside = ~pml.active(points)
    assert inside.sum() >= 3
    assert np.allclose(inverse[..., inside], np.eye(3)[..., None]) and np.allclose(det[inside], 1.0)


@pytest.mark.parametrize("order", [1, 2])
def test_stretched_assembly_is_the_stretched_weak_form(order):
    """Against the weak form written as scikit-fem forms on every element (the identity where the
    stretch does not act), and equal to the real assembly when the stretch is zero."""
    mesh = MeshTet.init_tensor(*(np.linspace(0, 2, 4),) * 3)
    pml = CylindricalPML(study_radius_m=1.2, study_length_m=1.0, thickness_m=1.0, stretch_length_m=3.0)
    stretched = operators(mesh, order, pml)
    assert np.iscomplexobj(stretched.stiffness.data) and stretched.stiffness.nnz > 0

    def grad(u, w):
        inverse, _ = pml.jacobian(w.x)
        return np.einsum("ij...,jk...->ik...", u.grad, inverse)

    @BilinearForm(dtype=complex)
    def stiffness(u, v, w):
        gu, gv = grad(u, w), grad(v, w)
        eu, ev = 0.5 * (gu + np.swapaxes(gu, 0, 1)), 0.5 * (gv + np.swapaxes(gv, 0, 1))
        form = (SAND.lame_lambda_pa * np.einsum("ii...", gu) * np.einsum("ii...", gv)
                + 2 * SAND.shear_modulus_pa * np.einsum("ij...,ij...", eu, ev))
        return form * pml.jacobian(w.x)[1]

    @BilinearForm(dtype=complex)
    def mass(u, v, w):
        return SAND.density_kg_m3 * dot(u, v) * pml.jacobian(w.x)[1]

    basis = CellBasis(mesh, vector_element(order), intorder=2 * order)
    for mine, reference in ((stretched.stiffness, asm(stiffness, basis)), (stretched.mass, asm(mass, basis))):
        assert abs(mine - reference).max() <= 1e-12 * abs(reference).max()
    assert abs(stretched.stiffness_damping - SAND.damping_ratio * stretched.stiffness).max() \
        <= 1e-12 * abs(stretched.stiffness).max()
    assert abs(stretched.stiffness - stretched.stiffness.T).max() <= 1e-12 * abs(stretched.stiffness).max()
    unstretched = operators(mesh, order, dataclasses.replace(pml, stretch_length_m=0.0))
    real = operators(mesh, order)
    for a, b in ((unstretched.stiffness, real.stiffness), (unstretched.mass, real.mass)):
        assert abs(a - b).max() <= 1e-12 * abs(b).max()


def column_top(order, absorbing, frequency_hz=100.0, study_m=5.0, layer_m=2.0, dz=0.25, width=0.25, tolerance=0.01):
    """u_z at z = 0 and z = study/2 of a laterally confined column along z under a unit axial force at
    z = 0, fixed at its far end behind an absorbing zone (PML or graded) over ``z > study_m``."""
    length = study_m + layer_m
    mesh = MeshTet.init_tensor(np.linspace(0, width, 2), np.linspace(0, width, 2),
                               np.linspace(0, length, int(round(length / dz)) + 1))
    faces = {name: mesh.facets_satisfying(test) for name, test in (
        ("x0", lambda x: np.isclose(x[0], 0)), ("x1", lambda x: np.isclose(x[0], width)),
        ("y0", lambda x: np.isclose(x[1], 0)), ("y1", lambda x: np.isclose(x[1], width)),
        ("near", lambda x: np.isclose(x[2], 0)), ("far", lambda x: np.isclose(x[2], length)))}
    damping = DampingModel(kind="hysteretic", pml_reflection_tolerance=tolerance)
    if absorbing == "pml":
        stretch = pml_stretch_length_m(damping.pml_reflection_tolerance, design_frequency_hz=frequency_hz,
                                       fastest_p_wave_speed_m_s=SAND.pressure_wave_speed_m_s)
        ops = operators(mesh, order, CylindricalPML(100.0, study_m, layer_m, stretch))
    else:
        from fem.damping import absorbing_zone_ratio

        centroid_z = mesh.p[2, mesh.t].mean(axis=0)
        xi = absorbing_zone_ratio(np.full(mesh.nelements, SAND.damping_ratio), np.clip(centroid_z - study_m, 0, None),
                                  layer_m, maximum_ratio=damping.absorbing_damping_ratio)
        ops = assemble_operators(mesh, order=order, lame_lambda_pa=SAND.lame_lambda_pa,
                                 shear_modulus_pa=SAND.shear_modulus_pa, density_kg_m3=SAND.density_kg_m3,
                                 damping_ratio=xi)
    fixed = constrained_dofs(ops.dofs, faces, rollers={"x0": ("u^1",), "x1": ("u^1",), "y0": ("u^2",),
                                                        "y1": ("u^2",)}, fixed=("far",))
    problem = HarmonicProblem(ops, damping, fixed, dof_locations(mesh, ops.dofs), dof_components(ops.dofs))

    @LinearForm
    def traction(v, w):
        return v[2] / width**2  # 1 N in +z over the face

    load = asm(traction, FacetBasis(mesh, vector_element(order), facets=faces["near"]))
    u = problem.expand(make_solver(problem, solver="superlu").solve(frequency_hz, problem.restrict(load)))
    nodes = [mesh.nodes_satisfying(lambda x, z=z: np.isclose(x[2], z)) for z in (0.0, study_m / 2)]
    return [u[ops.dofs.nodal_dofs[2, n]].mean() for n in nodes]


@pytest.mark.parametrize("tolerance", [0.01, 0.001])
def test_pml_absorbs_the_outgoing_p_wave_of_a_column_where_the_graded_zone_of_the_same_size_reflects(tolerance):
    """Closed form of the semi-infinite column: ``u_z = -i exp(-i k z) / (k M* A)`` for 1 N along +z
    (``exp(+i w t)``); a 2 m layer is 0.27 P wavelengths at 100 Hz. A wave reflected with ``R`` changes
    the driven end's displacement by about ``2 R`` (``(1 + R') / (1 - R')``), so the PML, designed for
    ``|R| = tolerance``, must be within ``2 tolerance``, and follow the tolerance down."""
    frequency, study = 100.0, 5.0
    modulus = (SAND.lame_lambda_pa + 2 * SAND.shear_modulus_pa) * (1 + 2j * SAND.damping_ratio)
    k = 2 * np.pi * frequency * np.sqrt(SAND.density_kg_m3 / modulus)
    exact = [-1j * np.exp(-1j * k * z) / (k * modulus * 0.25**2) for z in (0.0, study / 2)]
    errors = {kind: max(abs(u - e) / abs(e) for u, e in zip(column_top(2, kind, tolerance=tolerance), exact))
              for kind in ("pml", "graded")}
    assert errors["pml"] < 2 * tolerance
    assert errors["graded"] > 0.2 > 10 * errors["pml"]


def test_band_pml_from_the_mesh_layout_and_its_errors():
    import mesh as mesh_pkg
    from mesh.params import FullSpaceDomain, Material, MeshSettings

    material = Material.from_shear_wave_speed("soil", shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                                              density_kg_m3=2000.0, damping_ratio=0.03)
    settings = MeshSettings(elements_per_wavelength=8.0, element_order=1)
    tm = mesh_pkg.build_full_space(FullSpaceDomain(material=material, study_radius_m=2.0, absorbing="pml",
                                                   absorbing_thickness_m=1.25, pml_design_frequency="lowest"),
                                   40.0, settings=settings, band_min_hz=20.0, cache_dir=None)
    assert tm.absorbing_thickness_m == pytest.approx(1.25)
    damping = DampingModel(kind="hysteretic")
    pml = band_pml(tm, damping)
    k_p = 2 * np.pi * 20.0 / material.pressure_wave_speed_m_s
    assert np.exp(-2 * k_p * pml.stretch_length_m) == pytest.approx(damping.pml_reflection_tolerance)
    assert (pml.study_radius_m, pml.study_length_m, pml.thickness_m) == (2.0, 2.0, tm.absorbing_thickness_m)
    # designed at the band's geometric centre (20-40 Hz: 28.3 Hz): the P wave there meets the tolerance,
    # with a stretch sqrt(40 / 20) times weaker
    centre = dataclasses.replace(tm, layout=dataclasses.replace(tm.layout, pml_design_frequency="centre"))
    weaker = band_pml(centre, damping)
    assert np.exp(-2 * k_p * np.sqrt(2.0) * weaker.stretch_length_m) == pytest.approx(damping.pml_reflection_tolerance)
    assert pml.stretch_length_m / weaker.stretch_length_m == pytest.approx(np.sqrt(2.0))
    # a PML keeps the material's ratio; the graded zone of the same mesh raises it
    graded = dataclasses.replace(tm, layout=dataclasses.replace(tm.layout, absorbing="graded"))
    assert np.allclose(element_properties(tm, damping)["damping_ratio"], 0.03)
    assert element_properties(graded, damping)["damping_ratio"].max() > 0.5
    unknown = dataclasses.replace(tm, layout=dataclasses.replace(tm.layout, band_min_hz=None))
    with pytest.raises(ValueError, match="band_min_hz"):
        band_pml(unknown, damping)
    with pytest.raises(ValueError, match="pml_reflection_tolerance"):
        DampingModel(pml_reflection_tolerance=1.0)
    with pytest.raises(ValueError, match=r"model.pml_design_frequency.*'lowest' \| 'centre'.*'middle'"):
        pml_design_frequency_hz("middle", band_min_hz=1.0, band_max_hz=60.0)
    with pytest.raises(ValueError, match="band_max_hz"):
        pml_design_frequency_hz("centre", band_min_hz=60.0, band_max_hz=1.0)
    with pytest.raises(ValueError, match="stretch_length_m"):
        CylindricalPML(1.0, 1.0, 1.0, -1.0)


def test_model_absorbing_key_is_checked_and_sets_the_auto_thickness():
    from mesh.build import plan_tunnel
    from mesh.params import MeshSettings, ModelExtent, TunnelDomain

    with pytest.raises(ValueError, match="model.absorbing"):
        ModelExtent(absorbing="sponge")
    with pytest.raises(ValueError, match="model.pml_design_frequency = 'middle'.*'lowest', 'centre'"):
        ModelExtent(absorbing="pml", pml_design_frequency="middle")
    site = {"tunnel": {"inner_radius_m": 3.4, "lining_thickness_m": 0.3, "lining_youngs_modulus_pa": 30e9,
                       "lining_poisson_ratio": 0.2, "lining_density_kg_m3": 2500.0, "lining_damping_ratio": 0.03},
            "soil": {"layers": [{"name": "sand", "shear_wave_speed_m_s": 400.0, "poisson_ratio": 0.3,
                                 "density_kg_m3": 2000.0, "damping_ratio": 0.03}]}}
    settings = MeshSettings(element_order=2)
    graded, rule = plan_tunnel(TunnelDomain.from_site({**site, "model": {"absorbing": "graded"}}), 150.0,
                               settings=settings, band_min_hz=61.0)
    pml, _ = plan_tunnel(TunnelDomain.from_site({**site, "model": {"absorbing": "pml"}}), 150.0,
                         settings=settings, band_min_hz=61.0)
    assert graded.absorbing == "graded" and graded.absorbing_thickness_m == pytest.approx(5.0)
    assert pml.absorbing == "pml" and pml.band_min_hz == 61.0 and pml.pml_design_frequency == "centre"  # the default
    # the design frequency does not change the mesh, so it is not in the mesh cache's key
    from mesh.cache import cache_key

    assert cache_key(pml, rule, settings, "4.13") == cache_key(
        dataclasses.replace(pml, pml_design_frequency="lowest"), rule, settings, "4.13")
    assert cache_key(pml, rule, settings, "4.13") != cache_key(
        dataclasses.replace(pml, study_length_m=11.0), rule, settings, "4.13")
    # "auto" is one P wavelength at the band's lowest frequency, capped, for both kinds (measured:
    # docs/fem.md), and the PML is the default
    assert pml.absorbing_thickness_m == pytest.approx(graded.absorbing_thickness_m)
    assert ModelExtent().absorbing == "pml"


def test_absorbing_reflection_script_solves_both_kinds_on_the_same_mesh(tmp_path):
    import csv
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "absorbing_reflection.py"
    spec = importlib.util.spec_from_file_location("absorbing_reflection", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    rows = script.main(["--out", str(tmp_path), "--bands", "20:40", "--study-radius-m", "1.5",
                        "--element-order", "1", "--thicknesses-m", "1.5"])
    with open(tmp_path / "absorbing_reflection.csv") as handle:
        written = list(csv.DictReader(handle))
    assert len(rows) == len(written) == 6  # graded, PML at the lowest and at the centre, at 20 and 40 Hz
    assert {(r["absorbing"], r["pml_design_frequency"]) for r in written} == {
        ("graded", ""), ("pml", "lowest"), ("pml", "centre")}
    assert sorted({float(r["pml_design_hz"]) for r in written if r["absorbing"] == "pml"}) == pytest.approx(
        [20.0, np.sqrt(20.0 * 40.0)])
    assert len({r["free_dofs"] for r in written}) == 1  # the same mesh for both
    assert all(float(r["max_relative_error"]) >= 0 for r in written)
    with pytest.raises(SystemExit):
        script.main(["--out", str(tmp_path), "--bands", "40:20"])


def test_memory_estimate_reads_the_absorbing_kind():
    from types import SimpleNamespace

    import mesh as mesh_pkg
    from fem import memory
    from fem.fem3d.parallel import band_memory
    from mesh.params import FullSpaceDomain, Material, MeshSettings

    graded = memory.solve_memory_bytes(100_000, solver="pardiso", order=2, sweep="reduced")[1]
    pml = memory.solve_memory_bytes(100_000, solver="pardiso", order=2, sweep="reduced", absorbing="pml")[1]
    assert pml > graded
    # the factor is complex with either kind: what the solver adds does not change with it
    factor = {kind: memory.solve_memory_bytes(100_000, solver="pardiso", order=2, absorbing=kind)[1]
              - memory.solve_memory_bytes(100_000, solver="amg", order=2, absorbing=kind)[1] for kind in ("graded", "pml")}
    assert factor["pml"] == pytest.approx(factor["graded"]) and factor["graded"] > 0
    with pytest.raises(ValueError, match=re.escape("absorbing must be one of 'graded' | 'pml', got 'sponge'")):
        memory.solve_memory_bytes(100_000, absorbing="sponge")

    # a band's estimate (fem.parallel: the band's Dask resource and its guard) reads the mesh's kind
    material = Material.from_shear_wave_speed("soil", shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                                              density_kg_m3=2000.0, damping_ratio=0.03)
    tm = mesh_pkg.build_full_space(FullSpaceDomain(material=material, study_radius_m=2.0, absorbing="pml"), 40.0,
                                   settings=MeshSettings(elements_per_wavelength=8.0, element_order=1),
                                   band_min_hz=20.0, cache_dir=None)
    as_graded = dataclasses.replace(tm, layout=dataclasses.replace(tm.layout, absorbing="graded"))
    job = SimpleNamespace(order=1, solver="pardiso", precision="double", sweep="per_frequency")
    _, dofs, estimate_pml = band_memory(job, tm, 1e12)
    _, _, estimate_graded = band_memory(job, as_graded, 1e12)
    assert estimate_pml > estimate_graded and dofs > 0
