"""Observation operators: footprint-averaged invert receptance and receiver receptances.

All FRFs of one frequency come from one load case, the unit vertical force spread over the pad
footprint at ``z = 0`` (`fem.fem3d.loads`): by translation invariance of the tunnel along its axis,
the response at longitudinal distance ``d`` is the pad-to-pad (or pad-to-receiver) FRF for two
points ``d`` apart. Each FRF is a fixed linear functional of the displacement, so each is a row of
a sparse observation matrix ``W`` built once per mesh; per frequency the FRFs are ``W @ u``.

**Invert.** The receptance at distance ``d`` is the vertical displacement averaged over the
footprint translated to ``z = d`` on the inner tunnel surface (``|x| <= W/2``, ``|z - d| <= L/2``,
``y < 0``). The quarter model holds ``x, z >= 0`` only; the field is even in ``x`` and ``z``, so
the window weight on the meshed half is ``1[|z - d| <= L/2] + 1[|z + d| <= L/2]`` (the second
term folds back the part of the window at ``z < 0``). The integral is a facet quadrature of that
weight; at ``d = 0`` it is the exact average over the loaded footprint (the load functional), so
the driving-point receptance is reciprocal by construction. Where a window edge cuts a facet the
quadrature of the indicator is accurate to the facet size, which vanishes with the mesh.

**Receivers.** Cross-section points ``(x_r, y_r)`` evaluated at ``z = d`` by the element shape
functions (a point on the curved lining surface may lie a hair outside the polyhedral mesh; the
nearest element's polynomial is used there, and a point farther than ``tolerance_m`` outside is an
error).

**Sign.** The load acts in ``-y``; a vertical receptance has the same sign whether force and
displacement are both taken up or both down (`docs/interfaces.md`), so the FRF is ``-u_y`` per
newton of downward force.
"""

from __future__ import annotations


import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree
from skfem import FacetBasis, MeshTet
from skfem.assembly import Dofs

from .._validation import check_positive

__all__ = ["invert_operator", "point_operator", "receiver_operator"]


def invert_operator(mesh: MeshTet, element, dofs: Dofs, facets: np.ndarray, distance_m: np.ndarray, *,
                    length_m: float, width_m: float, intorder: int = 6) -> sp.csr_matrix:
    """Rows ``-average of u_y`` over the footprint translated to each distance.

    Parameters
    ----------
    mesh : skfem.MeshTet
    element : vector element of the operators
    dofs : skfem.assembly.Dofs
    facets : ndarray of int
        Boundary facets of the inner tunnel surface (footprint included).
    distance_m : (nd,) ndarray
        Longitudinal distances, >= 0 m.
    length_m, width_m : float
        Footprint length (along z) and width (across, full width), m.
    intorder : int, default: 6
        Facet quadrature order.

    Returns
    -------
    scipy.sparse.csr_matrix, (nd, N)
    """
    length = check_positive("length_m", length_m, unit="m")
    width = check_positive("width_m", width_m, unit="m")
    distance = np.asarray(distance_m, dtype=float)
    if distance.ndim != 1 or np.any(distance < 0):
        raise ValueError("distance_m must be a 1D array of distances >= 0 m")
    facets = np.asarray(facets)
    centres = mesh.p[:, mesh.facets[:, facets]].mean(axis=1)
    # Facets that can meet a window: the invert strip, within reach of the farthest window.
    span = np.ptp(mesh.p[:, mesh.facets[:, facets]], axis=1).max() if facets.size else 0.0
    near = (centres[1] < 0) & (np.abs(centres[0]) <= 0.5 * width + span) & \
           (centres[2] <= distance.max() + 0.5 * length + span)
    facets = facets[near]
    basis = FacetBasis(mesh, element, facets=facets, dofs=dofs, intorder=intorder, disable_doflocs=True)
    x = np.asarray(basis.global_coordinates())  # (3, nf, nq)
    dx = basis.dx  # (nf, nq)
    across = (np.abs(x[0]) <= 0.5 * width) & (x[1] < 0)
    # phi_y of every local basis function at every quadrature point: (nbfun, nf, nq)
    phi_y = np.stack([np.asarray(b[0])[1] for b in basis.basis])
    rows, cols, vals = [], [], []
    for i, d in enumerate(distance):
        weight = across * ((np.abs(x[2] - d) <= 0.5 * length).astype(float) +
                           (np.abs(x[2] + d) <= 0.5 * length))
        total = float((weight * dx).sum())
        if total <= 0:
            raise ValueError(f"no invert surface under the footprint at distance {d} m: is the mesh long enough "
                             f"and are the facets those of the inner tunnel surface?")
        local = (phi_y * (weight * dx)[None]).sum(axis=2)  # (nbfun, nf)
        keep = np.abs(local) > 0
        rows.append(np.full(int(keep.sum()), i))
        cols.append(basis.element_dofs[keep])
        vals.append(-local[keep] / total)
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(distance.size, dofs.N))


def point_operator(mesh: MeshTet, element, dofs: Dofs, points_m: np.ndarray, *, component: int = 1,
                   tolerance_m: float = 1e-3) -> sp.csr_matrix:
    """Rows giving one displacement component at each point.

    Parameters
    ----------
    mesh : skfem.MeshTet
    element : vector element
    dofs : skfem.assembly.Dofs
    points_m : (3, npoints) ndarray
        Points, m.
    component : {0, 1, 2}, default: 1
        Displacement component (x, y, z).
    tolerance_m : float, default: 1e-3
        Largest distance a point may lie outside the mesh, m.

    Returns
    -------
    scipy.sparse.csr_matrix, (npoints, N)
    """
    points = np.asarray(points_m, dtype=float)
    if points.ndim != 2 or points.shape[0] != 3:
        raise ValueError(f"points_m must have shape (3, npoints), got {points.shape}")
    if component not in (0, 1, 2):
        raise ValueError(f"component must be 0, 1 or 2, got {component!r}")
    cells, local = _locate(mesh, points, tolerance_m)
    mapping = mesh._mapping()
    rows, cols, vals = [], [], []
    element_dofs = dofs.element_dofs[:, cells]
    for j in range(element_dofs.shape[0]):
        phi = element.gbasis(mapping, local[:, :, None], j, tind=cells)[0]
        values = np.asarray(phi)[component][:, 0]
        rows.append(np.arange(points.shape[1]))
        cols.append(element_dofs[j])
        vals.append(values)
    matrix = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(points.shape[1], dofs.N))
    matrix.eliminate_zeros()
    return matrix


def receiver_operator(mesh: MeshTet, element, dofs: Dofs, receiver_xy_m: np.ndarray, distance_m: np.ndarray,
                      *, tolerance_m: float = 1e-3) -> sp.csr_matrix:
    """Rows ``-u_y`` at every receiver and distance, ordered receiver-major ``(nr * nd, N)``."""
    xy = np.atleast_2d(np.asarray(receiver_xy_m, dtype=float))
    distance = np.asarray(distance_m, dtype=float)
    if xy.shape[1] != 2:
        raise ValueError(f"receiver_xy_m must have shape (nr, 2), got {xy.shape}")
    points = np.stack([np.repeat(np.abs(xy[:, 0]), distance.size),  # even in x: the quarter model
                       np.repeat(xy[:, 1], distance.size),
                       np.tile(distance, xy.shape[0])])
    return -point_operator(mesh, element, dofs, points, component=1, tolerance_m=tolerance_m)


def _locate(mesh: MeshTet, points: np.ndarray, tolerance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Element and reference coordinates of each point (the least-outside of the nearest elements).

    The candidates are the elements with the 24 nearest centroids; a point that none of them holds
    is searched again among 128 and then 512 (the long cells of a structured grid, `mesh.structured`,
    put a point's element farther down the list of centroids than an isotropic mesh does).
    """
    centroids = mesh.p[:, mesh.t].mean(axis=1).T
    tree = cKDTree(centroids)
    cells = np.empty(points.shape[1], dtype=np.int64)
    local = np.empty((3, points.shape[1]))
    worst = np.full(points.shape[1], -np.inf)
    size = np.zeros(points.shape[1])
    todo = np.arange(points.shape[1])
    for count in (24, 128, 512):
        c, l, w, s = _nearest_elements(mesh, tree, points[:, todo], min(count, mesh.nelements))
        better = w > worst[todo]
        chosen = todo[better]
        cells[chosen], local[:, chosen], worst[chosen], size[chosen] = c[better], l[:, better], w[better], s[better]
        todo = todo[worst[todo] < 0]
        if todo.size == 0 or count >= mesh.nelements:
            break
    if np.any(worst < 0):
        # distance outside ~ -margin * element size
        outside = -np.minimum(worst, 0) * size
        if outside.max() > tolerance_m:
            k = int(outside.argmax())
            raise ValueError(f"point {points[:, k].tolist()} m lies about {outside[k]:.3g} m outside the mesh "
                             f"(tolerance_m {tolerance_m:g} m)")
    return cells, local


def _nearest_elements(mesh: MeshTet, tree, points: np.ndarray, count: int):
    """Among the ``count`` elements with the nearest centroids, each point's least-outside one:
    ``(cells, reference coordinates (3, n), smallest barycentric coordinate, element size)``."""
    _, candidates = tree.query(points.T, k=count)
    candidates = np.atleast_2d(candidates).reshape(points.shape[1], -1)
    corners = mesh.p[:, mesh.t[:, candidates]]  # (3, 4, npts, k)
    origin = corners[:, 0]
    jac = np.stack([corners[:, 1] - origin, corners[:, 2] - origin, corners[:, 3] - origin], axis=-1)
    jac = np.moveaxis(jac, 0, -2)  # (npts, k, 3, 3)
    rel = np.moveaxis(points[:, :, None] - origin, 0, -1)  # (npts, k, 3)
    ref = np.linalg.solve(jac, rel[..., None])[..., 0]  # (npts, k, 3)
    bary = np.concatenate([1 - ref.sum(axis=-1, keepdims=True), ref], axis=-1)
    margin = bary.min(axis=-1)
    best = margin.argmax(axis=1)
    index = np.arange(points.shape[1])
    size = np.linalg.norm(jac[index, best], axis=(1, 2)) / np.sqrt(3)
    return candidates[index, best], ref[index, best].T, margin[index, best], size
