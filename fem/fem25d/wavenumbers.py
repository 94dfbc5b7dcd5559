"""Axial wavenumber sampling and the inverse Fourier transform to longitudinal distance.

The load and the geometry are even in ``z``, so the vertical response is even in the axial
wavenumber ``k`` and the inverse transform is a cosine transform::

    u(d) = 1/(2 pi) int u^(k) exp(-i k d) dk = 1/pi int_0^inf u^(k) cos(k d) dk.

Quadrature (Filon, piecewise linear). ``u^`` is sampled on a non-uniform grid ``0 = k_0 < ... < k_N``
and interpolated linearly; the product with ``cos(k d)`` is integrated *exactly* on each
interval. Unlike a discrete Fourier sum there is no aliasing period: the error is the
interpolation error of ``u^`` alone, at every distance, so one grid serves the driving point and
40 m alike. Intervals with ``d * h`` small use 3-point Gauss-Legendre on the same linear
interpolant (the closed form cancels there).

Sampling. ``u^(k)`` is smooth except near the body-wave branch points ``k = w / c`` (P and S of
every soil layer) and near the poles of waves slower than the soil's S wave (the cavity's
Rayleigh-type wave, lining modes), where it varies on the scale ``xi * k`` set by the damping
ratio ``xi``. The grid is written in ``kappa = k / k_S`` (``k_S = w / c_S`` of the slowest soil):
uniform and dense (step ``resolution * xi``) over ``[kappa_dense_min, kappa_dense_max]``, which
holds every soil S branch point and the slow-wave poles, moderately spaced below it (with
clusters around the P branch points), and geometric above it up to ``k_max``, where the field is
quasi-static and smooth in ``log k``. Below ``k_S`` a receiver at in-section distance ``r`` from the
load carries the phase ``q r`` with ``q = sqrt(k_S^2 - k^2)``, which changes fast near ``k_S``; the
steps are refined so that it moves at most ``phase_step_rad`` per sample. ``k_max`` is set by the
pad footprint: the load's transform ``sinc(k L_p / 2)`` has fallen to a few per cent of its peak.

Error control. That grid is only the start: :func:`refine_for_transform` evaluates the midpoint
of every interval, estimates the transform's error at every distance of the dataset from the
midpoint defects (two ways, so that no single distance is blind to an interval), and bisects
the intervals that carry the error where it exceeds a relative tolerance (with a floor relative
to the largest value), until the estimate passes. Far from the
load the transform is a small remainder of cancelling contributions (at 40 m and 300 Hz about
1e-5 of the driving point), so it needs the section response far more accurately than the
driving point does; the control sees that for every output (the invert line and each receiver)
and distance, and puts the samples where that distance needs them (for the lined Turin tunnel,
mostly below ``k_S``, where the lining's structure lies).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["WavenumberSampling", "wavenumber_grid", "cosine_transform_weights", "sinc", "refine_for_transform",
           "TransformRefinement", "sine_transform_weights"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class WavenumberSampling:
    """How to choose the axial wavenumbers at one frequency.

    Parameters
    ----------
    resolution : float, default: 0.2
        Step of the dense range in units of ``xi * k_S`` (``xi`` the smallest soil damping ratio).
    dense_min, dense_max : float, default: 0.85, 1.3
        The dense range in ``kappa = k / k_S``.
    low_step : float, default: 0.03
        Step below the dense range (``kappa``), refined to ``resolution * xi`` near P branch points.
    growth : float, default: 1.15
        Ratio of successive steps above the dense range.
    footprint_periods : float, default: 3.0
        ``k_max = 2 pi * footprint_periods / L_p``, at least ``3 k_S``.
    phase_step_rad : float, default: 0.2
        Largest change, between samples, of the in-section phase ``q r`` of a receiver at
        in-section distance ``r`` from the load (``q = sqrt(k_S^2 - k^2)``): off-axis receivers
        at high frequency need finer steps below ``k_S``, where ``dq/dk`` grows as
        ``k / q`` (bounded by the damping: ``|q| >= sqrt(2 xi) k_S``).
    transform_tolerance : float, default: 0.05
        Error control of the grid (:func:`refine_for_transform`): the largest estimated error of
        the transformed response at any distance, relative to its modulus there (``0.05``: 0.4 dB;
        the returned transform is one bisection finer, typically 0.1 dB).
    transform_floor : float, default: 1e-6
        Below ``transform_floor`` times the largest modulus over distance (the driving point for
        the invert line), the tolerance is ``transform_tolerance`` times that level instead.
    max_refinements : int, default: 8
        Rounds of interval bisection at most; 0 keeps the initial grid (no error control: the
        sampling before issue 12).
    """

    resolution: float = 0.2
    dense_min: float = 0.85
    dense_max: float = 1.3
    low_step: float = 0.03
    growth: float = 1.15
    footprint_periods: float = 3.0
    phase_step_rad: float = 0.2
    transform_tolerance: float = 0.05
    transform_floor: float = 1e-6
    max_refinements: int = 8

    def __post_init__(self) -> None:
        if isinstance(self.max_refinements, bool) or not isinstance(self.max_refinements, int) \
                or not 0 <= self.max_refinements <= 30:
            raise ValueError(f"max_refinements must be an integer in [0, 30] (bisection rounds), "
                             f"got {self.max_refinements!r}; 0 disables the error control")
        for name in ("resolution", "low_step", "footprint_periods", "phase_step_rad", "transform_tolerance",
                     "transform_floor"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not 0 < self.dense_min < 1 < self.dense_max:
            raise ValueError(
                f"dense_min, dense_max must satisfy 0 < dense_min < 1 < dense_max (k / k_S), "
                f"got {self.dense_min}, {self.dense_max}"
            )
        if not (isinstance(self.growth, (int, float)) and 1 < self.growth <= 2):
            raise ValueError(f"growth must be in (1, 2], got {self.growth!r}")


def wavenumber_grid(
    omega_rad_s: float,
    *,
    shear_speeds_m_s,
    p_speeds_m_s,
    damping_ratio: float,
    footprint_length_m: float,
    receiver_distance_m: float = 0.0,
    sampling: WavenumberSampling = WavenumberSampling(),
) -> np.ndarray:
    """The axial wavenumbers (rad/m) to solve at one angular frequency, increasing, from 0.

    Parameters
    ----------
    omega_rad_s : float
        Angular frequency.
    shear_speeds_m_s, p_speeds_m_s : sequence of float
        Body-wave speeds of the soil layers.
    damping_ratio : float
        Smallest soil damping ratio (floored at 0.005 for the grid).
    footprint_length_m : float
        Pad footprint length along the axis.
    receiver_distance_m : float, default: 0.0
        Largest in-section distance between the load and a point whose response is wanted.
    sampling : WavenumberSampling
        The grid parameters.
    """
    s = sampling
    k_s = omega_rad_s / min(shear_speeds_m_s)
    xi = max(damping_ratio, 0.005)
    phase_rate = max(k_s * receiver_distance_m, 1e-12)  # d(q r)/d(kappa) ~ k_S r kappa / sqrt(1 - kappa^2)
    step = min(s.resolution * xi, s.phase_step_rad * math.sqrt(2 * xi) / phase_rate)
    low_step = min(s.low_step, s.phase_step_rad * math.sqrt(1 - s.dense_min**2) / phase_rate)
    kappa_branch_p = sorted(omega_rad_s / c / k_s for c in p_speeds_m_s)
    kappa_branch_s = sorted(omega_rad_s / c / k_s for c in shear_speeds_m_s)

    low = list(np.arange(0.0, s.dense_min, low_step))
    for kp in kappa_branch_p + [k for k in kappa_branch_s if k < s.dense_min]:
        low.extend(kp + step * np.arange(-4, 5))
    low = [k for k in low if 0.0 <= k < s.dense_min]
    dense = list(np.arange(s.dense_min, s.dense_max, step))
    k_max = max(2 * math.pi * s.footprint_periods / footprint_length_m, 3 * k_s) / k_s
    high, kappa, h = [], s.dense_max, step
    while kappa < k_max:
        high.append(kappa)
        h *= s.growth
        kappa += h
    high.append(k_max)
    kappa = np.unique(np.round(np.concatenate([low, dense, high]) / (0.05 * step)) * (0.05 * step))
    return kappa * k_s


def sinc(x: np.ndarray) -> np.ndarray:
    """``sin(x) / x`` with the value 1 at 0."""
    return np.sinc(np.asarray(x) / math.pi)


def _interval_weights(a: np.ndarray, b: np.ndarray, d: np.ndarray, *,
                      kernel: str = "cos") -> tuple[np.ndarray, np.ndarray]:
    """``(w_a, w_b)``, each ``(nd, n)``: ``int_a^b l(k) K(k d) dk`` for the linear interpolant ``l``
    with ``l(a) = 1, l(b) = 0`` and ``l(a) = 0, l(b) = 1``, ``K`` the cosine (even transform) or
    the sine (odd transform); exact, with 3-point Gauss-Legendre on the same interpolant where
    ``d h < 0.3`` (the closed form cancels there)."""
    a, b = np.asarray(a, dtype=float)[None, :], np.asarray(b, dtype=float)[None, :]
    h = b - a
    dd = np.asarray(d, dtype=float)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        if kernel == "cos":  # int (k - a)/h cos(kd) dk = sin(bd)/d + (cos bd - cos ad)/(h d^2), and its mirror
            dcos = -2 * np.sin(0.5 * (a + b) * dd) * np.sin(0.5 * h * dd)  # cos(bd) - cos(ad)
            w_b = np.sin(b * dd) / dd + dcos / (h * dd**2)
            w_a = -np.sin(a * dd) / dd - dcos / (h * dd**2)
            function = np.cos
        else:  # int (k - a)/h sin(kd) dk = -cos(bd)/d + (sin bd - sin ad)/(h d^2), and its mirror
            dsin = 2 * np.cos(0.5 * (a + b) * dd) * np.sin(0.5 * h * dd)  # sin(bd) - sin(ad)
            w_b = -np.cos(b * dd) / dd + dsin / (h * dd**2)
            w_a = np.cos(a * dd) / dd - dsin / (h * dd**2)
            function = np.sin
    rows, columns = np.nonzero((h * dd) < 0.3)  # the Gauss-Legendre rule there only
    if rows.size:
        nodes, gw = np.polynomial.legendre.leggauss(3)
        hs, as_, ds = h[0, columns], a[0, columns], dd[rows, 0]
        wa_s = np.zeros(rows.size)
        wb_s = np.zeros(rows.size)
        for t, wt in zip(nodes, gw):
            lam = 0.5 * (t + 1)
            c = 0.5 * hs * wt * function((as_ + lam * hs) * ds)
            wa_s = wa_s + c * (1 - lam)
            wb_s = wb_s + c * lam
        w_a[rows, columns] = wa_s
        w_b[rows, columns] = wb_s
    return w_a, w_b


def _arc_weights(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``(nd, n)``: ``1/pi int_a^b (1 - t^2) cos(k d) dk`` with ``t = (k - c) / w``, ``c`` and ``w`` the
    interval's centre and half-width: the cosine transform of the unit parabolic arc on ``[a, b]``,
    ``w cos(c d) 4 (sin x - x cos x) / x^3 / pi`` with ``x = w d`` (its series where ``x < 0.1``)."""
    c = 0.5 * (np.asarray(a, dtype=float) + np.asarray(b, dtype=float))[None, :]
    w = 0.5 * (np.asarray(b, dtype=float) - np.asarray(a, dtype=float))[None, :]
    dd = np.asarray(d, dtype=float)[:, None]
    x = w * dd
    small = x < 0.1
    xs = np.where(small, 1.0, x)
    shape = np.where(small, 4 / 3 - 2 * x**2 / 15 + x**4 / 210, 4 * (np.sin(xs) - xs * np.cos(xs)) / xs**3)
    return w * np.cos(c * dd) * shape / math.pi


def _check_grid(k: np.ndarray) -> None:
    """Refuse a wavenumber grid that does not start at 0 and increase strictly."""
    if k.ndim != 1 or k.size < 2 or k[0] != 0 or np.any(np.diff(k) <= 0):
        raise ValueError("wavenumber_rad_m must be strictly increasing from 0, with >= 2 samples")


def _transform_weights(wavenumber_rad_m, distance_m, kernel: str) -> np.ndarray:
    """The weights of :func:`cosine_transform_weights` (``kernel="cos"``) or
    :func:`sine_transform_weights` (``"sin"``): each interval's two hat weights summed per sample."""
    k = np.asarray(wavenumber_rad_m, dtype=float)
    d = np.asarray(distance_m, dtype=float)
    _check_grid(k)
    w_a, w_b = _interval_weights(k[:-1], k[1:], d, kernel=kernel)
    weights = np.zeros((d.size, k.size))
    weights[:, :-1] += w_a
    weights[:, 1:] += w_b
    return weights / math.pi


def cosine_transform_weights(wavenumber_rad_m: np.ndarray, distance_m: np.ndarray) -> np.ndarray:
    """Weights ``W`` with ``u(d_i) = W[i] @ u^(k)`` for the even inverse transform.

    ``u^`` is interpolated linearly between the samples and ``1/pi int_0^{k_N} u^(k) cos(k d) dk``
    is integrated exactly on each interval.

    Parameters
    ----------
    wavenumber_rad_m : (N + 1,) ndarray
        Strictly increasing samples, the first 0.
    distance_m : (nd,) ndarray
        Distances, >= 0.

    Returns
    -------
    (nd, N + 1) ndarray
    """
    return _transform_weights(wavenumber_rad_m, distance_m, "cos")


@dataclass(frozen=True)
class TransformRefinement:
    """What :func:`refine_for_transform` did at one frequency.

    Attributes
    ----------
    rounds : int
        Bisection rounds (0: the initial grid and its midpoints were enough).
    initial_samples, samples : int
        Wavenumbers before and after (the midpoints that the estimate needs included).
    error_ratio : float
        Largest estimated error over its tolerance, at any distance and output, of the returned
        grid's coarser level (<= 1 when the control converged; the returned transform, one level
        finer, is typically about four times better still).
    """

    rounds: int
    initial_samples: int
    samples: int
    error_ratio: float


def refine_for_transform(
    wavenumber_rad_m: np.ndarray,
    evaluate: Callable[[np.ndarray], np.ndarray],
    distance_m: np.ndarray,
    *,
    tolerance: float = 0.01,
    floor: float = 1e-6,
    max_rounds: int = 8,
    marking: float = 0.1,
) -> tuple[np.ndarray, np.ndarray, TransformRefinement]:
    """Bisect the wavenumber intervals until the cosine transform is right at every distance.

    The error of the piecewise-linear Filon transform (:func:`cosine_transform_weights`) is the
    interpolation error of the integrand alone. It is estimated by one more level: with the
    midpoint ``m`` of every interval ``[a, b]`` evaluated, ``e_i = F(m) - (F(a) + F(b)) / 2`` is
    the interval's midpoint interpolation defect, and the coarser level's error is estimated two
    ways:

    - ``sum_i e_i H_i(d)``, ``H_i(d)`` the transform of the hat function on ``[a, b]`` peaking
      at ``m`` (its column of the finer grid's weights): exactly the finer level minus the
      coarser one. It is blind at a distance where ``H_i(d)`` vanishes (``(b - a) d = 4 pi n``),
      where both levels can be equally wrong;
    - ``sum_i e_i P_i(d)``, ``P_i(d)`` the transform of the parabolic arc on ``[a, b]`` with peak
      1 at ``m`` (:func:`_arc_weights`): the coarser level's error if ``F`` is quadratic on each
      interval. Its zeros are not the hat's, and with both estimates small the finer level's
      error (their difference for a quadratic ``F``) is small too.

    Where the larger of the two exceeds ``tolerance * max(|u(d)|, floor * max_d |u|)`` at some
    distance and output, the intervals whose term (``|e_i| max(|H_i(d)|, |P_i(d)|)``) is largest
    there (at least ``marking`` times the largest, or above the tolerance on its own) are
    bisected, and their new midpoints evaluated. So samples go where the transform at the
    distances that fail needs them, and a receiver far along the axis is controlled at its own
    (small) level, not the driving point's.

    Written here rather than taken from a library: adaptive quadrature packages (``scipy.integrate``,
    ``quadpy``) refine one integral of a scalar function they may call anywhere, whereas this
    controls hundreds of oscillatory integrals (every distance) of a vector integrand that costs a
    reduced-basis evaluation per batch of samples.

    Parameters
    ----------
    wavenumber_rad_m : (N + 1,) ndarray
        Initial grid, strictly increasing from 0 (e.g. :func:`wavenumber_grid`).
    evaluate : callable
        ``evaluate(k)`` -> ``(n_out, k.size)`` complex array: the integrands (the transformed
        quantities' wavenumber spectra, load factors included) at wavenumbers ``k``.
    distance_m : (nd,) ndarray
        Distances at which the transforms must be right (m).
    tolerance, floor : float
        Relative tolerance and its floor (fraction of each output's largest modulus over distance).
    max_rounds : int
        Bisection rounds at most; 0 evaluates the initial grid only (no estimate,
        ``error_ratio`` NaN). If the estimate still fails then, a ``logging`` warning says so
        and the finest transform is returned (``error_ratio > 1`` in the report).
    marking : float
        Fraction of the largest term above which an interval is bisected.

    Returns
    -------
    wavenumber_rad_m : (M + 1,) ndarray
        Every wavenumber evaluated (the final grid and its midpoints), increasing.
    values : (n_out, M + 1) ndarray
        The integrands there.
    transform : (nd, n_out) ndarray
        Their cosine transforms at ``distance_m`` (``cosine_transform_weights(wavenumber_rad_m, d) @ values.T``).
    report : TransformRefinement
    """
    k = np.asarray(wavenumber_rad_m, dtype=float)
    d = np.asarray(distance_m, dtype=float)
    _check_grid(k)
    if not (0 < tolerance and 0 <= floor and 0 < marking <= 1):
        raise ValueError(f"tolerance must be > 0, floor >= 0 and marking in (0, 1], got {tolerance}, {floor}, {marking}")
    points = list(k)
    values = np.atleast_2d(np.asarray(evaluate(k)))
    if max_rounds == 0:
        transform = cosine_transform_weights(k, d) @ values.T
        return k, values, transform, TransformRefinement(rounds=0, initial_samples=k.size, samples=k.size,
                                                          error_ratio=math.nan)
    left, right = np.arange(k.size - 1), np.arange(1, k.size)
    mid = np.full(left.size, -1)
    # per interval [l, m, r]: the finer level's weights of its three nodes (the two halves'
    # Filon weights); only new intervals are computed, so a round costs what it adds
    weights = np.zeros((d.size, 0, 3))
    arcs = np.zeros((d.size, 0))  # per interval: the transform of its unit parabolic arc
    ratio, rounds = math.inf, 0
    while True:
        new = np.flatnonzero(mid < 0)  # the intervals added last round (all of them at first), in order
        grid = np.asarray(points)
        k_new = 0.5 * (grid[left[new]] + grid[right[new]])
        mid[new] = np.arange(len(points), len(points) + new.size)
        points.extend(k_new)
        values = np.concatenate([values, np.atleast_2d(np.asarray(evaluate(k_new)))], axis=1)
        grid = np.asarray(points)
        first = _interval_weights(grid[left[new]], grid[mid[new]], d)
        second = _interval_weights(grid[mid[new]], grid[right[new]], d)
        weights = np.concatenate([weights, np.stack([first[0], first[1] + second[0], second[1]], axis=2) / math.pi],
                                 axis=1)
        arcs = np.concatenate([arcs, _arc_weights(grid[left[new]], grid[right[new]], d)], axis=1)
        nodes = np.stack([left, mid, right], axis=1)  # (n_intervals, 3)
        fine = np.einsum("dic,oic->do", weights, values[:, nodes])  # (nd, n_out)
        defect = values[:, mid] - 0.5 * (values[:, left] + values[:, right])  # (n_out, n_intervals)
        hat = weights[:, :, 1]  # the midpoint's hat function, transformed (nd, n_intervals)
        # the coarse level's error, two ways: fine - coarse (exact, but blind at a distance where
        # the hats' transforms vanish), and the defects' parabolic arcs (a quadratic integrand)
        estimate = np.maximum(np.abs(hat @ defect.T), np.abs(arcs @ defect.T))  # (nd, n_out)
        level = np.abs(fine)
        allowed = tolerance * np.maximum(level, floor * level.max(axis=0, keepdims=True))
        allowed = np.where(allowed > 0, allowed, np.inf)
        excess = estimate / allowed
        ratio = float(excess.max())
        if ratio <= 1 or rounds == max_rounds:
            break
        score = np.zeros(left.size)
        kernel = np.maximum(np.abs(hat), np.abs(arcs))  # per distance and interval, shared by the outputs
        for j in range(values.shape[0]):
            failing = excess[:, j] > 1
            if failing.any():
                terms = kernel[failing] * np.abs(defect[j])[None, :] / allowed[failing, j][:, None]
                score = np.maximum(score, terms.max(axis=0))
        marked = (score >= marking * score.max()) | (score > 1)
        rounds += 1
        # a marked interval [a, b] with midpoint m becomes [a, m] and [m, b], their midpoints unknown
        keep = ~marked
        left = np.concatenate([left[keep], left[marked], mid[marked]])
        right = np.concatenate([right[keep], mid[marked], right[marked]])
        mid = np.concatenate([mid[keep], np.full(2 * int(marked.sum()), -1)])
        weights, arcs = weights[:, keep], arcs[:, keep]
    if ratio > 1:
        logger.warning("wavenumber grid: the transform's estimated error is %.3g times its tolerance %.3g "
                       "after %d bisection rounds (raise max_refinements)", ratio, tolerance, rounds)
    order = np.argsort(grid)
    report = TransformRefinement(rounds=rounds, initial_samples=k.size, samples=grid.size, error_ratio=ratio)
    return grid[order], values[:, order], fine, report


def sine_transform_weights(wavenumber_rad_m: np.ndarray, distance_m: np.ndarray) -> np.ndarray:
    """Weights ``W`` with ``W[i] @ u^(k) = 1/pi int_0^{k_N} u^(k) sin(k d_i) dk``, for an odd field.

    The counterpart of :func:`cosine_transform_weights` for a field odd in ``z`` (the axial
    displacement of the 2.5D section under a load even in ``z``: its spectrum is odd in ``k``, and
    ``1/(2 pi) int u^(k) exp(-i k d) dk = -i/pi int_0^inf u^(k) sin(k d) dk``). ``u^`` is
    interpolated linearly between the samples and each interval is integrated exactly
    (``int (k - a)/h sin(kd) dk = -cos(bd)/d + (sin bd - sin ad)/(h d^2)`` and its mirror), with
    3-point Gauss-Legendre on the same interpolant where ``d h < 0.3`` (the closed form cancels
    there); at ``d = 0`` the weights are zero.

    Parameters
    ----------
    wavenumber_rad_m : (N + 1,) ndarray
        Strictly increasing samples, the first 0.
    distance_m : (nd,) ndarray
        Distances, >= 0.

    Returns
    -------
    (nd, N + 1) ndarray
    """
    return _transform_weights(wavenumber_rad_m, distance_m, "sin")
