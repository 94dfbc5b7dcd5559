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
varies within an element, so there both forms use the mass's quadrature, degree ``2p`` (as the
2.5D model's PML, `fem.fem25d.operators`). The four matrices are then complex (and still symmetric); the study area's
elements are the real forms above.

The local matrices are ``einsum`` contractions of scikit-fem's basis values and gradients
(`_local_matrices`, which says why not ``BilinearForm``). Assembly is the memory wall of 3D FEM
in Python: scikit-fem precomputes every basis function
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
from skfem import CellBasis, ElementTetP1, ElementTetP2, ElementVector, MeshTet
from skfem.assembly import Dofs

__all__ = ["Operators", "assemble_operators", "dof_components", "dof_locations", "vector_element"]

logger = logging.getLogger(__name__)


def vector_element(order: int) -> ElementVector:
    """The 3-component Lagrange tetrahedron of ``order`` 1 or 2."""
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"order (element_order) must be 1 or 2, got {order!r}")
    return ElementVector(ElementTetP1() if order == 1 else ElementTetP2())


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
        Stretch the elements with a vertex in it (complex matrices); default: none.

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

    # stretched: every element with a vertex in the layer (its quadrature points then see the stretch,
    # which is zero on the layer's inner face, so an element that only touches it is exact too)
    stretched = np.zeros(nel, dtype=bool) if pml is None else pml.active(mesh.p)[mesh.t].any(axis=0)
    keys_parts, data_parts = [], []
    for group, is_pml in ((np.flatnonzero(~stretched), False), (np.flatnonzero(stretched), True)):
        # the layer's stiffness basis holds the mass's quadrature, and its strains are complex: smaller chunks
        step = max(1, chunk // 4) if is_pml else chunk
        for start in range(0, group.size, step):
            keys, values = _chunk_triplets(mesh, element, mapping, dofs, group[start:start + step], props,
                                           quad_m if is_pml else quad_k, quad_m, pml if is_pml else None)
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


def _local_matrices(basis_k, basis_m, lam, mu, rho, pml=None):
    """Local ``K`` and ``M`` of a chunk of elements, in scikit-fem's triplet order ``(j, i, element)``.

    ``K_ji = int lam tr(G_j) tr(G_i) + 2 mu sym(G_j) : sym(G_i) det J``, ``G = grad phi J^-1``,
    ``M_ji = int rho phi_j . phi_i det J``, with ``J`` the PML's stretch (`fem.damping.CylindricalPML`;
    the identity without one). Written as ``einsum`` over scikit-fem's basis values, gradients and
    quadrature weights rather than as a ``BilinearForm``: a form is evaluated in Python once per
    pair of local functions (900 calls for P2), and the stretched gradients would be recomputed in
    each; here each function's strain is computed once. Measured on 1758 P2 tetrahedra (loaded
    machine): 18 s as forms, 31 s as stretched forms, 8 s as einsum, stretched or not; the tests
    compare both ways.
    """
    coordinates_k, coordinates_m = np.asarray(basis_k.global_coordinates()), np.asarray(basis_m.global_coordinates())
    if pml is None:
        inverse, det, det_m = None, 1.0, 1.0
    else:
        inverse, det = pml.jacobian(coordinates_k)
        det_m = pml.jacobian(coordinates_m)[1]
    weight = basis_k.dx * det
    strains, traces = [], []
    for function in basis_k.basis:
        g = function[0].grad if inverse is None else np.einsum("ij...,jk...->ik...", function[0].grad, inverse)
        strains.append((0.5 * (g + g.transpose(1, 0, 2, 3))).reshape(9, *weight.shape))
        traces.append(np.einsum("ii...->...", g))
    strains, traces = np.stack(strains), np.stack(traces)
    k_local = (2.0 * np.einsum("jcen,icen,en->jie", strains, strains, mu * weight, optimize=True)
               + np.einsum("jen,ien,en->jie", traces, traces, lam * weight, optimize=True))
    values = np.stack([np.asarray(function[0]) for function in basis_m.basis])
    m_local = np.einsum("jcen,icen,en->jie", values, values, rho * basis_m.dx * det_m, optimize=True)
    nbfun = len(basis_k.basis)
    element_dofs = basis_k.element_dofs
    rows = np.broadcast_to(element_dofs[None, :, :], (nbfun, nbfun, element_dofs.shape[1])).ravel()
    cols = np.broadcast_to(element_dofs[:, None, :], (nbfun, nbfun, element_dofs.shape[1])).ravel()
    return (rows, cols), k_local.ravel(), m_local.ravel()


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
    (rows, cols), k_data, m_data = _local_matrices(basis_k, basis_m, lam, mu, rho, pml)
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
