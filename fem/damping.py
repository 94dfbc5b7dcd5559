"""Material damping of the harmonic operator: Rayleigh or hysteretic, graded into the absorbing zone.

Both models are written with per-element damping ratios ``xi_e``, so that the damping matrices
are assembled once per mesh as ``K_xi = sum_e xi_e K_e`` and ``M_xi = sum_e xi_e M_e``:

* **Rayleigh** (viscous), ``C = sum_e xi_e (a1 M_e + b1 K_e)``. The modal damping ratio of
  ``C = a M + b K`` at ``omega`` is ``a / (2 omega) + b omega / 2``; it is linear in (a, b), so
  the coefficients ``(a1, b1)`` are fitted once for a unit target ratio and scaled by ``xi_e``.
  The fit is a least-squares fit of that ratio to 1 over the band, on points equally spaced in
  log-frequency (each octave weighs the same). Over a wide band the realised ratio departs from
  the target (at most where the fit is worst, near the band edges and the centre):
  `rayleigh_ratio` reports it per frequency, and the sweep logs it.
* **Hysteretic**, a complex modulus ``K_e (1 + 2 i xi_e)`` (loss factor ``eta = 2 xi``), whose
  ratio is the same at every frequency; time dependence ``exp(+i omega t)``.

The operator is ``A(omega) = K + c_K(omega) K_xi + c_M(omega) M_xi - omega**2 M`` with
``c_K = i omega b1, c_M = i omega a1`` (Rayleigh) or ``c_K = 2 i, c_M = 0`` (hysteretic).

**Absorbing zone.** The ratio rises from the material's own value at the inner face of the zone
to ``absorbing_damping_ratio`` at the outer, fixed face as ``xi(s) = xi_0 + (xi_max - xi_0)
s**p`` with ``s = depth / thickness``. A smooth start (``p = 2``) keeps the impedance contrast at
the inner face small, so the zone absorbs what enters it instead of reflecting it at its face;
the wave that reaches the fixed face and comes back has crossed the zone twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import check_choice, check_positive, check_range

__all__ = [
    "DampingModel",
    "RayleighCoefficients",
    "absorbing_zone_ratio",
    "fit_rayleigh",
    "rayleigh_ratio",
]

DAMPING_KINDS = ("rayleigh", "hysteretic")


@dataclass(frozen=True)
class RayleighCoefficients:
    """Rayleigh coefficients of ``C = a M + b K``.

    Parameters
    ----------
    mass_coefficient_1_s : float
        ``a`` (1/s).
    stiffness_coefficient_s : float
        ``b`` (s).
    """

    mass_coefficient_1_s: float
    stiffness_coefficient_s: float

    def scaled(self, factor: float) -> "RayleighCoefficients":
        """Coefficients for ``factor`` times the damping ratio."""
        return RayleighCoefficients(factor * self.mass_coefficient_1_s, factor * self.stiffness_coefficient_s)


def rayleigh_ratio(coefficients: RayleighCoefficients, frequency_hz) -> np.ndarray:
    """Damping ratio ``a / (2 omega) + b omega / 2`` that Rayleigh damping gives at each frequency.

    Parameters
    ----------
    coefficients : RayleighCoefficients
    frequency_hz : array_like
        Frequencies, > 0 Hz.

    Returns
    -------
    ndarray
        The realised damping ratio, same shape as ``frequency_hz``.
    """
    f = np.asarray(frequency_hz, dtype=float)
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ValueError(f"frequency_hz must be finite and > 0 Hz, got {frequency_hz!r}")
    omega = 2 * np.pi * f
    return coefficients.mass_coefficient_1_s / (2 * omega) + coefficients.stiffness_coefficient_s * omega / 2


def fit_rayleigh(damping_ratio: float, band_hz: tuple[float, float], *, points: int = 64) -> RayleighCoefficients:
    """Least-squares Rayleigh coefficients for a constant target ratio over a frequency band.

    Parameters
    ----------
    damping_ratio : float
        Target ratio, in [0, 1).
    band_hz : (float, float)
        Band edges ``(f_low, f_high)``, 0 < f_low < f_high, Hz.
    points : int, default: 64
        Number of log-spaced fitting frequencies.

    Returns
    -------
    RayleighCoefficients
        ``(a, b)`` minimising ``sum (a / (2 w) + b w / 2 - xi)**2`` over the fitting points.
    """
    xi = check_range("damping_ratio", damping_ratio, low=0.0, high=1.0, high_open=True)
    return _unit_fit(_check_band(band_hz), points).scaled(xi)


def _unit_fit(band_hz: tuple[float, float], points: int) -> RayleighCoefficients:
    if not isinstance(points, (int, np.integer)) or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points!r}")
    omega = 2 * np.pi * np.geomspace(*band_hz, points)
    design = np.column_stack([1 / (2 * omega), omega / 2])
    (a, b), *_ = np.linalg.lstsq(design, np.ones(points), rcond=None)
    return RayleighCoefficients(float(a), float(b))


def absorbing_zone_ratio(material_ratio, depth_m, thickness_m: float, *, maximum_ratio: float,
                         power: float = 2.0) -> np.ndarray:
    """Damping ratio per element, rising smoothly with depth into the absorbing zone.

    Parameters
    ----------
    material_ratio : array_like
        Material damping ratio of each element (its value in the study area).
    depth_m : array_like
        Depth of each element into the absorbing zone (0 in the study area), m.
    thickness_m : float
        Thickness of the absorbing zone, > 0 m.
    maximum_ratio : float
        Ratio at the outer face of the zone, in [0, 5].
    power : float, default: 2.0
        Exponent ``p`` of the profile ``xi_0 + (xi_max - xi_0) s**p``, >= 1.

    Returns
    -------
    ndarray
        Damping ratio of each element.
    """
    xi0 = np.asarray(material_ratio, dtype=float)
    depth = np.asarray(depth_m, dtype=float)
    thickness = check_positive("thickness_m", thickness_m, unit="m")
    xi_max = check_range("maximum_ratio", maximum_ratio, low=0.0, high=5.0)
    power = check_range("power", power, low=1.0)
    if np.any(depth < 0) or np.any(~np.isfinite(depth)):
        raise ValueError("depth_m must be finite and >= 0 m")
    s = np.clip(depth / thickness, 0.0, 1.0)  # centroids can sit a hair beyond the nominal face
    return xi0 + np.maximum(xi_max - xi0, 0.0) * s**power


@dataclass(frozen=True)
class DampingModel:
    """How damping enters the harmonic operator.

    Parameters
    ----------
    kind : {"rayleigh", "hysteretic"}, default: "rayleigh"
    rayleigh_band_hz : (float, float), default: (5.0, 300.0)
        Band over which the Rayleigh coefficients are fitted, Hz.
    absorbing_damping_ratio : float, default: 1.0
        Damping ratio at the outer face of the absorbing zone, in [0, 5] (above 1 the zone is
        overdamped, which only an absorbing zone may be).
    absorbing_profile_power : float, default: 2.0
        Exponent of the rise of the ratio with depth into the zone, >= 1.
    """

    kind: str = "rayleigh"
    rayleigh_band_hz: tuple[float, float] = (5.0, 300.0)
    absorbing_damping_ratio: float = 1.0
    absorbing_profile_power: float = 2.0

    def __post_init__(self):
        check_choice("damping", self.kind, DAMPING_KINDS)
        object.__setattr__(self, "rayleigh_band_hz", _check_band(self.rayleigh_band_hz))
        check_range("absorbing_damping_ratio", self.absorbing_damping_ratio, low=0.0, high=5.0)
        check_range("absorbing_profile_power", self.absorbing_profile_power, low=1.0)

    @property
    def unit_rayleigh(self) -> RayleighCoefficients:
        """Rayleigh coefficients fitted for a unit damping ratio over the band."""
        return _unit_fit(self.rayleigh_band_hz, 64)

    def operator_coefficients(self, frequency_hz: float) -> tuple[complex, complex]:
        """Coefficients ``(c_K, c_M)`` of ``K_xi`` and ``M_xi`` in the operator at one frequency."""
        f = check_positive("frequency_hz", frequency_hz, unit="Hz")
        (k0, k1), (m0, m1) = self.operator_polynomial()
        omega = 2 * np.pi * f
        return k0 + k1 * omega, m0 + m1 * omega

    def operator_polynomial(self) -> tuple[tuple[complex, complex], tuple[complex, complex]]:
        """``c_K = k0 + k1 omega`` and ``c_M = m0 + m1 omega`` as ``((k0, k1), (m0, m1))``, omega in rad/s.

        Both damping models make the operator a quadratic polynomial in omega (`fem.reduced`).
        """
        if self.kind == "hysteretic":
            return (2j, 0j), (0j, 0j)
        unit = self.unit_rayleigh
        return (0j, 1j * unit.stiffness_coefficient_s), (0j, 1j * unit.mass_coefficient_1_s)

    def realised_ratio(self, target_ratio: float, frequency_hz) -> np.ndarray:
        """Damping ratio this model really gives, per frequency, for a material's target ratio."""
        target = check_range("target_ratio", target_ratio, low=0.0, high=1.0, high_open=True)
        f = np.asarray(frequency_hz, dtype=float)
        if self.kind == "hysteretic":
            return np.full(f.shape, target)
        return target * rayleigh_ratio(self.unit_rayleigh, f)


def _check_band(band_hz) -> tuple[float, float]:
    try:
        low, high = band_hz
    except (TypeError, ValueError):
        raise TypeError(f"rayleigh_band_hz must be a pair (f_low, f_high) in Hz, got {band_hz!r}") from None
    low = check_positive("rayleigh_band_hz[0]", low, unit="Hz")
    high = check_positive("rayleigh_band_hz[1]", high, unit="Hz")
    if not high > low:
        raise ValueError(f"rayleigh_band_hz must have f_low < f_high (Hz), got {band_hz!r}")
    return (low, high)
