"""Gmsh geometry of the 2D tunnel cross-section for the 2.5D model (half section, x >= 0).

The 2.5D model (:mod:`fem.fem25d`) Fourier-transforms the displacement along the tunnel axis ``z``,
so it needs only the cross-section: the plane ``(x, y)`` with ``x`` transverse and ``y`` vertical up,
origin on the tunnel axis (or, without a tunnel, at the load point). The load is vertical and lies
on the symmetry line ``x = 0``, so the half section ``x >= 0`` carries the whole problem.

Regions, from the inside out::

    +----------------------------+-------+   y = top_y_m + pml_thickness_m
    |            PML             |  PML  |
    +----------------------------+-------+   y = top_y_m
    |   soil layer 0             |       |
    |  ---------------------------  PML  |   horizontal layer interfaces, through the PML
    |   ( lining ring )  layer 1 |       |
    +----------------------------+-------+   y = bottom_y_m
    |            PML             |  PML  |
    +----------------------------+-------+   y = bottom_y_m - pml_thickness_m
    x = 0                 x = half_width_m   x = half_width_m + pml_thickness_m

With ``free_surface=True`` the top edge ``y = top_y_m`` is the traction-free ground surface: no
PML above it, the PML on the right and below only (a layered half-space)::

    +----------------------------+-------+   y = top_y_m: ground surface (free)
    |   soil layers              |  PML  |
    |   ( lining ring )          |       |
    +----------------------------+-------+   y = bottom_y_m
    |            PML             |  PML  |
    +----------------------------+-------+

The tunnel is a hole of radius ``inner_radius_m`` inside a lining ring of thickness
``lining_thickness_m``; without a tunnel (``inner_radius_m=None``) the soil is continuous and the
load point is the origin. The edge of the pad footprint (at half-width ``footprint_half_width_m``
from the symmetry line, on the tunnel's inner surface or, without a tunnel, on the line ``y = 0``)
is a mesh vertex, so the footprint is a union of element facets and its load is integrated
exactly.

Gmsh only makes the geometry and the triangles; materials are given to elements by their
centroids (lining by radius, layers by height), which is exact because the interfaces are mesh
edges; boundaries are found by their coordinates in :func:`_boundaries`, the one place that names
them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SectionGeometry", "SectionMesh", "build_section", "uniform_size"]

logger = logging.getLogger(__name__)

# Geometric tolerance relative to the model size for classifying facets by their coordinates.
_RTOL = 1e-6


def _positive(name: str, value: float, unit: str = "m") -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")


@dataclass(frozen=True)
class SectionGeometry:
    """The cross-section to mesh (FEM axes, metres).

    Parameters
    ----------
    half_width_m : float
        Transverse extent of the inner (unstretched) region, ``0 <= x <= half_width_m``.
    bottom_y_m, top_y_m : float
        Vertical extent of the inner region.
    pml_thickness_m : float
        Thickness of the perfectly matched layer around the inner region (right, top, bottom).
    inner_radius_m : float or None, default: None
        Tunnel inner radius; ``None`` for the no-tunnel full space.
    lining_thickness_m : float, default: 0.0
        Lining thickness (> 0 with a tunnel).
    interfaces_y_m : sequence of float, default: ()
        Heights of the horizontal soil-layer interfaces, top down, strictly inside the model.
    footprint_half_width_m : float, default: 0.15
        Half the pad footprint width across the track (m); its edge becomes a mesh vertex.
    free_surface : bool, default: False
        ``top_y_m`` is the traction-free ground surface (no PML above it).
    """

    half_width_m: float
    bottom_y_m: float
    top_y_m: float
    pml_thickness_m: float
    inner_radius_m: float | None = None
    lining_thickness_m: float = 0.0
    interfaces_y_m: tuple[float, ...] = ()
    footprint_half_width_m: float = 0.15
    free_surface: bool = False

    def __post_init__(self) -> None:
        _positive("half_width_m", self.half_width_m)
        _positive("pml_thickness_m", self.pml_thickness_m)
        _positive("footprint_half_width_m", self.footprint_half_width_m)
        if not self.bottom_y_m < self.top_y_m:
            raise ValueError(
                f"bottom_y_m must be below top_y_m, got {self.bottom_y_m} m and {self.top_y_m} m"
            )
        interfaces = tuple(float(y) for y in self.interfaces_y_m)
        object.__setattr__(self, "interfaces_y_m", interfaces)
        low = self.bottom_y_m - self.pml_thickness_m
        high = self.y_max_m
        for y in interfaces:
            if not low < y < high:
                raise ValueError(f"interfaces_y_m must lie in ({low}, {high}) m, got {y} m")
        if any(b >= a for a, b in zip(interfaces, interfaces[1:])):
            raise ValueError(f"interfaces_y_m must be strictly decreasing (top down), got {interfaces}")
        if self.inner_radius_m is not None:
            _positive("inner_radius_m", self.inner_radius_m)
            _positive("lining_thickness_m", self.lining_thickness_m)
            outer = self.inner_radius_m + self.lining_thickness_m
            if outer >= min(self.half_width_m, self.top_y_m, -self.bottom_y_m):
                raise ValueError(
                    f"the lining (outer radius {outer} m) must fit inside the inner region "
                    f"x <= {self.half_width_m} m, {self.bottom_y_m} m <= y <= {self.top_y_m} m"
                )
            if self.footprint_half_width_m >= self.inner_radius_m:
                raise ValueError(
                    f"footprint_half_width_m must be below inner_radius_m = {self.inner_radius_m} m, "
                    f"got {self.footprint_half_width_m} m"
                )
        elif not self.bottom_y_m < 0.0 < self.top_y_m or self.footprint_half_width_m >= self.half_width_m:
            raise ValueError(
                "without a tunnel the load point (0, 0) must lie inside the inner region and the "
                f"footprint inside x < {self.half_width_m} m; got y in [{self.bottom_y_m}, "
                f"{self.top_y_m}] m, footprint_half_width_m = {self.footprint_half_width_m} m"
            )

    @property
    def y_max_m(self) -> float:
        """Top of the meshed section: the ground surface, or the top of the PML above a full space."""
        return self.top_y_m if self.free_surface else self.top_y_m + self.pml_thickness_m

    @property
    def has_tunnel(self) -> bool:
        """Whether the section has a tunnel (lining ring and cavity)."""
        return self.inner_radius_m is not None

    @property
    def load_point_m(self) -> tuple[float, float]:
        """Centre of the load on the symmetry line: the invert, or the origin without a tunnel."""
        return (0.0, -self.inner_radius_m) if self.has_tunnel else (0.0, 0.0)


@dataclass(frozen=True)
class SectionMesh:
    """A meshed cross-section.

    Attributes
    ----------
    geometry : SectionGeometry
        What was meshed.
    skfem : skfem.MeshTri
        The P1 triangle mesh (corner nodes); higher orders are built on it by the FEM.
    region : ndarray of int, shape (n_elements,)
        Material region of each element: ``0`` the lining, ``1 + i`` soil layer ``i`` (top down).
    boundaries : dict of str to ndarray of int
        Facet indices: ``symmetry`` (x = 0), ``outer`` (the PML's outer edges, fixed), ``surface``
        (the free ground surface, empty for a full space),
        ``tunnel_inner`` (the cavity surface, free) and ``footprint`` (the half pad footprint).
    """

    geometry: SectionGeometry
    skfem: object
    region: np.ndarray
    boundaries: dict = field(default_factory=dict)

    @property
    def n_elements(self) -> int:
        """Number of triangles."""
        return int(self.skfem.t.shape[1])


def build_section(
    geometry: SectionGeometry,
    size_m: Callable[[float, float], float],
    *,
    algorithm: int = 6,
) -> SectionMesh:
    """Mesh the half cross-section with Gmsh (OpenCASCADE kernel).

    Parameters
    ----------
    geometry : SectionGeometry
        The section.
    size_m : callable ``(x_m, y_m) -> float``
        Target element edge length (m) at a point; it typically depends on the material there
        (see :func:`fem.fem25d.model.element_size_function`).
    algorithm : int, default: 6
        Gmsh 2D algorithm (6: Frontal-Delaunay, good quality for elasticity).

    Returns
    -------
    SectionMesh
    """
    import gmsh
    import skfem

    g = geometry
    pml = g.pml_thickness_m
    x_out = g.half_width_m + pml
    y_low, y_high = g.bottom_y_m - pml, g.y_max_m
    initialised_here = not gmsh.isInitialized()
    if initialised_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("section")
        occ = gmsh.model.occ
        domain = occ.addRectangle(0.0, y_low, 0.0, x_out, y_high - y_low)
        tools: list[tuple[int, int]] = []
        # the inner region's edges (the PML interfaces) and the layer interfaces
        tools.append((1, occ.addLine(occ.addPoint(g.half_width_m, y_low, 0), occ.addPoint(g.half_width_m, y_high, 0))))
        for y in (g.bottom_y_m, *(() if g.free_surface else (g.top_y_m,)), *g.interfaces_y_m):
            tools.append((1, occ.addLine(occ.addPoint(0, y, 0), occ.addPoint(x_out, y, 0))))
        if g.has_tunnel:
            r_in, r_out = g.inner_radius_m, g.inner_radius_m + g.lining_thickness_m
            half = occ.addRectangle(0.0, -2 * r_out, 0.0, 2 * r_out, 4 * r_out)
            annulus = occ.cut([(2, occ.addDisk(0, 0, 0, r_out, r_out))], [(2, occ.addDisk(0, 0, 0, r_in, r_in))])[0]
            ring = occ.intersect(annulus, [(2, half)])[0]
            domain = occ.cut([(2, domain)], [(2, occ.addDisk(0, 0, 0, r_in, r_in))])[0][0][1]
            tools.extend(ring)
            # the footprint edge, a point on the cavity surface
            angle = -0.5 * math.pi + g.footprint_half_width_m / r_in
            tools.append((0, occ.addPoint(r_in * math.cos(angle), r_in * math.sin(angle), 0)))
        else:
            tools.append((1, occ.addLine(occ.addPoint(0, 0, 0), occ.addPoint(g.footprint_half_width_m, 0, 0))))
        occ.fragment([(2, domain)], tools)
        occ.synchronize()
        # drop the pieces at x < 0 (of the ring), then the edges left without a surface
        drop = [(2, tag) for _, tag in gmsh.model.getEntities(2) if occ.getCenterOfMass(2, tag)[0] < 0]
        occ.remove(drop, recursive=True)
        occ.synchronize()
        for dim, tag in gmsh.model.getEntities(1):
            if not gmsh.model.getAdjacencies(dim, tag)[0].size:
                occ.remove([(dim, tag)], recursive=True)
        occ.synchronize()

        for name, value in (
            ("Mesh.MeshSizeExtendFromBoundary", 0),
            ("Mesh.MeshSizeFromPoints", 0),
            ("Mesh.MeshSizeFromCurvature", 0),
            ("Mesh.Algorithm", algorithm),
        ):
            gmsh.option.setNumber(name, value)
        gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: float(size_m(x, y)))
        gmsh.model.mesh.generate(2)

        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, elements = gmsh.model.mesh.getElementsByType(2)
    finally:
        gmsh.model.remove()
        if initialised_here:
            gmsh.finalize()

    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    points = coords.reshape(-1, 3)[:, :2]
    triangles = index[elements.astype(np.int64)].reshape(-1, 3)
    used, triangles = np.unique(triangles, return_inverse=True)
    triangles = triangles.reshape(-1, 3)
    mesh = skfem.MeshTri(np.ascontiguousarray(points[used].T), np.ascontiguousarray(triangles.T))
    region = _regions(g, mesh)
    boundaries = _boundaries(g, mesh)
    logger.info(
        "section mesh: %d triangles, %d corner nodes, footprint %d facets",
        mesh.t.shape[1], mesh.p.shape[1], boundaries["footprint"].size,
    )
    return SectionMesh(geometry=g, skfem=mesh, region=region, boundaries=boundaries)


def _regions(g: SectionGeometry, mesh) -> np.ndarray:
    """Material region per element from its centroid: 0 lining, 1 + i soil layer i."""
    cx, cy = mesh.p[:, mesh.t].mean(axis=1)
    layer = np.searchsorted(-np.asarray(g.interfaces_y_m, dtype=float), -cy, side="right")
    region = 1 + layer
    if g.has_tunnel:
        r = np.hypot(cx, cy)
        region[(r > g.inner_radius_m) & (r < g.inner_radius_m + g.lining_thickness_m)] = 0
    return region.astype(np.int64)


def _boundaries(g: SectionGeometry, mesh) -> dict[str, np.ndarray]:
    """The named facet sets, by the coordinates of the facet end points."""
    scale = g.half_width_m + g.pml_thickness_m + g.top_y_m - g.bottom_y_m
    tol = _RTOL * scale
    ends = mesh.p[:, mesh.facets]  # (2, 2 ends, n_facets)
    x, y = ends[0], ends[1]
    boundary = np.zeros(mesh.facets.shape[1], dtype=bool)
    boundary[mesh.boundary_facets()] = True

    def on(mask):
        return np.flatnonzero(np.all(mask, axis=0))

    x_out = g.half_width_m + g.pml_thickness_m
    y_low, y_high = g.bottom_y_m - g.pml_thickness_m, g.y_max_m
    top_is_outer = not g.free_surface
    result = {
        "symmetry": on(np.abs(x) < tol),
        "outer": on((np.abs(x - x_out) < tol) | (np.abs(y - y_low) < tol) | ((np.abs(y - y_high) < tol) & top_is_outer)),
        "surface": on(np.abs(y - y_high) < tol) if g.free_surface else np.zeros(0, dtype=np.int64),
    }
    result["surface"] = np.intersect1d(result["surface"], np.flatnonzero(boundary))
    result["symmetry"] = result["symmetry"][boundary[result["symmetry"]]]
    result["outer"] = np.intersect1d(result["outer"], np.flatnonzero(boundary))
    if g.has_tunnel:
        r = np.hypot(x, y)
        cavity = on(np.abs(r - g.inner_radius_m) < 1e-6 * g.inner_radius_m + tol)
        result["tunnel_inner"] = cavity
        # arc length from the invert along the cavity surface
        arc = g.inner_radius_m * (np.arctan2(y, x) + 0.5 * math.pi)
        inside = np.all(arc <= g.footprint_half_width_m + tol, axis=0) & np.all(y < 0, axis=0)
        result["footprint"] = cavity[inside[cavity]]
    else:
        result["tunnel_inner"] = np.zeros(0, dtype=np.int64)
        result["footprint"] = on((np.abs(y) < tol) & (x <= g.footprint_half_width_m + tol))
    return result


def uniform_size(value_m: float) -> Callable[[float, float], float]:
    """A constant element-size function (tests and quick studies)."""
    _positive("value_m", value_m)
    return lambda x, y: value_m


