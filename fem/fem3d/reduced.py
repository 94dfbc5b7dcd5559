"""A frequency sweep from a few factorisations: multi-point second-order Krylov reduction.

Within one mesh the operator is a quadratic polynomial in the angular frequency,
``A(omega) = A0 + omega A1 + omega**2 A2`` (`fem.fem3d.harmonic.HarmonicProblem.polynomial`), and the
solutions ``u(omega) = A(omega)^-1 f`` of a band form a smooth curve that a few dozen vectors span
to high accuracy. Around an expansion point ``omega_0`` the Taylor coefficients of ``u`` obey

    P0 t_0 = f,   P0 t_k = -P1 t_(k-1) - P2 t_(k-2),
    P0 = A(omega_0),  P1 = A1 + 2 omega_0 A2,  P2 = A2,

so all of them cost one factorisation of ``A(omega_0)`` and one solve each. Their span is the
second-order Krylov subspace; it is built stably as the top halves of the Arnoldi vectors of the
linearised recursion ``[t_k; t_(k-1)] -> [t_(k+1); t_k]`` (SOAR, Bai & Su, *SIAM J. Matrix Anal.
Appl.* 26 (2005) 640-659), since the raw Taylor vectors soon become parallel. Projected onto that
span (Galerkin, ``V^H A(omega) V y = V^H f``) the small system reproduces ``u`` near ``omega_0`` far
better than the Taylor series itself: it matches its moments and, being a rational function of
``omega``, it places poles where the true response has them.

**Greedy expansion points.** One point does not cover a wide band, so the points are chosen
where the current approximation is worst (the greedy of reduced-basis methods: Hesthaven, Rozza
& Stamm, *Certified Reduced Basis Methods for Parametrized PDEs*, Springer 2016, ch. 3): start at
the middle frequency, evaluate the true relative residual ``|A(omega) V y - f| / |f|`` at every
frequency of the sweep, add a point at the worst one, until every residual is below the
tolerance. The residuals are exact (no estimate): three sparse products with ``V y`` per
frequency, no solve. An expansion point's own solution is in the span, so the loop ends after at
most one point per frequency.

**Tolerance.** The residual is not the error: ``e = A^-1 r``, and near a lightly damped resonance
``A^-1`` amplifies. The default 1e-6 was calibrated on the Turin 60 Hz band (P1 and P2, Rayleigh
and hysteretic): the FRFs then differ from a direct solve by at most 7e-10 of the largest
receptance (`docs/fem.md`), far below the discretisation error.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from .._threads import limited_threads
from .._validation import check_positive

__all__ = ["ReducedSweep", "SweepResult", "SWEEPS", "CHUNK_FREQUENCIES", "DEFAULT_TOLERANCE",
           "DEFAULT_VECTORS_PER_POINT", "DEFAULT_MAX_VECTORS", "memory_bytes_per_dof"]

logger = logging.getLogger(__name__)

#: How a chunk of frequencies is solved (``[fem] sweep``): this module's sweep, or one solve each.
SWEEPS = ("reduced", "per_frequency")
#: Frequencies per chunk of the reduced sweep (`fem.fem3d.parallel`): its factorisations serve them all,
#: so chunks are long. Measured: Turin 1-60 Hz, P1, 2 factorisations and 17.5 s as one chunk, 5 and
#: 29 s as two of 30; Turin 61-150 Hz (P2 at the bound, 5 m PML, 210k dofs, Rayleigh damping),
#: 3 factorisations and 245 s as one chunk of 90, 5 and 343 s as two of 45 (docs/fem.md).
CHUNK_FREQUENCIES = 90
#: Relative residual accepted at every frequency (see the module docstring).
DEFAULT_TOLERANCE = 1e-6
#: Krylov vectors per expansion point: one factorisation buys this many solves. Measured on the
#: Turin 60 Hz band (P1, 1-60 Hz): 12 / 20 / 30 / 40 / 60 vectors took 6 / 4 / 3 / 2 / 2 points
#: and 34 / 21 / 22 / 17.5 / 25 s (docs/fem.md).
DEFAULT_VECTORS_PER_POINT = 40
#: Basis size beyond which a point adds only its own solution (`ReducedSweep`).
DEFAULT_MAX_VECTORS = 160


@dataclass
class SweepResult:
    """The reduced solution of a sweep.

    Attributes
    ----------
    frequency_hz : (nf,) ndarray
    blocks : list of (n, k) complex ndarray
        The orthonormal basis on the free dofs, as the blocks added at each expansion point.
    coefficients : (m, nf) complex ndarray
        The solution at ``frequency_hz[k]`` is ``basis @ coefficients[:, k]``.
    residual : (nf,) ndarray
        Relative residual ``|A V y - f| / |f|`` at each frequency.
    expansion_hz : list of float
        The expansion points, in the order they were chosen (one factorisation each).
    timings_s : dict
        ``factor_solve``, ``orthogonalise``, ``residual`` (seconds).
    restored_points : int
        Leading expansion points taken from a checkpoint, not factored in this call.
    """

    frequency_hz: np.ndarray
    blocks: list
    coefficients: np.ndarray
    residual: np.ndarray
    expansion_hz: list
    timings_s: dict = field(default_factory=dict)
    restored_points: int = 0

    @property
    def basis(self) -> np.ndarray:
        """The basis ``(n, m)`` as one array (a copy)."""
        return np.hstack(self.blocks)

    @property
    def size(self) -> int:
        """Number of basis vectors ``m``."""
        return self.coefficients.shape[0]

    def observe(self, rows) -> np.ndarray:
        """``rows @ u`` at every frequency, ``(nf, nrows)``, for rows acting on the free dofs."""
        out, start = 0.0, 0
        for block in self.blocks:
            out = out + (rows @ block) @ self.coefficients[start:start + block.shape[1]]
            start += block.shape[1]
        return np.asarray(out).T


def memory_bytes_per_dof(vectors_per_point: int = DEFAULT_VECTORS_PER_POINT,
                         max_vectors: int = DEFAULT_MAX_VECTORS, frequencies: int = CHUNK_FREQUENCIES) -> float:
    """Peak memory of a reduced sweep per free dof, bytes, an upper bound (`fem.memory`).

    All complex128: the basis (at most ``max_vectors`` plus one vector per frequency), the
    Arnoldi vectors of one point (``2 n`` long), the copies a new block goes through while it
    joins the basis (four of its size), and the residual temporaries of one frequency group.
    """
    return 16.0 * (max_vectors + frequencies + 2 * vectors_per_point + 4 * vectors_per_point
                   + 4 * _Basis.RESIDUAL_GROUP)


class ReducedSweep:
    """Solve ``A(omega) u = f`` at many frequencies of one problem from a few factorisations.

    Parameters
    ----------
    problem : fem.fem3d.harmonic.HarmonicProblem
    solver : object with ``solve(frequency_hz, rhs)``
        Repeated solves at one frequency must reuse its factorisation (`fem.fem3d.solvers.PardisoSolver`
        with ``reuse_iterations=0``, `fem.fem3d.solvers.SuperLUSolver`); an iterative solver works too,
        at the cost of one iterative solve per Krylov vector.
    tolerance : float, default: `DEFAULT_TOLERANCE`
        Largest relative residual accepted at any frequency.
    vectors_per_point : int, default: `DEFAULT_VECTORS_PER_POINT`
        Krylov vectors added at each expansion point.
    max_vectors : int, default: `DEFAULT_MAX_VECTORS`
        Basis size beyond which an expansion point adds only its own solution (so the basis,
        and the memory, stay bounded by ``max_vectors`` plus one vector per frequency).
    """

    def __init__(self, problem, solver, *, tolerance: float = DEFAULT_TOLERANCE,
                 vectors_per_point: int = DEFAULT_VECTORS_PER_POINT, max_vectors: int = DEFAULT_MAX_VECTORS):
        check_positive("tolerance", tolerance)
        for name, value in (("vectors_per_point", vectors_per_point), ("max_vectors", max_vectors)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.problem, self.solver = problem, solver
        self.tolerance, self.vectors_per_point = float(tolerance), int(vectors_per_point)
        self.max_vectors = int(max_vectors)
        self._matrices = problem.polynomial()  # A0, A1, A2 (omega in rad/s)

    def sweep(self, frequencies_hz, rhs: np.ndarray, *, checkpoint=None) -> SweepResult:
        """The reduced solution at every frequency, each residual below the tolerance.

        Parameters
        ----------
        frequencies_hz : (nf,) array_like
            Frequencies, > 0 Hz.
        rhs : (n,) ndarray
            Load on the free dofs (one load case).
        checkpoint : optional
            Keeps the basis after each expansion point (`fem.fem3d.parallel.BasisCheckpoint`): its
            ``restore(rhs)`` gives back ``(blocks, reduced, expansion_hz)`` saved by an interrupted
            call (or ``None``), its ``store(blocks, reduced, expansion_hz)`` is called after each
            point. The greedy loop continues from the restored state exactly as it would have
            gone on, so a resumed sweep gives the uninterrupted numbers; a kill loses at most the
            point in progress (one factorisation and its Krylov solves).
        """
        f = np.asarray(frequencies_hz, dtype=float).ravel()
        if f.size == 0 or np.any(~np.isfinite(f)) or np.any(f <= 0):
            raise ValueError(f"frequencies_hz must be a non-empty array of frequencies > 0 Hz, got {f!r}")
        rhs = np.asarray(rhs, dtype=complex)
        if rhs.ndim != 1 or rhs.size != self.problem.size:
            raise ValueError(f"rhs must be one load vector on the {self.problem.size} free dofs, got shape {rhs.shape}")
        with limited_threads(1, mkl=False):  # see fem._threads: OpenBLAS threads would slow PARDISO
            return self._sweep(f, rhs, checkpoint)

    def _sweep(self, f: np.ndarray, rhs: np.ndarray, checkpoint) -> SweepResult:
        omega = 2 * np.pi * f
        scale = 0.5 * np.ptp(omega) if f.size > 1 else 0.1 * omega[0]
        basis = _Basis(rhs.size, self._matrices)
        timings = {"factor_solve": 0.0, "orthogonalise": 0.0, "residual": 0.0}
        expansion: list[float] = []
        todo = f.size // 2  # the middle: measured best of middle, 2/3 and top on the Turin 60 Hz band
        restored = None if checkpoint is None else checkpoint.restore(rhs)
        if restored is not None:  # the points an interrupted call had finished: go on from the last
            blocks, reduced, expansion = restored
            basis.restore(blocks, reduced)
            expansion, todo = [float(x) for x in expansion], None
        while True:
            if todo is not None:
                expansion.append(float(f[todo]))
                vectors = min(self.vectors_per_point, max(1, self.max_vectors - basis.size))
                self._expand(basis, f[todo], rhs, max(scale, 1e-3 * omega[todo]), vectors, timings)
                if checkpoint is not None:
                    checkpoint.store(basis.blocks, basis.reduced, expansion)
            t0 = time.perf_counter()
            y, residual = basis.solve(omega, rhs)
            timings["residual"] += time.perf_counter() - t0
            worst = int(np.argmax(residual))
            logger.info("reduced sweep %g-%g Hz: point %d at %g Hz, %d vectors, %d of %d frequencies converged, "
                        "worst residual %.1e at %g Hz", f.min(), f.max(), len(expansion), expansion[-1], basis.size,
                        int(np.sum(residual <= self.tolerance)), f.size, residual[worst], f[worst])
            if residual[worst] <= self.tolerance:
                break
            if float(f[worst]) in expansion:  # its own solution is in the span: only round-off is left
                logger.warning("reduced sweep: residual %.2e at the expansion point %g Hz (tolerance %.1e); "
                               "round-off limits it", residual[worst], f[worst], self.tolerance)
                break
            todo = worst
        logger.info("reduced sweep %g-%g Hz: %d factorisations, %d vectors, largest residual %.1e",
                    f.min(), f.max(), len(expansion), basis.size, residual.max())
        return SweepResult(f, basis.blocks, y, residual, expansion, timings,
                           restored_points=0 if restored is None else len(restored[0]))

    def _expand(self, basis: "_Basis", frequency_hz: float, rhs: np.ndarray, scale: float, k: int,
                timings: dict) -> None:
        """Add ``k`` second-order Krylov vectors at ``frequency_hz`` (SOAR-like, see the module docstring).

        The Taylor coefficients are scaled by ``scale**k`` (``scale`` ~ the half-width of the
        sweep in rad/s) so that both halves of the linearised vectors have comparable norms.
        """
        a0, a1, a2 = self._matrices
        w0 = 2 * np.pi * frequency_hz
        p1, p2 = a1 + (2 * w0) * a2, a2
        n = rhs.size
        t0 = time.perf_counter()
        top = self.solver.solve(float(frequency_hz), rhs)
        timings["factor_solve"] += time.perf_counter() - t0
        q = np.zeros((k, 2 * n), dtype=complex)  # rows: orthonormal linearised vectors [top; bottom]
        q[0, :n] = top / np.linalg.norm(top)
        size = 1
        for j in range(1, k):
            # x -> [P0^-1 (-s P1 a - s^2 P2 b); a] on the last Arnoldi vector [a; b]
            a, b = q[j - 1, :n], q[j - 1, n:]
            t0 = time.perf_counter()
            new = np.concatenate([self.solver.solve(float(frequency_hz), -(scale * (p1 @ a) + scale**2 * (p2 @ b))), a])
            timings["factor_solve"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            before = np.linalg.norm(new)
            # classical Gram-Schmidt, repeated when it cancelled
            new -= _adjoint_product(q[:j].T, new) @ q[:j]
            norm = np.linalg.norm(new)
            if norm < 0.7 * before:  # (Daniel, Gragg, Kaufman & Stewart 1976)
                new -= _adjoint_product(q[:j].T, new) @ q[:j]
                norm = np.linalg.norm(new)
            timings["orthogonalise"] += time.perf_counter() - t0
            if not np.isfinite(norm) or norm == 0.0:
                break
            q[j] = new / norm
            size = j + 1
        t0 = time.perf_counter()
        basis.extend(q[:size, :n])
        timings["orthogonalise"] += time.perf_counter() - t0


def _adjoint_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^H b`` without copying ``a``: ``(b^H a)^H``."""
    return (b.conj().T @ a).conj().T


class _Basis:
    """An orthonormal basis ``V``, kept as the blocks added at each expansion point (no copies as
    it grows), with the projections ``V^H A_j V``.

    The images ``A_j V`` are not stored (they would triple the memory): the residuals are formed
    by sparse products with ``V y``, a few frequencies at a time.
    """

    #: Frequencies whose residuals are formed together (bounds the temporaries to 3 x n x this).
    RESIDUAL_GROUP = 16

    def __init__(self, n: int, matrices):
        self.n, self._matrices = n, matrices
        self.blocks: list[np.ndarray] = []
        self._reduced = [np.zeros((0, 0), dtype=complex) for _ in matrices]

    @property
    def size(self) -> int:
        return sum(block.shape[1] for block in self.blocks)

    @property
    def reduced(self) -> list[np.ndarray]:
        """The projections ``V^H A_j V`` (j = 0, 1, 2)."""
        return self._reduced

    def restore(self, blocks: list, reduced: list) -> None:
        """Take a basis saved before (its blocks and projections, as `reduced` gave them)."""
        m = sum(block.shape[1] for block in blocks)
        if any(block.ndim != 2 or block.shape[0] != self.n for block in blocks) or len(reduced) != len(self._matrices) \
                or any(r.shape != (m, m) for r in reduced):
            raise ValueError(f"a saved reduced basis must be blocks of {self.n} rows and {len(self._matrices)} "
                             f"projections of {m} x {m}, got blocks {[b.shape for b in blocks]} and projections "
                             f"{[r.shape for r in reduced]}")
        self.blocks, self._reduced = list(blocks), list(reduced)

    def project(self, x: np.ndarray) -> np.ndarray:
        """``V^H x``."""
        if not self.blocks:
            return np.zeros((0,) + x.shape[1:], dtype=complex)
        return np.concatenate([_adjoint_product(block, x) for block in self.blocks])

    def combine(self, y: np.ndarray) -> np.ndarray:
        """``V y``."""
        out = np.zeros((self.n,) + y.shape[1:], dtype=complex)
        start = 0
        for block in self.blocks:
            out += block @ y[start:start + block.shape[1]]
            start += block.shape[1]
        return out

    def extend(self, rows: np.ndarray) -> None:
        """Orthonormalise the rows against the basis and among themselves; append what is new."""
        new = rows.T.copy()  # (n, k)
        for _ in range(2):
            new -= self.combine(self.project(new))
        # rank-revealing orthonormalisation of the new block: drop directions already spanned
        u, s, _ = np.linalg.svd(new, full_matrices=False)
        keep = s > 1e-10 * max(s.max(initial=0.0), 1.0)
        new = u[:, keep]
        new -= self.combine(self.project(new))
        new, _ = np.linalg.qr(new)
        reduced = []
        for a, old in zip(self._matrices, self._reduced):
            image = a @ new
            # N^H A V = ((A^T conj N)^T V): one more sparse product instead of storing A V
            left = (a.T @ new.conj()).T
            bottom = np.hstack([left @ block for block in self.blocks] + [_adjoint_product(new, image)])
            reduced.append(np.block([[old, self.project(image)], [bottom]]))
        self._reduced = reduced
        self.blocks.append(new)

    def solve(self, omega: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Galerkin coefficients ``y`` (m, nf) and relative residuals (nf,) at each ``omega``."""
        r0, r1, r2 = self._reduced
        systems = r0[None] + omega[:, None, None] * r1[None] + (omega**2)[:, None, None] * r2[None]
        projected = self.project(rhs)
        y = np.linalg.solve(systems, np.broadcast_to(projected, (omega.size, projected.size))[..., None])[..., 0].T
        a0, a1, a2 = self._matrices
        residual = np.empty(omega.size)
        for start in range(0, omega.size, self.RESIDUAL_GROUP):
            part = slice(start, start + self.RESIDUAL_GROUP)
            u, w = self.combine(y[:, part]), omega[part]
            r = a0 @ u + (a1 @ u) * w + (a2 @ u) * w**2 - rhs[:, None]
            residual[part] = np.linalg.norm(r, axis=0)
        return y, residual / np.linalg.norm(rhs)
