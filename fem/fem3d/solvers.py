"""Linear solvers for the harmonic system, one frequency after another on a fixed pattern.

``solver="auto" | "pardiso" | "amg" | "superlu"``:

* ``"pardiso"``: MKL PARDISO ``L D L^T`` of the complex symmetric matrix (`fem.pardiso`). The
  METIS ordering and symbolic factorisation are computed once per mesh and reused at every
  frequency; each frequency is one numerical factorisation and a solve for all right-hand sides.
  Measured fastest by far on 3D elasticity here (docs/fem.md, Solvers).
* ``"amg"``: GMRES preconditioned by pyamg smoothed aggregation (complex symmetric, rigid-body
  near-nullspace) built on the *shifted* operator ``K + i omega C - (1 - 0.5 i) omega**2 M``. The
  complex shift of the mass term keeps the preconditioner definite-like (AMG of the indefinite
  operator itself fails above the first resonance). The hierarchy built at one frequency is
  reused while GMRES converges in fewer than ``amg_rebuild_iterations`` iterations; it is rebuilt
  when that is exceeded. For problems too big to factor, at low frequencies: it does not rescue
  high frequencies (docs/fem.md, Solvers: no convergence at 100 Hz on 79k unknowns).
* ``"superlu"``: scipy's SuperLU with the fill-reducing minimum-degree ordering of ``A^T + A``
  and symmetric mode (the default COLAMD ordering fills catastrophically in 3D). Last resort.
* ``"auto"``: PARDISO when MKL loads and its own peak-memory estimate (known after the symbolic
  analysis) fits in ``memory_limit_bytes``; otherwise AMG; SuperLU only when neither MKL is
  available nor the system is large (below ``SUPERLU_MAX_DOFS``).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import scipy.sparse.linalg as spla

from .._validation import check_choice
from ..pardiso import PardisoComplexSymmetric, pardiso_available
from .harmonic import HarmonicProblem

__all__ = ["AmgSolver", "PardisoSolver", "SolverError", "SuperLUSolver", "make_solver", "SOLVERS"]

logger = logging.getLogger(__name__)

SOLVERS = ("auto", "pardiso", "amg", "superlu")
AMG_SHIFT = 1.0 - 0.5j
SUPERLU_MAX_DOFS = 60_000


class SolverError(RuntimeError):
    """A linear solve failed (iterative solver not converged, factorisation failure)."""


class PardisoSolver:
    """PARDISO with the symbolic analysis shared by all frequencies of one problem.

    Parameters
    ----------
    problem : HarmonicProblem
    precision : {"double", "single"}, default: "double"
    reuse_iterations : int, default: 0
        If > 0, a factorisation is reused at the next frequencies as the preconditioner of GMRES
        (``A(omega_0)^-1 A(omega) = I + A(omega_0)^-1 (A(omega) - A(omega_0))`` stays close to the
        identity for nearby frequencies). It pays only where a solve with the factor is much
        cheaper than a factorisation (about 1 % of it on 400k dofs, a third on 20k): the GMRES
        budget is ``min(reuse_iterations, t_factor / t_solve - 1)`` iterations from the measured
        times, and beyond it (or without convergence) the matrix is factored anew at that
        frequency. 0: factor at every frequency.
    rtol : float, default: 1e-6
        GMRES relative residual ``|A x - b| / |b|`` when reusing a factorisation: the FRFs then
        differ from direct solves by about 5e-8 of the largest receptance (Turin 60 Hz band),
        far below the discretisation error, and the 1-60 Hz sweep takes 113 s instead of 129 s.
    """

    name = "pardiso"

    def __init__(self, problem: HarmonicProblem, *, precision: str = "double", reuse_iterations: int = 0,
                 rtol: float = 1e-6):
        if not isinstance(reuse_iterations, (int, np.integer)) or reuse_iterations < 0:
            raise ValueError(f"reuse_iterations must be an integer >= 0, got {reuse_iterations!r}")
        self.problem = problem
        self.reuse_iterations, self.rtol = int(reuse_iterations), rtol
        self._pardiso = PardisoComplexSymmetric(problem.upper_pattern(), precision=precision)
        self._factored_at: float | None = None
        self.factorizations = 0
        self.iterations: dict[float, int] = {}
        self._factor_seconds = self._solve_seconds = None
        self._history: list[tuple[float, np.ndarray]] = []  # last solutions for the same rhs
        self._history_rhs: np.ndarray | None = None

    @property
    def peak_memory_estimate_bytes(self) -> int:
        """PARDISO's peak-memory estimate for one factorisation."""
        return self._pardiso.peak_memory_estimate_bytes

    def solve(self, frequency_hz: float, rhs: np.ndarray) -> np.ndarray:
        """Solve ``A(omega) u = rhs`` on the free dofs (``rhs`` of shape (n,) or (n, k))."""
        budget = self._budget()
        if budget > 0 and self._factored_at is not None and self._factored_at != frequency_hz:
            solution = self._solve_reusing(frequency_hz, np.asarray(rhs, dtype=complex), budget)
            if solution is not None:
                self._remember(frequency_hz, rhs, solution)
                return solution
        if self._factored_at != frequency_hz:
            t0 = time.perf_counter()
            self._pardiso.factor(self.problem.upper_values(frequency_hz))
            self._factor_seconds = time.perf_counter() - t0
            self._factored_at = float(frequency_hz)
            self.factorizations += 1
        self.iterations[float(frequency_hz)] = 0
        t0 = time.perf_counter()
        solution = self._pardiso.solve(rhs)
        columns = 1 if np.ndim(rhs) == 1 else np.shape(rhs)[1]
        self._solve_seconds = (time.perf_counter() - t0) / columns
        if self.reuse_iterations:  # the history only serves the GMRES starts of factorisation reuse
            self._remember(frequency_hz, rhs, solution)
        return solution

    def _same_rhs(self, rhs: np.ndarray) -> bool:
        """Whether ``rhs`` is the right-hand side of the remembered solutions."""
        return self._history_rhs is not None and self._history_rhs.shape == rhs.shape and \
            np.array_equal(self._history_rhs, rhs)

    def _remember(self, frequency_hz: float, rhs, solution: np.ndarray) -> None:
        """Keep the last two solutions of a sweep over the same right-hand side."""
        rhs = np.asarray(rhs)
        if not self._same_rhs(rhs):
            self._history, self._history_rhs = [], rhs.copy()
        self._history = (self._history + [(float(frequency_hz), solution)])[-2:]

    def _initial_guess(self, frequency_hz: float, rhs: np.ndarray) -> np.ndarray | None:
        """The solution extrapolated linearly in frequency from the last two of the same
        right-hand side (the last one alone after one), or None.

        Along a sweep at a fine step the response is smooth in frequency, so the extrapolation
        starts GMRES closer to the solution than zero: measured on the Turin 60 Hz P1 band, 1-60 Hz
        at 1 Hz, it cut the preconditioner applications from 848 to 760 and the sweep from 145 s
        to 129 s.
        """
        if not self._history or not self._same_rhs(rhs):
            return None
        if len(self._history) == 1:
            return self._history[-1][1]
        (f0, u0), (f1, u1) = self._history
        return u1 + (u1 - u0) * ((frequency_hz - f1) / (f1 - f0))

    def _budget(self) -> int:
        """GMRES iterations a reused factor may take before a new factorisation is cheaper."""
        if not self.reuse_iterations or not self._factor_seconds or not self._solve_seconds:
            return 0
        return int(min(self.reuse_iterations, self._factor_seconds / self._solve_seconds - 1))

    def _solve_reusing(self, frequency_hz: float, rhs: np.ndarray, budget: int) -> np.ndarray | None:
        matrix = self.problem.matrix(frequency_hz)
        preconditioner = spla.LinearOperator(matrix.shape, matvec=self._pardiso.solve, dtype=complex)
        columns = rhs.reshape(rhs.shape[0], -1)
        guess = self._initial_guess(frequency_hz, rhs)
        guess = None if guess is None else guess.reshape(columns.shape)
        out = np.empty_like(columns)
        most = 0
        for k in range(columns.shape[1]):
            count = [0]

            def callback(_):
                count[0] += 1

            # A second and third cycle only matter when the first stops early on its preconditioned
            # residual estimate while the true residual is still above rtol.
            x, info = spla.gmres(matrix, columns[:, k], M=preconditioner, rtol=self.rtol,
                                 x0=None if guess is None else guess[:, k],
                                 restart=budget, maxiter=3, callback=callback, callback_type="pr_norm")
            if info != 0 or count[0] > budget:
                logger.debug("factor of %g Hz no longer preconditions %g Hz well: refactoring",
                             self._factored_at, frequency_hz)
                return None
            out[:, k] = x
            most = max(most, count[0])
        self.iterations[float(frequency_hz)] = most
        return out.reshape(rhs.shape)

    def restart(self) -> None:
        """Forget the current factorisation: the next solve factors anew (`fem.fem3d.parallel`: each chunk
        of frequencies starts fresh, whatever ran before it in this process)."""
        self._factored_at = None
        self._history, self._history_rhs = [], None

    def close(self) -> None:
        """Release the factorisation memory."""
        self._pardiso.release()
        self._factored_at = None


class SuperLUSolver:
    """SuperLU per frequency, minimum-degree ordering on ``A^T + A``, symmetric mode."""

    name = "superlu"

    def __init__(self, problem: HarmonicProblem):
        self.problem = problem
        self.factorizations = 0
        self._lu, self._factored_at = None, None

    def solve(self, frequency_hz: float, rhs: np.ndarray) -> np.ndarray:
        """Solve ``A(omega) u = rhs`` on the free dofs; the factorisation of the last frequency is kept."""
        if self._factored_at != frequency_hz:
            matrix = self.problem.matrix(frequency_hz).tocsc()
            self._lu = None
            try:
                self._lu = spla.splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1,
                                     options={"SymmetricMode": True})
            except RuntimeError as exc:
                raise SolverError(f"SuperLU failed at {frequency_hz} Hz: {exc}") from exc
            self._factored_at = float(frequency_hz)
            self.factorizations += 1
        return self._lu.solve(np.asarray(rhs, dtype=complex))

    def restart(self) -> None:
        """Drop the factorisation (see `PardisoSolver.restart`)."""
        self._lu, self._factored_at = None, None

    def close(self) -> None:
        """Release the factorisation."""
        self.restart()


class AmgSolver:
    """GMRES preconditioned by smoothed-aggregation AMG of the shifted operator."""

    name = "amg"

    def __init__(self, problem: HarmonicProblem, *, rtol: float = 1e-8, maxiter: int = 1000,
                 rebuild_iterations: int = 60, restart: int = 100):
        import pyamg  # noqa: F401  (imported here: only this solver needs it)

        self.problem = problem
        self.rtol, self.maxiter, self.restart = rtol, maxiter, restart
        self.rebuild_iterations = rebuild_iterations
        self._near_nullspace = problem.near_nullspace()
        self._hierarchy = None
        self.iterations: dict[float, int] = {}

    def _build(self, frequency_hz: float):
        import pyamg

        shifted = self.problem.matrix(frequency_hz, mass_shift=AMG_SHIFT)
        B = self._near_nullspace if self._near_nullspace is not None else None
        self._hierarchy = pyamg.smoothed_aggregation_solver(
            shifted, B=B, symmetry="symmetric", strength=("symmetric", {"theta": 0.0}),
            smooth=("jacobi", {"omega": 4.0 / 3.0}), max_coarse=2000,
        )
        logger.debug("AMG hierarchy at %g Hz: %d levels", frequency_hz, len(self._hierarchy.levels))

    def _gmres(self, matrix, b, preconditioner):
        count = [0]

        def callback(_):
            count[0] += 1

        x, info = spla.gmres(matrix, b, M=preconditioner, rtol=self.rtol, restart=self.restart,
                             maxiter=self.maxiter // self.restart + 1, callback=callback,
                             callback_type="pr_norm")
        return x, info, count[0]

    def solve(self, frequency_hz: float, rhs: np.ndarray) -> np.ndarray:
        """Solve ``A(omega) u = rhs`` on the free dofs, one right-hand side after another."""
        matrix = self.problem.matrix(frequency_hz)
        rhs = np.asarray(rhs, dtype=complex)
        columns = rhs.reshape(rhs.shape[0], -1)
        out = np.zeros_like(columns)
        if self._hierarchy is None:
            self._build(frequency_hz)
        for k in range(columns.shape[1]):
            x, info, iterations = self._gmres(matrix, columns[:, k], self._hierarchy.aspreconditioner(cycle="V"))
            if info != 0 or iterations > self.rebuild_iterations:
                self._build(frequency_hz)
                x, info, iterations = self._gmres(matrix, columns[:, k], self._hierarchy.aspreconditioner(cycle="V"))
            if info != 0:
                raise SolverError(f"AMG-GMRES did not converge at {frequency_hz} Hz in {self.maxiter} "
                                  f"iterations (rtol {self.rtol}); use solver='pardiso' or 'superlu'")
            self.iterations[float(frequency_hz)] = iterations
            out[:, k] = x
        return out.reshape(rhs.shape)

    def restart(self) -> None:
        """Drop the hierarchy: the next solve builds it at its own frequency (see `PardisoSolver.restart`)."""
        self._hierarchy = None

    def close(self) -> None:
        """Drop the hierarchy."""
        self._hierarchy = None


def available_memory_bytes() -> int:
    """Memory available to new allocations (``MemAvailable`` on Linux, else 8 GiB)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 * 2**30


def make_solver(problem: HarmonicProblem, *, solver: str = "auto", memory_limit_bytes: int | None = None,
                precision: str = "double", reuse_iterations: int = 0):
    """Build the frequency solver for one problem.

    Parameters
    ----------
    problem : HarmonicProblem
    solver : {"auto", "pardiso", "amg", "superlu"}, default: "auto"
    memory_limit_bytes : int, optional
        Memory ``"auto"`` may let PARDISO use; default 80 % of the available memory.
    precision : {"double", "single"}, default: "double"
        PARDISO factorisation precision.
    reuse_iterations : int, default: 0
        PARDISO: reuse a factorisation across frequencies while GMRES converges in at most this
        many iterations (`PardisoSolver`); 0 factors at every frequency.

    Returns
    -------
    PardisoSolver | AmgSolver | SuperLUSolver
        An object with ``solve(frequency_hz, rhs)``, ``close()`` and ``name``.
    """
    check_choice("solver", solver, SOLVERS)
    if solver == "pardiso":
        if not pardiso_available():
            raise ValueError("solver='pardiso' needs MKL (the `mkl` wheel); use 'auto', 'amg' or 'superlu'")
        return PardisoSolver(problem, precision=precision, reuse_iterations=reuse_iterations)
    if solver == "amg":
        return AmgSolver(problem)
    if solver == "superlu":
        return SuperLUSolver(problem)
    limit = int(0.8 * available_memory_bytes()) if memory_limit_bytes is None else int(memory_limit_bytes)
    if pardiso_available():
        candidate = PardisoSolver(problem, precision=precision, reuse_iterations=reuse_iterations)
        if candidate.peak_memory_estimate_bytes <= limit:
            logger.info("solver auto -> pardiso (estimated peak %.2f GB)", candidate.peak_memory_estimate_bytes / 1e9)
            return candidate
        logger.warning("PARDISO would need %.1f GB (limit %.1f GB): using AMG-GMRES",
                       candidate.peak_memory_estimate_bytes / 1e9, limit / 1e9)
        candidate.close()
        return AmgSolver(problem)
    if problem.size <= SUPERLU_MAX_DOFS:
        logger.info("solver auto -> superlu (MKL not available, %d dofs)", problem.size)
        return SuperLUSolver(problem)
    logger.info("solver auto -> amg (MKL not available, %d dofs)", problem.size)
    return AmgSolver(problem)

