"""How big a mesh will be, before Gmsh runs: nodes and meshing memory from the size field.

A tetrahedral mesh whose local edge length follows a target size ``h(x)`` has a node density
proportional to ``h^-3``, so the node count is

    N ~ (1 / kappa) * integral over the model of h(x)^-3 dV,

with ``h`` the closed-form size field handed to Gmsh (`mesh.sizing.SizeField`: footprint,
study area, the lining's arc spacing, grading and absorbing zone included), integrated over the
soil; the structured lining's nodes are counted exactly from its block grid
(`mesh.lining.lining_grid`). The integral is a Monte Carlo average over points drawn uniformly in
the soil's quarter annulus (fixed seed: the same estimate every time; 200,000 points, about 1 %
noise). ``kappa`` was measured on the four Turin P1 meshes of ``docs/mesh.md`` (HXT, size factor
0.57, structured lining): 0.93, 1.13, 1.43 and 1.54 at 15, 60, 150 and 300 Hz. It grows with
f_max because the refined, graded region around the load (denser per ``h^-3`` than the bulk)
weighs less in bigger meshes. `NODE_DENSITY_FACTOR` = 1.48 fits the bands the memory guard is for:
within 4 % at 150 and 300 Hz; the small low bands come out 20-27 % low.
Meshing memory: peak RSS 0.74,
0.95 and 3.4 GB measured for 142k, 244k and 912k nodes (the isotropic-lining meshes), i.e. at
most `MESHING_BYTES_PER_NODE` (3.8 kB) per node.
"""

from __future__ import annotations

import math

import numpy as np

from .build import plan_tunnel
from .lining import lining_grid
from .params import MeshSettings, TunnelDomain
from .sizing import SizeField
from .structured import grid_axes

__all__ = ["NODE_DENSITY_FACTOR", "MESHING_BYTES_PER_NODE", "estimate_nodes",
           "estimate_tunnel_mesh"]

#: ``integral h^-3 dV / nodes``, measured on the Turin meshes (see the module docstring).
NODE_DENSITY_FACTOR = 1.48
#: Peak resident memory of meshing, reading back and reporting, per node (Turin, 300 Hz).
MESHING_BYTES_PER_NODE = 3.8e3

_SAMPLES = 200_000


def estimate_nodes(layout, rule, *, samples: int = _SAMPLES, seed: int = 0) -> int:
    """Estimated node count of the mesh Gmsh would make for ``layout`` and ``rule``.

    The soil by the size-field integral; the structured lining (tunnel layouts) exactly, as the
    nodes of its block grid (the unstructured near cell counted as if it were structured).
    """
    rng = np.random.default_rng(seed)
    ro, ra, la = layout.lining_outer_radius_m, layout.outer_radius_m, layout.outer_length_m
    r = np.sqrt(rng.uniform(ro**2, ra**2, samples))  # uniform in area
    angle = rng.uniform(-0.5 * math.pi, 0.5 * math.pi, samples)
    points = np.column_stack([r * np.cos(angle), r * np.sin(angle), rng.uniform(0.0, la, samples)])
    volume = 0.5 * math.pi * (ra**2 - ro**2) * la
    integral = volume * float(np.mean(SizeField(rule, layout)(points) ** -3.0))
    soil = integral / NODE_DENSITY_FACTOR
    if not layout.has_tunnel:
        return int(round(soil))
    grid = lining_grid(layout, rule)
    around = sum(s.count for s in grid.angles) + 1
    along = sum(s.count for s in grid.z) + 1
    return int(round(soil + around * along * grid.radial_count))  # outer surface in the soil's


def estimate_tunnel_mesh(domain: TunnelDomain, f_max_hz: float, *, settings: MeshSettings | None = None,
                         band_min_hz: float | None = None) -> dict[str, float]:
    """Estimated size of ``mesh.build(domain, f_max_hz, ...)`` without running Gmsh.

    Returns
    -------
    dict
        ``nodes`` (corner nodes), ``meshing_bytes`` (peak memory of building it).
    """
    settings = MeshSettings() if settings is None else settings
    layout, rule = plan_tunnel(domain, f_max_hz, settings=settings, band_min_hz=band_min_hz)
    if settings.soil_mesh == "structured":  # exact: the grid's axes are known before it is built
        nodes = math.prod(len(axis) for axis in grid_axes(layout, rule))
    else:
        nodes = estimate_nodes(layout, rule)
    return {"nodes": nodes, "meshing_bytes": MESHING_BYTES_PER_NODE * nodes}
