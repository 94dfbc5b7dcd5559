"""Reduced-basis solution over axial wavenumber and frequency: a few section solves stand for
thousands.

Within a band (one mesh, one PML) the section solutions ``u(k, w) = A(k, w)^{-1} g`` with
``A = K0 + k K1 + k^2 K2 - w^2 M`` form a smooth two-parameter family; a modest number of them spans
it to high accuracy. The greedy reduced-basis method (Hesthaven, Rozza & Stamm, *Certified
Reduced Basis Methods for Parametrized PDEs*, Springer 2016, ch. 3) builds the span from full
solves chosen where the current approximation is worst:

1. ``V`` (orthonormal columns) spans the solutions computed so far; the Galerkin reduced system
   ``V^H A(k, w) V y = V^H g`` is solved for *every* candidate wavenumber: a batched dense solve of
   size ``m`` (the basis size) for up to a thousand candidates, beyond that (or when the same
   basis is evaluated again at the same frequency, as the wavenumber refinement does) through one
   eigen-decomposition of the reduced quadratic pencil in ``k`` (``O(m^2)`` per candidate; far
   surface receivers need up to ten thousand candidates per frequency). The projections
   ``V^H K_j V`` do not depend on ``(k, w)``, so the basis carries over from one frequency to the
   next at no cost.
2. The residual ``||A V y - g|| / ||g||`` is evaluated exactly for every candidate through the
   Gram matrix of ``B = [K0 V, K1 V, K2 V, M V]``: with ``z = (1, k, k^2, -w^2) (x) y`` it is
   ``z^H (B^H B) z - 2 Re z^H B^H g + g^H g``, a polynomial of degree 4 in ``k`` whose five
   coefficient matrices are summed once per call: ``5 m^2`` per candidate, no sparse work.
3. The largest local maxima of that estimate are checked with the explicit residual
   ``sum_j c_j (A_j V) y - g`` (``O(m n)`` each, from the stored images): the estimate subtracts
   large numbers and has a noise floor that depends on the operator's scale, so it ranks but
   does not decide. Where the explicit residual exceeds the tolerance (a few per round), the full
   system is factored and solved and the solutions join ``V``.

So the candidate grid can be as fine as the transform needs (it costs no factorisation), and the
full solves go where the solution changes: near the branch points and the slow-wave poles, and
where the frequency has moved the solution away from the span.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np

__all__ = ["ReducedBasis", "PENCIL_MIN_CANDIDATES"]

#: Candidates from which the reduced system goes through its pencil's eigen-decomposition: one
#: decomposition of size ``2m`` costs as much as 300-500 dense solves (measured for m = 40-160).
PENCIL_MIN_CANDIDATES = 1000

#: Candidates per batched dense solve (:meth:`ReducedBasis._dense_solutions`).
DENSE_BATCH = 8

logger = logging.getLogger(__name__)


class ReducedBasis:
    """A growing reduced basis of section solutions for one set of operators.

    Parameters
    ----------
    operators : SectionOperators
        The section's operators (:mod:`fem.fem25d.operators`).
    solver : factorisation object
        From :func:`fem.fem25d.solvers.make_solver` on ``operators.pattern``.
    max_size : int, default: 160
        Largest basis; when full, it restarts empty (a ``logging`` message says so).
    """

    def __init__(self, operators, solver, *, max_size: int = 160):
        if isinstance(max_size, bool) or not isinstance(max_size, int) or max_size < 4:
            raise ValueError(f"max_size must be an integer >= 4, got {max_size!r}")
        self.operators = operators
        self.solver = solver
        self.max_size = max_size
        p = operators.pattern
        self._matrices = [p.__class__((data, p.indices, p.indptr), shape=p.shape)
                          for data in (operators.k0, operators.k1, operators.k2, operators.mass)]
        self._g = operators.load.astype(complex)
        self._g_norm2 = float(np.vdot(self._g, self._g).real)
        n = self._g.size
        # basis vectors and their images are rows: contiguous slices as the basis grows
        self._V = np.zeros((max_size, n), dtype=complex)
        self._B = np.zeros((max_size, 4, n), dtype=complex)
        self._gram = np.zeros((max_size, 4, max_size, 4), dtype=complex)
        self._reduced = np.zeros((4, max_size, max_size), dtype=complex)
        self._Bg = np.zeros((max_size, 4), dtype=complex)
        self._Vg = np.zeros(max_size, dtype=complex)
        self._footprint = np.zeros(max_size, dtype=complex)
        self._receivers = np.zeros((operators.receivers.shape[0], max_size), dtype=complex)
        self.size = 0
        self.n_solves = 0
        self._version = 0  # counts changes of the basis (additions, restarts): a cached decomposition is valid for one
        self._pencil = None  # (omega, version, eigenvalues, X_1 diag(c)) or (omega, version, None)
        self._dense_state = None  # (omega, version) of the last call solved densely

    def _reset(self) -> None:
        logger.info("reduced basis full (%d vectors): restarting", self.size)
        self.size = 0
        self._version += 1

    def _add(self, wavenumber: float, omega: float) -> bool:
        """Full solve at ``(k, w)``; its solution joins the basis. False if it adds nothing."""
        self.solver.factor(self.operators.values(wavenumber, omega, upper=self.solver.takes_upper))
        u = self.solver.solve(self._g)
        self.n_solves += 1
        if self.size == self.max_size:
            self._reset()
        m, V, B = self.size, self._V, self._B
        norm0 = np.linalg.norm(u)
        for _ in range(2):  # classical Gram-Schmidt, twice is enough
            u = u - (V[:m] @ u.conj()).conj() @ V[:m]
        norm = np.linalg.norm(u)
        if not np.isfinite(norm) or norm <= 1e-12 * norm0:
            return False
        v = u / norm
        V[m] = v
        b = np.stack([a @ v for a in self._matrices])  # (4, n)
        B[m] = b
        # cross[m', j, i] = <B[m', j], b[i]>, conjugate-linear in the first slot
        cross = (B[: m + 1].reshape(-1, b.shape[1]) @ b.conj().T).conj().reshape(m + 1, 4, 4)
        self._gram[: m + 1, :, m, :] = cross
        self._gram[m, :, : m + 1, :] = cross.conj().transpose(2, 0, 1)
        self._reduced[:, : m + 1, m] = (V[: m + 1] @ b.conj().T).conj().T  # <V[a], b[j]>
        self._reduced[:, m, :m] = (B[:m] @ v.conj()).T  # <v, B[a, j]>
        self._Bg[m] = b.conj() @ self._g
        self._Vg[m] = np.vdot(v, self._g)
        self._footprint[m] = self.operators.footprint_average @ v
        self._receivers[:, m] = self.operators.receivers @ v
        self.size = m + 1
        self._version += 1
        return True

    def _evaluate(self, k: np.ndarray, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Reduced solutions ``y`` (nk, m) and relative residuals (nk,) at the candidates."""
        m = self.size
        y = self._reduced_solutions(k, omega)
        # the residual's square is a polynomial of degree 4 in k: z = (1, k, k^2, -w^2) (x) y, and
        # z^H G z = sum_p k^p y^H H_p y with H_p the sum of the Gram blocks of total degree p
        # (5 products of size m per candidate instead of 16)
        degree, scale = (0, 1, 2, 0), (1.0, 1.0, 1.0, -omega**2)
        gram = self._gram[:m, :, :m, :]
        quadratic = np.zeros(k.size)
        for p in range(5):
            h = sum(scale[i] * scale[j] * gram[:, i, :, j]
                    for i in range(4) for j in range(4) if degree[i] + degree[j] == p)
            quadratic += k**p * np.einsum("ka,ka->k", y.conj(), y @ h.T).real
        c = np.stack([np.ones_like(k), k, k * k, np.full_like(k, -omega**2)], axis=1)  # (nk, 4)
        linear = np.einsum("kj,kj->k", c, y.conj() @ self._Bg[:m]).real
        residual2 = quadratic - 2 * linear + self._g_norm2
        return y, np.sqrt(np.clip(residual2, 0.0, None) / self._g_norm2)

    def _reduced_solutions(self, k: np.ndarray, omega: float) -> np.ndarray:
        """``y(k) = (A0 + k A1 + k^2 A2)^{-1} V^H g`` at every candidate, (nk, m).

        Many candidates (thousands per frequency for far receivers) are evaluated through the
        eigen-decomposition of the reduced quadratic pencil: with ``w = (y, k y)`` the system is
        ``(S + k I) w = (0, A2^{-1} V^H g)``, ``S = [[0, -I], [A2^{-1} A0, A2^{-1} A1]]``, so with
        ``S = X diag(lambda) X^{-1}``, ``y(k) = X_1 diag(1 / (lambda + k)) X^{-1} (0, A2^{-1} V^H g)``:
        one decomposition of size ``2m`` per basis and frequency, then ``O(m^2)`` per candidate
        instead of a dense solve ``O(m^3)`` each. It is made for a call of at least
        :data:`PENCIL_MIN_CANDIDATES` candidates, or for the second call with the same basis and
        frequency (the wavenumber refinement's rounds evaluate a few hundred new wavenumbers each
        with an unchanged basis: 85-95 % of the dense solves of a Turin band), and kept until the
        basis or the frequency changes. Each use is checked against direct solves at a few
        candidates; if the eigenvectors are too ill-conditioned for that check (relative
        difference above 1e-8), the direct batched solves are used. Either way the residuals that
        decide the basis are computed from the returned ``y``, so the error control stands.
        """
        state = (omega, self._version)
        if self._pencil is None or self._pencil[:2] != state:
            if k.size < PENCIL_MIN_CANDIDATES and self._dense_state != state:
                self._dense_state = state
                return self._dense_solutions(k, omega)
            self._pencil = (*state, *self._pencil_decomposition(omega))
        if self._pencil[2] is None:
            return self._dense_solutions(k, omega)
        lam, left = self._pencil[2:]
        y = (left @ (1.0 / (lam[:, None] + k[None, :]))).T
        check = np.unique(np.linspace(0, k.size - 1, min(k.size, 6 if k.size >= PENCIL_MIN_CANDIDATES else 2))
                          .round().astype(int))
        exact = self._dense_solutions(k[check], omega)
        error = np.linalg.norm(y[check] - exact, axis=1) / np.maximum(np.linalg.norm(exact, axis=1), 1e-300)
        if not np.all(error <= 1e-8):
            logger.debug("reduced pencil eigenvectors ill-conditioned (%.1e): direct solves", error.max())
            self._pencil = (*state, None)
            return self._dense_solutions(k, omega)
        return y

    def _pencil_decomposition(self, omega: float):
        """``(lambda, X_1 diag(c))`` of the reduced pencil at ``omega`` (see `_reduced_solutions`),
        or ``(None,)`` if ``A2`` is singular."""
        m = self.size
        reduced = self._reduced[:, :m, :m]
        a0, a1, a2 = reduced[0] - omega**2 * reduced[3], reduced[1], reduced[2]
        try:
            a2_a0, a2_a1, a2_b = np.split(np.linalg.solve(a2, np.column_stack([a0, a1, self._Vg[:m]])),
                                          [m, 2 * m], axis=1)
            companion = np.block([[np.zeros((m, m)), -np.eye(m)], [a2_a0, a2_a1]])
            lam, vectors = np.linalg.eig(companion)
            coefficients = np.linalg.solve(vectors, np.concatenate([np.zeros(m), a2_b[:, 0]]))
        except np.linalg.LinAlgError:
            return (None,)
        return lam, vectors[:m] * coefficients

    def _dense_solutions(self, k: np.ndarray, omega: float) -> np.ndarray:
        """The same ``y(k)`` (nk, m) by one batched dense solve of size ``m`` per candidate."""
        m = self.size
        reduced = self._reduced[:, :m, :m]
        a0 = reduced[0] - omega**2 * reduced[3]
        y = np.empty((k.size, m), dtype=complex)
        # in batches of DENSE_BATCH: the systems of a thousand candidates at m = 160 take 400 MB, whose
        # page faults and memory traffic cost more than the solves (3x slower at m = 100-160)
        for start in range(0, k.size, DENSE_BATCH):
            kb = k[start:start + DENSE_BATCH]
            system = a0[None] + kb[:, None, None] * reduced[1][None] + (kb * kb)[:, None, None] * reduced[2][None]
            rhs = np.broadcast_to(self._Vg[:m], (kb.size, m))[..., None]
            y[start:start + kb.size] = np.linalg.solve(system, rhs)[..., 0]
        return y

    def _explicit_residual(self, wavenumber: float, omega: float, y: np.ndarray) -> float:
        """``||A(k, w) V y - g|| / ||g||`` from the stored images ``B = A_j V`` (no sparse work)."""
        m = self.size
        c = np.array([1.0, wavenumber, wavenumber**2, -omega**2])
        n = self._g.size
        r = c @ (y @ self._B[:m].reshape(m, 4 * n)).reshape(4, n) - self._g
        return float(np.linalg.norm(r) / np.sqrt(self._g_norm2))

    def sweep(self, wavenumber_rad_m: np.ndarray, omega_rad_s: float, *, tolerance: float = 1e-4,
              batch: int = 3, max_rounds: int = 60) -> tuple[np.ndarray, np.ndarray]:
        """Footprint and receiver responses at every candidate wavenumber, to ``tolerance``.

        Parameters
        ----------
        wavenumber_rad_m : (nk,) ndarray
            Candidate axial wavenumbers (rad/m).
        omega_rad_s : float
            Angular frequency.
        tolerance : float, default: 1e-4
            Largest relative residual accepted at any candidate.
        batch : int, default: 3
            Full solves per round at most (the largest local maxima of the residual).
        max_rounds : int, default: 60
            Rounds at most; a ``RuntimeWarning`` says when the tolerance was not met.

        Returns
        -------
        footprint : (nk,) complex ndarray
            Footprint-averaged vertical displacement.
        receivers : (nr, nk) complex ndarray
            Vertical displacement at each receiver.
        """
        k = np.asarray(wavenumber_rad_m, dtype=float)
        if self.size == 0:
            for index in np.linspace(0, k.size - 1, 4).round().astype(int):
                self._add(k[index], omega_rad_s)
        for _ in range(max_rounds):
            y, estimate = self._evaluate(k, omega_rad_s)
            peaks = np.flatnonzero(
                (estimate > tolerance)
                & (estimate >= np.r_[0.0, estimate[:-1]])
                & (estimate >= np.r_[estimate[1:], 0.0])
            )
            if peaks.size == 0:
                break
            # the Gram estimate ranks the candidates; the decision rests on explicit residuals
            # (the estimate subtracts large numbers and has a noise floor that depends on scale)
            residual, chosen = {}, []
            for i in peaks[np.argsort(estimate[peaks])[::-1][: 2 * batch]]:
                residual[int(i)] = self._explicit_residual(k[i], omega_rad_s, y[i])
                if residual[int(i)] > tolerance:
                    chosen.append(i)
                    if len(chosen) == batch:
                        break
            if not chosen or not any([self._add(k[i], omega_rad_s) for i in chosen]):
                break
        else:
            warnings.warn(
                f"reduced basis at {omega_rad_s / (2 * np.pi):.4g} Hz: residual {max(residual.values()):.2e} "
                f"above tolerance {tolerance:.1e} after {max_rounds} rounds",
                RuntimeWarning, stacklevel=2,
            )
        m = self.size
        if y.shape[1] != m:  # the rounds ran out right after adding solutions: use them too
            y, _ = self._evaluate(k, omega_rad_s)
        return y @ self._footprint[:m], self._receivers[:, :m] @ y.T
