r"""Green's function of a layered, damped elastic half-space: the independent reference of issue 13.

The steady-state vertical displacement of horizontal layers over a half-space (free surface on
top) due to a unit vertical harmonic force buried at a depth, by the exact stiffness-matrix method
(Kausel & Roesset, BSSA 71, 1981; Kausel, *Fundamental solutions in elastodynamics*, 2006, ch. 10).
It imports nothing from ``fem`` or ``mesh``: the 2.5D finite-element model is checked against it.
The method, its conventions and its measured accuracy are in ``docs/halfspace.md``.

Use
---
>>> soil = [Layer(5.0, 150.0, 0.35, 1800.0, 0.03), Layer(None, 400.0, 0.3, 2000.0, 0.02)]
>>> h = layered_halfspace_receptance(soil, source_depth_m=12.0, frequency_hz=[10.0, 50.0],
...     receiver_offset_m=[0.0, 20.0], receiver_depth_m=[12.0, 0.0], distance_m=[0.0, 5.0],
...     footprint_width_m=0.3, footprint_length_m=0.2)
>>> h.shape   # (frequency, receiver, distance), m/N
(2, 2, 2)

Conventions (``docs/interfaces.md``): time dependence ``exp(+i omega t)``; hysteretic damping
multiplies both moduli by ``1 + 2 i xi`` (as ``fem.fem25d.model.Material``); SI units; receptance
in m/N, the same whether force and displacement are both taken up or both down. Receiver ``j``
is at transverse horizontal offset ``x_j`` and depth ``z_j``; the load acts at ``x = 0``, depth
``z_s``, and ``distance_m`` is the longitudinal (axial) horizontal distance from it.

Method
------
The stiffness-matrix method rather than the thin-layer method: it is exact for any layer
thickness at any frequency, with no sub-layers to refine and no absorbing base to justify.
In the horizontal wavenumber domain (``f(k) = \iint f(x, y) e^{+i(k_x x + k_y y)} dx dy``, fields
``e^{-i k x}`` outgoing) a vertical force only excites P-SV waves, and in the direction of
``\mathbf k`` the problem is plane strain with wavenumber ``k = |\mathbf k|``. Each homogeneous
slab between consecutive *nodes* (the free surface, the layer interfaces, the source and receiver
depths) has the exact 4x4 dynamic stiffness ``K = P D^{-1}`` relating the external tractions on
its faces to their displacements; ``D`` and ``P`` hold the displacements and tractions of the four
plane waves (P and S, down- and up-going), each normalised at the face it leaves so that only
``exp(-nu h)``, never ``exp(+nu h)``, appears; the half-space below the last node adds
``-T_d M_d^{-1}``. The assembled block-tridiagonal system is solved for a unit vertical traction at
the source node, for all wavenumbers at once (batched ``numpy.linalg.solve``). The vertical
displacement at horizontal distance ``R`` is the Hankel transform

.. math::  w(R) = \frac{1}{2\pi}\int_0^\infty \tilde w(k)\, J_0(kR)\, k\, dk .

Singular parts in closed form. A receiver in the source's layer gets the full-space (Stokes)
solution of that layer's material from :mod:`coupling.greens`, and the integral carries only the
remainder ``\tilde w - \tilde w_{full}`` (the waves reflected by the surface and the interfaces),
which decays like ``exp(-k delta)``, ``delta`` the shortest reflected vertical path. A surface load
seen on the surface gets Boussinesq's static ``(1 - nu)/(2 pi mu R)`` (``\tilde w \to (1-nu)/(mu k)``)
and the integral carries the rest (``O(k^{-3})``). Elsewhere the integrand decays like
``exp(-k |z - z_s|)``.

Quadrature. ``[0, 2 omega/min(V_s)]`` holds every branch point and every pole (the Rayleigh and
layer modes, off the real axis by the damping); beyond it the integrand only decays. The range
``[0, k_max]`` (``k_max`` where ``exp(-k delta)`` falls below ``1e-13``; ``60 omega/min(V_s)``
surface to surface, with the ``c_2 / k^3`` tail added in closed form) is cut at the branch points
into panels of at most 6 periods of ``J_0`` at the farthest radius, each integrated by 16-point
Gauss-Legendre on its two halves (3 periods each: ``exp(i k R)`` to 1e-14). The panels holding
half the estimated error (the 16-point rule on the panel against that on its halves) are halved
until the errors sum to ``rtol`` of ``\int |k \tilde w|`` over the wave range, per receiver depth,
round-off aside. The transform is summed at the needed radii, or, when they outnumber the points
of a uniform radial grid of step ``radial_step / k_top`` (``k_top`` the slowest surface wave's
wavenumber or ``10 / delta``), on that grid and interpolated by a quintic spline.

Footprint load. A unit force spread uniformly over ``W`` (across, x) by ``L`` (along, z) in the
horizontal plane of the source. A receiver on the load line (``x = 0``, source depth) returns the
displacement averaged over a receiving footprint of the same size (the invert receptance of the
FEM); any other receiver is a point. Both averages are Gauss-Legendre on the weights of
:func:`coupling.greens.stokes_soil_frf` (the footprint-overlap weight for the footprint pair, the
uniform weight over the source for a point), whose closed-form Kelvin parts handle the direct
field; the reflected remainder is smooth on the footprint scale.

Not modelled: horizontal loads or displacements; the static limit ``f = 0`` (use a low frequency:
the ``exp(-nu h)`` basis needs ``omega > 0``); a source exactly on an interface below the surface.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import interpolate, special
from tqdm.auto import tqdm

from .greens import (FullSpace, _gauss_pieces, _mean_inverse_distance, _point_kelvin_moments,
                     _positive, stokes_green, stokes_soil_frf)
from .soil_frf import SoilFRF

__all__ = ["Layer", "layered_halfspace_receptance", "layered_soil_frf", "rayleigh_wave_speed_m_s"]

logger = logging.getLogger(__name__)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_TAIL = 30.0              # exp(-30) ~ 1e-13: where the evanescent integrand is cut
_WAVE_RANGE = 2.0         # k up to 2 omega / min(V_s) holds every pole and branch point
_MAX_NODES = 400_000      # wavenumbers per frequency before the refinement gives up
_BESSEL_PERIODS = 6       # longest initial panel, in periods of J0 at the farthest radius


@dataclass(frozen=True)
class Layer:
    """One horizontal layer of the soil profile, or the half-space below the last layer.

    Parameters
    ----------
    thickness_m : float or None
        Thickness in m, > 0; ``None`` for the half-space (the last entry of a profile, and only it).
    shear_wave_speed_m_s : float
        Shear-wave speed ``V_s`` in m/s, > 0 (undamped).
    poisson_ratio : float
        Poisson's ratio, in (-1, 0.5).
    density_kg_m3 : float
        Mass density in kg/m^3, > 0.
    damping_ratio : float
        Hysteretic damping ratio ``xi``, in (0, 0.5): both moduli times ``1 + 2 i xi``. It must be
        > 0 because the wavenumber integral runs along the real axis, where undamped poles lie.
    """

    thickness_m: float | None
    shear_wave_speed_m_s: float
    poisson_ratio: float
    density_kg_m3: float
    damping_ratio: float

    def __post_init__(self) -> None:
        h = self.thickness_m
        if h is not None and (isinstance(h, bool) or not isinstance(h, (int, float))
                              or not math.isfinite(h) or h <= 0):
            raise ValueError(f"thickness_m must be > 0 m, or None for the half-space, got {h!r}")
        _positive("shear_wave_speed_m_s", self.shear_wave_speed_m_s, "m/s")
        _positive("density_kg_m3", self.density_kg_m3, "kg/m^3")
        nu = self.poisson_ratio
        if isinstance(nu, bool) or not isinstance(nu, (int, float)) or not -1.0 < nu < 0.5:
            raise ValueError(f"poisson_ratio must be in (-1, 0.5) (dimensionless), got {nu!r}")
        xi = self.damping_ratio
        if isinstance(xi, bool) or not isinstance(xi, (int, float)) or not 0.0 < xi < 0.5:
            raise ValueError(f"damping_ratio must be in (0, 0.5) (dimensionless), got {xi!r}: the "
                             "wavenumber integral needs damping (use e.g. 0.001 for a nearly "
                             "elastic soil)")

    @property
    def compressional_wave_speed_m_s(self) -> float:
        """``V_p = V_s sqrt(2 (1 - nu) / (1 - 2 nu))`` in m/s (undamped)."""
        return self.full_space().compressional_wave_speed_m_s

    @property
    def shear_modulus_pa(self) -> complex:
        """``mu* = rho V_s^2 (1 + 2 i xi)`` in Pa."""
        return self.full_space().shear_modulus_pa

    @property
    def p_wave_modulus_pa(self) -> complex:
        """``(lambda + 2 mu)* = rho V_p^2 (1 + 2 i xi)`` in Pa."""
        return self.shear_modulus_pa * (self.compressional_wave_speed_m_s / self.shear_wave_speed_m_s) ** 2

    def full_space(self) -> FullSpace:
        """The same material as a :class:`coupling.greens.FullSpace` (``loss_factor = 2 xi``)."""
        return FullSpace(self.shear_wave_speed_m_s, self.poisson_ratio, self.density_kg_m3,
                         2 * self.damping_ratio)


def rayleigh_wave_speed_m_s(shear_wave_speed_m_s: float, poisson_ratio: float) -> float:
    """Rayleigh-wave speed of an undamped homogeneous half-space, m/s.

    The real root in ``(0, 1)`` of the Rayleigh equation in ``eta^2 = (c/V_s)^2``
    (Achenbach, *Wave propagation in elastic solids*, 1973, chapter 5),
    ``eta^6 - 8 eta^4 + (24 - 16 kappa^2) eta^2 - 16 (1 - kappa^2) = 0``,
    ``kappa^2 = V_s^2 / V_p^2 = (1 - 2 nu) / (2 (1 - nu))``. With hysteretic damping the speed is
    ``c_R sqrt(1 + 2 i xi)`` exactly, since every modulus carries the same factor.
    """
    layer = Layer(1.0, shear_wave_speed_m_s, poisson_ratio, 1.0, 0.01)  # validates the inputs
    kappa2 = (1 - 2 * poisson_ratio) / (2 * (1 - poisson_ratio))
    roots = np.roots([1.0, -8.0, 24.0 - 16.0 * kappa2, -16.0 * (1.0 - kappa2)])
    real = [r.real for r in roots if abs(r.imag) < 1e-12 and 0.0 < r.real < 1.0]
    if len(real) != 1:  # pragma: no cover - the cubic has exactly one root in (0, 1) for nu < 0.5
        raise ArithmeticError(f"Rayleigh equation has {len(real)} roots in (0, 1) for nu={poisson_ratio}")
    return layer.shear_wave_speed_m_s * math.sqrt(real[0])


# ---------------------------------------------------------------------- the soil profile

@dataclass(frozen=True)
class _Profile:
    layers: tuple[Layer, ...]
    tops_m: np.ndarray      # depth of the top of each layer, (n,), tops_m[0] = 0

    def index(self, depth_m: float) -> int:
        """The layer holding ``depth_m`` (an interface belongs to the layer below it)."""
        return int(np.searchsorted(self.tops_m, depth_m, side="right") - 1)

    def bounds(self, i: int) -> tuple[float, float]:
        top = float(self.tops_m[i])
        bottom = float(self.tops_m[i + 1]) if i + 1 < len(self.layers) else math.inf
        return top, bottom


def _profile(layers) -> _Profile:
    if isinstance(layers, Layer) or not isinstance(layers, Sequence) or len(layers) == 0:
        raise TypeError(f"layers must be a non-empty sequence of Layer (the last one the "
                        f"half-space, thickness_m=None), got {layers!r}")
    for i, layer in enumerate(layers):
        if not isinstance(layer, Layer):
            raise TypeError(f"layers[{i}] must be a Layer, got {type(layer).__name__}")
        last = i == len(layers) - 1
        if last and layer.thickness_m is not None:
            raise ValueError(f"layers[{i}] (the last) must be the half-space, thickness_m=None, got "
                             f"thickness_m={layer.thickness_m!r} m; append Layer(None, ...) below it")
        if not last and layer.thickness_m is None:
            raise ValueError(f"layers[{i}] has thickness_m=None but only the last layer may be the "
                             f"half-space; give it a thickness in m or move it last")
    thickness = [layer.thickness_m for layer in layers[:-1]]
    return _Profile(tuple(layers), np.concatenate([[0.0], np.cumsum(thickness)]))


# ---------------------------------------------------------------------- wavenumber domain

def _waves(layer: Layer, omega: float, k: np.ndarray):
    """Displacement and traction matrices of the P-SV plane waves, each ``(nk, 2, 2)``.

    Rows ``(u, w)`` (horizontal, vertical down) or ``(sigma_xz, sigma_zz)``; columns ``(P, S)``.
    Potentials ``phi, psi ~ exp(-i k x -+ nu z)``, ``u = phi_x - psi_z``, ``w = phi_z + psi_x``;
    ``nu = sqrt(k^2 - k_c^2)`` with ``Re nu > 0`` (down-going waves ``exp(-nu z)`` decay).
    """
    mu = layer.shear_modulus_pa
    rho_w2 = layer.density_kg_m3 * omega**2
    nu_p = np.sqrt(k**2 - rho_w2 / layer.p_wave_modulus_pa)
    nu_s = np.sqrt(k**2 - rho_w2 / mu)
    ik = 1j * k
    c = 2 * k**2 - rho_w2 / mu          # 2 k^2 - k_s^2
    md = np.stack([np.stack([-ik, nu_s], -1), np.stack([-nu_p, -ik], -1)], -2)
    mu_ = np.stack([np.stack([-ik, -nu_s], -1), np.stack([nu_p, -ik], -1)], -2)
    td = mu * np.stack([np.stack([2 * ik * nu_p, -c], -1), np.stack([c, 2 * ik * nu_s], -1)], -2)
    tu = mu * np.stack([np.stack([-2 * ik * nu_p, -c], -1), np.stack([c, -2 * ik * nu_s], -1)], -2)
    return nu_p, nu_s, md, mu_, td, tu


def _slab_stiffness(layer: Layer, omega: float, k: np.ndarray, thickness_m: float) -> np.ndarray:
    """Exact dynamic stiffness ``(nk, 4, 4)`` of a slab: tractions on (top, bottom) per (u, w)."""
    nu_p, nu_s, md, mu_, td, tu = _waves(layer, omega, k)
    e = np.stack([np.exp(-nu_p * thickness_m), np.exp(-nu_s * thickness_m)], -1)[..., None, :]
    d = np.block([[md, mu_ * e], [md * e, mu_]])
    p = np.block([[-td, -tu * e], [td * e, tu]])
    # K = P D^-1, i.e. K^T = solve(D^T, P^T)
    return np.swapaxes(np.linalg.solve(np.swapaxes(d, -1, -2), np.swapaxes(p, -1, -2)), -1, -2)


def _halfspace_stiffness(layer: Layer, omega: float, k: np.ndarray, *, below: bool = True) -> np.ndarray:
    """Stiffness ``(nk, 2, 2)`` of a half-space below (or above) a horizontal face."""
    _, _, md, mu_, td, tu = _waves(layer, omega, k)
    if below:   # down-going waves, outward normal -z: traction -T_d a, K = -T_d M_d^-1
        return -np.swapaxes(np.linalg.solve(np.swapaxes(md, -1, -2), np.swapaxes(td, -1, -2)), -1, -2)
    return np.swapaxes(np.linalg.solve(np.swapaxes(mu_, -1, -2), np.swapaxes(tu, -1, -2)), -1, -2)


def _layered_response(profile: _Profile, omega: float, k: np.ndarray, source_depth_m: float,
                      depths_m: np.ndarray) -> np.ndarray:
    """Vertical displacement ``(nk, nz)`` at ``depths_m`` for a unit vertical traction at the source."""
    nodes = np.unique(np.concatenate([profile.tops_m, [source_depth_m], depths_m]))
    n = nodes.size
    k_global = np.zeros(k.shape + (2 * n, 2 * n), dtype=complex)
    for i in range(n - 1):
        layer = profile.layers[profile.index(0.5 * (nodes[i] + nodes[i + 1]))]
        k_global[..., 2 * i:2 * i + 4, 2 * i:2 * i + 4] += _slab_stiffness(
            layer, omega, k, nodes[i + 1] - nodes[i])
    k_global[..., -2:, -2:] += _halfspace_stiffness(profile.layers[-1], omega, k)
    force = np.zeros(2 * n, dtype=complex)
    force[2 * int(np.searchsorted(nodes, source_depth_m)) + 1] = 1.0
    u = np.linalg.solve(k_global, np.broadcast_to(force, k.shape + (2 * n,))[..., None])[..., 0]
    return u[..., 2 * np.searchsorted(nodes, depths_m) + 1]


def _full_space_response(layer: Layer, omega: float, k: np.ndarray, offset_m: float) -> np.ndarray:
    """Vertical displacement ``(nk,)`` of the full space at ``offset_m`` below (> 0) or above the force.

    The force's plane joins the half-spaces below and above it: ``u_0 = (K_below + K_above)^-1 f``,
    then the down-going (or up-going) waves carry ``u_0`` to the receiver.
    """
    nu_p, nu_s, md, mu_, _, _ = _waves(layer, omega, k)
    stiffness = _halfspace_stiffness(layer, omega, k) + _halfspace_stiffness(layer, omega, k, below=False)
    u0 = np.linalg.solve(stiffness, np.broadcast_to(np.array([0.0, 1.0 + 0j]), k.shape + (2,))[..., None])
    m = md if offset_m >= 0 else mu_
    e = np.stack([np.exp(-nu_p * abs(offset_m)), np.exp(-nu_s * abs(offset_m))], -1)[..., :, None]
    return (m @ (np.linalg.solve(m, u0) * e))[..., 1, 0]


# ---------------------------------------------------------------------- receiver groups

@dataclass(frozen=True)
class _Group:
    """Receivers at one depth: what the wavenumber integral carries and how far it must run."""

    depth_m: float
    singular: str           # "stokes" (same layer as the source), "boussinesq" (both on the surface), ""
    decay_m: float          # delta: the remainder decays like exp(-k delta) (0: algebraically)


def _group(profile: _Profile, source_depth_m: float, depth_m: float) -> _Group:
    if source_depth_m == 0.0:
        if depth_m == 0.0:
            return _Group(depth_m, "boussinesq", 0.0)
        return _Group(depth_m, "", depth_m)
    top, bottom = profile.bounds(profile.index(source_depth_m))
    if top <= depth_m <= bottom:   # the source's layer, its faces included
        decay = min(source_depth_m + depth_m - 2 * top, 2 * bottom - source_depth_m - depth_m)
        return _Group(depth_m, "stokes", decay)
    return _Group(depth_m, "", abs(depth_m - source_depth_m))


# ---------------------------------------------------------------------- wavenumber quadrature

def _panel_nodes(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    half = 0.5 * (b - a)
    return (0.5 * (a + b))[:, None] + half[:, None] * _GL_X, half[:, None] * _GL_W


def _integrate(integrand, breaks: np.ndarray, max_panel: np.ndarray, wave_end: float, rtol: float,
               k_low: float):
    """Globally adaptive Gauss-Legendre over ``[breaks[0], breaks[-1]]`` of a vector integrand.

    ``integrand(k)`` returns ``(remainder, total)``, each ``k.shape + (ng,)``: the quantity to
    integrate and the one whose absolute integral over ``[0, wave_end]`` sets the scale per
    column (or the remainder's absolute integral, if larger). ``max_panel[i]`` is the longest
    initial panel between ``breaks[i]`` and ``breaks[i + 1]``. Each panel's error is the
    difference of the 16-point rule on it and on its two halves (whose sum is kept); the panels
    holding half the estimated error are halved until the sum of the errors, relative to the
    scale, is below ``rtol``. Round-off is not counted as error: that of the total, of which the
    remainder is a difference, and that of the slab matrices, whose P and S columns grow parallel
    as ``k`` passes the smallest body wavenumber ``k_low`` (relative ``~ eps (k / k_low)^2``).
    Returns the accepted nodes, weights and remainder values, flat.
    """
    edges = []
    for lo, hi, longest in zip(breaks[:-1], breaks[1:], max_panel):
        m = max(1, math.ceil((hi - lo) / longest))
        edges.append(np.linspace(lo, hi, m + 1)[:-1])
    a = np.concatenate(edges)
    b = np.append(a[1:], breaks[-1])
    k, w = _panel_nodes(a, b)
    coarse, total = integrand(k)
    wave = (k < wave_end)[..., None]
    scale = np.maximum(np.sum(np.abs(w[..., None] * total) * wave, axis=(0, 1)),
                       np.sum(np.abs(w[..., None] * coarse), axis=(0, 1)))
    scale = np.where(scale > 0, scale, 1.0)
    eps = np.finfo(float).eps

    def refine(a, b, coarse, w):
        """Halves of each panel, and the error of the coarse rule against them."""
        mid = 0.5 * (a + b)
        kl, wl = _panel_nodes(a, mid)
        kr, wr = _panel_nodes(mid, b)
        left, left_total = integrand(kl)
        right, right_total = integrand(kr)
        fine = np.einsum("pn,png->pg", wl, left) + np.einsum("pn,png->pg", wr, right)
        size = np.einsum("pn,png->pg", wl, np.abs(left_total)) + \
            np.einsum("pn,png->pg", wr, np.abs(right_total))
        noise = 100 * eps * (1 + (b / k_low) ** 2)[:, None] * size
        difference = np.abs(fine - np.einsum("pn,png->pg", w, coarse))
        error = np.max(np.maximum(difference - noise, 0.0) / scale, axis=-1)
        return (mid, np.stack([kl, kr], 1), np.stack([wl, wr], 1), np.stack([left, right], 1), error)

    mid, kk, ww, values, error = refine(a, b, coarse, w)
    count = 3 * k.size
    while error.sum() > rtol:
        order = np.argsort(error)[::-1]
        cut = int(np.searchsorted(np.cumsum(error[order]), 0.5 * error.sum())) + 1
        split = np.zeros(error.size, dtype=bool)
        split[order[:cut]] = True
        a_new = np.concatenate([a[split], mid[split]])
        b_new = np.concatenate([mid[split], b[split]])
        coarse_new = np.concatenate([values[split, 0], values[split, 1]])
        w_new = np.concatenate([ww[split, 0], ww[split, 1]])
        parts = refine(a_new, b_new, coarse_new, w_new)
        count += 2 * parts[1].shape[0] * parts[1].shape[2]
        keep = ~split
        a, b = np.concatenate([a[keep], a_new]), np.concatenate([b[keep], b_new])
        mid, kk, ww, values, error = (np.concatenate([old[keep], new])
                                      for old, new in zip((mid, kk, ww, values, error), parts))
        if count > _MAX_NODES and error.sum() > rtol:
            raise ArithmeticError(
                f"wavenumber integral not converged to rtol={rtol:g} with {count} wavenumbers "
                f"(estimated relative error {error.sum():.3g}); raise rtol or the damping_ratio "
                "of the layers")
    return kk.reshape(-1), ww.reshape(-1), values.reshape(-1, values.shape[-1])


# ---------------------------------------------------------------------- public entry point

def _array(name: str, value, *, unit: str, bound: str = ">= 0") -> np.ndarray:
    """A non-empty 1-D float array of finite values ``> 0``, ``>= 0`` or of any sign (``bound``)."""
    try:
        array = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be numbers in {unit}, got {value!r}") from exc
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array in {unit}, got shape {array.shape}")
    bad = ~np.isfinite(array) | {"> 0": array <= 0, ">= 0": array < 0, "any": False}[bound]
    if np.any(bad):
        condition = "finite" if bound == "any" else f"finite and {bound} {unit}"
        raise ValueError(f"{name} must be {condition}, got {float(array[bad][0])!r} {unit}")
    return array


def layered_halfspace_receptance(
    layers: Sequence[Layer],
    *,
    source_depth_m: float,
    frequency_hz,
    receiver_offset_m,
    receiver_depth_m,
    distance_m,
    footprint_width_m: float = 0.0,
    footprint_length_m: float = 0.0,
    rtol: float = 1e-8,
    quadrature_order: int = 8,
    radial_step: float = 0.5,
    progress: bool = False,
) -> np.ndarray:
    """Vertical receptance of a layered half-space to a buried vertical load, m/N.

    Parameters
    ----------
    layers : sequence of Layer
        From the free surface down; the last is the half-space (``thickness_m=None``).
    source_depth_m : float
        Depth of the load below the free surface, m, >= 0 (not on an interface below the surface).
    frequency_hz : array_like, shape (nf,)
        Frequencies in Hz, > 0.
    receiver_offset_m, receiver_depth_m : array_like, shape (nr,)
        Transverse horizontal offset of each receiver from the load line (m, any sign) and its
        depth below the free surface (m, >= 0).
    distance_m : array_like, shape (nd,)
        Longitudinal horizontal distances from the load, m, >= 0.
    footprint_width_m, footprint_length_m : float, default: 0.0
        The load's footprint across (x) and along (z), m: both 0 (a point force) or both > 0.
        With a footprint, a receiver at offset 0 and the source depth is the footprint average
        (the invert receptance); other receivers on the footprint's plane must lie off its strip.
    rtol : float, default: 1e-8
        Tolerance of the adaptive wavenumber quadrature, relative to the integrand's scale.
    quadrature_order : int, default: 8
        Gauss-Legendre points per linear piece of the footprint averages of the reflected field.
    radial_step : float, default: 0.5
        Step of the radial grid of the spline, times the largest significant wavenumber (the
        slowest surface wave's, or ``10 / delta``), rad; 0 evaluates ``J0`` at every radius.
    progress : bool, default: False
        Show a progress bar over frequencies.

    Returns
    -------
    numpy.ndarray, complex, shape (nf, nr, nd)
        Vertical displacement per unit vertical force, m/N.
    """
    profile = _profile(layers)
    if isinstance(source_depth_m, bool) or not isinstance(source_depth_m, (int, float)) \
            or not math.isfinite(source_depth_m) or source_depth_m < 0:
        raise ValueError(f"source_depth_m must be a finite number >= 0 m, got {source_depth_m!r}")
    source_depth_m = float(source_depth_m)
    if source_depth_m > 0 and np.any(profile.tops_m == source_depth_m):
        raise ValueError(f"source_depth_m={source_depth_m} m lies on a layer interface (tops at "
                         f"{profile.tops_m.tolist()} m); move it into a layer, e.g. by 1 cm")
    frequency = _array("frequency_hz", frequency_hz, unit="Hz", bound="> 0")
    offset = _array("receiver_offset_m", receiver_offset_m, unit="m", bound="any")
    depth = _array("receiver_depth_m", receiver_depth_m, unit="m")
    if offset.shape != depth.shape:
        raise ValueError(f"receiver_offset_m and receiver_depth_m must have one value per receiver, "
                         f"got shapes {offset.shape} and {depth.shape}")
    distance = _array("distance_m", distance_m, unit="m")
    for name, value in (("footprint_width_m", footprint_width_m), ("footprint_length_m", footprint_length_m)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0 m, got {value!r}")
    width, length = float(footprint_width_m), float(footprint_length_m)
    if (width > 0) != (length > 0):
        raise ValueError(f"footprint_width_m and footprint_length_m must both be 0 (point force) or "
                         f"both > 0 m, got {width!r} m and {length!r} m")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 1e-13 <= rtol <= 1e-2:
        raise ValueError(f"rtol must be in [1e-13, 1e-2] (relative), got {rtol!r}")
    if isinstance(quadrature_order, bool) or not isinstance(quadrature_order, int) or quadrature_order < 2:
        raise ValueError(f"quadrature_order must be an integer >= 2, got {quadrature_order!r}")
    if isinstance(radial_step, bool) or not isinstance(radial_step, (int, float)) \
            or not 0 <= radial_step <= 1:
        raise ValueError(f"radial_step must be in [0, 1] rad (0: no spline), got {radial_step!r}")

    footprint = width > 0
    on_plane = depth == source_depth_m
    invert = on_plane & (offset == 0.0) & footprint
    if footprint:
        strip = on_plane & ~invert & (np.abs(offset) <= width / 2)
        if np.any(strip):
            j = int(np.flatnonzero(strip)[0])
            raise ValueError(f"receiver {j} (offset {offset[j]} m, depth {depth[j]} m) lies on the "
                             f"footprint's strip |x| <= {width / 2} m in the source plane, where only "
                             "offset 0 (the footprint average) is defined; move it off the strip")
    elif np.any(on_plane & (offset == 0.0)) and np.any(distance == 0.0):
        raise ValueError("a receiver at offset 0 m and the source depth sees a point force at distance "
                         "0 m, where the displacement is infinite; give a footprint "
                         "(footprint_width_m, footprint_length_m) or move the receiver")

    groups = [_group(profile, source_depth_m, z) for z in np.unique(depth)]
    source_layer = profile.layers[profile.index(source_depth_m)]
    top_layer = profile.layers[0]

    # Where each receiver needs the reflected field: radii and weights of its averaging rule.
    radii, rule = _averaging_rules(offset, invert, distance, width, length, quadrature_order)
    result = _singular_parts(groups, depth, offset, invert, distance, frequency, width, length,
                             source_layer, top_layer, source_depth_m)
    members = [np.flatnonzero(depth == g.depth_m) for g in groups]
    group_radii = [np.concatenate([radii[j] for j in m]) for m in members]
    max_radius = max(float(np.max(np.concatenate(group_radii))), 1e-9)
    min_speed = min(layer.shear_wave_speed_m_s for layer in profile.layers)
    logger.info("layered half-space: %d frequencies x %d receivers x %d distances, %d layers",
                frequency.size, offset.size, distance.size, len(profile.layers))
    for i_f, f in enumerate(tqdm(frequency, desc="layered half-space", unit="freq",
                                 disable=not progress)):
        omega = 2 * math.pi * f
        k, weighted, k_cut, tail = _reflected_field(profile, omega, groups, source_depth_m,
                                                    source_layer, top_layer, max_radius, min_speed, rtol)
        for g, group in enumerate(groups):
            keep = k <= k_cut[g]
            k_top = max(1.25 * omega / min_speed, 10.0 / group.decay_m if group.decay_m else 0.0)
            field = _hankel(k[keep], weighted[keep, g], group_radii[g], radial_step / k_top)
            if tail[g] != 0:
                field = field + _algebraic_tail(group_radii[g], k_cut[g], tail[g])
            start = 0
            for j in members[g]:
                result[i_f, j] += np.einsum("dq,dq->d", rule[j], field[start:start + radii[j].size]
                                            .reshape(rule[j].shape))
                start += radii[j].size
    return result


def _averaging_rules(offset, invert, distance, width, length, order):
    """Per receiver, the radii ``(nd, q)`` at which the reflected field is needed and their weights.

    The receptance at distance ``d`` is ``sum_q weight[d, q] * field(radius[d, q])``.
    """
    radii, weights = [], []
    for j in range(offset.size):
        if width == 0.0:
            r = np.hypot(offset[j], distance)[:, None]
            w = np.ones_like(r)
        elif invert[j]:
            v, wv = _gauss_pieces([0.0, width], order, lambda t: 2 * (width - t) / width**2)
            u, wu = zip(*(_gauss_pieces([d - length, d, d + length], order,
                                        lambda t, d=d: (length - np.abs(t - d)) / length**2)
                          for d in distance))
            r = np.hypot(np.array(u)[:, :, None], v[None, None, :]).reshape(distance.size, -1)
            w = (np.array(wu)[:, :, None] * wv[None, None, :]).reshape(distance.size, -1)
        else:
            xs, wx = _gauss_pieces([-width / 2, width / 2], order, lambda t: 1 / width)
            zs, wz = _gauss_pieces([-length / 2, length / 2], order, lambda t: 1 / length)
            r = np.hypot(distance[:, None, None] - zs[None, :, None],
                         offset[j] - xs[None, None, :]).reshape(distance.size, -1)
            w = np.broadcast_to((wz[:, None] * wx[None, :]).reshape(1, -1), r.shape)
        radii.append(r.ravel())
        weights.append(w)
    return radii, weights


def _singular_parts(groups, depth, offset, invert, distance, frequency, width, length,
                    source_layer, top_layer, source_depth_m) -> np.ndarray:
    """The closed-form parts: Stokes in the source layer, Boussinesq surface-to-surface."""
    out = np.zeros((frequency.size, offset.size, distance.size), dtype=complex)
    kind = {g.depth_m: g.singular for g in groups}
    stokes = np.array([kind[z] == "stokes" for z in depth])
    surface = np.array([kind[z] == "boussinesq" for z in depth])
    medium = source_layer.full_space()
    if np.any(stokes):
        if width == 0.0:
            pos = np.stack(np.broadcast_arrays(offset[:, None], source_depth_m - depth[:, None],
                                               distance[None, :]), -1)        # FEM axes, y up
            out[:, stokes] = stokes_green(frequency, pos[stokes], medium)[..., 1, 1]
        else:
            # stokes_soil_frf wants increasing frequencies and distances from 0 (a SoilFRF)
            f_unique, f_index = np.unique(frequency, return_inverse=True)
            d_unique, d_index = np.unique(np.concatenate([[0.0], distance]), return_inverse=True)
            d_index = d_index[1:]
            points = {f"r{j}": (offset[j], -depth[j]) for j in np.flatnonzero(stokes & ~invert)}
            frf = stokes_soil_frf(f_unique, d_unique, shear_wave_speed_m_s=medium.shear_wave_speed_m_s,
                                  poisson_ratio=medium.poisson_ratio, density_kg_m3=medium.density_kg_m3,
                                  loss_factor=medium.loss_factor, footprint_length_m=length,
                                  footprint_width_m=width, receivers=points,
                                  load_xy_m=(0.0, -source_depth_m), progress=False)
            for j in np.flatnonzero(stokes):
                if invert[j]:
                    block = frf.invert_m_per_n
                else:
                    block = frf.receiver_m_per_n[:, frf.receiver_names.index(f"r{j}")]
                out[:, j] = block[f_index][:, d_index]
    if np.any(surface):
        # Boussinesq: w = (1 - nu) / (2 pi mu* R) (Johnson, Contact Mechanics, 1985, section 3.2)
        factor = (1 - top_layer.poisson_ratio) / (2 * math.pi * top_layer.shear_modulus_pa)
        for j in np.flatnonzero(surface):
            if width == 0.0:
                mean = 1 / np.hypot(offset[j], distance)
            elif invert[j]:
                mean = np.array([_mean_inverse_distance(d, length, width) for d in distance])
            else:
                x0, x1 = -width / 2 - offset[j], width / 2 - offset[j]
                mean = np.array([_point_kelvin_moments(d, x0, x1, 0.0, length)[0] for d in distance])
            out[:, j] = factor * mean
    return out


def _reflected_field(profile, omega, groups, source_depth_m, source_layer, top_layer,
                     max_radius, min_speed, rtol):
    """The integrand of what the closed forms leave, on its quadrature.

    Returns the wavenumbers ``(nk,)``, ``weight * k * w(k) / (2 pi)`` per group ``(nk, ng)``,
    per group the wavenumber ``K`` where its integral stops (beyond it the integrand is below
    ``exp(-30)`` of its scale, or algebraic), and per group ``c_2`` of the algebraic tail
    ``k w(k) ~ c_2 / k^2`` (0 where the integrand decays exponentially).
    """
    depths = np.array([g.depth_m for g in groups])
    k_wave = _WAVE_RANGE * omega / min_speed
    k_cut = np.array([k_wave + _TAIL / g.decay_m if g.decay_m > 0 else 60 * omega / min_speed
                      for g in groups])
    k_max = float(k_cut.max())
    boussinesq = (1 - top_layer.poisson_ratio) / top_layer.shear_modulus_pa
    stokes_columns = [i for i, g in enumerate(groups) if g.singular == "stokes"]
    surface_columns = [i for i, g in enumerate(groups) if g.singular == "boussinesq"]

    def integrand(k):
        total = _layered_response(profile, omega, k, source_depth_m, depths)
        remainder = total.copy()
        for i in stokes_columns:
            remainder[..., i] -= _full_space_response(source_layer, omega, k,
                                                      groups[i].depth_m - source_depth_m)
        for i in surface_columns:
            remainder[..., i] -= boussinesq / k
        return remainder * k[..., None], total * k[..., None]

    branch = sorted({omega / c for layer in profile.layers
                     for c in (layer.shear_wave_speed_m_s, layer.compressional_wave_speed_m_s)})
    breaks = np.array([0.0] + [b for b in branch if b < k_wave] + [k_wave, k_max])
    # A panel's two halves, 16 points each, must hold J0(k R_max) to round-off: 3 periods each.
    bessel = _BESSEL_PERIODS * 2 * math.pi / max_radius
    positive = [g.decay_m for g in groups if g.decay_m > 0]
    tail = 4.0 / min(positive) if positive else (k_max - k_wave) / 16
    max_panel = np.where(breaks[1:] <= k_wave, min(bessel, k_wave / 32), min(bessel, tail))
    k_low = omega / max(layer.compressional_wave_speed_m_s for layer in profile.layers)
    k, w, values = _integrate(integrand, breaks, max_panel, k_wave, rtol, k_low)
    # Surface to surface: w - (1 - nu)/(mu k) = c_2 / k^3 (1 + O(k_s^2 / k^2)): c_2 from K.
    tail = np.zeros(len(groups), dtype=complex)
    if surface_columns:
        tail[surface_columns] = integrand(np.array([k_max]))[0][0, surface_columns] * k_max**2
    return k, (w[:, None] * values) / (2 * math.pi), k_cut, tail


def _algebraic_tail(radius, k_cut, c2):
    """``(c_2 / 2 pi) int_K^inf k^-2 J0(k R) dk = (c_2 / 2 pi) R g(K R)``, ``R = 0``: ``c_2 / (2 pi K)``.

    ``g(a) = int_a^inf J0(x) x^-2 dx = J0(a)/a - J1(a) - 1 + int_0^a J0`` (from
    ``(J0/x)' = -J1/x - J0/x^2`` and ``J1/x = J0 - J1'``; ``int_0^a J0`` by ``scipy.special.itj0y0``).
    """
    a = k_cut * np.asarray(radius, dtype=float)
    small = a < 1e-8
    safe = np.where(small, 1.0, a)
    g = special.j0(safe) / safe - special.j1(safe) - 1 + special.itj0y0(safe)[0]
    return c2 / (2 * math.pi) * np.where(small, 1 / k_cut, radius * g)


def _hankel(k, weighted, radii, step) -> np.ndarray:
    """``sum_k weighted(k) J0(k R)`` at ``radii``: directly, or on a grid by a quintic spline.

    The grid (``step`` m, 0: none) is used when it has fewer points than there are radii.
    """
    unique, inverse = np.unique(radii, return_inverse=True)
    n_grid = int(math.ceil(unique[-1] / step)) + 8 if step > 0 else unique.size
    if unique.size <= n_grid:
        return _j0_sum(k, weighted, unique)[inverse]
    grid = (np.arange(n_grid) - 3) * step                    # J0 is even: the grid crosses R = 0
    spline = interpolate.make_interp_spline(grid, _j0_sum(k, weighted, np.abs(grid)), k=5)
    return spline(unique)[inverse]


def _j0_sum(k, weighted, r, chunk: int = 4_000_000) -> np.ndarray:
    """``J0(r k) @ weighted`` for complex ``weighted (nk,)``, in real arithmetic, by blocks of r."""
    parts = np.stack([weighted.real, weighted.imag], -1)
    out = np.empty((r.size, 2))
    rows = max(1, chunk // max(k.size, 1))
    for start in range(0, r.size, rows):
        stop = min(start + rows, r.size)
        out[start:stop] = special.j0(np.outer(r[start:stop], k)) @ parts
    return out[:, 0] + 1j * out[:, 1]


def layered_soil_frf(
    frequency_hz,
    distance_m,
    *,
    layers: Sequence[Layer],
    source_depth_m: float,
    footprint_length_m: float,
    footprint_width_m: float,
    receivers: Mapping[str, tuple[float, float]] | None = None,
    load_xy_m: tuple[float, float] = (0.0, 0.0),
    rtol: float = 1e-8,
    progress: bool = True,
) -> SoilFRF:
    """The layered half-space without a tunnel as a :class:`SoilFRF` (as :func:`stokes_soil_frf`).

    Parameters
    ----------
    frequency_hz : array_like, shape (nf,)
        Frequencies in Hz, > 0, strictly increasing.
    distance_m : array_like, shape (nd,)
        Longitudinal distances between load and response in m, strictly increasing from 0.
    layers : sequence of Layer
        The soil from the free surface down, see :func:`layered_halfspace_receptance`.
    source_depth_m : float
        Depth of the loaded footprint below the free surface, m.
    footprint_length_m, footprint_width_m : float
        The pad footprint, along and across the line, m, > 0.
    receivers : mapping of str to (x_m, y_m), optional
        Cross-section points (FEM axes: x transverse, y vertical up), m, at or below the surface.
    load_xy_m : (float, float), default: (0, 0)
        Cross-section position of the centre of the loaded footprint, same axes; the ground
        surface is at ``y = load_xy_m[1] + source_depth_m``.
    rtol, progress
        See :func:`layered_halfspace_receptance`.

    Returns
    -------
    SoilFRF
        ``attrs["model"] == "layered-halfspace"``; the invert is the footprint average at the load.
    """
    _positive("footprint_length_m", footprint_length_m, "m")
    _positive("footprint_width_m", footprint_width_m, "m")
    receivers = dict(receivers or {})
    names = tuple(receivers)
    xy = np.array([receivers[n] for n in names], dtype=float).reshape(len(names), 2)
    surface_y = load_xy_m[1] + source_depth_m
    for name, (x, y) in zip(names, xy):
        if y > surface_y:
            raise ValueError(f"receiver {name!r} at ({x}, {y}) m lies above the ground surface "
                             f"y = {surface_y} m (load at y = {load_xy_m[1]} m, {source_depth_m} m "
                             "deep); give it y <= the surface")
        if y == load_xy_m[1] and abs(x - load_xy_m[0]) <= footprint_width_m / 2:
            raise ValueError(f"receiver {name!r} at ({x}, {y}) m lies on the loaded footprint's strip "
                             f"|x - {load_xy_m[0]}| <= {footprint_width_m / 2} m in the load's plane, "
                             "where a point receptance is singular (the invert is the footprint "
                             "average there); move it off the strip")
    h = layered_halfspace_receptance(
        layers, source_depth_m=source_depth_m, frequency_hz=frequency_hz,
        receiver_offset_m=np.concatenate([[0.0], xy[:, 0] - load_xy_m[0]]),
        receiver_depth_m=np.concatenate([[source_depth_m], surface_y - xy[:, 1]]),
        distance_m=distance_m, footprint_width_m=footprint_width_m,
        footprint_length_m=footprint_length_m, rtol=rtol, progress=progress)
    attrs = {
        "model": "layered-halfspace",
        "layers": repr([tuple(vars(layer).values()) for layer in layers]),
        "layer_fields": "thickness_m, shear_wave_speed_m_s, poisson_ratio, density_kg_m3, damping_ratio",
        "source_depth_m": repr(float(source_depth_m)),
        "footprint_length_m": repr(float(footprint_length_m)),
        "footprint_width_m": repr(float(footprint_width_m)),
        "load_xy_m": repr(tuple(float(c) for c in load_xy_m)),
        "rtol": repr(rtol),
    }
    return SoilFRF(frequency_hz=frequency_hz, distance_m=distance_m, invert_m_per_n=h[:, 0],
                   receiver_names=names, receiver_xy_m=xy, receiver_m_per_n=h[:, 1:], attrs=attrs)
