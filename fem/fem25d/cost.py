"""Size, memory and time of a 2.5D sweep, estimated before any band is meshed, and its guard.

A band's mesh follows its element-size function (`fem.fem25d.frf.element_size_function`), so its
triangle count is ``integral dA / (KAPPA h(x, y)^2)`` over the half-section (the cavity
excluded), evaluated on a grid without meshing: a 3000 Hz request (a typing error for 300) is
refused in a second instead of reaching 14 GB in 94 s. Unknowns: three per node, nodes = half
the triangles (P1) or twice them (P2, vertices plus edge midpoints).

**Calibration** (measured in this project, ``docs/fem25d.md``, Turin section, PARDISO, one
thread):

* `KAPPA` = 0.39 reproduces the Turin bands' unknowns (13,713 for every band to 90 Hz, 17,992
  for 211-240 Hz, 25,327 for 271-300 Hz) within 5 % (`tests/test_fem25d_cost.py` holds the check);
* peak memory of a band: `BYTES_PER_DOF` = 15 kB per unknown, the slope of the mesh-convergence
  study (3,958 to 195,686 unknowns, 0.22 to 3.07 GB), plus `BASE_BYTES` = 0.3 GB, the interpreter
  and a Dask worker's own share (a full Turin sweep's workers peaked at 0.69-0.77 GB with a
  largest band of 25,327 unknowns; the estimate gives 0.69 GB);
* time per frequency: ``(n / REFERENCE_DOFS)^1.2`` times `SECONDS_PER_FREQUENCY` (the exponent
  from the convergence study: 2.3 s at 13,713 unknowns, 55 s at 195,686). 0.96 s is the fit to the
  full Turin sweep's band times on two Dask workers of the idle machine (386 s measured,
  389 s estimated; 1.6 s before the workers' allocator fix, `coupling.distributed.local_cluster`,
  which halved them; 341 s measured with the cheaper PML check of later, against 369 s
  estimated). A band's set-up is not modelled apart, so the cheap low bands come out
  2-3x low and the top bands up to 1.27x high;
* receivers far from the load need more factorisations per frequency (the reduced basis follows
  their phase, `docs/fem25d.md` "Cost with surface receivers"): the time is multiplied by
  ``1 + FAR_FIELD_FACTOR * r / lambda_S``, ``r`` the largest in-section distance from the load to a
  receiver and ``lambda_S`` the slowest soil's S wavelength at the band's upper frequency.
  `FAR_FIELD_FACTOR` = 0.035 makes the Turin surface sweep's band times add up to the 4,070 s
  measured (`sites/turin.toml`, receivers 26.2 m from the load, ``r / lambda_S`` up to 41; the
  two top bands 960 s and 804 s at 136,744 and 112,310 unknowns, estimated 1.27x and 1.12x of
  that); for the invert sensor of the full space (0.6 m away) the factor is 1.02.

These are estimates for planning and refusing, not promises: the shared machine's load moves
the times by a factor of two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..memory import check_memory, memory_limit_bytes

__all__ = ["BandCost", "SweepCost", "estimate_sweep", "check_sweep_memory"]

KAPPA = 0.39
BASE_BYTES = 0.3e9
BYTES_PER_DOF = 15e3
REFERENCE_DOFS = 13_713
SECONDS_PER_FREQUENCY = 0.96
TIME_EXPONENT = 1.2
FAR_FIELD_FACTOR = 0.035
#: Nodes per triangle of a large mesh (vertices: half a node per triangle; each of the 1.5 edges
#: per triangle adds order - 1 nodes; P3 also one inside each triangle).
NODES_PER_TRIANGLE = {1: 0.5, 2: 2.0, 3: 4.5}
#: Grid points per side of the integration of the triangle density.
_GRID = 100


@dataclass(frozen=True)
class BandCost:
    """Estimate of one band: ``lower_hz..upper_hz``, its frequencies, unknowns, peak bytes, seconds."""

    lower_hz: float
    upper_hz: float
    frequencies: int
    dofs: int
    memory_bytes: float
    seconds: float


@dataclass(frozen=True)
class SweepCost:
    """Estimate of a sweep: its bands and the wall time on ``workers`` workers."""

    bands: tuple[BandCost, ...]
    workers: int

    @property
    def seconds(self) -> float:
        """Wall time, s: the bands spread over the workers (largest first, greedy)."""
        loads = [0.0] * max(1, self.workers)
        for band in sorted(self.bands, key=lambda b: -b.seconds):
            loads[loads.index(min(loads))] += band.seconds
        return max(loads)

    @property
    def peak_bytes(self) -> float:
        """Peak memory of one worker, bytes (its largest band)."""
        return max(b.memory_bytes for b in self.bands)

    def summary(self) -> str:
        top = max(self.bands, key=lambda b: b.dofs)
        return (f"2.5D sweep: {sum(b.frequencies for b in self.bands)} frequencies in {len(self.bands)} bands, "
                f"about {_duration(self.seconds)} on {self.workers} worker(s), peak about "
                f"{self.peak_bytes / 1e9:.2g} GB per worker (largest band {top.lower_hz:g}-{top.upper_hz:g} Hz: "
                f"{top.dofs:,} unknowns)")


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def band_dofs(model, settings, upper_hz: float, *, pml_refinement: float = 1.0) -> int:
    """Estimated unknowns of the band mesh sized for ``upper_hz`` (see the module docstring), with
    its PML elements ``pml_refinement`` times smaller (below 1: larger, the PML check's mesh)."""
    from .frf import element_size_function, section_geometry

    geometry = section_geometry(model, settings)
    size = element_size_function(model, settings, upper_hz, pml_refinement=pml_refinement)
    width = geometry.half_width_m + geometry.pml_thickness_m
    low, high = geometry.bottom_y_m - geometry.pml_thickness_m, geometry.y_max_m  # no PML above a free surface
    dx, dy = width / _GRID, (high - low) / _GRID
    xs = (np.arange(_GRID) + 0.5) * dx
    ys = low + (np.arange(_GRID) + 0.5) * dy
    cavity = geometry.inner_radius_m if geometry.has_tunnel else 0.0
    triangles = 0.0
    for x in xs:
        for y in ys:
            if math.hypot(x, y) >= cavity:
                triangles += dx * dy / (KAPPA * size(x, y) ** 2)
    nodes = triangles * NODES_PER_TRIANGLE[settings.element_order]
    return int(3 * nodes)


def estimate_sweep(model, frequency_hz, settings, *, workers: int = 1) -> SweepCost:
    """Estimate every band of a sweep (`fem.fem25d.settings.Fem25dSettings.bands`)."""
    from .frf import PML_REFINEMENT_STEP, receiver_reach_m, section_geometry

    reach = receiver_reach_m(model, section_geometry(model, settings))
    slowest = min(m.shear_wave_speed_m_s for m in model.layers)
    bands = []
    for lower, upper, indices in settings.bands(np.asarray(frequency_hz, dtype=float)):
        dofs = band_dofs(model, settings, upper)
        far_field = 1.0 + FAR_FIELD_FACTOR * reach * upper / slowest

        def seconds(n: int) -> float:
            return SECONDS_PER_FREQUENCY * (n / REFERENCE_DOFS) ** TIME_EXPONENT * far_field

        work, memory = seconds(dofs) * indices.size, BASE_BYTES + BYTES_PER_DOF * dofs
        if settings.pml_max_refinements:
            # the PML check: the top frequency once more on a coarser PML, both sections alive meanwhile
            # (a refinement it asks for, which depends on the result, is not foreseen)
            check = band_dofs(model, settings, upper, pml_refinement=1 / PML_REFINEMENT_STEP)
            work, memory = work + seconds(check), memory + BYTES_PER_DOF * check
        bands.append(BandCost(lower, upper, int(indices.size), dofs, memory, work))
    return SweepCost(tuple(bands), workers)


def check_sweep_memory(cost: SweepCost, *, limit_bytes: float | None = None) -> None:
    """Refuse a sweep whose largest band would not fit (`fem.memory.InsufficientMemoryError`),
    naming the band, its estimate, the limit and what to change."""
    top = max(cost.bands, key=lambda b: b.memory_bytes)
    limit = memory_limit_bytes(limit_bytes)
    if top.memory_bytes > limit:
        fits = [b.upper_hz for b in cost.bands if b.memory_bytes <= limit]
        check_memory(f"the 2.5D band {top.lower_hz:g}-{top.upper_hz:g} Hz ({top.dofs:,} unknowns)",
                     top.memory_bytes, limit_bytes=limit,
                     change=("lower the highest frequency (is it in Hz?)"
                             + (f": the bands up to {max(fits):g} Hz fit" if fits else "")
                             + ", or coarsen fem.fem25d settings (nodes_per_wavelength, element_order)"))
