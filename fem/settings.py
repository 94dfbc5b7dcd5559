"""The ``[fem]`` section of the site file: soil model, damping model, solver, frequencies and bands.

Keys (units in the names): ``model`` ("fem3d", the paper's 3D model and the default, | "fem2.5d",
the cross-section model of `fem.fem25d`; `fem.soil_model`), ``damping`` ("rayleigh" | "hysteretic"), ``rayleigh_band_hz``,
``solver`` ("auto" | "pardiso" | "amg" | "superlu"), ``frequency_min_hz``, ``frequency_max_hz``,
``frequency_step_hz``, ``bands_hz`` (upper edges of the bands, each meshed for its own f_max),
and, with defaults, ``absorbing_damping_ratio``, ``absorbing_profile_power``,
``distance_step_m`` (spacing of the FRF distance grid), ``precision`` ("double" | "single",
for PARDISO), ``sweep`` ("reduced": a few factorisations and a reduced basis for all the
frequencies of a chunk, `fem.fem3d.reduced`; "per_frequency": one solve per frequency),
``reduced_tolerance`` (the reduced sweep's largest relative residual), ``reuse_iterations``
(per-frequency sweep only: PARDISO factorisation reused across frequencies while GMRES
converges within this many iterations; 0 = factor at every frequency), ``pml_max_refinements``
(2.5D only: the PML checks per band, `fem.fem25d.Fem25dSettings`; 0 = off).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ._validation import (check_choice, check_pml_max_refinements, check_positive, check_range,
                          check_section_element_order)
from .damping import DAMPING_KINDS, DampingModel
from .fem3d.reduced import SWEEPS
from .fem3d.solvers import SOLVERS

__all__ = ["FemSettings"]


@dataclass(frozen=True)
class FemSettings:
    """Settings of the FEM frequency sweep (site file ``[fem]``).

    Parameters
    ----------
    model : {"fem3d", "fem2.5d"}, default: "fem3d"
        The soil model that produces the FRF dataset (`fem.soil_model`).
    damping : {"rayleigh", "hysteretic"}, default: "rayleigh"
    rayleigh_band_hz : (float, float), default: (5.0, 300.0)
    solver : {"auto", "pardiso", "amg", "superlu"}, default: "auto"
    frequency_min_hz, frequency_max_hz, frequency_step_hz : float, default: 1, 300, 1
        The frequency grid ``f_min, f_min + df, ..., <= f_max``, Hz.
    bands_hz : tuple of float, default: (60.0, 150.0, 300.0)
        Increasing upper band edges, Hz; the last must be >= ``frequency_max_hz``.
    absorbing_damping_ratio : float, default: 1.0
        Damping ratio reached at the outer face of the absorbing zone.
    absorbing_profile_power : float, default: 2.0
        Exponent of its rise with depth into the zone.
    distance_step_m : float, default: 0.1
        Spacing of the longitudinal distances at which the FRFs are reported, m.
    precision : {"double", "single"}, default: "double"
        PARDISO factorisation precision.
    sweep : {"reduced", "per_frequency"}, default: "reduced"
        How a chunk of frequencies is solved: "reduced", from a few factorisations by the
        multi-point Krylov reduced basis of `fem.fem3d.reduced` (FRFs within 1e-6 of direct solves,
        about 6x faster on the Turin 60 Hz band); "per_frequency", one solve per frequency.
    reduced_tolerance : float, default: 1e-6
        Reduced sweep: the largest relative residual ``|A u - f| / |f|`` accepted at any frequency.
    reuse_iterations : int, default: 30
        Per-frequency sweep, PARDISO: reuse a factorisation at the next frequencies while GMRES
        preconditioned by it converges within this many iterations (0: factor at every frequency).
    pml_max_refinements : int, default: 0
        ``fem2.5d`` only: how many times a band's PML may be refined by the PML check (its
        highest frequency solved again with the PML's elements 1.5x larger, and where the
        estimated error exceeds 5 %, 1.5x smaller; docs/fem25d.md). 0: no check. On for the full-space
        site, whose far field it fixes at 32 Hz; off by default because with surface receivers
        it mistakes the soil's mesh error next to the PML for the PML's.
    section_element_order : int, default: 2
        ``fem2.5d`` only: the Lagrange order of the cross-section's triangles (1, 2 or 3). With
        surface receivers 3 is the more accurate per unknown: 1.3 % against the default's 12 % at
        150 Hz for 1.5x the unknowns (docs/fem25d.md, "Higher-order elements").
    """

    model: str = "fem3d"
    damping: str = "rayleigh"
    rayleigh_band_hz: tuple[float, float] = (5.0, 300.0)
    solver: str = "auto"
    frequency_min_hz: float = 1.0
    frequency_max_hz: float = 300.0
    frequency_step_hz: float = 1.0
    bands_hz: tuple[float, ...] = (60.0, 150.0, 300.0)
    absorbing_damping_ratio: float = 1.0
    absorbing_profile_power: float = 2.0
    distance_step_m: float = 0.1
    precision: str = "double"
    sweep: str = "reduced"
    reduced_tolerance: float = 1e-6
    reuse_iterations: int = 30
    pml_max_refinements: int = 0
    section_element_order: int = 2

    def __post_init__(self):
        check_choice("fem.model", self.model, ("fem3d", "fem2.5d"))
        check_choice("fem.damping", self.damping, DAMPING_KINDS)
        check_choice("fem.solver", self.solver, SOLVERS)
        check_choice("fem.precision", self.precision, ("double", "single"))
        check_choice("fem.sweep", self.sweep, SWEEPS)
        check_range("fem.reduced_tolerance", self.reduced_tolerance, low=1e-12, high=1e-2)
        f_min = check_positive("fem.frequency_min_hz", self.frequency_min_hz, unit="Hz")
        f_max = check_positive("fem.frequency_max_hz", self.frequency_max_hz, unit="Hz")
        check_positive("fem.frequency_step_hz", self.frequency_step_hz, unit="Hz")
        check_positive("fem.distance_step_m", self.distance_step_m, unit="m")
        if isinstance(self.reuse_iterations, bool) or not isinstance(self.reuse_iterations, int) \
                or self.reuse_iterations < 0:
            raise ValueError(f"fem.reuse_iterations must be an integer >= 0, got {self.reuse_iterations!r}")
        check_pml_max_refinements("fem.pml_max_refinements", self.pml_max_refinements)
        check_section_element_order("fem.section_element_order", self.section_element_order)
        if f_max < f_min:
            raise ValueError(f"fem.frequency_max_hz = {f_max} Hz must be >= fem.frequency_min_hz = {f_min} Hz")
        bands = tuple(check_positive(f"fem.bands_hz[{i}]", b, unit="Hz") for i, b in enumerate(self.bands_hz))
        if not bands or any(b >= c for b, c in zip(bands, bands[1:])):
            raise ValueError(f"fem.bands_hz must be a non-empty increasing list of Hz, got {list(self.bands_hz)}")
        if bands[-1] < f_max:
            raise ValueError(f"fem.bands_hz[-1] = {bands[-1]} Hz must be >= fem.frequency_max_hz = {f_max} Hz")
        object.__setattr__(self, "bands_hz", bands)
        object.__setattr__(self, "rayleigh_band_hz", tuple(self.rayleigh_band_hz))
        self.damping_model  # validates the damping keys  # noqa: B018
        check_range("fem.absorbing_profile_power", self.absorbing_profile_power, low=1.0)

    @classmethod
    def from_site(cls, site: dict) -> "FemSettings":
        """Read ``[fem]``; unknown keys are an error."""
        section = dict(site.get("fem", {}))
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(section) - known)
        if unknown:
            raise ValueError(f"unknown key(s) in [fem]: {', '.join(unknown)}; allowed: {', '.join(sorted(known))}")
        if "bands_hz" in section:
            section["bands_hz"] = tuple(section["bands_hz"])
        return cls(**section)

    @property
    def damping_model(self) -> DampingModel:
        """The `DampingModel` of these settings."""
        return DampingModel(kind=self.damping, rayleigh_band_hz=tuple(self.rayleigh_band_hz),
                            absorbing_damping_ratio=self.absorbing_damping_ratio,
                            absorbing_profile_power=self.absorbing_profile_power)

    def frequencies_hz(self) -> np.ndarray:
        """The frequency grid, Hz."""
        n = int(np.floor((self.frequency_max_hz - self.frequency_min_hz) / self.frequency_step_hz + 1e-9)) + 1
        return self.frequency_min_hz + self.frequency_step_hz * np.arange(n)

    def bands(self) -> list[tuple[float, np.ndarray]]:
        """``(f_max of the band, its frequencies)`` for every band holding at least one frequency."""
        f = self.frequencies_hz()
        out, low = [], 0.0
        for edge in self.bands_hz:
            members = f[(f > low) & (f <= edge + 1e-9)]
            if members.size:
                out.append((edge, members))
            low = edge
        return out
