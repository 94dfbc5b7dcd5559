"""Mesh report: counts, edge lengths against the size rule, quality, volumes, times.

The size rule is a bound on the edge length ``d``, so the report measures every edge of each
region against its bound (``docs/mesh.md``): the study soil against ``p Vs_min / (n f_max)``, the
lining against its in-plane bound (the soil's, or the lining's bending wavelength over ``n``), the
absorbing zone against its local
target divided by ``size_factor``. The quality measure is the normalised radius ratio
``3 r_in / r_circ`` (1 for the regular tetrahedron, 0 for a flat one).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RegionEdges", "MeshReport", "edge_lengths", "radius_ratio", "tet_volumes"]


def tet_volumes(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Volumes of tetrahedra ``tets`` (n, 4) over ``points`` (N, 3), m^3."""
    a, b, c, d = (points[tets[:, i]] for i in range(4))
    return np.abs(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))) / 6.0


def radius_ratio(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Normalised radius ratio ``3 r_in / r_circ`` of each tetrahedron.

    ``r_in = 3 V / S`` (S the total face area) and, with edge vectors ``a, b, c`` from one
    vertex, ``r_circ = | |a|^2 (b x c) + |b|^2 (c x a) + |c|^2 (a x b) | / (12 V)``.
    """
    p0 = points[tets[:, 0]]
    a, b, c = (points[tets[:, i]] - p0 for i in (1, 2, 3))
    six_v = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    faces = (np.cross(a, b), np.cross(b, c), np.cross(c, a), np.cross(b - a, c - a))
    area = 0.5 * sum(np.linalg.norm(f, axis=1) for f in faces)
    r_in = 0.5 * six_v / area
    num = (np.sum(a * a, 1)[:, None] * np.cross(b, c) + np.sum(b * b, 1)[:, None] * np.cross(c, a)
           + np.sum(c * c, 1)[:, None] * np.cross(a, b))
    r_circ = np.linalg.norm(num, axis=1) / (2.0 * six_v)
    return 3.0 * r_in / r_circ


def edge_lengths(points: np.ndarray, tets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges of ``tets`` as ``(lengths (ne,), midpoints (ne, 3))``."""
    pairs = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])
    e = np.sort(tets[:, pairs].reshape(-1, 2), axis=1).astype(np.int64)
    key = np.unique(e[:, 0] * np.int64(len(points)) + e[:, 1])
    i, j = np.divmod(key, np.int64(len(points)))
    return np.linalg.norm(points[i] - points[j], axis=1), 0.5 * (points[i] + points[j])


@dataclass(frozen=True)
class RegionEdges:
    """Edge lengths of one region against its bound.

    ``bound_m`` is ``None`` where the bound varies in space (absorbing zone); then the ratios
    are to the local bound.
    """

    name: str
    bound_m: float | None
    edge_count: int
    mean_m: float
    p95_m: float
    max_m: float
    fraction_within: float
    max_ratio: float
    over_count: int
    worst_midpoint_m: tuple[float, float, float]
    mean_over_target: float

    @classmethod
    def measure(cls, name: str, lengths: np.ndarray, midpoints: np.ndarray,
                bound: float | np.ndarray, target: float | np.ndarray) -> "RegionEdges":
        """Statistics of ``lengths`` against ``bound`` (scalar or per edge)."""
        ratio = lengths / bound
        worst = int(np.argmax(ratio))
        return cls(name, float(bound) if np.isscalar(bound) else None, int(len(lengths)),
                   float(lengths.mean()), float(np.percentile(lengths, 95)), float(lengths.max()),
                   float(np.mean(ratio <= 1.0)), float(ratio.max()),
                   int(np.count_nonzero(ratio > 1.0)),
                   tuple(float(c) for c in midpoints[worst]), float(np.mean(lengths / target)))


@dataclass
class MeshReport:
    """What a mesh is and how well it meets the size rule (see the module docstring)."""

    kind: str
    f_max_hz: float
    element_order: int
    elements_per_wavelength: float
    size_factor: float
    slowest_shear_wave_speed_m_s: float
    bound_m: float
    node_count: int
    element_count: int
    boundary_facets: dict[str, int]
    invert_node_count: int
    regions: list[RegionEdges]
    study_fraction_within: float
    quality_min: float
    quality_mean: float
    volumes_m3: dict[str, float]
    analytic_volumes_m3: dict[str, float]
    geometry: dict[str, float]
    algorithm_3d: str
    gmsh_version: str
    geometry_time_s: float
    mesh_time_s: float
    total_time_s: float
    key: str = ""
    cached: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def volume_errors(self) -> dict[str, float]:
        """Relative error of each physical volume against the analytic quarter geometry."""
        return {k: self.volumes_m3.get(k, 0.0) / a - 1.0
                for k, a in self.analytic_volumes_m3.items() if a > 0}

    def to_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "MeshReport":
        """Inverse of :meth:`to_dict`."""
        data = dict(data)
        data["regions"] = [RegionEdges(**{**r, "worst_midpoint_m": tuple(r["worst_midpoint_m"])})
                           for r in data["regions"]]
        return cls(**data)

    def write_json(self, path: str | Path) -> None:
        """Write the report as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def read_json(cls, path: str | Path) -> "MeshReport":
        """Read a report written by :meth:`write_json`."""
        return cls.from_dict(json.loads(Path(path).read_text()))

    def __str__(self) -> str:
        g = self.geometry
        lines = [
            f"metrovib mesh report ({self.kind}){'  [from cache]' if self.cached else ''}",
            f"  f_max {self.f_max_hz:g} Hz, P{self.element_order}, rule d <= "
            f"{self.element_order} * {self.slowest_shear_wave_speed_m_s:g} m/s / "
            f"({self.elements_per_wavelength:g} * f_max) = {self.bound_m:.4f} m, "
            f"Gmsh asked for {self.size_factor:g} of the bound",
            "  geometry: " + ", ".join(f"{k} {val:g}" for k, val in g.items()),
            f"  {self.node_count} nodes, {self.element_count} tetrahedra, "
            f"{self.invert_node_count} invert nodes",
            "  boundary facets: " + ", ".join(f"{k} {n}" for k, n in self.boundary_facets.items()),
            f"  quality (3 r_in / r_circ): min {self.quality_min:.3f}, "
            f"mean {self.quality_mean:.3f}",
            "  edges           bound_m   count     mean_m    p95_m     max_m  within  max/bound",
        ]
        for r in self.regions:
            bound = f"{r.bound_m:8.4f}" if r.bound_m is not None else "   local"
            lines.append(f"  {r.name:<14} {bound} {r.edge_count:8d} {r.mean_m:9.4f} "
                         f"{r.p95_m:8.4f} {r.max_m:9.4f} {100 * r.fraction_within:6.1f}% "
                         f"{r.max_ratio:9.2f}")
        lines.append(f"  study area: {100 * self.study_fraction_within:.1f} % of edges within "
                     "their bound")
        errors = self.volume_errors
        lines.append("  volume error vs analytic: " + ", ".join(
            f"{k} {100 * e:+.3f}%" for k, e in errors.items()))
        lines.append(f"  times: geometry {self.geometry_time_s:.1f} s, mesh "
                     f"{self.mesh_time_s:.1f} s ({self.algorithm_3d}), total "
                     f"{self.total_time_s:.1f} s; gmsh {self.gmsh_version}; key {self.key[:12]}")
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def over_bound_note(region: RegionEdges, size_factor: float) -> str | None:
    """Why edges of ``region`` exceed the bound, or ``None`` if none do."""
    if region.over_count == 0:
        return None
    x, y, z = region.worst_midpoint_m
    return (f"{region.over_count} of {region.edge_count} {region.name} edges "
            f"({100 * (1 - region.fraction_within):.1f} %) exceed the bound, the longest by "
            f"{100 * (region.max_ratio - 1):.0f} % (at x {x:.2f}, y {y:.2f}, z {z:.2f} m): "
            f"Gmsh's edge lengths scatter about the size asked for (here mean "
            f"{region.mean_over_target:.2f} x target, target = {size_factor:g} x bound); lower "
            "mesh.size_factor to tighten the tail")
