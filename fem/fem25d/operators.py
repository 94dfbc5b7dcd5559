"""The 2.5D elastodynamic operators of a cross-section, assembled once per mesh and PML band.

Derivation. With time dependence ``exp(+i w t)`` and the axial transform
``u(x, y, z) = 1/(2 pi) int u^(x, y, k) exp(-i k z) dk``, the axial derivative of the trial field
is ``-i k`` and that of the test field (``v^ exp(+i k z)``, so that their product does not depend
on ``z``) is ``+i k``. Writing the axial components as ``u_z = -i w`` and ``v_z = +i w_v`` makes
every strain either real or ``-i`` (trial) / ``+i`` (test) times a real combination::

    e_xx = X u_x          e_yy = Y u_y          e_zz = -k w
    g_xy = Y u_x + X u_y  g_yz = -i (k u_y + Y w)   g_xz = -i (k u_x + X w)

with ``X = d/dx~ = (1/s_x) d/dx`` and ``Y = (1/s_y) d/dy`` in the PML-stretched coordinates
(:mod:`fem.fem25d.pml`). Normal and shear strains do not couple in an isotropic solid, so the
``-i * +i = 1`` of the shear products leaves the bilinear form
``int (lambda tr e tr e_v + 2 mu e:e_v) s_x s_y dA`` real symmetric in ``(u_x, u_y, w)`` apart from
the complex moduli (hysteretic damping ``1 + 2 i xi``) and the stretch factors. It is a quadratic in
``k``::

    A(k, w) = K0 + k K1 + k**2 K2 - w**2 M,

and the vertical load ``f_y`` gives a real right-hand side; ``u_y`` is the vertical displacement
itself. The three displacement components are blocks ``[u_x | u_y | w]`` of one scalar
Lagrange space (P1 or P2 triangles).

Why not ``skfem.BilinearForm``. The blocks need thirteen scalar forms with complex
coefficient fields per PML band; scikit-fem evaluates a form once per pair of local basis
functions in Python (324 calls for a 3-component P2 form: 10 s on 20k triangles). The same
integrals as one ``einsum`` over scikit-fem's own basis values, gradients and quadrature weights
take a fraction of a second. The basis, the quadrature, the degrees of freedom and the probes
are scikit-fem's.

Boundary conditions. Symmetry line ``x = 0``: the load is vertical and on the line, so ``u_x`` is
odd (fixed to zero there) and ``u_y``, ``u_z`` are even (free). The PML's outer edge is fixed; the
cavity surface is free.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .model import SectionModel
from .pml import PerfectlyMatchedLayer

__all__ = ["SectionOperators", "assemble_operators", "lagrange_element", "LAGRANGE_ELEMENTS"]

#: The scikit-fem Lagrange triangle of each displacement order
#: (`fem._validation.SECTION_ELEMENT_ORDERS`).
LAGRANGE_ELEMENTS = {1: "ElementTriP1", 2: "ElementTriP2", 3: "ElementTriP3"}


def lagrange_element(order: int):
    """The scikit-fem Lagrange triangle of ``order`` (1, 2 or 3)."""
    import skfem

    return getattr(skfem, LAGRANGE_ELEMENTS[order])()

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SectionOperators:
    """The condensed operators of one mesh and PML band, on one common sparsity pattern.

    Attributes
    ----------
    pattern : scipy.sparse.csr_matrix
        Common pattern (free degrees of freedom only, sorted indices); its ``data`` is unused.
    k0, k1, k2, mass : ndarray, complex
        Values of ``K0``, ``K1``, ``K2`` and ``M`` on the pattern (``pattern.data`` order).
    load : ndarray, float
        Right-hand side of the unit vertical load spread over the (half) pad footprint, free dofs.
    footprint_average : ndarray, float
        Row vector giving the footprint-averaged vertical displacement, free dofs (``2 * load``).
    receivers : scipy.sparse.csr_matrix
        Vertical displacement at each receiver point, free dofs.
    n_dofs : int
        Number of free unknowns.
    upper_mask : ndarray of bool
        Entries of :attr:`pattern` on or above the diagonal.
    upper_data : ndarray, complex, shape (4, n_upper)
        ``K0, K1, K2, M`` restricted to :attr:`upper_mask` (for solvers that take the upper triangle).
    free_dofs : ndarray of int, optional
        Indices of the free unknowns in the full vector ``[u_x | u_y | w]`` of ``3 N`` scalar
        dofs (``N`` per component), to expand a solution onto the whole section (`fem.fem25d.field`).
    """

    pattern: sp.csr_matrix
    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    mass: np.ndarray
    load: np.ndarray
    footprint_average: np.ndarray
    receivers: sp.csr_matrix
    n_dofs: int
    upper_mask: np.ndarray
    upper_data: np.ndarray
    free_dofs: np.ndarray | None = None

    def values(self, wavenumber_rad_m: float, omega_rad_s: float, *, upper: bool = False) -> np.ndarray:
        """Values of ``A(k, w) = K0 + k K1 + k^2 K2 - w^2 M`` on :attr:`pattern` (or its upper triangle)."""
        k = wavenumber_rad_m
        coefficients = np.array([1.0, k, k * k, -(omega_rad_s**2)])
        if upper:
            return coefficients @ self.upper_data
        return self.k0 + k * self.k1 + (k * k) * self.k2 + coefficients[3] * self.mass


class _ScalarForms:
    """Coefficient-weighted scalar integrals ``int c a_i b_j dA`` on one Lagrange basis."""

    def __init__(self, basis):
        nb = len(basis.basis)
        self.value = np.stack([np.asarray(basis.basis[i][0]) for i in range(nb)])  # (nb, ne, nq)
        self.grad = np.stack([basis.basis[i][0].grad for i in range(nb)], axis=1)  # (2, nb, ne, nq)
        self.dx = basis.dx
        dofs = basis.element_dofs  # (nb, ne)
        self.rows = np.broadcast_to(dofs[:, None, :], (nb, nb, dofs.shape[1])).ravel()
        self.cols = np.broadcast_to(dofs[None, :, :], (nb, nb, dofs.shape[1])).ravel()
        self.n = basis.N

    def _field(self, name):
        return self.value if name is None else self.grad[name]

    def matrix(self, coefficient: np.ndarray, test=None, trial=None) -> sp.csr_matrix:
        """``M[i, j] = int c D_test(phi_i) D_trial(phi_j)``; ``None`` means the value, 0/1 d/dx, d/dy."""
        local = np.einsum("ieq,jeq,eq->ije", self._field(test), self._field(trial), coefficient * self.dx)
        return sp.csr_matrix((local.ravel(), (self.rows, self.cols)), shape=(self.n, self.n))


def assemble_operators(section_mesh, materials, model: SectionModel, pml: PerfectlyMatchedLayer, *, order: int = 2) -> SectionOperators:
    """Assemble the condensed 2.5D operators of a section mesh.

    Parameters
    ----------
    section_mesh : mesh.section.SectionMesh
        The meshed half section.
    materials : sequence of Material
        Material of each mesh region (``section_mesh.region``): the lining, then the layers.
    model : SectionModel
        Footprint and receivers.
    pml : PerfectlyMatchedLayer
        The coordinate stretch of this band.
    order : {1, 2, 3}, default: 2
        Lagrange order of the displacement.

    Returns
    -------
    SectionOperators
    """
    import skfem

    if order not in LAGRANGE_ELEMENTS:
        raise ValueError(f"order must be 1, 2 or 3, got {order!r}")
    mesh = section_mesh.skfem
    element = lagrange_element(order)
    basis = skfem.Basis(mesh, element, intorder=2 * order)
    forms = _ScalarForms(basis)

    region = section_mesh.region
    mu = np.array([m.shear_modulus_pa * m.complex_factor for m in materials])[region][:, None]
    lam = np.array([m.lame_lambda_pa * m.complex_factor for m in materials])[region][:, None]
    rho = np.array([m.density_kg_m3 for m in materials])[region][:, None]
    x, y = np.asarray(basis.global_coordinates())
    sx, sy = pml.stretch(x, y)
    jac = sx * sy
    p2 = lam + 2 * mu
    X, Y = 0, 1
    D = forms.matrix

    xx_mu, yy_mu = D(mu * sy / sx, X, X), D(mu * sx / sy, Y, Y)
    xx_p2, yy_p2 = D(p2 * sy / sx, X, X), D(p2 * sx / sy, Y, Y)
    # (test, trial) blocks, components ordered (x, y, w)
    k0 = [
        [xx_p2 + yy_mu, D(lam, X, Y) + D(mu, Y, X), None],
        [D(lam, Y, X) + D(mu, X, Y), yy_p2 + xx_mu, None],
        [None, None, yy_mu + xx_mu],
    ]
    wx = D(-lam * sy, None, X) + D(mu * sy, X, None)  # test w, trial u_x
    wy = D(-lam * sx, None, Y) + D(mu * sx, Y, None)  # test w, trial u_y
    k1 = [[None, None, wx.T], [None, None, wy.T], [wx, wy, None]]
    n_mu, n_p2 = D(mu * jac), D(p2 * jac)
    k2 = [[n_mu, None, None], [None, n_mu, None], [None, None, n_p2]]
    n_rho = D(rho * jac)
    mass = [[n_rho, None, None], [None, n_rho, None], [None, None, n_rho]]
    blocks = [sp.bmat(b, format="csr") for b in (k0, k1, k2, mass)]

    n = basis.N
    fixed = [basis.get_dofs(section_mesh.boundaries["symmetry"]).all(),  # u_x on x = 0
             np.concatenate([c * n + basis.get_dofs(section_mesh.boundaries["outer"]).all() for c in range(3)])]
    free = np.setdiff1d(np.arange(3 * n), np.concatenate(fixed))
    blocks = [b[free][:, free] for b in blocks]
    pattern = abs(blocks[0]) + abs(blocks[1]) + abs(blocks[2]) + abs(blocks[3])
    pattern = sp.csr_matrix(pattern)
    pattern.sort_indices()
    keys = _keys(pattern)
    aligned = []
    for b in blocks:
        b = b.tocoo()
        values = np.zeros(pattern.nnz, dtype=complex)
        np.add.at(values, np.searchsorted(keys, b.row.astype(np.int64) * pattern.shape[1] + b.col), b.data)
        aligned.append(values)

    load = _footprint_load(section_mesh, model, element)
    load_free = np.concatenate([np.zeros(n), load, np.zeros(n)])[free]
    probes = _receiver_probes(basis, model, n, free)
    logger.info("2.5D operators: %d triangles, %d free unknowns, %d non-zeros", mesh.t.shape[1], free.size, pattern.nnz)
    rows = np.repeat(np.arange(pattern.shape[0]), np.diff(pattern.indptr))
    upper = pattern.indices >= rows
    return SectionOperators(pattern, *aligned, load_free, 2.0 * load_free, probes, int(free.size),
                            upper, np.stack([a[upper] for a in aligned]), free)


def _keys(matrix: sp.csr_matrix) -> np.ndarray:
    rows = np.repeat(np.arange(matrix.shape[0], dtype=np.int64), np.diff(matrix.indptr))
    return rows * matrix.shape[1] + matrix.indices


def _footprint_load(section_mesh, model: SectionModel, element) -> np.ndarray:
    """Scalar load vector of a traction ``1 / width`` over the half footprint (total 1/2 N per m)."""
    import skfem

    facets = section_mesh.boundaries["footprint"]
    if facets.size == 0:
        raise ValueError("the section mesh has no footprint facets: cannot place the load")
    fbasis = skfem.FacetBasis(section_mesh.skfem, element, facets=facets, intorder=4)
    traction = 1.0 / model.footprint_width_m

    @skfem.LinearForm
    def line_load(v, w):
        return traction * v

    return line_load.assemble(fbasis)


def _receiver_probes(basis, model: SectionModel, n: int, free: np.ndarray) -> sp.csr_matrix:
    """Rows giving ``u_y`` at each receiver (``|x|`` by symmetry), restricted to the free dofs."""
    if not model.receivers:
        return sp.csr_matrix((0, free.size))
    # |x| by symmetry; points on the symmetry line are nudged into the mesh by 1e-9 m, because
    # scikit-fem's element finder may miss a point lying exactly on the boundary
    # (and points on the ground surface 1e-9 m into it)
    top = math.inf if model.surface_y_m is None else model.surface_y_m - 1e-9
    points = np.array([[max(abs(r.x_m), 1e-9), min(r.y_m, top)] for r in model.receivers]).T
    probes = sp.csr_matrix(basis.probes(points))
    full = sp.hstack([sp.csr_matrix((len(model.receivers), n)), probes, sp.csr_matrix((len(model.receivers), n))]).tocsc()
    return full[:, free].tocsr()
