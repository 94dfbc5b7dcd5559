"""The structured lining: a grid of annular-sector blocks, each meshed transfinite.

The lining is thin (Turin: 0.30 m) and stiff (its own shear wavelength is six times the soil's),
so an isotropic mesh that puts ``n_t`` elements through its thickness everywhere spends most of
the model's unknowns on it: 336k of the 767k tetrahedra of the Turin 60 Hz mesh, the same count
at 10 Hz. A structured mesh decouples the two directions:

* **through the thickness** ``n_r = max(ceil(n_t / p), ceil(t / s))`` equal layers, ``s`` the
  in-plane spacing of the study lining: at least ``n_t`` node spacings (``p`` the element order),
  and never coarser than in the plane;
* **in the plane** (along the axis and around the circumference) one uniform spacing: the
  soil's target, limited by the lining's own bending wavelength (:func:`bending_wavelength_m`, via
  the rule's ``lining_bound_m``) and by its curvature (:func:`mesh.sizing.arc_spacing_m`), the
  same in both directions so that the soil meets well-shaped triangles.

The lining is cut into blocks by polar-angle breakpoints (the invert ``-pi/2``, the end of the
near cell, the angles where soil-layer interfaces meet the outer lining surface, the crown
``pi/2``) and axial breakpoints (0, the end of the near cell, the study length, the outer
length). Every block but the near cell is a topological hexahedron (inner and outer cylinder
patches, two radial or symmetry planes, two cross-sections), meshed transfinite: Gmsh splits each
hexahedral cell into tetrahedra, conforming with the unstructured soil around it
(:func:`constrain_lining` gives the corners so that they conform). One count per segment keeps
opposite edges of every face equal, as a transfinite face needs.

The **near cell** around the load (:func:`near_cell_extent`) is one unstructured volume, split by
the footprint volume of :mod:`mesh.geometry`: there the size field grades the lining from the
footprint's size to the blocks' spacing, which a transfinite count (one per segment, along the
whole tunnel) cannot do without needle elements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .geometry import Layout
from .params import Material
from .sizing import SizeRule, arc_spacing_m

__all__ = ["LiningGrid", "lining_grid", "lining_spacing_m", "near_cell_extent",
           "bending_wavelength_m", "constrain_lining"]


def bending_wavelength_m(material: Material, thickness_m: float, frequency_hz: float) -> float:
    """Free bending wavelength of the lining as a Kirchhoff plate, m.

    ``lambda_b = 2 pi (D / (rho t omega^2))^(1/4)`` with ``D = E t^3 / (12 (1 - nu^2))``. The
    soil around it only shortens the waves it carries less than this free plate would; curvature
    (ring modes) matters below the ring frequency, where wavelengths are long anyway.
    """
    d = material.youngs_modulus_pa * thickness_m**3 / (12.0 * (1.0 - material.poisson_ratio**2))
    omega = 2.0 * math.pi * frequency_hz
    return 2.0 * math.pi * (d / (material.density_kg_m3 * thickness_m * omega**2)) ** 0.25


@dataclass(frozen=True)
class Segment:
    """One segment of a grid direction: ``count`` equal elements from ``start`` to ``end``."""

    start: float
    end: float
    count: int


@dataclass(frozen=True)
class LiningGrid:
    """The block grid of the structured lining.

    ``angles`` are polar angles (rad, from ``-pi/2`` at the invert to ``pi/2`` at the crown),
    ``z`` axial positions (m); each tuple of segments covers its direction from end to end.
    The near cell around the load (polar angle up to ``near_angle_rad``, ``z`` up to
    ``near_length_m``, one volume over however many segments it spans) is left to the
    unstructured mesher: it holds the footprint volume and the grading away from it. Every
    other cell is a transfinite block with ``radial_count`` elements through the thickness.
    """

    angles: tuple[Segment, ...]
    z: tuple[Segment, ...]
    radial_count: int
    study_length_m: float
    near_angle_rad: float
    near_length_m: float

    def cells(self):
        """``(angle segment, z segment, structured, labels)`` of the near cell and then every
        structured block; ``labels`` name the inputs of :mod:`mesh.geometry` it belongs to."""
        yield (Segment(-0.5 * math.pi, self.near_angle_rad, 0), Segment(0.0, self.near_length_m, 0),
               False, {"lining", "study"})
        for a in self.angles:
            for z in self.z:
                if a.end <= self.near_angle_rad + 1e-12 and z.end <= self.near_length_m + 1e-12:
                    continue  # inside the near cell
                labels = {"lining"}
                if z.end <= self.study_length_m * (1 + 1e-12):
                    labels.add("study")
                yield a, z, True, labels


def _segments(breaks: list[float], spacing: float, scale: float = 1.0) -> tuple[Segment, ...]:
    """Segments between sorted ``breaks``, each with ``ceil(length / spacing)`` elements.

    ``scale`` converts the coordinate to length (the radius for angles).
    """
    return tuple(Segment(a, b, max(1, math.ceil(scale * (b - a) / spacing - 1e-9)))
                 for a, b in zip(breaks[:-1], breaks[1:]))


def lining_spacing_m(layout: Layout, rule: SizeRule) -> float:
    """In-plane spacing of the structured blocks, m: the rule's, and at most the curvature's arc
    spacing (:func:`mesh.sizing.arc_spacing_m`), the same along the axis and around it so that
    the surface triangles the soil is meshed against are not elongated (flat soil tetrahedra
    otherwise)."""
    return min(rule.lining_target_m, arc_spacing_m(layout.lining_outer_radius_m))


def near_cell_extent(layout: Layout, rule: SizeRule) -> tuple[float, float]:
    """``(polar angle, axial position)`` where the lining's near cell ends.

    The near cell reaches from the load over the footprint, the refined radius and the length
    over which the size field grows from there to the lining's in-plane spacing (at least one
    spacing), so that every structured block is uniform in the plane: a transfinite count runs
    the whole length of its segment, and a fine count there would make needle triangles on the
    lining surface (and slivers in the soil against them) all along the tunnel. Unstructured, it
    may span soil interfaces; it stops at the crown and at the study length.
    """
    s_t = lining_spacing_m(layout, rule)
    s_f = min(rule.footprint_target_m, s_t)
    s_n = min(rule.near_lining_target_m, s_t)
    g = rule.growth_rate
    grading = max((s_t - s_f) / g, rule.lining_refined_radius_m + (s_t - s_n) / g, s_t)
    ro = layout.lining_outer_radius_m
    theta_f = -0.5 * math.pi + layout.footprint_half_angle_rad
    interfaces = _interface_angles(layout)
    if interfaces and interfaces[0] <= theta_f:
        raise ValueError(
            f"a soil interface meets the lining at polar angle {interfaces[0]:.4f} rad, under the "
            f"pad footprint (which ends at {theta_f:.4f} rad): move the interface away from the "
            "tunnel invert")
    theta_near = min(theta_f + grading / ro, 0.5 * math.pi)
    z_near = min(layout.footprint_half_length_m + grading, layout.study_length_m)
    return theta_near, z_near


def _interface_angles(layout: Layout) -> list[float]:
    """Polar angles where soil-layer interfaces meet the outer lining surface, rad."""
    ro = layout.lining_outer_radius_m
    return sorted(math.asin(low / ro) for low, _ in layout.layer_spans_y_m[1:] if abs(low) < ro)


def lining_grid(layout: Layout, rule: SizeRule) -> LiningGrid:
    """The block grid for ``layout`` meshed by ``rule`` (tunnel layouts only).

    In-plane spacing :func:`lining_spacing_m`; ``max(t / lining_thickness_bound_m, t / spacing)``
    elements through the thickness (rounded up).
    """
    if not layout.has_tunnel:
        raise ValueError("lining_grid needs a tunnel layout (layout.has_tunnel is False)")
    t = layout.lining_outer_radius_m - layout.inner_radius_m
    ro = layout.lining_outer_radius_m
    s_t = lining_spacing_m(layout, rule)
    ls, la = layout.study_length_m, layout.outer_length_m
    theta_near, z_near = near_cell_extent(layout, rule)
    # Around: radial cuts where layer interfaces meet the outer lining surface, so that each
    # block's outer face is one soil contact patch. Uniform spacing in both directions, the
    # absorbing zone included: coarser there, the blocks' cells would flatten (1.3 x 0.4 x
    # 0.15 m at 60 Hz for Turin), and the lining is a small part of the unknowns.
    angles = sorted({-0.5 * math.pi, theta_near, 0.5 * math.pi, *_interface_angles(layout)})
    z_segments = _segments(sorted({0.0, z_near, ls, la}), s_t)
    angle_segments = _segments(angles, s_t, scale=ro)
    radial = max(math.ceil(t / rule.lining_thickness_bound_m - 1e-9), math.ceil(t / s_t - 1e-9))
    return LiningGrid(angle_segments, z_segments, radial, ls, theta_near, z_near)


def constrain_lining(gmsh, grid: LiningGrid, layout: Layout, volumes: list[int]) -> None:
    """Make every lining volume transfinite, with the grid's counts on its curves.

    Each curve of a lining volume is an axial line, an arc at the inner or outer radius, or a
    radial line; its count comes from the segment it spans. Anything else means the geometry is
    not the grid: an error.

    Corners are given explicitly, in one global order (radius, then angle, then axis) for every
    face and every block: Gmsh splits each hexahedral cell of a transfinite volume into
    tetrahedra with a fixed pattern in the volume's own index space, and its faces must be
    triangulated the same way, or the tetrahedra do not conform to the face triangles (with the
    corners left to Gmsh, one radial face of every block came out mismatched). With the global
    order and the ``"Left"`` arrangement every face matches both blocks that share it; the
    mesh hand-over (:func:`mesh.tunnel_mesh.from_meshio`) checks conformity.
    """
    tol = 1e-7 * max(layout.outer_radius_m, layout.outer_length_m)
    ri, ro = layout.inner_radius_m, layout.lining_outer_radius_m
    digits = max(0, int(-math.log10(tol)))
    point_tag = {tuple(round(c, digits) for c in gmsh.model.getValue(0, p, [])): p
                 for _, p in gmsh.model.getEntities(0)}

    def corner(r: float, angle: float, z: float) -> int:
        key = tuple(round(c, digits) for c in (r * math.cos(angle), r * math.sin(angle), z))
        if key not in point_tag:
            raise RuntimeError(f"lining grid corner (r={r}, angle={angle}, z={z}) is no "
                               "geometry point")
        return point_tag[key]

    def find(segments, a, b):
        lo, hi = min(a, b), max(a, b)
        for seg in segments:
            if abs(seg.start - lo) < 1e-6 * (1 + abs(lo)) and abs(seg.end - hi) < 1e-6 * (1 + abs(hi)):
                return seg
        raise RuntimeError(f"lining curve from {a:.6g} to {b:.6g} spans no grid segment")

    def points_of(dim: int, tag: int) -> frozenset[int]:
        return frozenset(p for _, p in gmsh.model.getBoundary([(dim, tag)], recursive=True))

    volume_of = {points_of(3, vol): vol for vol in volumes}
    curves, faces = set(), {}
    for a, z, structured, _ in grid.cells():
        if not structured:
            continue
        # c[i][j][k]: radius i, angle j, axial position k (0: start, 1: end)
        c = [[[corner(r, t, zz) for zz in (z.start, z.end)] for t in (a.start, a.end)]
             for r in (ri, ro)]
        vol = volume_of.get(frozenset(c[i][j][k] for i in (0, 1) for j in (0, 1) for k in (0, 1)))
        if vol is None:
            raise RuntimeError(f"no lining volume has the corners of the block at angles "
                               f"{a.start:.4f}..{a.end:.4f} rad, z {z.start:g}..{z.end:g} m")
        surfaces = {points_of(2, s): s for _, s in gmsh.model.getBoundary([(3, vol)], oriented=False)}
        for fixed in range(3):
            for side in (0, 1):
                grid4 = [[None, None], [None, None]]
                for u in (0, 1):
                    for w in (0, 1):
                        index = [u, w]
                        index.insert(fixed, side)
                        grid4[u][w] = c[index[0]][index[1]][index[2]]
                order = [grid4[0][0], grid4[1][0], grid4[1][1], grid4[0][1]]
                faces[surfaces[frozenset(order)]] = order
        for s in surfaces.values():
            curves.update(t for _, t in gmsh.model.getBoundary([(2, s)], oriented=False))
        gmsh.model.mesh.setTransfiniteVolume(vol, [c[0][0][0], c[1][0][0], c[1][1][0], c[0][1][0],
                                                   c[0][0][1], c[1][0][1], c[1][1][1], c[0][1][1]])
    for curve in sorted(curves):
        ends = gmsh.model.getBoundary([(1, curve)], oriented=True)
        (x0, y0, z0), (x1, y1, z1) = (gmsh.model.getValue(0, abs(p), []) for _, p in ends)
        r0, r1 = math.hypot(x0, y0), math.hypot(x1, y1)
        if abs(z1 - z0) > tol:
            seg = find(grid.z, z0, z1)
        elif abs(r1 - r0) < tol and min(abs(r0 - ri), abs(r0 - ro)) < tol:
            seg = find(grid.angles, math.atan2(y0, x0), math.atan2(y1, x1))
        elif abs(math.atan2(y0, x0) - math.atan2(y1, x1)) < 1e-9:
            gmsh.model.mesh.setTransfiniteCurve(curve, grid.radial_count + 1)
            continue
        else:
            raise RuntimeError(f"lining curve {curve} is neither axial, an arc nor radial")
        gmsh.model.mesh.setTransfiniteCurve(curve, seg.count + 1)
    for surface, order in faces.items():
        gmsh.model.mesh.setTransfiniteSurface(surface, "Left", order)
