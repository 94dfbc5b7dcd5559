r"""A thick elastic lining in an elastic full space: the pipe-in-pipe solution (semi-analytical).

The reference for the 2.5D FE model of a lined tunnel (``fem.fem25d``). Forrest & Hunt (2006), *A
three-dimensional tunnel model for calculation of train-induced ground vibration*, J. Sound Vib.
294, 678-705: the lining is a thick cylinder (inner radius ``a``, outer ``b``), the soil an elastic
full space outside it; each is solved exactly in the axial wavenumber ``k`` and angular frequency
``w`` domain with a Fourier series in the circumferential angle ``theta``.

Axes and conventions (those of ``fem.fem25d``): ``x`` transverse, ``y`` vertical up, ``z`` along
the axis; time ``exp(+i w t)``; fields ``~ exp(-i k z)``; ``theta`` measured from the downward
vertical (the invert, ``(x, y) = (r sin theta, -r cos theta)``). Hysteretic damping: both Lamé
moduli times ``1 + 2 i xi``.

Potentials. ``u = grad phi + curl(psi e_z) + curl curl(chi e_z)`` with ``phi`` a P potential and
``psi``, ``chi`` S potentials; for order ``n``, ``phi = F(r) cos n theta``, ``psi = G(r) sin n theta``,
``chi = X(r) cos n theta``, each radial function a cylinder function ``Z_n(gamma r)`` with
``gamma = alpha = sqrt(k_P^2 - k^2)`` (P) or ``beta = sqrt(k_S^2 - k^2)`` (S), ``Im gamma <= 0``. The
displacement components ``u_r = U cos n theta``, ``u_theta = V sin n theta``, ``u_z = W cos n theta``:

    phi: U = F',       V = -n F / r,   W = -i k F
    psi: U = n G / r,  V = -G',        W = 0
    chi: U = -i k X',  V = i k n X / r, W = beta^2 X

and the tractions on a cylinder ``r = const`` (``sigma = lambda tr(eps) I + 2 mu eps``; ``tr eps = lap phi =
-k_P^2 F`` for ``phi``, with ``k_P^2 = alpha^2 + k^2``, and 0 for the S potentials):

    phi: s_rr = -lambda k_P^2 F + 2 mu F'',  s_rt = 2 mu n (F / r^2 - F' / r),  s_rz = -2 i k mu F'
    psi: s_rr = 2 mu n (G' / r - G / r^2),      s_rt = mu (G' / r - G'' - n^2 G / r^2),  s_rz = -i k mu n G / r
    chi: s_rr = -2 i k mu X'',  s_rt = 2 i k mu n (X' / r - X / r^2),  s_rz = mu (beta^2 - k^2) X'

with ``f'' = -f' / r - (gamma^2 - n^2 / r^2) f`` (Bessel's equation). In the lining each potential is
a combination of ``J_n`` (regular) and ``H^(2)_n`` (singular at the axis), in the soil of ``H^(2)_n``
alone (outgoing and decaying for ``exp(+i w t)``): 9 unknowns per ``(n, k, w)``, fixed by the
traction on the inner surface (3 equations), and continuity of displacement and traction at
``r = b`` (6).

Load and outputs, as in the FE model: a unit vertical force spread uniformly over the pad
footprint, an arc of width ``W`` at the invert (traction ``1/W`` in ``+y``, ``|theta| < W / 2a``) and
length ``L`` along the axis (transform ``sinc(k L / 2)``); the invert receptance is the cosine
transform of ``sinc^2 <u_y>_W`` (footprint average), a receiver's that of ``sinc u_y``.

Numerics (why not ``scipy.special`` directly). The footprint average needs a few hundred orders
``n``; ``J_n`` underflows and ``H_n`` overflows there for small arguments. Each column is therefore
scaled by its function's value at one radius, and only ratios enter: ``rho_n(z) = Z_{n+1}(z) /
Z_n(z)``, from the three-term recurrence (backward for ``J``, the minimal solution; forward for
``H^(2)``, the dominant one), and ``Z_n(z_1) / Z_n(z_2)`` as the order-0 ratio times the products of
``rho``. ``tests/test_lined_tunnel.py`` checks them against ``scipy.special`` where it is finite.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import special

from .soil_frf import SoilFRF

__all__ = ["ElasticSolid", "LinedTunnel", "section_response", "lined_tunnel_soil_frf"]

logger = logging.getLogger(__name__)


def _positive(name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ElasticSolid:
    """An isotropic, hysteretically damped solid (moduli times ``1 + 2 i damping_ratio``).

    Parameters
    ----------
    shear_wave_speed_m_s : float
    poisson_ratio : float
        In (-1, 0.5).
    density_kg_m3 : float
    damping_ratio : float
        In [0, 0.5).
    """

    shear_wave_speed_m_s: float
    poisson_ratio: float
    density_kg_m3: float
    damping_ratio: float

    def __post_init__(self) -> None:
        _positive("shear_wave_speed_m_s", self.shear_wave_speed_m_s, "m/s")
        _positive("density_kg_m3", self.density_kg_m3, "kg/m^3")
        nu, xi = self.poisson_ratio, self.damping_ratio
        if isinstance(nu, bool) or not isinstance(nu, (int, float)) or not -1 < nu < 0.5:
            raise ValueError(f"poisson_ratio must be in (-1, 0.5) (dimensionless), got {nu!r}")
        if isinstance(xi, bool) or not isinstance(xi, (int, float)) or not 0 <= xi < 0.5:
            raise ValueError(f"damping_ratio must be in [0, 0.5) (dimensionless), got {xi!r}")

    @classmethod
    def from_youngs(cls, *, youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float,
                    damping_ratio: float) -> ElasticSolid:
        """From Young's modulus (Pa) instead of the shear-wave speed."""
        e = _positive("youngs_modulus_pa", youngs_modulus_pa, "Pa")
        rho = _positive("density_kg_m3", density_kg_m3, "kg/m^3")
        return cls(math.sqrt(e / (2 * (1 + poisson_ratio)) / rho), poisson_ratio, rho, damping_ratio)

    @property
    def lame_pa(self) -> tuple[complex, complex]:
        """Complex ``(lambda, mu)`` (Pa), damping included."""
        mu = self.density_kg_m3 * self.shear_wave_speed_m_s**2
        lam = 2 * mu * self.poisson_ratio / (1 - 2 * self.poisson_ratio)
        factor = 1 + 2j * self.damping_ratio
        return lam * factor, mu * factor


@dataclass(frozen=True)
class LinedTunnel:
    """A circular lining (inner radius, thickness) in a full space, loaded over a pad footprint at the invert.

    Parameters
    ----------
    inner_radius_m, lining_thickness_m : float
    lining, soil : ElasticSolid
    footprint_width_m : float
        Arc width of the loaded footprint on the inner surface (across the track).
    footprint_length_m : float
        Footprint length along the axis.
    """

    inner_radius_m: float
    lining_thickness_m: float
    lining: ElasticSolid
    soil: ElasticSolid
    footprint_width_m: float
    footprint_length_m: float

    def __post_init__(self) -> None:
        _positive("inner_radius_m", self.inner_radius_m, "m")
        _positive("lining_thickness_m", self.lining_thickness_m, "m")
        _positive("footprint_length_m", self.footprint_length_m, "m")
        width = _positive("footprint_width_m", self.footprint_width_m, "m")
        if width >= math.pi * self.inner_radius_m:
            raise ValueError(f"footprint_width_m must be below half the inner circumference "
                             f"{math.pi * self.inner_radius_m:.3f} m, got {width} m")

    @property
    def outer_radius_m(self) -> float:
        return self.inner_radius_m + self.lining_thickness_m

    @property
    def footprint_half_angle_rad(self) -> float:
        return 0.5 * self.footprint_width_m / self.inner_radius_m

    @classmethod
    def from_site(cls, site: Mapping) -> LinedTunnel:
        """From a site file's ``[tunnel]``, its single ``[[soil.layers]]`` and ``[rail]`` footprint keys."""
        tunnel, layers, rail = site["tunnel"], site["soil"]["layers"], site["rail"]
        if len(layers) != 1:
            raise ValueError(f"the pipe-in-pipe solution needs a homogeneous soil (one soil.layers entry), "
                             f"got {len(layers)} layers")
        soil = layers[0]
        return cls(
            inner_radius_m=tunnel["inner_radius_m"], lining_thickness_m=tunnel["lining_thickness_m"],
            lining=ElasticSolid.from_youngs(youngs_modulus_pa=tunnel["lining_youngs_modulus_pa"],
                                            poisson_ratio=tunnel["lining_poisson_ratio"],
                                            density_kg_m3=tunnel["lining_density_kg_m3"],
                                            damping_ratio=tunnel["lining_damping_ratio"]),
            soil=ElasticSolid(soil["shear_wave_speed_m_s"], soil["poisson_ratio"], soil["density_kg_m3"],
                              soil["damping_ratio"]),
            footprint_width_m=rail["pad_footprint_width_m"], footprint_length_m=rail["pad_footprint_length_m"],
        )


# ---------------------------------------------------------------- cylinder functions, as ratios


def _ratios_j(z: np.ndarray, orders: int) -> np.ndarray:
    """``J_{n+1}(z) / J_n(z)`` for ``n = 0 .. orders`` (rows), by backward recurrence (Miller)."""
    z = np.asarray(z, dtype=complex)
    top = orders + 40 + int(2 * np.abs(z).max())
    rho = z / (2 * (top + 1))
    out = np.empty((orders + 1,) + z.shape, dtype=complex)
    for m in range(top, 0, -1):  # rho_{m-1} = J_m / J_{m-1} = 1 / (2 m / z - rho_m)
        rho = 1.0 / (2 * m / z - rho)
        if m - 1 <= orders:
            out[m - 1] = rho
    return out


def _ratios_h(z: np.ndarray, orders: int) -> np.ndarray:
    """``H_{n+1}(z) / H_n(z)`` (Hankel, second kind) for ``n = 0 .. orders``, by forward recurrence."""
    z = np.asarray(z, dtype=complex)
    out = np.empty((orders + 1,) + z.shape, dtype=complex)
    out[0] = special.hankel2e(1, z) / special.hankel2e(0, z)
    for n in range(1, orders + 1):  # H_{n+1} = (2 n / z) H_n - H_{n-1}
        out[n] = 2 * n / z - 1.0 / out[n - 1]
    return out


def _across_j(z1: np.ndarray, z2: np.ndarray, rho1: np.ndarray, rho2: np.ndarray) -> np.ndarray:
    """``J_n(z1) / J_n(z2)`` for every order, from the order-0 ratio and products of ``rho``."""
    r0 = special.jve(0, z1) / special.jve(0, z2) * np.exp(np.abs(z1.imag) - np.abs(z2.imag))
    return r0 * np.concatenate([np.ones((1,) + z1.shape), np.cumprod(rho1[:-1] / rho2[:-1], axis=0)])


def _across_h(z1: np.ndarray, z2: np.ndarray, rho1: np.ndarray, rho2: np.ndarray) -> np.ndarray:
    """``H_n(z1) / H_n(z2)`` for every order."""
    r0 = special.hankel2e(0, z1) / special.hankel2e(0, z2) * np.exp(-1j * (z1 - z2))
    return r0 * np.concatenate([np.ones((1,) + z1.shape), np.cumprod(rho1[:-1] / rho2[:-1], axis=0)])


def _radial(n: np.ndarray, gamma: np.ndarray, r: float, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f, f', f'')`` of ``f = Z_n(gamma r)`` divided by ``Z_n(gamma r)``, given ``rho = Z_{n+1} / Z_n`` there."""
    d1 = gamma * (n / (gamma * r) - rho)  # Z_n' = (n / z) Z_n - Z_{n+1}
    d2 = -d1 / r - (gamma**2 - n**2 / r**2)
    return np.ones_like(d1), d1, d2


def _columns(n, k, alpha, beta, lam, mu, r, p, s):
    """Displacement and traction coefficients of the potentials ``phi, psi, chi`` at radius ``r``.

    ``p`` and ``s`` are ``(f, f', f'')`` of the P and S radial functions (scaled). Returns an array
    ``(6, 3, ...)``: rows ``U, V, W, s_rr, s_rt, s_rz``, columns ``phi, psi, chi``.
    """
    f, f1, f2 = p
    g, g1, g2 = s
    ik = 1j * k
    phi = [f1, -n * f / r, -ik * f,
           -lam * (alpha**2 + k**2) * f + 2 * mu * f2, 2 * mu * n * (f / r**2 - f1 / r), -2 * ik * mu * f1]
    psi = [n * g / r, -g1, 0 * g,
           2 * mu * n * (g1 / r - g / r**2), mu * (g1 / r - g2 - n**2 * g / r**2), -ik * mu * n * g / r]
    chi = [-ik * g1, ik * n * g / r, beta**2 * g,
           -2 * ik * mu * g2, 2 * ik * mu * n * (g1 / r - g / r**2), mu * (beta**2 - k**2) * g1]
    return np.stack([np.stack(np.broadcast_arrays(*c)) for c in (phi, psi, chi)], axis=1)


def _radial_wavenumber(omega: float, speed: complex, k: np.ndarray) -> np.ndarray:
    """``sqrt((w / c)^2 - k^2)`` on the branch ``Im <= 0`` (outgoing waves decay)."""
    root = np.sqrt((omega / speed) ** 2 - k.astype(complex) ** 2)
    return np.where(root.imag > 0, -root, root)


def _load_integrals(theta0: float, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``int cos(theta) cos(n theta)`` and ``int sin(theta) sin(n theta)`` over ``|theta| < theta0``."""
    def s(m):  # int_{-theta0}^{theta0} cos(m theta) d theta
        m = np.asarray(m, dtype=float)
        return np.where(m == 0, 2 * theta0, 2 * np.sin(m * theta0) / np.where(m == 0, 1, m))
    return 0.5 * (s(n - 1) + s(n + 1)), 0.5 * (s(n - 1) - s(n + 1))


def _modal_fields(tunnel: LinedTunnel, omega: float, k: np.ndarray, n_max: int, t_r: np.ndarray, t_t: np.ndarray):
    """Solve every order ``0..n_max`` at every ``k`` for the inner-surface traction ``(t_r cos, t_t sin)``.

    Returns ``fields(r)``: the ``(6, n_max + 1, nk)`` coefficients ``U, V, W, s_rr, s_rt, s_rz`` at
    radius ``r >= a`` (``u_r = U cos n theta``, ``u_theta = V sin n theta``, ...).
    """
    a, b = tunnel.inner_radius_m, tunnel.outer_radius_m
    n = np.arange(n_max + 1, dtype=float)[:, None]
    kk = k[None, :]
    materials = []
    for solid in (tunnel.lining, tunnel.soil):
        lam, mu = solid.lame_pa
        cp = np.sqrt((lam + 2 * mu) / solid.density_kg_m3)
        cs = np.sqrt(mu / solid.density_kg_m3)
        materials.append((lam, mu, _radial_wavenumber(omega, cp, k), _radial_wavenumber(omega, cs, k)))

    def lining(r):  # columns phi_J, psi_J, chi_J (scaled at b), phi_H, psi_H, chi_H (scaled at a)
        lam, mu, alpha, beta = materials[0]
        cols = []
        for ratios, across, ref in ((_ratios_j, _across_j, b), (_ratios_h, _across_h, a)):
            scaled = []
            for gamma in (alpha, beta):
                rho_r = ratios(gamma * r, n_max)
                scale = across(gamma * r, gamma * ref, rho_r, ratios(gamma * ref, n_max))
                scaled.append((scale, _radial(n, gamma[None, :], r, rho_r)))
            (scale_p, p), (scale_s, s) = scaled
            c = _columns(n, kk, alpha[None, :], beta[None, :], lam, mu, r, p, s)
            cols.append(c * np.stack([scale_p, scale_s, scale_s])[None])
        return np.concatenate(cols, axis=1)  # (6, 6, N, nk)

    def soil(r):  # columns phi_H, psi_H, chi_H scaled at b
        lam, mu, alpha, beta = materials[1]
        rp, rs = _ratios_h(alpha * r, n_max), _ratios_h(beta * r, n_max)
        scale_p = _across_h(alpha * r, alpha * b, rp, _ratios_h(alpha * b, n_max))
        scale_s = _across_h(beta * r, beta * b, rs, _ratios_h(beta * b, n_max))
        c = _columns(n, kk, alpha[None, :], beta[None, :], lam, mu, r, _radial(n, alpha[None, :], r, rp),
                     _radial(n, beta[None, :], r, rs))
        return c * np.stack([scale_p, scale_s, scale_s])[None]  # (6, 3, N, nk)

    inner, outer = lining(a), lining(b)
    system = np.zeros((n_max + 1, k.size, 9, 9), dtype=complex)
    system[..., 0:3, 0:6] = np.moveaxis(inner[3:6], (0, 1), (-2, -1))  # lining tractions at r = a
    system[..., 3:9, 0:6] = np.moveaxis(outer, (0, 1), (-2, -1))       # lining at r = b ...
    system[..., 3:9, 6:9] = -np.moveaxis(soil(b), (0, 1), (-2, -1))    # ... minus soil at r = b
    rhs = np.zeros((n_max + 1, k.size, 9), dtype=complex)
    rhs[..., 0] = -np.asarray(t_r)[:, None]  # the lining's traction on r = a is -sigma . e_r = t
    rhs[..., 1] = -np.asarray(t_t)[:, None]
    norms = np.abs(system).max(axis=-2, keepdims=True)  # column equilibration
    norms = np.where(norms > 0, norms, 1.0)
    coefficients = np.linalg.solve(system / norms, rhs[..., None])[..., 0] / norms[..., 0, :]

    def fields(r: float) -> np.ndarray:
        if r <= b:
            return np.einsum("icnk,nkc->ink", inner if r == a else lining(r), coefficients[..., 0:6])
        return np.einsum("icnk,nkc->ink", soil(r), coefficients[..., 6:9])

    return fields


def _footprint_tractions(tunnel: LinedTunnel, n_max: int):
    """Fourier coefficients ``(t_r, t_theta)`` of the unit vertical load over the footprint arc, and
    the integrals ``(int cos cos n, int sin sin n)`` over it (the footprint average)."""
    n = np.arange(n_max + 1, dtype=float)
    c_int, s_int = _load_integrals(tunnel.footprint_half_angle_rad, n)
    # traction (1/W) e_y with e_y = -cos(theta) e_r + sin(theta) e_theta, |theta| < theta0
    epsilon = np.where(n == 0, 1.0, 2.0)
    t_r = -(epsilon / (2 * math.pi)) * c_int / tunnel.footprint_width_m
    t_t = (1 / math.pi) * s_int / tunnel.footprint_width_m
    return t_r, t_t, c_int, s_int


def section_response(tunnel: LinedTunnel, omega_rad_s: float, wavenumber_rad_m, *, points_m=(),
                     orders: int | None = None, chunk: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Footprint-averaged vertical displacement and ``u_y`` at points, per axial wavenumber.

    Parameters
    ----------
    tunnel : LinedTunnel
    omega_rad_s : float
        Angular frequency, > 0.
    wavenumber_rad_m : (nk,) array_like
        Axial wavenumbers, >= 0 (the response is even in ``k``).
    points_m : sequence of (x_m, y_m)
        Cross-section points at ``r >= inner_radius_m`` (lining or soil).
    orders : int, optional
        Highest circumferential order; default ``ceil(12 / theta0)``, ``theta0`` the footprint's half
        angle (``tests/test_lined_tunnel.py`` measures the convergence).
    chunk : int, default: 64
        Wavenumbers solved together (memory ``~ 1.3 kB * orders * chunk``).

    Returns
    -------
    footprint : (nk,) complex ndarray
        ``<u_y>_W(k)``, m^2/N (the transform ``int u(z) exp(i k z) dz`` of the receptance per unit
        load per unit length).
    points : (np, nk) complex ndarray
        ``u_y`` at each point, m^2/N.
    """
    k = np.atleast_1d(np.asarray(wavenumber_rad_m, dtype=float))
    if np.any(k < 0) or not np.all(np.isfinite(k)):
        raise ValueError("wavenumber_rad_m must be finite and >= 0 rad/m")
    _positive("omega_rad_s", omega_rad_s, "rad/s")
    a = tunnel.inner_radius_m
    n_max = int(math.ceil(12 / tunnel.footprint_half_angle_rad)) if orders is None else orders
    if isinstance(n_max, bool) or not isinstance(n_max, int) or n_max < 1:
        raise ValueError(f"orders must be an integer >= 1 (circumferential orders), got {orders!r}")
    pts = np.asarray(points_m, dtype=float).reshape(-1, 2)
    radius = np.hypot(pts[:, 0], pts[:, 1])
    if np.any(radius < a * (1 - 1e-9)):
        raise ValueError(f"points_m must lie at r >= inner_radius_m = {a} m (lining or soil), "
                         f"got r = {radius.min():.4g} m; the cavity has no field")
    t_r, t_t, c_int, s_int = _footprint_tractions(tunnel, n_max)
    n = np.arange(n_max + 1, dtype=float)[:, None]
    footprint = np.zeros(k.size, dtype=complex)
    at_points = np.zeros((pts.shape[0], k.size), dtype=complex)
    for start in range(0, k.size, chunk):
        part = slice(start, start + chunk)
        fields = _modal_fields(tunnel, omega_rad_s, k[part], n_max, t_r, t_t)
        u = fields(a)
        footprint[part] = (a / tunnel.footprint_width_m) * np.sum(-u[0] * c_int[:, None] + u[1] * s_int[:, None], axis=0)
        for i, ((x, y), r) in enumerate(zip(pts, radius)):
            u = fields(max(r, a))
            theta = math.atan2(x, -y)
            at_points[i, part] = np.sum(-math.cos(theta) * u[0] * np.cos(n * theta)
                                        + math.sin(theta) * u[1] * np.sin(n * theta), axis=0)
    return footprint, at_points


def lined_tunnel_soil_frf(tunnel: LinedTunnel, frequency_hz, distance_m, *,
                          receivers: Mapping[str, tuple[float, float]] | None = None,
                          orders: int | None = None, tolerance: float = 2e-4, footprint_periods: float = 12.0,
                          progress: bool = True) -> SoilFRF:
    """Invert-line and receiver receptances versus longitudinal distance, as a :class:`SoilFRF`.

    The wavenumber integrals are evaluated with the piecewise-linear Filon cosine transform of
    ``fem.fem25d.wavenumbers`` on a grid refined by its error control (:func:`refine_for_transform`)
    to ``tolerance`` at every distance (floor 1e-7 of the driving point), up to
    ``k_max = 2 pi footprint_periods / L``, twice the FE model's by default.

    ``tolerance = 2e-4`` (2e-3 before): at 32 Hz the Turin invert line at its 35.25 m interference
    minimum (1.8e-5 of the driving point) moved by 0.8 dB from 2e-3 to 2e-4 (0.25 % of the field's
    level around it), while 600 instead of 272 orders or twice the ``k_max`` changed nothing
    (``docs/fem25d.md``, validation with a lined tunnel); it costs about 3x the samples.

    Parameters
    ----------
    tunnel : LinedTunnel
    frequency_hz : (nf,) array_like
        Frequencies, > 0 Hz.
    distance_m : (nd,) array_like
        Distances along the axis, >= 0 m, increasing from 0.
    receivers : mapping of name to (x_m, y_m), optional
        Cross-section points at ``r >= inner_radius_m``.
    orders, tolerance, footprint_periods
        Circumferential orders (see :func:`section_response`), the transform tolerance, ``k_max``.
    progress : bool
        A progress bar over frequencies.
    """
    from tqdm.auto import tqdm

    from fem.fem25d.wavenumbers import WavenumberSampling, refine_for_transform, sinc, wavenumber_grid

    frequency = np.asarray(frequency_hz, dtype=float)
    distance = np.asarray(distance_m, dtype=float)
    if frequency.ndim != 1 or frequency.size == 0 or np.any(frequency <= 0) or not np.all(np.isfinite(frequency)):
        raise ValueError(f"frequency_hz must be a non-empty 1-D array of finite values > 0 Hz, got {frequency}")
    if distance.ndim != 1 or distance[0] != 0 or np.any(np.diff(distance) <= 0):
        raise ValueError("distance_m must be a 1-D array increasing from 0 m")
    receivers = dict(receivers or {})
    names = tuple(receivers)
    points = [receivers[name] for name in names]
    length = tunnel.footprint_length_m
    soil = tunnel.soil
    cp = soil.shear_wave_speed_m_s * math.sqrt(2 * (1 - soil.poisson_ratio) / (1 - 2 * soil.poisson_ratio))
    sampling = WavenumberSampling(footprint_periods=footprint_periods, resolution=0.1, low_step=0.015)
    invert = np.zeros((frequency.size, distance.size), dtype=complex)
    at = np.zeros((frequency.size, len(names), distance.size), dtype=complex)
    for i, f in enumerate(tqdm(frequency, desc="pipe-in-pipe", unit="f", disable=not progress)):
        omega = 2 * math.pi * f
        grid = wavenumber_grid(omega, shear_speeds_m_s=[soil.shear_wave_speed_m_s], p_speeds_m_s=[cp],
                               damping_ratio=soil.damping_ratio, footprint_length_m=length,
                               receiver_distance_m=max([math.hypot(x, y + tunnel.inner_radius_m) for x, y in points],
                                                       default=0.0) + 0.5 * tunnel.footprint_width_m,
                               sampling=sampling)

        def integrands(k, omega=omega):
            footprint, values = section_response(tunnel, omega, k, points_m=points, orders=orders)
            load = sinc(0.5 * k * length)
            return np.vstack([load**2 * footprint, load * values])

        k, _, transformed, report = refine_for_transform(grid, integrands, distance, tolerance=tolerance,
                                                         floor=1e-7, max_rounds=12)
        invert[i], at[i] = transformed[:, 0], transformed[:, 1:].T
        logger.info("pipe-in-pipe %.4g Hz: %d wavenumbers, %d rounds", f, k.size, report.rounds)
    return SoilFRF(frequency_hz=frequency, distance_m=distance, invert_m_per_n=invert, receiver_names=names,
                   receiver_xy_m=np.array(points, dtype=float).reshape(-1, 2), receiver_m_per_n=at,
                   attrs={"model": "pipe-in-pipe", "orders": str(orders or "auto"),
                          "transform_tolerance": str(tolerance)})
