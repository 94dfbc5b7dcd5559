"""Numerical settings of the 2.5D model (mesh, PML, wavenumbers, bands, solver, distances)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_pml_max_refinements, check_section_element_order
from .solvers import SOLVERS
from .wavenumbers import WavenumberSampling

__all__ = ["Fem25dSettings", "WAVENUMBER_SOLVERS"]

#: How the wavenumber samples are solved.
WAVENUMBER_SOLVERS = ("reduced", "direct")


def _check(name: str, value, unit: str, *, low: float = 0.0, integer: bool = False) -> None:
    kind = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, bool) or not isinstance(value, kind):
        raise TypeError(f"{name} must be {'an integer' if integer else 'a number'} ({unit}), got {value!r}")
    if not (math.isfinite(value) and value > low):
        raise ValueError(f"{name} must be a finite number > {low} {unit}, got {value!r}")


@dataclass(frozen=True)
class Fem25dSettings:
    """Settings of the 2.5D cross-section model.

    Parameters
    ----------
    element_order : {1, 2, 3}, default: 2
        Lagrange order of the triangles (site key ``[fem] section_element_order``).
    nodes_per_wavelength : float, default: 8.0
        Node spacing ``<= lambda_S / nodes_per_wavelength`` at each band's upper frequency (the
        paper's ``d <= Vs / (8 f_max)`` read as a node spacing; a P2 element is twice as long).
    max_element_size_m : float, default: 1.0
        Largest element edge (m), whatever the frequency.
    lining_elements : int, default: 2
        Elements through the lining thickness.
    footprint_elements : int, default: 2
        Elements across the half pad footprint (sets the element size at the load).
    grading : float, default: 0.4
        Growth of the element size with distance from the lining (m per m).
    pml_thickness_m : float, default: 4.0
        Thickness of the perfectly matched layer (m).
    pml_stretch_wavelengths : float or None, default: None
        Stretch length of the PML in P wavelengths at the band's lowest frequency; ``None``
        chooses the weakest stretch whose estimated reflection of the band's longest wave meets
        ``pml_reflection_tolerance`` (:func:`fem.fem25d.pml.stretch_length_for_reflection`; 0.37
        wavelengths for 1 %). A number fixes it (1.0 before issue 12).
    pml_reflection_tolerance : float, default: 0.01
        Largest estimated reflection ``exp(-2 k_P ell)`` of the P wave at the band's lowest frequency.
    pml_elements : int, default: 8
        Elements through the PML thickness (at least; finer where the wavelength rule asks, or
        where the PML check asks).
    pml_tolerance : float, default: 0.05
        The PML check: each band's highest frequency is solved again, at the same wavenumbers, on
        a mesh whose PML elements are 1.5 times larger, and the band's error estimated from the
        difference (Richardson); where it exceeds this (relative to the level at each distance,
        with the sampling's ``transform_floor``), a mesh with 1.5 times smaller PML elements
        decides, and becomes the band's if it must (:func:`fem.fem25d.frf._checked_band_section`).
    pml_max_refinements : int, default: 0
        Refinements of a band's PML at most (the last mesh is checked too, with a warning if it
        fails); 0: no check, the mesh of ``pml_elements``. Off by default: on the surface site the
        finer PML also refines the soil next to it, whose mesh error the check then reads as the
        PML's (docs/fem25d.md, "The fix ... and why it is not the default yet").
    study_margin_m : float or None, default: 2.0
        Soil between the lining and the PML (m); ``None`` takes the site's ``model.study_radial_m``.
        The PML absorbs at any distance, so this only sets where in-section fields are available.
    band_upper_edges_hz : tuple of float, default: geometric to 60 Hz, then every 30 Hz to 300 Hz
        Each band has its own mesh (sized for its upper edge) and PML (stretched for its lower
        edge); the last edge must reach the highest frequency asked for.
    sampling : WavenumberSampling
        Axial wavenumber grid per frequency.
    solver : {"auto", "pardiso", "superlu"}, default: "auto"
    wavenumber_solver : {"reduced", "direct"}, default: "reduced"
        ``"direct"`` factors the section at every sampled wavenumber; ``"reduced"`` factors only
        where a greedy reduced basis needs it (:mod:`fem.fem25d.reduced`) and evaluates the
        reduced model at every sample.
    reduced_tolerance : float, default: 1e-4
        Largest relative residual of the reduced solutions.
    reduced_max_size : int, default: 160
        Largest reduced basis (it is shared by the frequencies of a band and restarts when full).
    workers : int, default: 1
        Without a Dask ``client``: 1 solves the bands in order in this process; more starts a
        local Dask cluster of that many single-threaded worker processes for the call, which
        solve bands side by side. Ignored when a ``client`` is given (its cluster decides);
        results do not depend on it.
    threads : int or None, default: 1
        BLAS and MKL threads while a band is solved (``None``: leave them alone); one is
        fastest for these small systems (:mod:`fem._threads`).
    max_distance_m : float, default: 40.0
        Largest longitudinal distance of the FRF dataset (m).
    distance_step_m : float, default: 0.25
        Spacing of the distance grid (m).
    """

    element_order: int = 2
    nodes_per_wavelength: float = 8.0
    max_element_size_m: float = 1.0
    lining_elements: int = 2
    footprint_elements: int = 2
    grading: float = 0.4
    pml_thickness_m: float = 4.0
    pml_stretch_wavelengths: float | None = None
    pml_reflection_tolerance: float = 0.01
    pml_elements: int = 8
    pml_tolerance: float = 0.05
    pml_max_refinements: int = 0
    study_margin_m: float | None = 2.0
    band_upper_edges_hz: tuple[float, ...] = (2.0, 4.0, 8.0, 16.0, 32.0, 60.0, 90.0, 120.0, 150.0,
                                              180.0, 210.0, 240.0, 270.0, 300.0)
    sampling: WavenumberSampling = field(default_factory=WavenumberSampling)
    solver: str = "auto"
    wavenumber_solver: str = "reduced"
    reduced_tolerance: float = 1e-4
    reduced_max_size: int = 160
    workers: int = 1
    threads: int | None = 1
    max_distance_m: float = 40.0
    distance_step_m: float = 0.25

    def __post_init__(self) -> None:
        check_section_element_order("element_order", self.element_order)
        _check("nodes_per_wavelength", self.nodes_per_wavelength, "(nodes per S wavelength)")
        _check("max_element_size_m", self.max_element_size_m, "m")
        _check("lining_elements", self.lining_elements, "(elements)", integer=True)
        _check("footprint_elements", self.footprint_elements, "(elements)", integer=True)
        _check("grading", self.grading, "(m/m)")
        _check("pml_thickness_m", self.pml_thickness_m, "m")
        if self.pml_stretch_wavelengths is not None:
            _check("pml_stretch_wavelengths", self.pml_stretch_wavelengths, "(P wavelengths)")
        _check("pml_reflection_tolerance", self.pml_reflection_tolerance, "(reflection coefficient)")
        if not self.pml_reflection_tolerance < 1:
            raise ValueError(f"pml_reflection_tolerance must be in (0, 1) (reflection coefficient), "
                             f"got {self.pml_reflection_tolerance!r}")
        _check("pml_elements", self.pml_elements, "(elements)", integer=True)
        _check("pml_tolerance", self.pml_tolerance, "(relative FRF change)")
        check_pml_max_refinements("pml_max_refinements", self.pml_max_refinements)
        if self.study_margin_m is not None:
            _check("study_margin_m", self.study_margin_m, "m")
        edges = tuple(float(e) for e in self.band_upper_edges_hz)
        if not edges or any(e <= 0 for e in edges) or any(b <= a for a, b in zip(edges, edges[1:])):
            raise ValueError(f"band_upper_edges_hz must be increasing and > 0 Hz, got {self.band_upper_edges_hz}")
        object.__setattr__(self, "band_upper_edges_hz", edges)
        if not isinstance(self.sampling, WavenumberSampling):
            raise TypeError(f"sampling must be a WavenumberSampling, got {type(self.sampling).__name__}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.wavenumber_solver not in WAVENUMBER_SOLVERS:
            raise ValueError(f"wavenumber_solver must be one of {WAVENUMBER_SOLVERS}, got {self.wavenumber_solver!r}")
        _check("reduced_tolerance", self.reduced_tolerance, "(relative residual)")
        _check("reduced_max_size", self.reduced_max_size, "(vectors)", low=3, integer=True)
        _check("workers", self.workers, "(processes)", integer=True)
        if self.threads is not None:
            _check("threads", self.threads, "(threads)", integer=True)
        _check("max_distance_m", self.max_distance_m, "m")
        _check("distance_step_m", self.distance_step_m, "m")

    @classmethod
    def fixed_sampling(cls, **overrides) -> Fem25dSettings:
        """The settings before issue 12, for comparison: the fixed wavenumber grid without error
        control (``max_refinements = 0``), the PML stretched one P wavelength and not checked
        (``pml_max_refinements = 0``); ``overrides`` as for the constructor."""
        overrides.setdefault("sampling", WavenumberSampling(max_refinements=0))
        overrides.setdefault("pml_stretch_wavelengths", 1.0)
        overrides.setdefault("pml_max_refinements", 0)
        return cls(**overrides)

    @property
    def distance_m(self) -> np.ndarray:
        """The distance grid ``0, step, ..., max_distance_m`` (m)."""
        n = int(round(self.max_distance_m / self.distance_step_m))
        return np.linspace(0.0, n * self.distance_step_m, n + 1)

    def bands(self, frequency_hz: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
        """``(lower_hz, upper_hz, indices)`` of the non-empty bands covering ``frequency_hz``."""
        frequency = np.asarray(frequency_hz, dtype=float)
        if frequency.max() > self.band_upper_edges_hz[-1] * (1 + 1e-12):
            raise ValueError(
                f"frequency_hz reaches {frequency.max()} Hz, above the last band edge "
                f"{self.band_upper_edges_hz[-1]} Hz of band_upper_edges_hz"
            )
        result, lower = [], 0.0
        for upper in self.band_upper_edges_hz:
            inside = np.flatnonzero((frequency > lower * (1 + 1e-12)) & (frequency <= upper * (1 + 1e-12)))
            if inside.size:
                result.append((float(frequency[inside].min()), float(upper), inside))
            lower = upper
        return result
