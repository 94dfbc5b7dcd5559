"""The constrained harmonic system ``A(omega) u = f`` of one mesh.

``A(omega) = K + c_K K_xi + c_M M_xi - omega**2 M`` (`fem.damping`) restricted to the free
degrees of freedom. Constraints of the quarter model:

* symmetry planes are rollers: ``u_x = 0`` on ``x = 0``, ``u_z = 0`` on ``z = 0`` (the load and the
  geometry are symmetric about both planes, so the normal displacement vanishes there);
* the outer cylinder and the outer end face are fixed (all components zero), behind the
  absorbing zone.

The reduced matrices keep the shared pattern of `fem.fem3d.assembly.Operators`, and the upper triangle
(for the symmetric factorisation) is a fixed mask of it, so a new frequency costs only a linear
combination of four ``data`` arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .._validation import check_positive
from ..damping import DampingModel
from .assembly import Operators

__all__ = ["HarmonicProblem", "constrained_dofs", "rigid_body_modes"]

ROLLERS = {"symmetry_x": ("u^1",), "symmetry_z": ("u^3",)}
FIXED = ("outer_cylinder", "outer_end")


def constrained_dofs(dofs, boundaries: dict, *, rollers: dict | None = None, fixed=FIXED) -> np.ndarray:
    """Degrees of freedom set to zero by rollers and fixed boundaries.

    Parameters
    ----------
    dofs : skfem.assembly.Dofs
    boundaries : dict of str -> ndarray
        Facet indices per boundary name.
    rollers : dict of str -> tuple of str, optional
        Boundary name to the constrained components (default: ``symmetry_x`` -> ``u^1``,
        ``symmetry_z`` -> ``u^3``). A name absent from ``boundaries`` is skipped.
    fixed : sequence of str, default: ("outer_cylinder", "outer_end")
        Boundaries where every component is zero; a name absent from ``boundaries`` is skipped.

    Returns
    -------
    ndarray of int
        Sorted unique constrained dof indices.
    """
    rollers = ROLLERS if rollers is None else rollers
    parts = [np.zeros(0, dtype=np.int64)]
    for name, components in rollers.items():
        if name in boundaries and len(boundaries[name]):
            view = dofs.get_facet_dofs(np.asarray(boundaries[name]))
            parts += [view.all(component) for component in components]
    for name in fixed:
        if name in boundaries and len(boundaries[name]):
            parts.append(dofs.get_facet_dofs(np.asarray(boundaries[name])).all())
    return np.unique(np.concatenate(parts))


def rigid_body_modes(locations: np.ndarray, components: np.ndarray) -> np.ndarray:
    """The six rigid-body modes at dof locations ``(3, N)`` with the component (0, 1, 2) of each dof.

    Returns
    -------
    ndarray, (N, 6)
        Three translations and three rotations about the centroid (AMG near-nullspace).
    """
    n = locations.shape[1]
    comp = np.asarray(components)
    x = locations - locations.mean(axis=1, keepdims=True)
    modes = np.zeros((n, 6))
    for c in range(3):
        modes[comp == c, c] = 1.0
    # rotation about axis a: u = e_a x r
    for col, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):  # about x, y, z
        modes[comp == i, 3 + col] = -x[j, comp == i]
        modes[comp == j, 3 + col] = x[i, comp == j]
    return modes


@dataclass(eq=False)
class HarmonicProblem:
    """``A(omega)`` on the free dofs of one mesh.

    Parameters
    ----------
    operators : Operators
    damping : DampingModel
    constrained : ndarray of int
        Constrained dofs (see `constrained_dofs`).
    locations : ndarray, (3, N), optional
        Dof coordinates, for the AMG near-nullspace.
    components : ndarray of int, (N,), optional
        Displacement component (0, 1, 2 = x, y, z) of each dof.
    """

    operators: Operators
    damping: DampingModel
    constrained: np.ndarray
    locations: np.ndarray | None = None
    components: np.ndarray | None = None

    def __post_init__(self):
        n = self.operators.ndofs
        self.constrained = np.unique(np.asarray(self.constrained, dtype=np.int64))
        if self.constrained.size and (self.constrained[0] < 0 or self.constrained[-1] >= n):
            raise ValueError(f"constrained dofs must lie in [0, {n}), got range "
                             f"[{self.constrained[0]}, {self.constrained[-1]}]")
        mask = np.ones(n, dtype=bool)
        mask[self.constrained] = False
        self.free = np.flatnonzero(mask)
        ops = self.operators
        reduced = [m[self.free][:, self.free].tocsr() for m in
                   (ops.stiffness, ops.stiffness_damping, ops.mass_damping, ops.mass)]
        for m in reduced[1:]:
            if not (np.array_equal(m.indptr, reduced[0].indptr) and np.array_equal(m.indices, reduced[0].indices)):
                raise RuntimeError("the operators lost their shared sparsity pattern")
        self._data = np.stack([m.data for m in reduced])
        self._indptr, self._indices = reduced[0].indptr, reduced[0].indices
        rows = np.repeat(np.arange(self.size), np.diff(self._indptr))
        self._upper = self._indices >= rows
        counts = np.bincount(rows[self._upper], minlength=self.size)
        self._upper_indptr = np.concatenate([[0], np.cumsum(counts)])
        self._upper_indices = self._indices[self._upper]

    @property
    def size(self) -> int:
        """Number of free dofs."""
        return self.free.size

    def coefficients(self, frequency_hz: float, *, mass_shift: complex = 1.0) -> np.ndarray:
        """Weights of ``(K, K_xi, M_xi, M)`` at a frequency; ``mass_shift`` multiplies ``-omega**2``."""
        f = check_positive("frequency_hz", frequency_hz, unit="Hz")
        omega = 2 * np.pi * f
        c_k, c_m = self.damping.operator_coefficients(f)
        return np.array([1.0, c_k, c_m, -mass_shift * omega**2], dtype=complex)

    def matrix(self, frequency_hz: float, *, mass_shift: complex = 1.0) -> sp.csr_matrix:
        """``A(omega)`` on the free dofs (full CSR); ``mass_shift = 1 - 0.5j`` gives the AMG shift."""
        data = self.coefficients(frequency_hz, mass_shift=mass_shift) @ self._data
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self.size, self.size))

    def polynomial(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """``(A0, A1, A2)`` with ``A(omega) = A0 + omega A1 + omega**2 A2`` (omega in rad/s), full CSR."""
        (k0, k1), (m0, m1) = self.damping.operator_polynomial()
        weights = np.array([[1.0, k0, m0, 0.0], [0.0, k1, m1, 0.0], [0.0, 0.0, 0.0, -1.0]], dtype=complex)
        return tuple(sp.csr_matrix((w @ self._data, self._indices, self._indptr), shape=(self.size, self.size))
                     for w in weights)

    def upper_pattern(self) -> sp.csr_matrix:
        """Upper triangle pattern (CSR, sorted, diagonal first in each row)."""
        ones = np.ones(self._upper_indices.size)
        return sp.csr_matrix((ones, self._upper_indices, self._upper_indptr), shape=(self.size, self.size))

    def upper_values(self, frequency_hz: float) -> np.ndarray:
        """Values of the upper triangle of ``A(omega)`` in the order of `upper_pattern`."""
        return self.coefficients(frequency_hz) @ self._data[:, self._upper]

    def restrict(self, vector: np.ndarray) -> np.ndarray:
        """Full-length vector(s) -> free entries."""
        return np.asarray(vector)[self.free]

    def expand(self, vector: np.ndarray) -> np.ndarray:
        """Free entries -> full-length vector(s), zero on constrained dofs."""
        vector = np.asarray(vector)
        out = np.zeros((self.operators.ndofs,) + vector.shape[1:], dtype=vector.dtype)
        out[self.free] = vector
        return out

    def near_nullspace(self) -> np.ndarray | None:
        """Rigid-body modes on the free dofs, or None without dof locations."""
        if self.locations is None or self.components is None:
            return None
        return rigid_body_modes(self.locations, self.components)[self.free]
