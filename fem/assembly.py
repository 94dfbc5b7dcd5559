"""Stiffness, mass and damping matrices of linear elastodynamics on vector tetrahedra.

The weak form of ``rho omega**2 u + div sigma(u) = 0`` with ``sigma = lambda tr(eps) I + 2 mu eps``
gives, for Lagrange tetrahedra of order 1 or 2 (scikit-fem ``ElementVector(ElementTetP1/P2)``),

    K = sum_e  int_e  lambda_e div(u) div(v) + 2 mu_e eps(u) : eps(v)
    M = sum_e  int_e  rho_e u . v

and the damping matrices of `fem.damping`, ``K_xi = sum_e xi_e K_e`` and ``M_xi = sum_e xi_e M_e``.
Element properties are constant per element. None of the four depends on frequency: they are
assembled **once per mesh**. Quadrature is exact for both forms (degree ``2(p-1)`` for K, ``2p``
for M).

With a perfectly matched layer (`fem.damping.CylindricalPML`) the elements of the layer are
integrated in the stretched coordinates, ``grad u -> grad u J^-1`` and ``dV -> det J dV``; ``J``
varies within an element, so there the quadrature is raised by 2 (the stretch profile is cubic
in the depth). The four matrices are then complex (and still symmetric); the study area's
elements are the real forms above.

Assembly is the memory wall of 3D FEM in Python: scikit-fem precomputes every basis function
and its gradient at every quadrature point of every element it is given. Elements are therefore
assembled in chunks sized to a memory budget; each chunk's triplets are summed to unique
(row, column) keys at once, and the chunks are merged at the end. The four matrices come out on
one shared CSR pattern, so that ``A(omega)`` is a sum of their ``data`` arrays.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, CellBasis, ElementTetP1, ElementTetP2, ElementVector, MeshTet
from skfem.assembly import Dofs
from skfem.helpers import ddot, div, dot, sym_grad

__all__ = ["Operators", "assemble_operators", "dof_components", "dof_locations", "vector_element"]

logger = logging.getLogger(__name__)


def vector_element(order: int) -> ElementVector:
    """The 3-component Lagrange tetrahedron of ``order`` 1 or 2."""
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"order (element_order) must be 1 or 2, got {order!r}")
    return ElementVector(ElementTetP1() if order == 1 else ElementTetP2())


@BilinearForm
def _stiffness(u, v, w):
    return w["lam"] * div(u) * div(v) + 2.0 * w["mu"] * ddot(sym_grad(u), sym_grad(v))


@BilinearForm
def _mass(u, v, w):
    return w["rho"] * dot(u, v)


def _stretched_gradient(u, w):
    """``grad u J^-1`` with ``J^-1 = [[a, b, 0], [b, c, 0], [0, 0, d]]`` (the PML's, symmetric)."""
    g = u.grad
    a, b, c, d = w["jinv_xx"].value, w["jinv_xy"].value, w["jinv_yy"].value, w["jinv_zz"].value
    return np.stack([g[:, 0] * a + g[:, 1] * b, g[:, 0] * b + g[:, 1] * c, g[:, 2] * d], axis=1)


@BilinearForm(dtype=np.complex128)
def _stiffness_stretched(u, v, w):
    gu, gv = _stretched_gradient(u, w), _stretched_gradient(v, w)
    eu, ev = 0.5 * (gu + gu.transpose(1, 0, 2, 3)), 0.5 * (gv + gv.transpose(1, 0, 2, 3))
    trace_u, trace_v = np.einsum("ii...->...", gu), np.einsum("ii...->...", gv)
    return (w["lam"] * trace_u * trace_v + 2.0 * w["mu"] * np.einsum("ij...,ij...->...", eu, ev)) * w["detj"].value


@BilinearForm(dtype=np.complex128)
def _mass_stretched(u, v, w):
    return w["rho"] * dot(u, v) * w["detj"].value


@dataclass(frozen=True, eq=False)
class Operators:
    """The frequency-independent matrices of one mesh, on one shared CSR pattern.

    Attributes
    ----------
    stiffness, mass, stiffness_damping, mass_damping : scipy.sparse.csr_matrix
        ``K``, ``M``, ``K_xi``, ``M_xi`` (see the module docstring); same ``indptr``/``indices``.
    dofs : skfem.assembly.Dofs
        Degree-of-freedom numbering (components ``u^1, u^2, u^3`` = x, y, z).
    order : int
        Element order, 1 or 2.
    """

    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    stiffness_damping: sp.csr_matrix
    mass_damping: sp.csr_matrix
    dofs: Dofs
    order: int

    @property
    def ndofs(self) -> int:
        """Number of degrees of freedom before constraints."""
        return self.stiffness.shape[0]

    def combination(self, c_stiffness: complex, c_stiffness_damping: complex, c_mass_damping: complex,
                    c_mass: complex) -> sp.csr_matrix:
        """``c_K K + c_Kxi K_xi + c_Mxi M_xi + c_M M`` as a complex CSR matrix on the shared pattern."""
        data = (c_stiffness * self.stiffness.data + c_stiffness_damping * self.stiffness_damping.data
                + c_mass_damping * self.mass_damping.data + c_mass * self.mass.data)
        return sp.csr_matrix((data, self.stiffness.indices, self.stiffness.indptr), shape=self.stiffness.shape)


def assemble_operators(mesh: MeshTet, *, order: int, lame_lambda_pa, shear_modulus_pa, density_kg_m3,
                       damping_ratio, chunk_memory_bytes: int = 256 * 2**20, pml=None) -> Operators:
    """Assemble ``K``, ``M``, ``K_xi`` and ``M_xi`` on a tetrahedral mesh, in chunks of elements.

    Parameters
    ----------
    mesh : skfem.MeshTet
        Linear (corner-node) tetrahedral mesh, m.
    order : {1, 2}
        Lagrange order of the displacement.
    lame_lambda_pa, shear_modulus_pa, density_kg_m3, damping_ratio : array_like, (nelements,)
        Element properties: Lame constants (Pa), density (kg/m^3), damping ratio.
    chunk_memory_bytes : int, default: 256 MiB
        Budget for the basis data of one chunk of elements.
    pml : fem.damping.CylindricalPML, optional
        Stretch the elements whose centroid lies in it (complex matrices); default: none.

    Returns
    -------
    Operators
    """
    if not isinstance(mesh, MeshTet):
        raise TypeError(f"mesh must be a skfem.MeshTet, got {type(mesh).__name__}")
    element = vector_element(order)
    nel = mesh.nelements
    props = {}
    for name, value in (("lame_lambda_pa", lame_lambda_pa), ("shear_modulus_pa", shear_modulus_pa),
                        ("density_kg_m3", density_kg_m3), ("damping_ratio", damping_ratio)):
        arr = np.broadcast_to(np.asarray(value, dtype=float), (nel,))
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite for every element")
        props[name] = arr
    if np.any(props["shear_modulus_pa"] <= 0) or np.any(props["density_kg_m3"] <= 0):
        raise ValueError("shear_modulus_pa and density_kg_m3 must be > 0 for every element")
    if np.any(props["damping_ratio"] < 0):
        raise ValueError("damping_ratio must be >= 0 for every element")
    if not isinstance(chunk_memory_bytes, (int, np.integer)) or chunk_memory_bytes < 2**20:
        raise ValueError(f"chunk_memory_bytes must be an integer >= 1 MiB, got {chunk_memory_bytes!r}")

    dofs = Dofs(mesh, element)
    mapping = mesh._mapping()  # affine, shared by every chunk
    nbfun = dofs.element_dofs.shape[0]
    quad_k, quad_m = 2 * (order - 1), 2 * order
    probe = CellBasis(mesh, element, mapping=mapping, intorder=quad_m, elements=np.array([0]), dofs=dofs,
                      disable_doflocs=True)
    nqp = probe.X.shape[1]
    # Basis values and gradients (3 + 9 per function and point), two bases, and the local matrices.
    per_element = 8 * (2 * nbfun * 12 * nqp + 4 * nbfun**2 + 16 * nbfun**2)
    chunk = max(1, int(chunk_memory_bytes // per_element))
    n_total = dofs.N
    logger.info("assembling %d tetrahedra (P%d, %d dofs) in chunks of %d", nel, order, n_total, chunk)

    stretched = np.zeros(nel, dtype=bool) if pml is None else pml.active(mesh.p[:, mesh.t].mean(axis=1))
    keys_parts, data_parts = [], []
    for group, is_pml in ((np.flatnonzero(~stretched), False), (np.flatnonzero(stretched), True)):
        # the layer's bases hold the raised quadrature: smaller chunks
        step = max(1, chunk // 3) if is_pml else chunk
        for start in range(0, group.size, step):
            keys, values = _chunk_triplets(mesh, element, mapping, dofs, group[start:start + step], props,
                                           quad_k + 2 * is_pml, quad_m + 2 * is_pml, pml if is_pml else None)
            unique, inverse = np.unique(keys, return_inverse=True)
            keys_parts.append(unique)
            data_parts.append(_sum_by_key(inverse, values, unique.size))
            del keys, values, inverse

    keys = np.concatenate(keys_parts)
    complex_data = any(np.iscomplexobj(d) for d in data_parts)
    data = np.concatenate([d.astype(complex) if complex_data else d for d in data_parts], axis=1)
    del keys_parts, data_parts
    unique, inverse = np.unique(keys, return_inverse=True)
    summed = _sum_by_key(inverse, data, unique.size)
    rows = unique // n_total
    cols = (unique % n_total).astype(np.int32)
    indptr = np.zeros(n_total + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_total), out=indptr[1:])
    indptr = indptr.astype(np.int32) if indptr[-1] < 2**31 else indptr
    # Keys are sorted row-major, so (indptr, cols) is already canonical CSR.
    mats = [sp.csr_matrix((d, cols, indptr), shape=(n_total, n_total)) for d in summed]
    for m in mats:
        m.has_sorted_indices = True
    return Operators(stiffness=mats[0], mass=mats[1], stiffness_damping=mats[2], mass_damping=mats[3],
                     dofs=dofs, order=order)


def _sum_by_key(inverse: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    """Rows of ``values`` summed over equal keys (``np.bincount``, real and imaginary parts apart)."""
    def total(v):
        return np.bincount(inverse, weights=v, minlength=size)

    if np.iscomplexobj(values):
        return np.stack([total(v.real) + 1j * total(v.imag) for v in values])
    return np.stack([total(v) for v in values])


def _chunk_triplets(mesh, element, mapping, dofs, tind, props, quad_k, quad_m, pml):
    """Keys ``row * N + col`` and values ``(K, M, K_xi, M_xi)`` of the elements ``tind``."""
    n_total, nbfun = dofs.N, dofs.element_dofs.shape[0]
    basis_k = CellBasis(mesh, element, mapping=mapping, intorder=quad_k, elements=tind, dofs=dofs,
                        disable_doflocs=True)
    basis_m = CellBasis(mesh, element, mapping=mapping, intorder=quad_m, elements=tind, dofs=dofs,
                        disable_doflocs=True)
    nk, nm = basis_k.X.shape[1], basis_m.X.shape[1]
    lam = np.repeat(props["lame_lambda_pa"][tind, None], nk, axis=1)
    mu = np.repeat(props["shear_modulus_pa"][tind, None], nk, axis=1)
    rho = np.repeat(props["density_kg_m3"][tind, None], nm, axis=1)
    if pml is None:
        (rows, cols), k_data, *_ = _stiffness._assemble(basis_k, lam=lam, mu=mu)
        (rows_m, cols_m), m_data, *_ = _mass._assemble(basis_m, rho=rho)
    else:
        inverse, det = pml.jacobian(basis_k.global_coordinates().value)
        (rows, cols), k_data, *_ = _stiffness_stretched._assemble(
            basis_k, lam=lam, mu=mu, jinv_xx=inverse[0, 0], jinv_xy=inverse[0, 1], jinv_yy=inverse[1, 1],
            jinv_zz=inverse[2, 2], detj=det)
        _, det_m = pml.jacobian(basis_m.global_coordinates().value)
        (rows_m, cols_m), m_data, *_ = _mass_stretched._assemble(basis_m, rho=rho, detj=det_m)
    if not (np.array_equal(rows, rows_m) and np.array_equal(cols, cols_m)):
        raise RuntimeError("scikit-fem returned different triplet orders for K and M")
    xi = props["damping_ratio"][tind]
    # Triplets are ordered (local j, local i, element): the element index runs fastest.
    k_local = k_data.reshape(nbfun * nbfun, tind.size)
    m_local = m_data.reshape(nbfun * nbfun, tind.size)
    values = np.stack([k_local.ravel(), m_local.ravel(), (k_local * xi).ravel(), (m_local * xi).ravel()])
    return rows.astype(np.int64) * n_total + cols, values


def dof_locations(mesh: MeshTet, dofs: Dofs) -> np.ndarray:
    """Coordinates of every degree of freedom, ``(3, N)``: nodes, then edge midpoints for P2."""
    locations = np.zeros((3, dofs.N))
    for component in range(3):
        locations[:, dofs.nodal_dofs[component]] = mesh.p
        if dofs.edge_dofs.size:
            midpoints = mesh.p[:, mesh.edges].mean(axis=1)
            locations[:, dofs.edge_dofs[component]] = midpoints
    return locations


def dof_components(dofs: Dofs) -> np.ndarray:
    """Displacement component of every degree of freedom, ``(N,)``: 0, 1, 2 for x, y, z."""
    components = np.empty(dofs.N, dtype=np.int8)
    for component in range(3):
        components[dofs.nodal_dofs[component]] = component
        if dofs.edge_dofs.size:
            components[dofs.edge_dofs[component]] = component
    return components
