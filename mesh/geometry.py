"""Geometry of the quarter models in Gmsh's OpenCASCADE kernel.

Axes (``docs/interfaces.md``): ``x`` transverse (>= 0), ``y`` vertical up, ``z`` along the
tunnel axis (>= 0). The quarter model keeps ``x >= 0`` (symmetry about the vertical plane through
the axis) and ``z >= 0`` (symmetry about the transverse plane through the load).

Every solid is an angular sector of a cylinder about the z axis, ``addCylinder(..., angle=pi)``
rotated by ``-pi/2`` so that it spans the polar angle ``[-pi/2, pi/2]``, i.e. ``x >= 0``. Building
the half directly, instead of cutting a full cylinder, keeps the OCC seam on the symmetry plane,
so no curved face is split in two, and it makes the axis (or the invert line) a geometric edge:
the two flat side faces of a sector meet there.

The pieces, all fragmented together so that the mesh is conforming:

=====================  ==========================================================
soil                   ``lining_outer <= r <= outer``, ``0 <= z <= outer_length``
lining cells           ``inner <= r <= lining_outer``, one per cell of the grid of
                       :class:`mesh.lining.LiningGrid` (all but the near cell at the load
                       meshed transfinite); labelled ``study`` for ``z <= study_length``
study soil (tool)      ``lining_outer <= r <= study``, ``z <= study_length``
footprint (tool)       the lining under the quarter pad: polar angle within
                       ``half_width / inner`` of the invert, ``z <= half_length`` (it
                       splits the near cell)
layers (tools)         soil between two interface heights
=====================  ==========================================================

Each final volume is classified by the inputs it came from (the fragment map), never by its
centre of mass, which for a curved piece can lie outside it. Boundary faces are classified by a
point and normal sampled on each face. The no-tunnel validation domain is the same construction
with ``inner = lining_outer = 0``: no lining, no footprint, the axis ``x = y = 0`` plays the role
of the invert line and the origin is the load point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import PML_DESIGN_FREQUENCY

__all__ = ["Layout", "Entities", "build_geometry", "half_annulus_area", "BOUNDARY_NAMES"]

#: Boundary (physical surface) names, in the order of ``docs/interfaces.md``.
BOUNDARY_NAMES = ("symmetry_x", "symmetry_z", "outer_cylinder", "outer_end", "tunnel_inner",
                  "footprint")


@dataclass(frozen=True)
class Layout:
    """Radii, lengths and layer spans of one quarter model, m.

    ``inner_radius_m = lining_outer_radius_m = 0`` describes the no-tunnel domain.
    ``layer_spans_y_m[i] = (bottom, top)`` of the soil layer ``layer_index[i]`` (its index in the
    site file), clipped to the model; only layers present in the model are listed.
    ``absorbing`` ("graded" or "pml", ``[model] absorbing``) says what the zone between the study
    area and the outer faces is, ``band_min_hz`` the lowest frequency it was laid out for
    (None: not given), and ``pml_design_frequency`` ("lowest" or "centre", ``[model]
    pml_design_frequency``) where in the band `fem` fixes a PML's stretch; neither changes the
    mesh, so the mesh cache's key leaves the latter out (`mesh.cache.cache_key`).
    """

    kind: str
    inner_radius_m: float
    lining_outer_radius_m: float
    study_radius_m: float
    outer_radius_m: float
    study_length_m: float
    outer_length_m: float
    layer_spans_y_m: tuple[tuple[float, float], ...]
    layer_index: tuple[int, ...]
    footprint_half_length_m: float = 0.0
    footprint_half_width_m: float = 0.0
    absorbing: str = "graded"
    band_min_hz: float | None = None
    pml_design_frequency: str = PML_DESIGN_FREQUENCY

    @property
    def has_tunnel(self) -> bool:
        """``True`` for the tunnel model, ``False`` for the no-tunnel full space."""
        return self.inner_radius_m > 0.0

    @property
    def load_point_m(self) -> tuple[float, float, float]:
        """The invert load point ``(0, -inner_radius_m, 0)``; the origin without a tunnel."""
        return (0.0, -self.inner_radius_m, 0.0)

    @property
    def footprint_half_angle_rad(self) -> float:
        """Polar angle subtended by the quarter footprint's arc on the inner surface."""
        return self.footprint_half_width_m / self.inner_radius_m if self.has_tunnel else 0.0

    @property
    def absorbing_thickness_m(self) -> float:
        """Thickness of the absorbing zone (the same radially and at the end), m."""
        return self.outer_radius_m - self.study_radius_m

    def analytic_volumes_m3(self) -> dict[str, float]:
        """Exact volumes of the quarter model's regions, m^3.

        Keys: ``"lining:study"``, ``"lining:absorbing"`` (tunnel only), and for each present
        layer ``k`` (site-file index): ``"layer{k}:study"``, ``"layer{k}:absorbing"``.
        """
        ri, ro, rs, ra = (self.inner_radius_m, self.lining_outer_radius_m, self.study_radius_m,
                          self.outer_radius_m)
        ls, la = self.study_length_m, self.outer_length_m
        out: dict[str, float] = {}
        if self.has_tunnel:
            ring = 0.5 * math.pi * (ro**2 - ri**2)
            out["lining:study"] = ring * ls
            out["lining:absorbing"] = ring * (la - ls)
        for (low, high), k in zip(self.layer_spans_y_m, self.layer_index):
            study = half_annulus_area(ro, rs, low, high) * ls
            whole = half_annulus_area(ro, ra, low, high) * la
            out[f"layer{k}:study"] = study
            out[f"layer{k}:absorbing"] = whole - study
        return out


def half_annulus_area(r_in: float, r_out: float, y_low: float, y_high: float) -> float:
    """Area of ``{x >= 0, r_in <= sqrt(x^2 + y^2) <= r_out, y_low <= y <= y_high}``, m^2.

    The half disc of radius R has width ``sqrt(R^2 - y^2)`` at height y; its integral is
    ``F(y) = (y sqrt(R^2 - y^2) + R^2 asin(y / R)) / 2``.
    """

    def half_disc(radius: float) -> float:
        if radius <= 0.0:
            return 0.0

        def primitive(y: float) -> float:
            y = min(max(y, -radius), radius)
            return 0.5 * (y * math.sqrt(radius**2 - y**2) + radius**2 * math.asin(y / radius))

        return primitive(y_high) - primitive(y_low)

    return half_disc(r_out) - half_disc(r_in)


@dataclass(frozen=True)
class Entities:
    """Gmsh entities of the fragmented model, grouped for physical groups.

    ``volumes`` maps a physical name ``"<material>:<zone>"`` (material ``lining`` or
    ``layer<k>`` with ``k`` the site-file layer index, zone ``study`` or ``absorbing``) to
    volume tags; ``surfaces`` maps the names of :data:`BOUNDARY_NAMES` to surface tags (``tunnel_inner`` excludes the footprint); ``invert``
    holds the curve tags of the invert line (the axis without a tunnel), ``load`` the point tag
    of the load point.
    """

    volumes: dict[str, list[int]]
    surfaces: dict[str, list[int]]
    invert: list[int]
    load: int


def _sector(occ, r_in: float, r_out: float, length: float, angle: float, *,
            start_angle: float = -0.5 * math.pi, z0: float = 0.0) -> int:
    """Solid ``r_in <= r <= r_out``, ``z0 <= z <= z0 + length``, polar angle in
    ``[start_angle, start_angle + angle]``."""
    tag = occ.addCylinder(0.0, 0.0, z0, 0.0, 0.0, length, r_out, angle=angle)
    if r_in > 0.0:
        hole = occ.addCylinder(0.0, 0.0, z0, 0.0, 0.0, length, r_in, angle=angle)
        (result,), _ = occ.cut([(3, tag)], [(3, hole)])
        tag = result[1]
    occ.rotate([(3, tag)], 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, start_angle)
    return tag


def build_geometry(gmsh, layout: Layout, lining=None) -> Entities:
    """Create the fragmented OCC model of ``layout`` in the current Gmsh model.

    Parameters
    ----------
    gmsh : module
        The initialised ``gmsh`` module (passed in so that this module never starts Gmsh).
    layout : Layout
        The geometry.
    lining : mesh.lining.LiningGrid, optional
        The lining's block grid (required with a tunnel): the lining is built block by block.

    Returns
    -------
    Entities
        The tags for the physical groups.
    """
    occ = gmsh.model.occ
    ri, ro, rs, ra = (layout.inner_radius_m, layout.lining_outer_radius_m,
                      layout.study_radius_m, layout.outer_radius_m)
    ls, la = layout.study_length_m, layout.outer_length_m

    # Inputs in fragment order; each with a label used to classify the pieces.
    # A block's labels are joined with "+": the lining blocks are objects like the soil.
    inputs: list[tuple[str, int]] = [("soil", _sector(occ, ro, ra, la, math.pi))]
    if layout.has_tunnel:
        if lining is None:
            raise ValueError("build_geometry needs the lining grid for a tunnel layout")
        for a, z, _, labels in lining.cells():
            tag = _sector(occ, ri, ro, z.end - z.start, a.end - a.start, start_angle=a.start,
                          z0=z.start)
            inputs.append(("+".join(sorted(labels)), tag))
    inputs.append(("study", _sector(occ, ro, rs, ls, math.pi)))
    if layout.has_tunnel:
        inputs.append(("footprint", _sector(occ, ri, ro, layout.footprint_half_length_m,
                                            layout.footprint_half_angle_rad)))
    if len(layout.layer_spans_y_m) > 1:
        margin = 1.0 + 0.1 * ra
        for (low, high), k in zip(layout.layer_spans_y_m, layout.layer_index):
            low, high = max(low, -ra - margin), min(high, ra + margin)
            box = occ.addBox(-margin, low, -margin, ra + 2 * margin, high - low, la + 2 * margin)
            soil_copy = occ.copy([(3, inputs[0][1])])
            pieces, _ = occ.intersect(soil_copy, [(3, box)])
            inputs.extend((f"layer{k}", tag) for _, tag in pieces)
    def is_object(label: str) -> bool:
        return label == "soil" or "lining" in label.split("+")

    objects = [(3, tag) for label, tag in inputs if is_object(label)]
    tools = [(3, tag) for label, tag in inputs if not is_object(label)]
    _, piece_map = occ.fragment(objects, tools)
    occ.synchronize()

    # Labels per final volume, from the fragment map (objects first, then tools).
    ordered = [x for x in inputs if is_object(x[0])] + [x for x in inputs if not is_object(x[0])]
    labels: dict[int, set[str]] = {}
    for (label, _), pieces in zip(ordered, piece_map):
        for dim, tag in pieces:
            if dim == 3:
                labels.setdefault(tag, set()).update(label.split("+"))
    single_layer = layout.layer_index[0] if len(layout.layer_index) == 1 else None
    volumes: dict[str, list[int]] = {}
    for tag, lab in sorted(labels.items()):
        zone = "study" if "study" in lab or "footprint" in lab else "absorbing"
        if "lining" in lab:
            material = "lining"
        else:
            layer = [x for x in lab if x.startswith("layer")]
            if single_layer is not None:
                material = f"layer{single_layer}"
            elif len(layer) == 1:
                material = layer[0]
            else:
                raise RuntimeError(f"volume {tag} belongs to layers {layer}: geometry error")
        volumes.setdefault(f"{material}:{zone}", []).append(tag)

    surfaces = _classify_surfaces(gmsh, layout)
    invert, load = _invert_and_load(gmsh, layout)
    return Entities(volumes, surfaces, invert, load)


def _classify_surfaces(gmsh, layout: Layout) -> dict[str, list[int]]:
    tol = 1e-7 * max(layout.outer_radius_m, layout.outer_length_m)
    angle_tol = 1e-6
    out: dict[str, list[int]] = {name: [] for name in BOUNDARY_NAMES}
    for _, tag in gmsh.model.getEntities(2):
        kind = gmsh.model.getType(2, tag)
        low, high = gmsh.model.getParametrizationBounds(2, tag)
        mid = [0.5 * (a + b) for a, b in zip(low, high)]
        x, y, z = gmsh.model.getValue(2, tag, mid)
        nx, _, nz = gmsh.model.getNormal(tag, mid)
        if kind == "Plane":
            if abs(abs(nx) - 1) < angle_tol and abs(x) < tol:
                out["symmetry_x"].append(tag)
            elif abs(abs(nz) - 1) < angle_tol and abs(z) < tol:
                out["symmetry_z"].append(tag)
            elif abs(abs(nz) - 1) < angle_tol and abs(z - layout.outer_length_m) < tol:
                out["outer_end"].append(tag)
        elif kind == "Cylinder":
            r = math.hypot(x, y)
            if abs(r - layout.outer_radius_m) < tol:
                out["outer_cylinder"].append(tag)
            elif layout.has_tunnel and abs(r - layout.inner_radius_m) < tol:
                box = gmsh.model.getBoundingBox(2, tag)
                slack = 1e-3 * layout.footprint_half_length_m
                in_footprint = (box[5] <= layout.footprint_half_length_m + slack
                                and box[3] <= layout.footprint_half_width_m + slack)
                out["footprint" if in_footprint else "tunnel_inner"].append(tag)
    return out


def _invert_and_load(gmsh, layout: Layout) -> tuple[list[int], int]:
    tol = 1e-7 * max(layout.outer_radius_m, layout.outer_length_m)
    x0, y0, z0 = layout.load_point_m
    invert = []
    for _, tag in gmsh.model.getEntities(1):
        xmin, ymin, _, xmax, ymax, zmax = gmsh.model.getBoundingBox(1, tag)
        if (gmsh.model.getType(1, tag) == "Line" and max(abs(xmin - x0), abs(xmax - x0)) < tol
                and max(abs(ymin - y0), abs(ymax - y0)) < tol):
            invert.append(tag)
    loads = [tag for _, tag in gmsh.model.getEntities(0)
             if np.allclose(gmsh.model.getValue(0, tag, []), (x0, y0, z0), atol=tol, rtol=0)]
    if len(loads) != 1 or not invert:
        raise RuntimeError(f"geometry error: found {len(loads)} load points and {len(invert)} "
                           "invert curves (expected 1 and at least 1)")
    return invert, loads[0]
