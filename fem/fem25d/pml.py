"""Perfectly matched layer for the 2.5D cross-section: complex coordinate stretching.

Outside the inner region ``0 <= x <= x0``, ``y0 <= y <= y1`` the coordinates are stretched,
``x -> x + (1 - i) * int_x0^x beta(s) ds`` (and likewise in ``y`` above and below), with
``beta(d) = 3 * ell / L * (d / L)**2`` at depth ``d`` into a layer of thickness ``L``, so that
``int_0^L beta = ell``, the *stretch length*.

Why the factor ``1 - i``. With time dependence ``exp(+i w t)`` an outgoing or decaying field in the
section behaves as ``exp(-i q x)`` with ``q = |q| exp(i phi)``, ``-pi/2 <= phi <= 0``: ``phi = 0`` is a
propagating wave, ``phi = -pi/2`` an evanescent one. In 2.5D both matter: for an axial
wavenumber ``k`` the in-plane wavenumber is ``q = sqrt(k_c**2 - k**2)`` (``k_c`` the P or S
wavenumber), propagating for ``k < k_c`` and evanescent above. Through the stretch the field picks
up ``exp(-i q (1 - i) ell)``, whose modulus is ``exp(-sqrt(2) |q| ell sin(pi/4 - phi))``: at least
``exp(-|q| ell)`` for every ``phi`` in the range. A purely imaginary stretch (the classical PML)
leaves evanescent waves untouched, and near the branch points ``k ~ k_c`` these reach the fixed
outer edge of a small domain at low frequency; the real part of the stretch takes care of them.

How strong a stretch: by the reflection it lets through. A propagating wave crossing the
layer and back returns with ``|R| = exp(-2 |q| ell)``; the longest wave to absorb is the P wave at
normal incidence at the band's lowest frequency (``q = k_P``, the fastest soil), so
:func:`stretch_length_for_reflection` gives the *weakest* stretch whose estimated reflection
``exp(-2 k_P ell)`` meets a tolerance: ``ell = ln(1 / tol) / (2 k_P)`` (0.37 ``lambda_P`` for 1 %).
Every other wave of the band (higher frequency, shorter wavelength, or evanescent) loses more.
Not stronger: at a fixed thickness and element count a stronger stretch makes the field inside
the layer vary faster than its elements resolve, and the discrete layer reflects what the
continuous one would absorb. Measured on the lined Turin tunnel at 1-2 Hz against the
pipe-in-pipe solution (``docs/fem25d.md``): the earlier fixed ``1 lambda_P`` in 4 m and 8
elements left the far field 5 % low, 0.37 ``lambda_P`` brings it within about 1 %. The stretch is
frequency-independent within a band, so the operators are assembled once per band (the
attenuation grows with frequency across the band).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PerfectlyMatchedLayer", "stretch_length_for_reflection"]


@dataclass(frozen=True)
class PerfectlyMatchedLayer:
    """Stretching of the half section outside its inner region.

    Parameters
    ----------
    x_start_m : float
        The layer starts at ``x = x_start_m`` (right side).
    y_bottom_m, y_top_m : float
        The layer starts below ``y_bottom_m`` and above ``y_top_m``.
    thickness_m : float
        Thickness ``L`` of the layer on each side.
    stretch_length_m : float
        ``ell = int_0^L beta``; 0 disables the stretch (a fixed outer boundary).
    """

    x_start_m: float
    y_bottom_m: float
    y_top_m: float
    thickness_m: float
    stretch_length_m: float

    def __post_init__(self) -> None:
        if not self.thickness_m > 0:
            raise ValueError(f"thickness_m must be > 0 m, got {self.thickness_m} m")
        if not self.stretch_length_m >= 0:
            raise ValueError(f"stretch_length_m must be >= 0 m, got {self.stretch_length_m} m")

    def _factor(self, depth: np.ndarray) -> np.ndarray:
        d = np.clip(depth, 0.0, None) / self.thickness_m
        beta = 3 * self.stretch_length_m / self.thickness_m * d**2
        return 1 + (1 - 1j) * beta

    def stretch(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stretch factors ``s_x = dx~/dx`` and ``s_y = dy~/dy`` at points ``(x, y)``."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        s_x = self._factor(x - self.x_start_m)
        s_y = self._factor(np.maximum(y - self.y_top_m, self.y_bottom_m - y))
        return s_x, s_y



def stretch_length_for_reflection(tolerance: float, wavenumber_rad_m: float) -> float:
    """The weakest stretch length ``ell`` (m) with ``exp(-2 k ell) <= tolerance`` for the wavenumber ``k``.

    Parameters
    ----------
    tolerance : float
        Largest reflection of the longest wave, in (0, 1).
    wavenumber_rad_m : float
        Its wavenumber (rad/m), > 0: the P wavenumber of the fastest soil at the band's lowest frequency.
    """
    if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
        raise ValueError(f"tolerance must be in (0, 1) (reflection coefficient), got {tolerance!r}")
    if not (isinstance(wavenumber_rad_m, (int, float)) and wavenumber_rad_m > 0 and math.isfinite(wavenumber_rad_m)):
        raise ValueError(f"wavenumber_rad_m must be a finite number > 0 rad/m, got {wavenumber_rad_m!r}")
    return math.log(1 / tolerance) / (2 * wavenumber_rad_m)
