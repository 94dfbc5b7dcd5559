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

**Perfectly matched layer** (`CylindricalPML`, ``[model] absorbing = "pml"``), the alternative
to the graded zone in the same place: the radius beyond the study radius and the axial coordinate
beyond the study length are stretched into the complex plane, ``r -> r~ = r + (1 - i) ell
(d_r / L)**3`` and ``z -> z + (1 - i) ell (d_z / L)**3`` (depths ``d`` into a layer of thickness
``L``), the 2.5D model's stretch (`fem.fem25d.pml`: ``beta = 3 ell / L (d / L)**2``, the factor
``1 - i`` and the stretch length ``ell`` from the reflection ``exp(-2 k_P ell)`` of the P
wave at the design frequency: the band's lowest, or its geometric centre, ``[model]
pml_design_frequency``, `pml_design_frequency_hz`). The weak form is the elastic one in the stretched
coordinates: gradients ``grad u J^-1`` and volumes ``det J dV`` with ``J = dx~/dx``, which in the
cylindrical frame is ``diag(s_r, r~/r, s_z)``; ``J`` is symmetric, so the operators stay complex
*symmetric* (PARDISO's ``L D L^T``). The stretch does not depend on frequency: it is fixed per
band, so ``K`` and ``M`` are constant complex matrices and ``A(omega) = K - omega**2 M`` (plus the
material damping, also stretched) keeps the polynomial form of the reduced sweep. The material
ratio is not graded in a PML. The stretch is separable in ``r`` and ``z``, so the corner where both
act is matched too; the lining that runs through the axial layer is stretched along its own
axis, where it is uniform, which a z-stretch matches exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import check_choice, check_positive, check_range

__all__ = [
    "ABSORBING_KINDS",
    "CylindricalPML",
    "DampingModel",
    "RayleighCoefficients",
    "absorbing_zone_ratio",
    "fit_rayleigh",
    "pml_design_frequency_hz",
    "pml_stretch_length_m",
    "rayleigh_ratio",
]

DAMPING_KINDS = ("rayleigh", "hysteretic")
#: What the absorbing zone is (``[model] absorbing``, ``mesh.params.ABSORBING_KINDS``).
ABSORBING_KINDS = ("graded", "pml")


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
    pml_reflection_tolerance : float, default: 0.01
        Where the mesh's zone is a PML (``[model] absorbing = "pml"``): the round-trip reflection
        ``exp(-2 k_P ell)`` of the P wave at the design frequency (`pml_design_frequency_hz`)
        that sets the stretch length ``ell`` (`pml_stretch_length_m`), in (0, 1).
    """

    kind: str = "rayleigh"
    rayleigh_band_hz: tuple[float, float] = (5.0, 300.0)
    absorbing_damping_ratio: float = 1.0
    absorbing_profile_power: float = 2.0
    pml_reflection_tolerance: float = 0.01

    def __post_init__(self):
        check_choice("damping", self.kind, DAMPING_KINDS)
        object.__setattr__(self, "rayleigh_band_hz", _check_band(self.rayleigh_band_hz))
        check_range("absorbing_damping_ratio", self.absorbing_damping_ratio, low=0.0, high=5.0)
        check_range("absorbing_profile_power", self.absorbing_profile_power, low=1.0)
        check_range("pml_reflection_tolerance", self.pml_reflection_tolerance, low=0.0, high=1.0, low_open=True,
                    high_open=True)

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

        Both damping models make the operator a quadratic polynomial in omega (`fem.fem3d.reduced`).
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


@dataclass(frozen=True)
class CylindricalPML:
    """Complex stretch of the radius beyond ``study_radius_m`` and of ``z`` beyond ``study_length_m``.

    Parameters
    ----------
    study_radius_m, study_length_m : float
        Where the layer starts, radially and along the axis, m (> 0).
    thickness_m : float
        Thickness ``L`` of the layer, the same radially and at the end, m (> 0).
    stretch_length_m : float
        ``ell``: the stretch ``(1 - i) ell`` reached at the outer faces, m (>= 0; 0 is no stretch).
    """

    study_radius_m: float
    study_length_m: float
    thickness_m: float
    stretch_length_m: float

    def __post_init__(self):
        check_positive("study_radius_m", self.study_radius_m, unit="m")
        check_positive("study_length_m", self.study_length_m, unit="m")
        check_positive("thickness_m", self.thickness_m, unit="m")
        check_range("stretch_length_m", self.stretch_length_m, low=0.0)

    def _coordinate(self, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Complex offset ``int_0^d beta`` and factor ``1 + (1 - i) beta(d)`` at depths ``d`` (0 outside)."""
        s = np.clip(depth, 0.0, None) / self.thickness_m
        offset = (1 - 1j) * self.stretch_length_m * s**3
        factor = 1 + (1 - 1j) * 3 * self.stretch_length_m / self.thickness_m * s**2
        return offset, factor

    def active(self, points: np.ndarray) -> np.ndarray:
        """Where the stretch acts: ``r > study_radius_m`` or ``z > study_length_m`` at ``points`` (3, ...),
        beyond a round-off margin (1e-9 relative: the nodes a mesher puts on the inner faces)."""
        x, y, z = np.asarray(points, dtype=float)
        return (np.hypot(x, y) > self.study_radius_m * (1 + 1e-9)) | (z > self.study_length_m * (1 + 1e-9))

    def jacobian(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``J^-1`` (3, 3, ...) and ``det J`` (...) of the stretch ``x -> x~`` at ``points`` (3, ...).

        ``J = s_r e_r e_r^T + (r~ / r) e_t e_t^T + s_z e_z e_z^T`` with ``e_r = (x, y, 0) / r`` and
        ``e_t = (-y, x, 0) / r``; the identity where the stretch does not act.
        """
        x, y, z = np.asarray(points, dtype=float)
        r = np.hypot(x, y)
        offset_r, s_r = self._coordinate(r - self.study_radius_m)
        _, s_z = self._coordinate(z - self.study_length_m)
        safe = np.where(r > 0, r, 1.0)
        s_t = 1 + offset_r / safe  # r~ / r (the offset vanishes inside the study radius)
        cos, sin = np.where(r > 0, x / safe, 1.0), np.where(r > 0, y / safe, 0.0)
        inv_r, inv_t = 1 / s_r, 1 / s_t
        inverse = np.zeros((3, 3) + x.shape, dtype=complex)
        inverse[0, 0] = inv_r * cos**2 + inv_t * sin**2
        inverse[1, 1] = inv_r * sin**2 + inv_t * cos**2
        inverse[0, 1] = inverse[1, 0] = (inv_r - inv_t) * cos * sin
        inverse[2, 2] = 1 / s_z
        return inverse, s_r * s_t * s_z


def pml_design_frequency_hz(choice: str, *, band_min_hz: float, band_max_hz: float) -> float:
    """The frequency whose P wave a band's PML stretch is designed for, Hz.

    ``choice`` is ``[model] pml_design_frequency``: ``"lowest"``, the band's lowest frequency (the
    weakest stretch that meets the tolerance everywhere in the band, since ``k_P ell`` grows with
    frequency), or ``"centre"``, the band's geometric centre ``sqrt(f_low f_high)``: a stretch
    ``sqrt(f_high / f_low)`` times weaker, which the layer's elements still resolve at the
    band's highest frequency, where the lowest frequency's stretch makes the field decay within
    the first element and the discrete layer reflects (measured, docs/fem.md "Absorbing zone:
    measured").
    """
    from mesh.params import PML_DESIGN_FREQUENCIES

    check_choice("model.pml_design_frequency", choice, PML_DESIGN_FREQUENCIES)
    low = check_positive("band_min_hz", band_min_hz, unit="Hz")
    high = check_positive("band_max_hz", band_max_hz, unit="Hz")
    if high < low:
        raise ValueError(f"band_max_hz = {high:g} Hz is below band_min_hz = {low:g} Hz: a band needs "
                         "f_low <= f_high")
    return low if choice == "lowest" else float(np.sqrt(low * high))


def pml_stretch_length_m(tolerance: float, *, design_frequency_hz: float, fastest_p_wave_speed_m_s: float) -> float:
    """The weakest stretch length whose round-trip reflection ``exp(-2 k_P ell)`` of the P wave at
    ``design_frequency_hz`` meets ``tolerance`` (`fem.fem25d.pml.stretch_length_for_reflection`), m."""
    from .fem25d.pml import stretch_length_for_reflection

    f = check_positive("design_frequency_hz", design_frequency_hz, unit="Hz")
    c = check_positive("fastest_p_wave_speed_m_s", fastest_p_wave_speed_m_s, unit="m/s")
    return stretch_length_for_reflection(float(tolerance), 2 * np.pi * f / c)
