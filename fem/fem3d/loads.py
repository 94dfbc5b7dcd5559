"""Load vectors: a uniform traction over a footprint, and a nodal point force.

The rail pad loads the invert through its footprint: a point load has no finite displacement
under it in 3D, so the unit vertical force is spread as a uniform traction ``t = -F/A e_y`` over
the footprint (``y`` up in the FEM axes, the load pushes down). In the quarter model only a
quarter of the footprint is meshed and it carries a quarter of the force, with the same traction:
the displacement field is then that of the full model under the full unit force. The traction
uses the area of the meshed facets, so the applied force is exactly the requested one even
where the facets approximate the curved invert.

The load functional ``f . u = integral of t . u over the footprint`` is, up to the factor
``-F``, the footprint average of ``u_y`` that `fem.fem3d.frf` reports as the pad receptance: the
driving-point receptance is reciprocal by construction.
"""

from __future__ import annotations

import numpy as np
from skfem import FacetBasis, LinearForm, MeshTet
from skfem.assembly import Dofs

from .._validation import check_positive, check_range

__all__ = ["facet_area", "footprint_load", "point_load"]


@LinearForm
def _uniform_traction(v, w):
    return w["tx"] * v[0] + w["ty"] * v[1] + w["tz"] * v[2]


def facet_area(mesh: MeshTet, facets: np.ndarray) -> float:
    """Total area of the given boundary facets, m^2."""
    facets = np.asarray(facets)
    p = mesh.p[:, mesh.facets[:, facets]]  # (3, 3 corners, nf)
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], axis=0), axis=0).sum())


def footprint_load(mesh: MeshTet, element, dofs: Dofs, facets: np.ndarray, *, force_n: float = 1.0,
                   symmetry_fraction: float = 0.25) -> np.ndarray:
    """Load vector of a downward vertical force spread uniformly over the footprint facets.

    Parameters
    ----------
    mesh : skfem.MeshTet
    element : skfem element (vector)
    dofs : skfem.assembly.Dofs
        Numbering of the operators.
    facets : ndarray of int
        Footprint facets (the quarter footprint in the quarter model).
    force_n : float, default: 1.0
        Total force on the *full* footprint, N (> 0); it acts in ``-y``.
    symmetry_fraction : float, default: 0.25
        Fraction of the full footprint that is meshed (0.25 in the quarter model, 1 in a full one).

    Returns
    -------
    ndarray, (N,)
        Consistent nodal forces, N; they sum to ``-force_n * symmetry_fraction`` in ``y``.
    """
    force = check_positive("force_n", force_n, unit="N")
    fraction = check_range("symmetry_fraction", symmetry_fraction, low=0.0, high=1.0, low_open=True)
    facets = np.asarray(facets)
    if facets.size == 0:
        raise ValueError("facets (the footprint) is empty")
    area = facet_area(mesh, facets)
    traction = -force * fraction / area  # Pa, along y
    basis = FacetBasis(mesh, element, facets=facets, dofs=dofs, disable_doflocs=True)
    return _uniform_traction.assemble(basis, tx=0.0, ty=traction, tz=0.0)


def point_load(mesh: MeshTet, dofs: Dofs, point_m, force_n, *, tolerance_m: float = 1e-9) -> np.ndarray:
    """Nodal load vector of a point force applied at a mesh node.

    Parameters
    ----------
    mesh : skfem.MeshTet
    dofs : skfem.assembly.Dofs
    point_m : (3,) array_like
        Load point, m; a mesh node must lie within ``tolerance_m`` of it.
    force_n : (3,) array_like
        Force vector (x, y, z), N.
    tolerance_m : float, default: 1e-9
        Maximum distance between the point and the nearest node, m.

    Returns
    -------
    ndarray, (N,)
    """
    point = np.asarray(point_m, dtype=float).reshape(3)
    force = np.asarray(force_n, dtype=float).reshape(3)
    distance = np.linalg.norm(mesh.p - point[:, None], axis=0)
    node = int(np.argmin(distance))
    if distance[node] > tolerance_m:
        raise ValueError(f"point_m {point.tolist()} is {distance[node]:.3g} m from the nearest node "
                         f"(tolerance_m {tolerance_m:g} m): the mesh needs a node at the load point")
    load = np.zeros(dofs.N)
    load[dofs.nodal_dofs[:, node]] = force
    return load
