"""Input checks shared by the `fem` modules: messages name the parameter, value, range and unit."""

from __future__ import annotations

import math
from numbers import Real

__all__ = ["check_choice", "check_positive", "check_range", "check_pml_max_refinements",
           "check_section_element_order"]


def check_range(name: str, value, *, low: float | None = None, high: float | None = None,
                unit: str = "", low_open: bool = False, high_open: bool = False) -> float:
    """Return ``float(value)`` if it is a finite real within the bounds, else raise.

    Raises
    ------
    TypeError
        If ``value`` is not a real number (booleans are rejected).
    ValueError
        If ``value`` is not finite or lies outside ``[low, high]`` (open ends as requested).
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number{_unit(unit)}, got {value!r} ({type(value).__name__})")
    value = float(value)
    lo = "(" if low_open else "["
    hi = ")" if high_open else "]"
    interval = f"{lo}{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}{hi}"
    bad = not math.isfinite(value)
    if low is not None:
        bad |= value <= low if low_open else value < low
    if high is not None:
        bad |= value >= high if high_open else value > high
    if bad:
        raise ValueError(f"{name} must be in {interval}{_unit(unit)}, got {value!r}")
    return value


def check_positive(name: str, value, *, unit: str = "") -> float:
    """Return ``float(value)`` if it is a finite real > 0, else raise (see `check_range`)."""
    return check_range(name, value, low=0.0, low_open=True, unit=unit)


def check_choice(name: str, value, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of the string ``choices``, else raise ``ValueError``."""
    if not isinstance(value, str) or value not in choices:
        allowed = " | ".join(repr(c) for c in choices)
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


#: Most PML refinements per band of the 2.5D model (each divides the PML's element size by 1.5).
PML_MAX_REFINEMENTS_LIMIT = 6


def check_pml_max_refinements(name: str, value) -> int:
    """Return ``value`` if it is an integer in ``0..PML_MAX_REFINEMENTS_LIMIT``, else raise
    ``ValueError``: the 2.5D PML check's rounds, read by `fem.settings.FemSettings` (site key) and
    `fem.fem25d.Fem25dSettings`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= PML_MAX_REFINEMENTS_LIMIT:
        raise ValueError(f"{name} must be an integer in 0..{PML_MAX_REFINEMENTS_LIMIT} (PML checks per band of "
                         f"the 2.5D model; 0 disables the check), got {value!r}")
    return value


#: Lagrange orders of the 2.5D section's triangles (`fem.fem25d.operators.LAGRANGE_ELEMENTS`).
SECTION_ELEMENT_ORDERS = (1, 2, 3)


def check_section_element_order(name: str, value) -> int:
    """Return ``value`` if it is one of :data:`SECTION_ELEMENT_ORDERS`, else raise ``ValueError``:
    the 2.5D section's Lagrange order, read by `fem.settings.FemSettings` (site key) and
    `fem.fem25d.Fem25dSettings`."""
    if isinstance(value, bool) or not isinstance(value, int) or value not in SECTION_ELEMENT_ORDERS:
        raise ValueError(f"{name} must be 1, 2 or 3 (the 2.5D section's Lagrange order), got {value!r}")
    return value


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""
