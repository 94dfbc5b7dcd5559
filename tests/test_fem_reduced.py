"""The reduced frequency sweep (`fem.fem3d.reduced`) against direct solves and the confined column's closed form."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from fem.fem3d.reduced import ReducedSweep
from fem.settings import FemSettings
from fem.fem3d.solvers import make_solver
from test_fem_core import column, column_exact


@pytest.fixture(scope="module")
def column_problem():
    """P1 column, 10 m long, 2 % hysteretic: P-wave resonances at 18.7, 56 and 93 Hz."""
    return column(1, 40)


def direct(problem, frequency_hz, rhs):
    return spla.spsolve(problem.matrix(frequency_hz).tocsc(), rhs)


def test_polynomial_form_equals_the_operator(column_problem):
    problem, *_ = column_problem
    a0, a1, a2 = problem.polynomial()
    for f in (3.0, 47.0):
        omega = 2 * np.pi * f
        difference = (a0 + omega * a1 + omega**2 * a2 - problem.matrix(f)).tocsr()
        assert abs(difference).max() <= 1e-12 * abs(problem.matrix(f)).max()


@pytest.mark.parametrize("damping", ["hysteretic", "rayleigh"])
def test_sweep_through_three_resonances_matches_direct_solves_from_few_factorisations(column_problem, damping):
    problem, load, top, area = column_problem
    if damping == "rayleigh":
        from fem.damping import DampingModel
        from fem.fem3d.harmonic import HarmonicProblem

        problem = HarmonicProblem(problem.operators, DampingModel(kind="rayleigh"), problem.constrained,
                                  problem.locations, problem.components)
    rhs = problem.restrict(load).astype(complex)
    frequencies = np.arange(1.0, 101.0)
    solver = make_solver(problem, solver="superlu")
    result = ReducedSweep(problem, solver, tolerance=1e-8, vectors_per_point=8).sweep(frequencies, rhs)
    assert np.all(result.residual <= 1e-8)
    assert len(result.expansion_hz) == solver.factorizations <= 4  # against 100 for a direct sweep (2 measured)
    reduced = result.basis @ result.coefficients
    errors = []
    for k in range(0, frequencies.size, 9):
        exact = direct(problem, frequencies[k], rhs)
        errors.append(np.linalg.norm(reduced[:, k] - exact) / np.linalg.norm(exact))
        true_residual = np.linalg.norm(problem.matrix(frequencies[k]) @ reduced[:, k] - rhs) / np.linalg.norm(rhs)
        assert true_residual == pytest.approx(result.residual[k], rel=1e-3, abs=1e-10)  # round-off floor
    assert max(errors) < 1e-6
    if damping == "hysteretic":  # and the observed top displacement is the column's, to the P1 error
        u_top = problem.expand(reduced)[top].mean(axis=0)
        exact = column_exact(frequencies)
        assert np.max(np.abs(u_top - exact) / np.abs(exact).max()) < 0.02


def test_basis_holds_the_taylor_coefficients_at_its_expansion_point(column_problem):
    problem, load, *_ = column_problem
    rhs = problem.restrict(load).astype(complex)
    f0 = 30.0
    result = ReducedSweep(problem, make_solver(problem, solver="superlu"), vectors_per_point=6).sweep([f0], rhs)
    assert result.expansion_hz == [f0] and result.basis.shape[1] == 6
    # t_0 = A^-1 f, t_k = -A^-1 (A'(w0) t_(k-1) + A2 t_(k-2)): the derivatives of u(omega) / k!
    a0, a1, a2 = problem.polynomial()
    omega = 2 * np.pi * f0
    lu = spla.splu(problem.matrix(f0).tocsc())
    taylor = [lu.solve(rhs)]
    taylor.append(lu.solve(-((a1 + 2 * omega * a2) @ taylor[0])))
    for _ in range(4):
        taylor.append(lu.solve(-((a1 + 2 * omega * a2) @ taylor[-1] + a2 @ taylor[-2])))
    basis = result.basis
    np.testing.assert_allclose(basis.conj().T @ basis, np.eye(6), atol=1e-12)
    for t in taylor:
        outside = t - basis @ (basis.conj().T @ t)
        assert np.linalg.norm(outside) <= 1e-8 * np.linalg.norm(t)
    np.testing.assert_allclose(result.basis @ result.coefficients[:, 0], taylor[0], rtol=1e-10,
                               atol=1e-10 * np.abs(taylor[0]).max())


def test_observe_applies_rows_to_every_frequency(column_problem):
    problem, load, top, _ = column_problem
    rhs = problem.restrict(load).astype(complex)
    result = ReducedSweep(problem, make_solver(problem, solver="superlu")).sweep([10.0, 20.0], rhs)
    rows = np.zeros((1, problem.size))
    rows[0, :5] = 1.0
    np.testing.assert_allclose(result.observe(rows)[:, 0], (result.basis @ result.coefficients)[:5].sum(axis=0))


@pytest.mark.parametrize("kwargs, match", [
    ({"tolerance": 0.0}, "tolerance"), ({"tolerance": float("nan")}, "tolerance"),
    ({"vectors_per_point": 0}, "vectors_per_point"), ({"vectors_per_point": 2.5}, "vectors_per_point"),
    ({"max_vectors": 0}, "max_vectors"),
])
def test_bad_settings_are_rejected(column_problem, kwargs, match):
    problem, *_ = column_problem
    with pytest.raises((ValueError, TypeError), match=match):
        ReducedSweep(problem, make_solver(problem, solver="superlu"), **kwargs)


def test_bad_frequencies_and_loads_are_rejected(column_problem):
    problem, load, *_ = column_problem
    sweep = ReducedSweep(problem, make_solver(problem, solver="superlu"))
    rhs = problem.restrict(load)
    for bad in ([], [10.0, -1.0], [np.nan]):
        with pytest.raises(ValueError, match="frequencies_hz"):
            sweep.sweep(bad, rhs)
    with pytest.raises(ValueError, match="free dofs"):
        sweep.sweep([10.0], load)  # all dofs, not the free ones
    with pytest.raises(ValueError, match="one load vector"):
        sweep.sweep([10.0], np.stack([rhs, rhs], axis=1))


def test_fem_settings_sweep_keys():
    assert FemSettings().sweep == "reduced" and FemSettings().reduced_tolerance == 1e-6
    with pytest.raises(ValueError, match="fem.sweep"):
        FemSettings(sweep="modal")
    with pytest.raises(ValueError, match="fem.reduced_tolerance"):
        FemSettings(reduced_tolerance=0.5)


def test_superlu_keeps_the_factorisation_of_the_last_frequency(column_problem):
    problem, load, *_ = column_problem
    rhs = problem.restrict(load)
    solver = make_solver(problem, solver="superlu")
    first = solver.solve(12.0, rhs)
    np.testing.assert_array_equal(solver.solve(12.0, rhs), first)
    solver.solve(13.0, rhs)
    assert solver.factorizations == 2
    solver.restart()
    solver.solve(13.0, rhs)
    assert solver.factorizations == 3


def test_a_full_basis_still_converges_one_solution_per_point(column_problem):
    problem, load, *_ = column_problem
    rhs = problem.restrict(load).astype(complex)
    frequencies = np.arange(1.0, 101.0, 3.0)
    result = ReducedSweep(problem, make_solver(problem, solver="superlu"), tolerance=1e-8, vectors_per_point=8,
                          max_vectors=8).sweep(frequencies, rhs)
    assert np.all(result.residual <= 1e-8)
    assert len(result.expansion_hz) > 1 and result.size <= 8 + len(result.expansion_hz) - 1
    assert [block.shape[1] for block in result.blocks][1:] == [1] * (len(result.blocks) - 1)


def test_memory_guard_counts_the_reduced_basis():
    from fem import memory
    from fem.fem3d.reduced import memory_bytes_per_dof

    plain = memory.solve_memory_bytes(100_000, solver="pardiso")[1]
    reduced = memory.solve_memory_bytes(100_000, solver="pardiso", sweep="reduced")[1]
    assert reduced - plain == pytest.approx(100_000 * memory_bytes_per_dof())
    assert 16 * 160 < memory_bytes_per_dof() < 16 * 1000  # at least the basis, at most ~1000 vectors
    with pytest.raises(ValueError, match="sweep"):
        memory.solve_memory_bytes(100_000, sweep="modal")
