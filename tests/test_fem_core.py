"""Assembly, damping, loads, solvers and observation operators of `fem`, on meshes built in code."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import Basis, MeshTet, condense, solve
from skfem.assembly import Dofs
from skfem.helpers import ddot, div, dot, sym_grad
from skfem import BilinearForm

from fem.fem3d.assembly import assemble_operators, dof_components, dof_locations, vector_element
from fem.damping import DampingModel, RayleighCoefficients, absorbing_zone_ratio, fit_rayleigh, rayleigh_ratio
from fem.fem3d.frf import invert_operator, receiver_operator
from fem.fem3d.harmonic import HarmonicProblem, constrained_dofs, rigid_body_modes
from fem.fem3d.loads import facet_area, footprint_load, point_load
from fem.fem3d.materials import ElasticMaterial, as_elastic_material
from fem.pardiso import PardisoComplexSymmetric, pardiso_available
from fem.settings import FemSettings
from fem.fem3d.solvers import make_solver

SAND = ElasticMaterial(density_kg_m3=2000.0, shear_wave_speed_m_s=400.0, poisson_ratio=0.3, damping_ratio=0.02)
needs_mkl = pytest.mark.skipif(not pardiso_available(), reason="MKL PARDISO (the `mkl` wheel) not available")


def box(nx, ny, nz, size=(1.0, 1.0, 1.0)):
    return MeshTet.init_tensor(*(np.linspace(0, s, n + 1) for s, n in zip(size, (nx, ny, nz))))


def operators_for(mesh, order, material=SAND, xi=None):
    return assemble_operators(mesh, order=order, lame_lambda_pa=material.lame_lambda_pa,
                              shear_modulus_pa=material.shear_modulus_pa, density_kg_m3=material.density_kg_m3,
                              damping_ratio=material.damping_ratio if xi is None else xi)


# --- materials -------------------------------------------------------------------------------

def test_material_constants_match_closed_forms():
    assert SAND.shear_modulus_pa == pytest.approx(3.2e8)
    assert SAND.lame_lambda_pa == pytest.approx(2 * 3.2e8 * 0.3 / 0.4)
    assert SAND.pressure_wave_speed_m_s == pytest.approx(400 * np.sqrt(2 * 0.7 / 0.4))
    concrete = ElasticMaterial.from_youngs_modulus(youngs_modulus_pa=30e9, poisson_ratio=0.2, density_kg_m3=2500)
    assert concrete.youngs_modulus_pa == pytest.approx(30e9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(density_kg_m3=-1.0, shear_wave_speed_m_s=400, poisson_ratio=0.3), "density_kg_m3"),
    (dict(density_kg_m3=2000, shear_wave_speed_m_s=0.0, poisson_ratio=0.3), "shear_wave_speed_m_s"),
    (dict(density_kg_m3=2000, shear_wave_speed_m_s=400, poisson_ratio=0.5), "poisson_ratio"),
    (dict(density_kg_m3=2000, shear_wave_speed_m_s=400, poisson_ratio=0.3, damping_ratio=1.2), "damping_ratio"),
])
def test_material_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ElasticMaterial(**kwargs)


def test_material_rejects_wrong_type_and_converts_records():
    with pytest.raises(TypeError, match="density_kg_m3"):
        ElasticMaterial(density_kg_m3="heavy", shear_wave_speed_m_s=400, poisson_ratio=0.3)
    record = {"youngs_modulus_pa": 30e9, "poisson_ratio": 0.2, "density_kg_m3": 2500.0, "damping_ratio": 0.03}
    assert as_elastic_material(record).youngs_modulus_pa == pytest.approx(30e9)
    with pytest.raises(TypeError, match="shear_wave_speed_m_s or youngs_modulus_pa"):
        as_elastic_material({"density_kg_m3": 1.0, "poisson_ratio": 0.2})


# --- damping ---------------------------------------------------------------------------------

def test_rayleigh_ratio_formula_and_two_point_exactness():
    # a / (2 w) + b w / 2 with (a, b) from the classic two-frequency formulas gives xi at both.
    xi, f1, f2 = 0.03, 5.0, 50.0
    w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
    coeffs = RayleighCoefficients(2 * xi * w1 * w2 / (w1 + w2), 2 * xi / (w1 + w2))
    np.testing.assert_allclose(rayleigh_ratio(coeffs, [f1, f2]), xi, rtol=1e-12)
    # minimum 2 sqrt(ab)/2 at w = sqrt(a/b)
    w_min = np.sqrt(coeffs.mass_coefficient_1_s / coeffs.stiffness_coefficient_s)
    assert rayleigh_ratio(coeffs, w_min / (2 * np.pi)) == pytest.approx(
        np.sqrt(coeffs.mass_coefficient_1_s * coeffs.stiffness_coefficient_s))


def test_rayleigh_fit_is_the_least_squares_optimum_and_realised_ratio_is_reported():
    coeffs = fit_rayleigh(0.03, (5.0, 300.0))
    f = np.geomspace(5, 300, 64)

    def cost(a, b):
        return np.sum((rayleigh_ratio(RayleighCoefficients(a, b), f) - 0.03) ** 2)

    best = cost(coeffs.mass_coefficient_1_s, coeffs.stiffness_coefficient_s)
    for da, db in ((1.01, 1), (0.99, 1), (1, 1.01), (1, 0.99)):
        assert cost(coeffs.mass_coefficient_1_s * da, coeffs.stiffness_coefficient_s * db) > best
    model = DampingModel(kind="rayleigh", rayleigh_band_hz=(5.0, 300.0))
    np.testing.assert_allclose(model.realised_ratio(0.03, f), rayleigh_ratio(coeffs, f), rtol=1e-10)
    # Over a 60:1 band the ratio cannot stay at the target: the report must show it.
    realised = model.realised_ratio(0.03, f)
    assert realised.min() < 0.5 * 0.03 and realised.max() > 1.5 * 0.03
    np.testing.assert_allclose(DampingModel(kind="hysteretic").realised_ratio(0.03, f), 0.03)


def test_absorbing_profile_rises_smoothly_from_material_to_maximum():
    depth = np.linspace(0, 2.0, 11)
    xi = absorbing_zone_ratio(np.full(11, 0.03), depth, 2.0, maximum_ratio=0.5, power=2.0)
    assert xi[0] == pytest.approx(0.03) and xi[-1] == pytest.approx(0.5)
    assert np.all(np.diff(xi) > 0)
    assert xi[1] - xi[0] < xi[-1] - xi[-2]  # slow start: small contrast at the inner face
    with pytest.raises(ValueError, match="thickness_m"):
        absorbing_zone_ratio(0.03, depth, -1.0, maximum_ratio=0.5)
    with pytest.raises(ValueError, match="maximum_ratio"):
        absorbing_zone_ratio(0.03, depth, 1.0, maximum_ratio=6.0)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(kind="viscous"), ValueError, "damping"),
    (dict(rayleigh_band_hz=(50.0, 5.0)), ValueError, "f_low < f_high"),
    (dict(rayleigh_band_hz=5.0), TypeError, "rayleigh_band_hz"),
    (dict(absorbing_damping_ratio=6.0), ValueError, "absorbing_damping_ratio"),
])
def test_damping_model_rejects_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        DampingModel(**kwargs)


# --- settings --------------------------------------------------------------------------------

def test_fem_settings_from_site_bands_and_errors():
    settings = FemSettings.from_site({"fem": {"frequency_min_hz": 1.0, "frequency_max_hz": 10.0,
                                              "frequency_step_hz": 1.0, "bands_hz": [4.0, 10.0]}})
    (e1, f1), (e2, f2) = settings.bands()
    assert (e1, e2) == (4.0, 10.0)
    np.testing.assert_array_equal(f1, [1, 2, 3, 4])
    np.testing.assert_array_equal(f2, [5, 6, 7, 8, 9, 10])
    with pytest.raises(ValueError, match="unknown key"):
        FemSettings.from_site({"fem": {"solvr": "amg"}})
    with pytest.raises(ValueError, match="fem.solver"):
        FemSettings(solver="mumps")
    with pytest.raises(ValueError, match="bands_hz"):
        FemSettings(frequency_max_hz=400.0)
    with pytest.raises(ValueError, match="frequency_step_hz"):
        FemSettings(frequency_step_hz=0.0)


# --- assembly --------------------------------------------------------------------------------

@pytest.mark.parametrize("order", [1, 2])
def test_chunked_assembly_equals_one_shot_scikit_fem(order):
    mesh = box(3, 4, 2, size=(1.0, 2.0, 1.0))
    rng = np.random.default_rng(0)
    lam, mu, rho, xi = (rng.uniform(1, 2, mesh.nelements) for _ in range(4))
    ops = assemble_operators(mesh, order=order, lame_lambda_pa=lam, shear_modulus_pa=mu, density_kg_m3=rho,
                             damping_ratio=xi, chunk_memory_bytes=2**20)
    basis = Basis(mesh, vector_element(order), intorder=2 * order)
    nq = basis.X.shape[1]

    def field(a):
        return np.repeat(a[:, None], nq, axis=1)

    stiffness = BilinearForm(lambda u, v, w: w.lam * div(u) * div(v) + 2 * w.mu * ddot(sym_grad(u), sym_grad(v)))
    mass = BilinearForm(lambda u, v, w: w.rho * dot(u, v))
    for mine, ref in ((ops.stiffness, stiffness.assemble(basis, lam=field(lam), mu=field(mu))),
                      (ops.stiffness_damping, stiffness.assemble(basis, lam=field(lam * xi), mu=field(mu * xi))),
                      (ops.mass, mass.assemble(basis, rho=field(rho))),
                      (ops.mass_damping, mass.assemble(basis, rho=field(rho * xi)))):
        assert abs(mine - ref).max() <= 1e-12 * abs(ref).max()
    for m in (ops.mass, ops.stiffness_damping, ops.mass_damping):  # one shared pattern
        np.testing.assert_array_equal(m.indices, ops.stiffness.indices)
    np.testing.assert_allclose(dof_locations(mesh, ops.dofs), basis.doflocs)


@pytest.mark.parametrize("order", [1, 2])
def test_rigid_body_modes_are_in_the_stiffness_kernel_and_mass_is_exact(order):
    mesh = box(2, 2, 2, size=(1.0, 2.0, 3.0))
    ops = operators_for(mesh, order)
    modes = rigid_body_modes(dof_locations(mesh, ops.dofs), dof_components(ops.dofs))
    assert np.abs(ops.stiffness @ modes).max() < 1e-6 * abs(ops.stiffness).max()
    translation = modes[:, 1]
    assert translation @ ops.mass @ translation == pytest.approx(SAND.density_kg_m3 * 6.0, rel=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_static_patch_test_reproduces_an_affine_field_exactly(order):
    mesh = box(3, 3, 3)
    mesh = mesh.__class__(mesh.p + 0.05 * np.sin(7 * mesh.p) * (mesh.p * (1 - mesh.p) > 0), mesh.t)  # distort interior
    ops = operators_for(mesh, order)
    x = dof_locations(mesh, ops.dofs)
    comp = dof_components(ops.dofs)
    grad = np.array([[1e-3, 2e-4, -3e-4], [5e-4, -2e-3, 1e-4], [0.0, 7e-4, 1.5e-3]])
    exact = np.einsum("ij,jn->in", grad, x)[comp, np.arange(comp.size)]
    boundary = ops.dofs.get_facet_dofs(mesh.boundary_facets()).all()
    u = solve(*condense(ops.stiffness, np.zeros(comp.size), x=exact, D=boundary))
    np.testing.assert_allclose(u, exact, atol=1e-12)


def test_assembly_rejects_bad_input():
    mesh = box(1, 1, 1)
    good = dict(lame_lambda_pa=1.0, shear_modulus_pa=1.0, density_kg_m3=1.0, damping_ratio=0.0)
    with pytest.raises(ValueError, match="order"):
        assemble_operators(mesh, order=3, **good)
    with pytest.raises(ValueError, match="shear_modulus_pa"):
        assemble_operators(mesh, order=1, **{**good, "shear_modulus_pa": -1.0})
    with pytest.raises(ValueError, match="damping_ratio"):
        assemble_operators(mesh, order=1, **{**good, "damping_ratio": -0.1})
    with pytest.raises(TypeError, match="MeshTet"):
        assemble_operators("mesh", order=1, **good)


# --- a 1D-like bar: P-wave column against the closed form ------------------------------------

def column(order, ny, length=10.0, width=0.5):
    """Laterally confined column (rollers on its sides), fixed at y = 0, unit traction on top."""
    mesh = MeshTet.init_tensor(np.linspace(0, width, 3), np.linspace(0, length, ny + 1), np.linspace(0, width, 3))
    ops = operators_for(mesh, order)
    faces = {
        "x0": mesh.facets_satisfying(lambda x: np.isclose(x[0], 0)),
        "x1": mesh.facets_satisfying(lambda x: np.isclose(x[0], width)),
        "z0": mesh.facets_satisfying(lambda x: np.isclose(x[2], 0)),
        "z1": mesh.facets_satisfying(lambda x: np.isclose(x[2], width)),
        "bottom": mesh.facets_satisfying(lambda x: np.isclose(x[1], 0)),
        "top": mesh.facets_satisfying(lambda x: np.isclose(x[1], length)),
    }
    fixed = constrained_dofs(ops.dofs, faces, rollers={"x0": ("u^1",), "x1": ("u^1",), "z0": ("u^3",),
                                                        "z1": ("u^3",)}, fixed=("bottom",))
    problem = HarmonicProblem(ops, DampingModel(kind="hysteretic"), fixed, dof_locations(mesh, ops.dofs),
                              dof_components(ops.dofs))
    load = footprint_load(mesh, vector_element(order), ops.dofs, faces["top"], symmetry_fraction=1.0)
    top = mesh.nodes_satisfying(lambda x: np.isclose(x[1], length))
    return problem, load, ops.dofs.nodal_dofs[1, top], width**2


def column_exact(frequency_hz, length=10.0, area=0.25):
    """u_y at the top of a confined column under a downward force of 1 N: -sin(kL)/(A M* k cos(kL))."""
    modulus = (SAND.lame_lambda_pa + 2 * SAND.shear_modulus_pa) * (1 + 2j * SAND.damping_ratio)
    k = 2 * np.pi * frequency_hz * np.sqrt(SAND.density_kg_m3 / modulus)
    return -np.sin(k * length) / (area * modulus * k * np.cos(k * length))


def column_error(order, ny, frequency_hz=40.0):
    """Relative error of the top displacement, isotropic refinement (two elements across)."""
    problem, load, top, area = column(order, ny, width=20.0 / ny)
    u = problem.expand(make_solver(problem, solver="superlu").solve(frequency_hz, problem.restrict(load)))
    exact = column_exact(frequency_hz, area=area)
    return abs(u[top].mean() - exact) / abs(exact)


def test_column_p1_converges_at_second_order_to_the_closed_form():
    levels = np.array([20, 40, 80])
    errors = [column_error(1, ny) for ny in levels]
    rate = np.polyfit(np.log(levels), np.log(errors), 1)[0]
    assert -2.3 < rate < -1.8
    assert errors[-1] < 2e-3


def test_column_p2_converges_at_third_order_and_beats_p1_per_dof():
    levels = np.array([10, 20, 40])
    errors = [column_error(2, ny) for ny in levels]
    rate = np.polyfit(np.log(levels), np.log(errors), 1)[0]
    assert -3.4 < rate < -2.7  # L2-type rate p + 1 for the 3D Galerkin solution
    assert errors[-1] < 5e-5
    assert errors[1] < column_error(1, 40) / 10  # same node count along the column


@pytest.mark.parametrize("name", ["superlu", "amg", pytest.param("pardiso", marks=needs_mkl), "auto"])
def test_every_solver_agrees_with_scipy_spsolve(name):
    problem, load, top, _ = column(1, 30)
    solver = make_solver(problem, solver=name)
    for frequency in (5.0, 40.0, 60.0):
        reference = spla.spsolve(problem.matrix(frequency).tocsc(), problem.restrict(load).astype(complex))
        u = solver.solve(frequency, problem.restrict(load))
        assert np.linalg.norm(u - reference) <= 1e-7 * np.linalg.norm(reference)
    solver.close()


def test_make_solver_rejects_unknown_choice():
    problem, *_ = column(1, 4)
    with pytest.raises(ValueError, match="solver must be one of"):
        make_solver(problem, solver="mumps")


def test_rayleigh_operator_is_k_plus_i_omega_c_minus_omega2_m():
    mesh = box(2, 2, 2)
    ops = operators_for(mesh, 1, xi=0.04)
    damping = DampingModel(kind="rayleigh", rayleigh_band_hz=(5.0, 100.0))
    problem = HarmonicProblem(ops, damping, np.array([0, 1, 2]))
    unit = damping.unit_rayleigh
    c = 0.04 * (unit.mass_coefficient_1_s * ops.mass + unit.stiffness_coefficient_s * ops.stiffness)
    w = 2 * np.pi * 30.0
    expected = (ops.stiffness + 1j * w * c - w**2 * ops.mass)[problem.free][:, problem.free]
    assert abs(problem.matrix(30.0) - expected).max() < 1e-12 * abs(expected).max()
    upper = sp.csr_matrix((problem.upper_values(30.0), problem.upper_pattern().indices,
                           problem.upper_pattern().indptr), shape=expected.shape)
    assert abs(upper - sp.triu(expected)).max() < 1e-12 * abs(expected).max()


# --- PARDISO wrapper -------------------------------------------------------------------------

@needs_mkl
def test_pardiso_solves_complex_symmetric_indefinite_systems_with_several_rhs():
    problem, load, *_ = column(2, 12)
    matrix = problem.matrix(90.0)  # above several resonances: indefinite
    rng = np.random.default_rng(1)
    rhs = rng.standard_normal((problem.size, 3)) + 1j * rng.standard_normal((problem.size, 3))
    with PardisoComplexSymmetric(problem.upper_pattern()) as pardiso:
        pardiso.factor(problem.upper_values(90.0))
        x = pardiso.solve(rhs)
        assert pardiso.peak_memory_estimate_bytes > 0 and pardiso.factor_nnz > problem.upper_pattern().nnz
    assert np.linalg.norm(matrix @ x - rhs) < 1e-10 * np.linalg.norm(rhs)


@needs_mkl
def test_pardiso_rejects_a_full_matrix_and_solve_before_factor():
    matrix = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 3.0]]))
    with pytest.raises(ValueError, match="upper triangle"):
        PardisoComplexSymmetric(matrix)
    pardiso = PardisoComplexSymmetric(sp.triu(matrix))
    with pytest.raises(RuntimeError, match="factor"):
        pardiso.solve(np.ones(2))
    with pytest.raises(ValueError, match="precision"):
        PardisoComplexSymmetric(sp.triu(matrix), precision="half")
    pardiso.release()


# --- loads and observation operators ---------------------------------------------------------

def test_footprint_load_applies_the_requested_force_and_is_the_average_functional():
    mesh = box(6, 2, 6, size=(0.3, 0.2, 0.4))
    mesh = MeshTet(mesh.p - np.array([[0.0], [0.5], [0.0]]), mesh.t)  # bottom face at y = -0.5
    element = vector_element(1)
    dofs = Dofs(mesh, element)
    bottom = mesh.facets_satisfying(lambda x: np.isclose(x[1], -0.5))
    assert facet_area(mesh, bottom) == pytest.approx(0.3 * 0.4)
    load = footprint_load(mesh, element, dofs, bottom, force_n=2.0)
    assert load[dofs.nodal_dofs[1]].sum() == pytest.approx(-0.5)
    assert abs(load[dofs.nodal_dofs[0]]).sum() == 0
    # the window average at d = 0 over the full (0.6 x 0.8, quarter 0.3 x 0.4) footprint is -load / F
    window = invert_operator(mesh, element, dofs, bottom, np.array([0.0]), length_m=0.8, width_m=0.6)
    np.testing.assert_allclose(window.toarray()[0], load / 0.5, atol=1e-14)
    with pytest.raises(ValueError, match="force_n"):
        footprint_load(mesh, element, dofs, bottom, force_n=0.0)
    with pytest.raises(ValueError, match="point_m"):
        point_load(mesh, dofs, (0.01, -0.5, 0.0), (0, -1, 0))


@pytest.mark.parametrize("order", [1, 2])
def test_window_and_receiver_operators_reproduce_polynomial_fields(order):
    mesh = MeshTet.init_tensor(np.linspace(0, 1, 11), np.linspace(-1, -0.5, 3), np.linspace(0, 2, 21))
    element = vector_element(order)
    dofs = Dofs(mesh, element)
    x = dof_locations(mesh, dofs)
    comp = dof_components(dofs)
    u = np.where(comp == 1, 1 + x[2] + (0.3 * x[0] ** 2 if order == 2 else 0.3 * x[0]), 0.0)
    bottom = mesh.facets_satisfying(lambda p: np.isclose(p[1], -1))
    distance = np.array([0.0, 0.5, 1.0])
    window = invert_operator(mesh, element, dofs, bottom, distance, length_m=0.2, width_m=0.4)
    across = 0.3 * 0.04 / 3 if order == 2 else 0.3 * 0.1  # average of 0.3 x^2 (0.3 x) over [0, 0.2]
    np.testing.assert_allclose(-(window @ u), [1 + 0.05 + across, 1.5 + across, 2.0 + across], rtol=1e-12)
    receivers = receiver_operator(mesh, element, dofs, np.array([[0.33, -0.77]]), np.array([0.0, 0.37]))
    across = 0.3 * 0.33**2 if order == 2 else 0.3 * 0.33
    np.testing.assert_allclose(-(receivers @ u), [1 + across, 1.37 + across], rtol=1e-12)
    with pytest.raises(ValueError, match="outside the mesh"):
        receiver_operator(mesh, element, dofs, np.array([[0.5, 3.0]]), distance)


@needs_mkl
def test_pardiso_reuse_of_a_factorisation_matches_fresh_factorisations():
    problem, load, *_ = column(1, 40, width=0.5)
    rhs = problem.restrict(load)
    fresh = make_solver(problem, solver="pardiso")
    reusing = make_solver(problem, solver="pardiso", reuse_iterations=30)
    reusing.solve(20.0, rhs)
    reusing._factor_seconds = 1e3 * reusing._solve_seconds  # as on a large mesh: a factorisation costs ~100 solves
    for f in (21.0, 22.0, 25.0):
        expected = fresh.solve(f, rhs)
        np.testing.assert_allclose(reusing.solve(f, rhs), expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
    assert reusing.factorizations == 1 and 0 < max(reusing.iterations.values()) <= 30
    with pytest.raises(ValueError, match="reuse_iterations"):
        make_solver(problem, solver="pardiso", reuse_iterations=-1)
