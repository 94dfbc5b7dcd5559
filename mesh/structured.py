"""The structured quarter model: a polar grid ``(r, theta, z)`` at the rule's bound, hexahedra split
into tetrahedra (``[mesh] soil_mesh = "structured"``).

The quarter model is an annular sector times a length, so it is a tensor product of three 1D
node distributions, and a grid can meet the size rule exactly instead of through Gmsh's
``size_factor`` (Gmsh's edges overshoot the size asked for by about 1.3x, so the unstructured
soil is asked for 0.57 of the bound and its mean edge is about 0.74 of it: 2.5x the nodes of a
mesh at the bound, ``docs/mesh.md``). Here every grid spacing -- radial, axial, and the chord
between neighbouring nodes around the circumference -- is at most the local bound:

* **radius** ``ri -> ro -> rs -> ra``: the lining at ``min(p t / n_t, lining bound)`` (its
  ``n_t`` node spacings through the thickness); the study soil at the bound ``p Vs / (n f)``,
  graded up from the lining's spacing at slope ``growth_rate`` beyond ``lining_refined_radius_m``
  (the load's near field, as the unstructured field does); the absorbing zone from the bound up to
  ``p Vs / (n_a f)`` at the same slope;
* **angle** ``-pi/2 -> footprint edge -> pi/2``: one angular step for every radius, so the step is
  set where the arcs are longest -- the study area's outer radius ``rs`` (bound), the outer radius
  ``ra`` (absorbing bound), the lining's outer surface (lining bound and curvature,
  ``mesh.sizing.arc_spacing_m``); refined towards the invert to the footprint's and the near
  lining's sizes along the inner surface, graded at ``growth_rate``;
* **length** ``0 -> footprint half-length -> study length -> outer length``: the footprint's size,
  the near lining's size within ``lining_refined_radius_m``, the lining bound (which the study soil
  needs too), graded, and into the absorbing zone up to its bound.

Each grid cell is split into six tetrahedra around its main diagonal (Kuhn's split), which is
conforming across cells of a tensor grid. The rule is a node-spacing rule: grid spacings meet
it; the cells' face and body diagonals (``sqrt 2`` and ``sqrt 3`` times the spacing) are the
tetrahedra's longer edges and are reported as measured (`mesh.report`). Why our own grid instead
of Gmsh's transfinite blocks: a transfinite block needs opposite edges of every face to have equal
counts, so the lining's near cell (unstructured around the footprint) could not be joined to a
structured soil without a second unstructured region; a tensor grid carries the footprint and the
refinement at the load as breakpoints of its three axes, in numpy, in a second or two, and the
result is handed over through the same meshio path as a Gmsh mesh (`mesh.tunnel_mesh.from_meshio`).

One soil layer in the model only: a horizontal interface ``y = const`` is no grid surface of a
polar grid (use ``soil_mesh = "unstructured"`` for layered sites).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import Layout
from .sizing import SizeRule, arc_spacing_m

__all__ = ["graded_nodes", "grid_axes", "structured_meshio", "KUHN_TETRAHEDRA"]

#: The six tetrahedra of a unit cell around its diagonal 000-111 (corner index ``4 i + 2 j + k``
#: for the cell's local offsets ``i, j, k`` along r, theta, z): each follows one monotone path.
KUHN_TETRAHEDRA = np.array([[0, 4, 6, 7], [0, 4, 5, 7], [0, 2, 6, 7], [0, 2, 3, 7], [0, 1, 5, 7],
                            [0, 1, 3, 7]])

_SAMPLES = 4001


def graded_nodes(breakpoints, size) -> np.ndarray:
    """Nodes through ``breakpoints`` (increasing) whose spacing follows the size function ``size``.

    Within each segment the nodes are equally spaced in ``s(x) = int dx / size(x)`` with the
    fewest intervals (``ceil`` of the segment's ``s``), so each spacing is the harmonic mean of
    ``size`` over its interval times a factor <= 1: never more than the largest ``size`` there,
    and never more than a cap that ``size`` respects.

    Parameters
    ----------
    breakpoints : sequence of float
        Segment ends that must be nodes, increasing.
    size : callable
        Vectorised largest spacing at ``x`` (> 0), in the units of ``x``.
    """
    breakpoints = np.asarray(breakpoints, dtype=float)
    if np.any(np.diff(breakpoints) <= 0):
        raise ValueError(f"breakpoints must increase, got {breakpoints.tolist()}")
    nodes = [breakpoints[:1]]
    for a, b in zip(breakpoints[:-1], breakpoints[1:]):
        x = np.linspace(a, b, _SAMPLES)
        inverse = 1.0 / np.asarray(size(x), dtype=float)
        if not np.all(np.isfinite(inverse)) or np.any(inverse <= 0):
            raise ValueError(f"size must be positive and finite on [{a:g}, {b:g}]")
        s = np.concatenate([[0.0], np.cumsum(0.5 * (inverse[1:] + inverse[:-1]) * np.diff(x))])
        count = max(1, math.ceil(s[-1] - 1e-9))
        inner = np.interp(np.linspace(0.0, s[-1], count + 1), s, x)
        inner[-1] = b
        nodes.append(inner[1:])
    return np.concatenate(nodes)


def _ramp(fine: float, growth: float, start: float):
    """``fine`` up to ``start``, then growing at slope ``growth``."""
    return lambda x: fine + growth * np.maximum(np.asarray(x) - start, 0.0)


def grid_axes(layout: Layout, rule: SizeRule) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid's radii (m), polar angles (rad, from ``-pi/2`` at the invert) and axial positions (m)."""
    if not layout.has_tunnel:
        raise ValueError("the structured mesh is built for the tunnel model only (the no-tunnel validation "
                         "domain stays unstructured)")
    if len(layout.layer_spans_y_m) > 1:
        raise ValueError(f"mesh.soil_mesh = \"structured\" meshes one soil layer, but {len(layout.layer_spans_y_m)} "
                         "layers lie in the model: a horizontal interface is no surface of the polar grid; set "
                         "[mesh] soil_mesh = \"unstructured\" for a layered site")
    ri, ro, rs, ra = (layout.inner_radius_m, layout.lining_outer_radius_m, layout.study_radius_m,
                      layout.outer_radius_m)
    ls, la = layout.study_length_m, layout.outer_length_m
    g, radius = rule.growth_rate, rule.lining_refined_radius_m
    bound, absorbing, lining = rule.bound_m, rule.absorbing_bound_m, rule.lining_bound_m
    near = min(rule.lining_thickness_bound_m, lining)  # the near lining's size (mesh.sizing.SizeField)
    footprint = rule.footprint_bound_m
    hl, hw = layout.footprint_half_length_m, layout.footprint_half_width_m

    def radial(r):
        r = np.asarray(r, dtype=float)
        soil = np.where(r <= rs, bound, np.minimum(absorbing, bound + g * (r - rs)))
        return np.where(r <= ro, near, np.minimum(soil, _ramp(near, g, ro + radius)(r)))

    def axial(z):
        z = np.asarray(z, dtype=float)
        cap = np.where(z <= ls, lining, np.minimum(absorbing, lining + g * (z - ls)))
        return np.minimum.reduce([cap, _ramp(footprint, g, hl)(z), _ramp(near, g, hl + radius)(z)])

    # one angular step for all radii: the chord at the longest arc of each zone within its bound
    # (chords are shorter than arcs: a step of h / r radians gives a chord of at most h)
    step = min(bound / rs, absorbing / ra, lining / ro, arc_spacing_m(ro) / ro)

    def angular(theta):
        arc = ri * (np.asarray(theta, dtype=float) + 0.5 * math.pi)  # along the inner surface from the invert
        return np.minimum.reduce([np.full_like(arc, step), _ramp(footprint, g, hw)(arc) / ri,
                                  _ramp(near, g, hw + radius)(arc) / ri])

    radii = graded_nodes([ri, ro, rs, ra], radial)
    angles = graded_nodes([-0.5 * math.pi, -0.5 * math.pi + layout.footprint_half_angle_rad, 0.5 * math.pi],
                          angular)
    lengths = graded_nodes([0.0, hl, ls, la], axial)
    return radii, angles, lengths


def structured_meshio(layout: Layout, rule: SizeRule):
    """The structured quarter model as a ``meshio.Mesh`` with the physical groups of a Gmsh mesh.

    Volumes ``lining:study``, ``lining:absorbing``, ``layer<k>:study``, ``layer<k>:absorbing``;
    surfaces of `mesh.geometry.BOUNDARY_NAMES`; the ``invert`` line and the ``load`` point:
    exactly what `mesh.tunnel_mesh.from_meshio` reads from a file written by `mesh.build`.
    """
    import meshio

    radii, angles, lengths = grid_axes(layout, rule)
    nr, nt, nz = len(radii), len(angles), len(lengths)
    r, t, z = np.meshgrid(radii, angles, lengths, indexing="ij")
    points = np.column_stack([(r * np.cos(t)).ravel(), (r * np.sin(t)).ravel(), z.ravel()])
    points[:, 0] = np.maximum(points[:, 0], 0.0)  # cos(+-pi/2) is 6e-17, not 0: keep x = 0 exact

    def index(i, j, k):
        return (np.asarray(i) * nt + np.asarray(j)) * nz + np.asarray(k)

    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(nr - 1), np.arange(nt - 1), np.arange(nz - 1),
                                               indexing="ij"))
    corners = np.stack([index(i + a, j + b, k + c) for a in (0, 1) for b in (0, 1) for c in (0, 1)], axis=1)
    tets = corners[:, KUHN_TETRAHEDRA].reshape(-1, 4)
    a, b, c, d = (points[tets[:, q]] for q in range(4))
    negative = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) < 0
    tets[negative] = tets[negative][:, [0, 2, 1, 3]]

    cell_r = np.repeat(0.5 * (radii[i] + radii[i + 1]), 6)
    cell_z = np.repeat(0.5 * (lengths[k] + lengths[k + 1]), 6)
    ro, rs, ls = layout.lining_outer_radius_m, layout.study_radius_m, layout.study_length_m
    layer = f"layer{layout.layer_index[0]}"
    lining, study = cell_r < ro, (cell_z < ls) & (cell_r < rs)
    volumes = {"lining:study": lining & (cell_z < ls), "lining:absorbing": lining & (cell_z >= ls),
               f"{layer}:study": ~lining & study, f"{layer}:absorbing": ~lining & ~study}

    # boundary triangles: faces of one tetrahedron only, classified by their nodes' grid indices
    faces = np.sort(tets[:, [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]].reshape(-1, 3), axis=1).astype(np.int64)
    n = np.int64(len(points))
    if int(n) ** 3 < np.iinfo(np.int64).max:  # one integer key per face: a 1D unique, seconds faster
        unique, counts = np.unique((faces[:, 0] * n + faces[:, 1]) * n + faces[:, 2], return_counts=True)
        once = unique[counts == 1]
        boundary = np.column_stack([once // (n * n), (once // n) % n, once % n])
    else:
        unique, counts = np.unique(faces, axis=0, return_counts=True)
        boundary = unique[counts == 1]
    gi, gj, gk = np.unravel_index(boundary, (nr, nt, nz))
    on = lambda g, value: np.all(g == value, axis=1)  # noqa: E731
    inner = on(gi, 0)
    in_footprint = (inner & np.all(angles[gj] <= angles[0] + layout.footprint_half_angle_rad + 1e-12, axis=1)
                    & np.all(lengths[gk] <= layout.footprint_half_length_m + 1e-12, axis=1))
    surfaces = {"symmetry_x": on(gj, 0) | on(gj, nt - 1), "symmetry_z": on(gk, 0),
                "outer_cylinder": on(gi, nr - 1), "outer_end": on(gk, nz - 1),
                "tunnel_inner": inner & ~in_footprint, "footprint": in_footprint}
    invert_nodes = index(0, 0, np.arange(nz))

    cells, tags, field_data, tag = [], [], {}, 0
    for dim, kind, groups in ((3, "tetra", {n: tets[m] for n, m in volumes.items()}),
                              (2, "triangle", {n: boundary[m] for n, m in surfaces.items()}),
                              (1, "line", {"invert": np.column_stack([invert_nodes[:-1], invert_nodes[1:]])}),
                              (0, "vertex", {"load": np.array([[index(0, 0, 0)]])})):
        for name, block in groups.items():
            if len(block) == 0:
                continue
            tag += 1
            field_data[name] = np.array([tag, dim])
            cells.append(meshio.CellBlock(kind, np.ascontiguousarray(block, dtype=np.int64)))
            tags.append(np.full(len(block), tag, dtype=np.int32))
    return meshio.Mesh(points, cells, cell_data={"gmsh:physical": tags}, field_data=field_data)
