"""Time history of a train passage by Betti-Rayleigh reciprocity (paper §2, last part).

Physics
-------
The coupled solve gives, for a train standing over the modelled stretch, the pad forces per
unit roughness ``F_i(f)`` at pads ``x_i`` (train frame, m). The response at a receiver whose
longitudinal offset from the train frame origin is ``xi`` follows from the soil receptance
``H(f, |xi - x_i|)``:

- coherent:    ``T(f, xi) = sum_i H(f, |xi - x_i|) F_i(f)``, response PSD ``|T|^2 G_D``;
- incoherent (paper eq. 5): ``P(f, xi) = sum_i |H|^2 |F_i|^2``, response PSD ``P G_D``.

By reciprocity the response at a fixed point to the source moving at ``V`` is the response
to the fixed source seen by an observer moving at ``V``: at time ``t`` the observer is at
``xi(t) = -V t`` (``t = 0`` when the train frame origin passes the receiver section). Each
observer position has its own stationary history, synthesised as a sum of harmonics with
**one** set of random phases ``phi_k`` (one roughness realisation, seeded) shared by every
position; the history at the fixed point takes from each position only the sample at the time
the observer is there, evaluated directly as one DFT sum rather than a full inverse FFT:

.. math:: u(t_n) = \\mathrm{Re} \\sum_k A_k(\\xi_n)\\, e^{i(2\\pi f_k t_n + \\phi_k)}, \\qquad
          A_k = \\sqrt{2 G_D(f_k) \\Delta f}\\; T(f_k, \\xi_n)
          \\;\\text{or}\\; \\sqrt{2 G_D(f_k) \\Delta f\\, P(f_k, \\xi_n)},

so that ``E[u^2] = sum_k G_D |T|^2 Delta f``, the PSD integral, at every instant. The synthesis
grid is ``f_k = k / T_rec`` with ``T_rec`` the record duration: the record is one period of the
synthesised process, so its time-average variance equals the PSD sum exactly (Parseval) and no
harmonic repeats within the passage.

Velocity and acceleration are the time derivatives of the composed displacement. The observer
moves, ``d xi / dt = -V``, so besides ``i 2 pi f_k A_k`` they carry the convective terms:

.. math:: \\dot u = \\mathrm{Re} \\sum_k \\big(i\\omega_k A_k - V A_k'\\big) e^{i(\\omega_k t + \\phi_k)},
          \\quad
          \\ddot u = \\mathrm{Re} \\sum_k \\big(-\\omega_k^2 A_k - 2 i \\omega_k V A_k'
          + V^2 A_k''\\big) e^{i(\\omega_k t + \\phi_k)},

``A_k' = dA_k/dxi``. The term is not small: near the source the FRF changes along the track over
a length much shorter than a wavelength, so ``V |A'| / (omega |A|)`` is large at low frequency
(on the Table 1 rail on its pads at 10 m/s, leaving it out errs by 18 % of the peak velocity at
10 Hz, 4 % at 50 Hz; tests/test_timehistory.py). ``A_k`` is a natural cubic spline of the
tabulated spectra along ``xi`` (``T``, or ``sqrt(P)`` for the incoherent form), so ``A'`` and
``A''`` are exact derivatives of the interpolant that the displacement uses.

The incoherent form has no phase across positions, so its histories carry the spectral
amplitudes only; the coherent form keeps the phase of ``T`` and thus the actual interference of
the pad contributions (docs/prediction.md).

Geometry of the passage: the FRF is zero beyond ``max_distance_m`` (the modelled length), so the
response is non-zero for ``xi`` in ``[x_min - d_max, x_max + d_max]``; the default duration spans
exactly that, the train entering and leaving the modelled stretch.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from tqdm.auto import tqdm

from .psd import RESPONSE_SUMS

logger = logging.getLogger(__name__)

#: Complex elements evaluated per block of the direct DFT sums (memory bound, ~64 MB).
_BLOCK_ELEMENTS = 2 ** 22
#: Amplitude tables of the receivers composed together (`synthesise_passages`), bytes: 11
#: receivers of the Turin passage (2 x 2,381 offsets x 3,558 harmonics, real) hold 1.5 GB.
TABLE_BYTES = 1.6e9


def _positive(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a number ({unit}), got {type(value).__name__}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0 {unit}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PassageSettings:
    """How a passage is synthesised.

    Attributes
    ----------
    speed_m_s : float
        Train speed, m/s.
    sample_rate_hz : float, default: 1024.0
        Sampling rate of the history, Hz; must exceed twice the highest spectrum frequency.
    seed : int, default: 1
        Seed of the roughness realisation (the random phases).
    response_sum : str, default: "incoherent"
        ``"incoherent"`` (paper eq. 5) or ``"coherent"``.
    duration_s : float or None, default: None
        Record duration, s, centred on the passage; None spans the whole passage.
    position_step_m : float, default: 0.05
        Spacing of the offsets at which the response spectra are tabulated before linear
        interpolation onto the observer positions, m.
    """

    speed_m_s: float
    sample_rate_hz: float = 1024.0
    seed: int = 1
    response_sum: str = "incoherent"
    duration_s: float | None = None
    position_step_m: float = 0.05

    def __post_init__(self) -> None:
        _positive(self.speed_m_s, "speed_m_s", "m/s")
        _positive(self.sample_rate_hz, "sample_rate_hz", "Hz")
        _positive(self.position_step_m, "position_step_m", "m")
        if self.duration_s is not None:
            _positive(self.duration_s, "duration_s", "s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.response_sum not in RESPONSE_SUMS:
            raise ValueError(
                f"response_sum must be one of {RESPONSE_SUMS}, got {self.response_sum!r}")


# --------------------------------------------------------------------------- synthesis kernel

def synthesis_frequencies(duration_s: float, f_min_hz: float, f_max_hz: float) -> np.ndarray:
    """Harmonics ``k / duration_s`` inside ``[f_min_hz, f_max_hz]``, Hz."""
    duration_s = _positive(duration_s, "duration_s", "s")
    df = 1.0 / duration_s
    k = np.arange(int(np.ceil(f_min_hz / df - 1e-9)), int(np.floor(f_max_hz / df + 1e-9)) + 1)
    k = k[k > 0]
    if k.size == 0:
        raise ValueError(f"no harmonic of 1/{duration_s} s between {f_min_hz} and {f_max_hz} Hz")
    return k * df


def random_phases(count: int, seed: int) -> np.ndarray:
    """Uniform phases in ``[0, 2 pi)``: one roughness realisation, reproducible by its seed."""
    return np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, count)


def compose(times_s, offsets_m, frequency_hz, amplitude, phases_rad, *,
            derivatives: tuple[int, ...] = (0,), offset_rate_m_s: float = 0.0,
            progress: bool = False) -> np.ndarray:
    """Moving-observer composition: one directly evaluated sample per observer position.

    Parameters
    ----------
    times_s : array_like, shape (nt,)
        Sample times, s.
    offsets_m : array_like, shape (nt,)
        Observer offset from the source frame at each sample time, m.
    frequency_hz : array_like, shape (nf,)
        Harmonics of the synthesis, Hz (>= 0).
    amplitude : callable or sequence of callables
        ``amplitude(frequency_hz, offsets_m) -> (n, nf)`` complex spectral amplitude ``A_k``
        (peak amplitude of harmonic k, in the unit of the response) at the given offsets; one
        row per offset. A sequence (one per receiver, e.g. from `amplitudes`) composes all
        receivers in one pass over the samples.
    phases_rad : array_like, shape (nf,) or (ns, nf)
        Random phase of each harmonic, the same for all positions; one row per roughness
        realisation to compose ``ns`` passages at once (`coupling.ensemble`): the amplitudes are
        then evaluated once and the sum becomes one matrix product for all realisations.
    derivatives : tuple of int, default: (0,)
        Time-derivative orders to return: 0 displacement, 1 velocity, 2 acceleration.
    offset_rate_m_s : float, default: 0.0
        ``d offset / dt``, m/s (``-V`` for a passage). Non-zero, the derivatives are total time
        derivatives of the composed displacement, with the convective terms of the offset's
        motion (module docstring), and `amplitude` must accept ``order=(0, 1, ...)`` and return
        the list of ``A_k`` and its derivatives along the offset up to the highest time
        derivative asked.
        Zero, ``A_k`` is held fixed: the derivative of each position's own history.
    progress : bool, default: False
        Show a tqdm bar over the blocks of samples.

    Returns
    -------
    ndarray, shape (len(derivatives), nt), or (ns, len(derivatives), nt) for 2-D phases
        ``Re sum_k D^d [A_k(offset(t)) exp(i (2 pi f_k t + phi_k))]`` at ``t_n``, with
        ``D^d = sum_m binom(d, m) r^m A_k^(m) (i 2 pi f_k)^(d-m)``, ``r = offset_rate_m_s``.
        For a sequence of amplitudes, one more leading axis: the receivers.

    Notes
    -----
    The amplitudes of `ResponseSpectra.amplitude` and `amplitudes` are cubic splines along the
    offset held as node tables (`SplineTables`), and two exact rearrangements of the same sum
    use them (``c`` the four node tables of the interval the sample falls in, values and moments
    at its two ends, ``w_{mc}(x_n)`` the spline's weights, ``p = d - m``):

    .. math:: u_d(t_n) = \\sum_{m, c} \\binom{d}{m} r^m w_{mc}(x_n)\\,
              \\mathrm{Re} \\sum_k T_c[j_n, k]\\, (i\\omega_k)^p e^{i(\\omega_k t_n + \\phi_k)}.

    - one realisation (a prediction, any number of receivers): the samples of one interval of
      the offset table share its node rows, so the inner sums of all receivers, node tables
      and powers ``p`` for those samples are one small matrix product (node rows times the
      phase factors of the samples), with no gathered copy of the table per sample;
    - many realisations (an ensemble): the spline and its derivative factors are evaluated once
      per sample, ``E_d[n, k]``, and the realisations are one matrix product
      ``Re(E_d e^{i phi_sk})`` over the harmonics.

    Both do the multiply-adds of the direct sum only (no approximation: equal to round-off,
    tests/test_timehistory.py). A plain callable (no tables) is evaluated block by block.
    """
    t = np.asarray(times_s, dtype=float)
    x = np.asarray(offsets_m, dtype=float)
    f = np.asarray(frequency_hz, dtype=float)
    phi = np.asarray(phases_rad, dtype=float)
    if t.ndim != 1 or x.shape != t.shape or t.size == 0:
        raise ValueError(f"times_s and offsets_m must be 1-D of equal, non-zero length, got "
                         f"shapes {t.shape} and {x.shape}")
    if f.ndim != 1 or phi.ndim not in (1, 2) or phi.shape[-1:] != f.shape or phi.size == 0:
        raise ValueError(f"frequency_hz must be 1-D and phases_rad (nf,) or (ns, nf) with the same "
                         f"nf, got shapes {f.shape} and {phi.shape}")
    single = phi.ndim == 1
    phi = np.atleast_2d(phi)
    if np.any(f < 0):
        raise ValueError("frequency_hz must be >= 0 Hz")
    if not derivatives or any(d not in (0, 1, 2) for d in derivatives):
        raise ValueError(f"derivatives must be orders among 0, 1, 2, got {derivatives!r}")
    rate = float(offset_rate_m_s)
    if not np.isfinite(rate):
        raise ValueError(f"offset_rate_m_s must be finite (m/s), got {offset_rate_m_s!r}")
    many = isinstance(amplitude, (list, tuple))
    callables = list(amplitude) if many else [amplitude]
    if not callables or not all(callable(a) for a in callables):
        raise TypeError("amplitude must be a callable or a non-empty sequence of callables "
                        "(e.g. ResponseSpectra.amplitude or timehistory.amplitudes)")
    # orders m of the offset derivative of A that enter, with binom(d, m) r^m
    orders = tuple(range(max(derivatives) + 1)) if rate != 0.0 else (0,)
    coefficient = np.array([[math.comb(d, m) * rate ** m if d >= m else 0.0 for m in orders]
                            for d in derivatives])  # (nd, nm)
    tables = [getattr(a, "tables", None) for a in callables]
    if all(isinstance(tb, SplineTables) for tb in tables):
        for tb in tables:
            if tb.harmonics_hz.shape != f.shape or not np.array_equal(tb.harmonics_hz, f):
                raise ValueError("an amplitude of ResponseSpectra.amplitude serves the harmonics "
                                 "it was built for only; build it for these frequency_hz")
        if phi.shape[0] == 1:
            out = _compose_by_interval(t, x, f, tables, phi[0], derivatives, orders,
                                       coefficient, progress)[:, None]
        else:
            out = np.stack([_compose_by_seed(t, x, f, tb, phi, derivatives, orders,
                                             coefficient, progress) for tb in tables])
    else:
        out = np.stack([_compose_plain(t, x, f, a, phi, derivatives, orders, coefficient,
                                       progress) for a in callables])
    out = out[:, 0] if single else out
    return out if many else out[0]


def _phase_blocks(t: np.ndarray, omega: np.ndarray, phi: np.ndarray, block: int, progress: bool):
    """``(start, stop, exp(i(omega_k t_n + phi_k)))`` over blocks of samples, shape (nb, nk).

    Uniform times: ``exp(i(w t_0 + phi)) * exp(i w b dt)``, the second factor computed once.
    """
    uniform = t.size > 1 and np.allclose(np.diff(t), t[1] - t[0], rtol=1e-9, atol=0.0)
    if uniform:
        steps = np.exp(1j * np.outer((t[1] - t[0]) * np.arange(min(block, t.size)), omega))
    for start in tqdm(range(0, t.size, block), disable=not progress, desc="passage samples",
                      unit="block"):
        stop = min(start + block, t.size)
        if uniform:
            yield start, stop, steps[:stop - start] * np.exp(1j * (omega * t[start] + phi))
        else:
            yield start, stop, np.exp(1j * (np.outer(t[start:stop], omega) + phi))


def _powers(derivatives, orders) -> list[int]:
    """Powers ``p = d - m`` of ``i omega`` that the terms (d, m) need."""
    return sorted({d - m for d in derivatives for m in orders if m <= d})


def _compose_by_interval(t, x, f, tables, phi, derivatives, orders, coefficient, progress):
    """One realisation, all receivers: per interval of the offset table, one matrix product.

    Returns shape (nrec, nd, nt).
    """
    omega = 2.0 * np.pi * f
    nodes = _node_stack(tables)  # (nx, 2 nrec, nk): values then moments of receiver r at 2r, 2r+1
    nx, rows, nk = nodes.shape
    complex_nodes = np.iscomplexobj(nodes)
    first = tables[0]
    j, weights = _spline_weights(x, first.offset0_m, first.step_m, nx, orders)  # (nm, 4, nt)
    powers = _powers(derivatives, orders)
    npow = len(powers)
    # inner[n, node (j, j+1), row, power]: Re sum_k node_row[k] (i w_k)^p exp(i(w_k t_n + phi_k))
    inner = np.empty((t.size, 2, rows, npow))
    width = 2 * nk if complex_nodes else nk
    block = max(1, min(t.size, _BLOCK_ELEMENTS // max(1, npow * width)))
    flat = nodes.view(float).reshape(nx, rows, width) if complex_nodes else nodes
    for start, stop, phase in _phase_blocks(t, omega, phi, block, progress):
        factors = np.empty((stop - start, npow, nk), dtype=complex)
        for q, p in enumerate(powers):
            factors[:, q] = phase * (1j * omega) ** p if p else phase
        # Re(T F) = Re T Re F - Im T Im F: pairs (re, im) of T against (Re F, -Im F)
        right = np.conj(factors).view(float) if complex_nodes else factors.real.copy()
        jb = j[start:stop]
        order = np.argsort(jb, kind="stable")
        cuts = np.flatnonzero(np.diff(jb[order])) + 1
        for group in np.split(order, cuts):
            lo = jb[group[0]]
            if group[-1] - group[0] + 1 == group.size:  # consecutive samples: a view
                group = slice(group[0], group[-1] + 1)
            left = flat[lo:lo + 2].reshape(2 * rows, width)
            product = left @ right[group].reshape(-1, width).T  # (2 rows, ng npow)
            inner[np.arange(start, stop)[group]] = product.reshape(2, rows, -1, npow).transpose(2, 0, 1, 3)
    nrec = rows // 2
    inner = inner.reshape(t.size, 2, nrec, 2, npow)  # (n, node, receiver, value|moment, p)
    out = np.zeros((nrec, len(derivatives), t.size))
    tables_of = ((0, 0), (1, 0), (0, 1), (1, 1))  # weight c -> (node, value|moment)
    for a, d in enumerate(derivatives):
        for b, m in enumerate(orders):
            if m > d or coefficient[a, b] == 0.0:
                continue
            q = powers.index(d - m)
            for c, (node, kind) in enumerate(tables_of):
                if np.any(weights[b, c]):
                    out[:, a] += (coefficient[a, b] * weights[b, c]) * inner[:, node, :, kind, q].T
    return out


def _compose_by_seed(t, x, f, table, phi, derivatives, orders, coefficient, progress):
    """Many realisations, one receiver: ``E_d[n, k]`` once per sample, then one product over
    the realisations. Returns shape (ns, nd, nt)."""
    omega = 2.0 * np.pi * f
    nk, ns, nd = f.size, phi.shape[0], len(derivatives)
    values, moments = table.values, table.moments
    j, weights = _spline_weights(x, table.offset0_m, table.step_m, values.shape[0], orders)
    seeds = np.concatenate([np.cos(phi), -np.sin(phi)], axis=1)  # Re(E e^{i phi})
    out = np.empty((ns, nd, t.size))
    block = max(1, min(t.size, _BLOCK_ELEMENTS // (max(1, nk) * (len(orders) + nd))))
    for start, stop, phase in _phase_blocks(t, omega, np.zeros(nk), block, progress):
        jb = j[start:stop]
        nodes = (values[jb], values[jb + 1], moments[jb], moments[jb + 1])
        spline = []  # A^(m) at the samples, (nb, nk)
        for b in range(len(orders)):
            total = np.zeros(nodes[0].shape, dtype=np.result_type(values, float))
            for c, node in enumerate(nodes):
                if np.any(weights[b, c, start:stop]):
                    total += weights[b, c, start:stop, None] * node
            spline.append(total)
        del nodes
        e = np.empty((nd, stop - start, 2 * nk))
        for a, d in enumerate(derivatives):
            total = np.zeros((stop - start, nk), dtype=complex)
            for b, m in enumerate(orders):
                if m <= d and coefficient[a, b] != 0.0:
                    total += (coefficient[a, b] * (1j * omega) ** (d - m)) * spline[b]
            total *= phase
            e[a, :, :nk], e[a, :, nk:] = total.real, total.imag
        out[:, :, start:stop] = (e.reshape(-1, 2 * nk) @ seeds.T).reshape(
            nd, stop - start, ns).transpose(2, 0, 1)
    return out


def _compose_plain(t, x, f, amplitude, phi, derivatives, orders, coefficient, progress):
    """Any amplitude callable, block by block. Returns shape (ns, nd, nt)."""
    omega = 2.0 * np.pi * f
    ns, nd = phi.shape[0], len(derivatives)
    seeds = np.exp(1j * phi)  # (ns, nf)
    out = np.empty((ns, nd, t.size))
    block = max(1, min(t.size, _BLOCK_ELEMENTS // max(1, f.size)))
    for start, stop, phase in _phase_blocks(t, omega, np.zeros(f.size), block, progress):
        nb = stop - start
        values = ([amplitude(f, x[start:stop])] if len(orders) == 1
                  else amplitude(f, x[start:stop], order=orders))
        total = np.zeros((nd, nb, f.size), dtype=complex)
        for b, (m, a) in enumerate(zip(orders, values)):
            a = np.asarray(a)
            if a.shape != (nb, f.size):
                raise ValueError(f"amplitude returned shape {a.shape}, expected {(nb, f.size)}")
            for k, d in enumerate(derivatives):
                if m <= d and coefficient[k, b] != 0.0:
                    total[k] += (coefficient[k, b] * (1j * omega) ** (d - m)) * a
        out[:, :, start:stop] = ((total * phase).reshape(nd * nb, f.size) @ seeds.T).real.reshape(
            nd, nb, ns).transpose(2, 0, 1)
    return out


# --------------------------------------------------------------------------- response spectra

@dataclass(frozen=True)
class ResponseSpectra:
    """Response per unit roughness at one receiver, tabulated over observer offsets.

    Attributes
    ----------
    frequency_hz : ndarray, shape (nf,)
        Frequencies of the coupled solve, Hz.
    offset_m : ndarray, shape (nx,)
        Observer offsets from the train frame origin, m, uniformly spaced and increasing.
    response_sum : str
        ``"coherent"``: `values` is the complex transfer ``T`` (m per m of roughness);
        ``"incoherent"``: `values` is ``P = sum_i |H F_i|^2`` (dimensionless, m^2 per m^2).
    values : ndarray, shape (nf, nx)
    """

    frequency_hz: np.ndarray
    offset_m: np.ndarray
    response_sum: str
    values: np.ndarray

    def __post_init__(self) -> None:
        if self.response_sum not in RESPONSE_SUMS:
            raise ValueError(
                f"response_sum must be one of {RESPONSE_SUMS}, got {self.response_sum!r}")
        if self.values.shape != (self.frequency_hz.size, self.offset_m.size):
            raise ValueError(f"values must have shape (nf, nx) = "
                             f"{(self.frequency_hz.size, self.offset_m.size)}, "
                             f"got {self.values.shape}")
        step = np.diff(self.offset_m)
        if self.offset_m.size < 2 or np.any(step <= 0) or not np.allclose(step, step[0],
                                                                          rtol=1e-6):
            raise ValueError("offset_m must hold at least 2 uniformly spaced, increasing offsets")

    def power(self) -> np.ndarray:
        """``|T|^2`` or ``P``: response PSD per unit roughness PSD, shape (nf, nx)."""
        if self.response_sum == "coherent":
            return np.abs(self.values) ** 2
        return self.values

    def amplitude(self, roughness_psd: Callable, frequency_hz, df_hz: float) -> Callable:
        """Spectral amplitude callable for `compose`: linear in frequency, cubic spline in offset.

        Parameters
        ----------
        roughness_psd : callable
            ``G_D(frequency_hz)``, one-sided, m^2/Hz.
        frequency_hz : array_like, shape (nk,)
            Synthesis harmonics, Hz, inside the spectra's frequency range.
        df_hz : float
            Spacing of the synthesis harmonics, Hz.

        Returns
        -------
        callable
            ``evaluate(frequency_hz, offsets_m, order=0) -> (n, nk)``: ``A_k`` (``order=0``) or
            its first or second derivative along the offset (per m, per m^2) for these
            harmonics, or a list of them for a tuple of orders; zero at offsets outside the
            table. Its ``tables`` attribute (`SplineTables`) is what `compose` works from.

        Notes
        -----
        Along the offset ``A_k`` is the natural cubic spline through the tabulated values
        (``T``, or ``sqrt(P)`` for the incoherent sum): twice continuously differentiable, so
        the composed displacement has exact first and second time derivatives (velocity and
        acceleration with their convective terms), and it converges as ``h^4`` (value),
        ``h^3`` (slope), ``h^2`` (curvature) in the step ``h``. The spline is held as its values
        and second derivatives ("moments") at the nodes, two tables instead of four
        coefficients, and evaluated in the moment form (e.g. Press et al., Numerical Recipes,
        §3.3); scipy's CubicSpline would store four. `amplitudes` builds several receivers'
        at once, in one table that `compose` reads without copying.
        """
        return amplitudes([self], roughness_psd, frequency_hz, df_hz)[0]


@dataclass(frozen=True, eq=False)
class SplineTables:
    """Node tables of the offset spline of ``A_k`` (`amplitudes`), as `compose` reads them.

    Attributes
    ----------
    harmonics_hz : ndarray, shape (nk,)
        The harmonics the tables are built for, Hz.
    offset0_m, step_m : float
        First node and node spacing of the offset table, m.
    stack : ndarray, shape (nx, 2 n, nk)
        Shared by the receivers of one `amplitudes` call: row ``2 i`` holds ``A_k`` of receiver
        ``i`` at the nodes (unit of the response), row ``2 i + 1`` its second derivative along
        the offset (per m^2); real (incoherent sum) or complex (coherent).
    index : int
        This receiver's ``i``.
    """

    harmonics_hz: np.ndarray
    offset0_m: float
    step_m: float
    stack: np.ndarray
    index: int

    @property
    def values(self) -> np.ndarray:
        """``A_k`` at the nodes, shape (nx, nk)."""
        return self.stack[:, 2 * self.index]

    @property
    def moments(self) -> np.ndarray:
        """Second derivative of ``A_k`` along the offset at the nodes, per m^2, shape (nx, nk)."""
        return self.stack[:, 2 * self.index + 1]


def amplitudes(spectra: Sequence[ResponseSpectra], roughness_psd: Callable, frequency_hz,
               df_hz: float) -> list[Callable]:
    """The amplitude callables of `ResponseSpectra.amplitude` for several receivers at once.

    The receivers of one passage share the offsets and the harmonics; their node tables are
    built into one array (`SplineTables.stack`), so that `compose` composes them all in one
    pass over the samples. Same values as one `ResponseSpectra.amplitude` per receiver.

    Parameters
    ----------
    spectra : sequence of ResponseSpectra
        Same offsets, frequencies and response sum.
    roughness_psd, frequency_hz, df_hz
        As for `ResponseSpectra.amplitude`.

    Returns
    -------
    list of callable, one per spectra
    """
    spectra = list(spectra)
    if not spectra:
        raise ValueError("spectra must hold at least one ResponseSpectra")
    first = spectra[0]
    for other in spectra[1:]:
        if (other.response_sum != first.response_sum
                or not np.array_equal(other.offset_m, first.offset_m)
                or not np.array_equal(other.frequency_hz, first.frequency_hz)):
            raise ValueError("spectra composed together must share offset_m, frequency_hz and "
                             "response_sum (the receivers of one passage); build separate "
                             "amplitudes otherwise")
    harmonics = np.asarray(frequency_hz, dtype=float)
    scale = np.sqrt(2.0 * np.asarray(roughness_psd(harmonics), dtype=float) * df_hz)
    step = first.offset_m[1] - first.offset_m[0]
    dtype = complex if first.response_sum == "coherent" else float
    stack = np.empty((first.offset_m.size, 2 * len(spectra), harmonics.size), dtype=dtype)

    def build(i: int) -> None:
        rows = _interp_frequency(spectra[i].frequency_hz, spectra[i].values, harmonics)
        if dtype is float:
            np.sqrt(np.maximum(rows, 0.0, out=rows), out=rows)
        np.multiply(scale, rows, out=stack[:, 2 * i])
        del rows
        stack[:, 2 * i + 1] = _spline_moments(stack[:, 2 * i], step)

    if len(spectra) == 1:
        build(0)
    else:  # receivers side by side on the cores (numpy and LAPACK release the GIL)
        from concurrent.futures import ThreadPoolExecutor

        from .distributed import local_workers

        with ThreadPoolExecutor(max_workers=min(len(spectra), local_workers())) as pool:
            list(pool.map(build, range(len(spectra))))
    return [_evaluator(SplineTables(harmonics, float(first.offset_m[0]), float(step), stack, i))
            for i in range(len(spectra))]


def _evaluator(tables: SplineTables) -> Callable:
    """``evaluate(frequency_hz, offsets_m, order=0)`` of `ResponseSpectra.amplitude`."""
    harmonics = tables.harmonics_hz

    def evaluate(frequency: np.ndarray, offsets_m: np.ndarray, order=0):
        if frequency.shape != harmonics.shape or not np.array_equal(frequency, harmonics):
            raise ValueError("evaluate() serves the harmonics it was built for only")
        orders = (order,) if np.isscalar(order) else tuple(order)
        if not orders or any(m not in (0, 1, 2) for m in orders):
            raise ValueError(f"order must be 0, 1 or 2 (derivative along the offset) or a "
                             f"tuple of them, got {orders!r}")
        values, moments = tables.values, tables.moments
        j, weights = _spline_weights(offsets_m, tables.offset0_m, tables.step_m,
                                     values.shape[0], orders)
        nodes = (values[j], values[j + 1], moments[j], moments[j + 1])
        out = []
        for weight in weights:
            total = np.zeros(nodes[0].shape, dtype=values.dtype)
            for c, node in enumerate(nodes):
                if np.any(weight[c]):
                    total += weight[c][:, None] * node
            out.append(total)
        return out[0] if np.isscalar(order) else out

    evaluate.tables = tables
    return evaluate


def _spline_weights(offsets_m, offset0_m: float, step_m: float, nodes: int,
                    orders: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Interval and moment-form weights of a natural cubic spline on a uniform node table.

    Returns the lower node ``j`` of each offset's interval, shape (n,), and the weights, shape
    (len(orders), 4, n), of (value at j, value at j + 1, moment at j, moment at j + 1) for each
    derivative order along the offset (Press et al., Numerical Recipes, §3.3, eq. 3.3.3 and
    its derivatives); zero outside the table.
    """
    position = (np.asarray(offsets_m, dtype=float) - offset0_m) / step_m
    inside = ((position >= -1e-9) & (position <= nodes - 1 + 1e-9)).astype(float)
    j = np.clip(np.floor(position).astype(int), 0, nodes - 2)
    w = np.clip(position - j, 0.0, 1.0)
    v = 1.0 - w
    h = step_m
    zero = np.zeros_like(w)
    table = {
        0: (v, w, h ** 2 / 6 * (v ** 3 - v), h ** 2 / 6 * (w ** 3 - w)),
        1: (zero - 1.0 / h, zero + 1.0 / h, h / 6 * (1 - 3 * v ** 2), h / 6 * (3 * w ** 2 - 1)),
        2: (zero, zero, v, w),
    }
    return j, np.array([table[m] for m in orders]) * inside


def _node_stack(tables: Sequence[SplineTables]) -> np.ndarray:
    """The node rows of these receivers, (nx, 2 n, nk): their shared stack, or a copy."""
    shared = tables[0].stack
    if (all(tb.stack is shared for tb in tables)
            and [tb.index for tb in tables] == list(range(shared.shape[1] // 2))):
        return shared
    first = tables[0]
    for tb in tables[1:]:
        if (tb.stack.shape[0] != shared.shape[0] or tb.offset0_m != first.offset0_m
                or tb.step_m != first.step_m):
            raise ValueError("amplitudes composed together must share their offset table "
                             "(the receivers of one passage)")
    out = np.empty((shared.shape[0], 2 * len(tables), shared.shape[2]),
                   dtype=np.result_type(*(tb.stack for tb in tables)))
    for i, tb in enumerate(tables):
        out[:, 2 * i], out[:, 2 * i + 1] = tb.values, tb.moments
    return out


def _spline_moments(values: np.ndarray, step: float) -> np.ndarray:
    """Second derivatives at the nodes of the natural cubic spline through ``values`` (nx, ...).

    Uniform step ``h``: ``M_{j-1} + 4 M_j + M_{j+1} = 6 (y_{j+1} - 2 y_j + y_{j-1}) / h^2`` with
    ``M_0 = M_{n-1} = 0`` (the response vanishes at the ends of the table), one tridiagonal
    solve (scipy.linalg.solve_banded) for every column.
    """
    n = values.shape[0]
    moments = np.zeros_like(values)
    if n < 3:
        return moments
    rhs = values[2:] - 2.0 * values[1:-1]  # (y_{j+1} - 2 y_j) + y_{j-1}, in place
    rhs += values[:-2]
    rhs *= 6.0 / step ** 2
    bands = np.empty((2, n - 2))  # upper form of the symmetric positive definite [1 4 1]
    bands[0], bands[1] = 1.0, 4.0
    moments[1:-1] = scipy.linalg.solveh_banded(bands, rhs.reshape(n - 2, -1), overwrite_b=True,
                                               check_finite=False).reshape(rhs.shape)
    return moments


def _interp_frequency(grid_hz: np.ndarray, table: np.ndarray, frequency_hz) -> np.ndarray:
    """Linear interpolation of ``table`` (nf, nx) to ``frequency_hz``, as rows (nx, nk)."""
    f = np.asarray(frequency_hz, dtype=float)
    if np.any(f < grid_hz[0] * (1 - 1e-9)) or np.any(f > grid_hz[-1] * (1 + 1e-9)):
        raise ValueError(f"synthesis frequencies must lie in the spectra's range "
                         f"[{grid_hz[0]}, {grid_hz[-1]}] Hz")
    i = np.clip(np.searchsorted(grid_hz, f, side="right") - 1, 0, grid_hz.size - 2)
    w = np.clip((f - grid_hz[i]) / (grid_hz[i + 1] - grid_hz[i]), 0.0, 1.0)
    columns = table.T  # (nx, nf): each offset's spectrum, gathered at the harmonics
    rows = columns[:, i]
    rows *= 1 - w  # (1 - w) a + w b, in place
    rows += w * columns[:, i + 1]
    return rows


def pad_response_spectra(frequency_hz, pad_position_m, pad_force_per_roughness,
                         receptance: Callable, offset_m, *, response_sum: str = "incoherent",
                         progress: bool = False) -> ResponseSpectra:
    """Tabulate the response per unit roughness at one receiver over observer offsets.

    Parameters
    ----------
    frequency_hz : array_like, shape (nf,)
        Frequencies of the coupled solve, Hz.
    pad_position_m : array_like, shape (npad,)
        Pad positions in the train frame, m.
    pad_force_per_roughness : array_like, shape (nf, npad)
        Complex pad forces per unit roughness, N/m.
    receptance : callable
        ``receptance(frequency_hz, distance_m) -> (nf,) + distance.shape`` complex m/N, for
        instance ``functools.partial(soil_frf.receiver_at, name)``.
    offset_m : array_like, shape (nx,)
        Uniformly spaced, increasing observer offsets, m.
    response_sum : str, default: "incoherent"
        ``"incoherent"`` or ``"coherent"``.
    progress : bool, default: False

    Returns
    -------
    ResponseSpectra
    """
    f = np.asarray(frequency_hz, dtype=float)
    pads = np.asarray(pad_position_m, dtype=float)
    forces = np.asarray(pad_force_per_roughness)
    x = np.asarray(offset_m, dtype=float)
    if forces.shape != (f.size, pads.size):
        raise ValueError(f"pad_force_per_roughness must have shape (nf, npad) = "
                         f"{(f.size, pads.size)}, got {forces.shape}")
    if response_sum not in RESPONSE_SUMS:
        raise ValueError(f"response_sum must be one of {RESPONSE_SUMS}, got {response_sum!r}")
    dtype = complex if response_sum == "coherent" else float
    values = np.empty((f.size, x.size), dtype=dtype)
    # offsets and pads on one grid (the default: offsets every 0.05 m, pads 1 m apart) repeat
    # the same pad-to-observer distances many times: the receptance is interpolated once per
    # distinct distance (the same floating-point values, so the same numbers) and gathered
    distance, inverse = np.unique(x[:, None] - pads[None, :], return_inverse=True)
    inverse = inverse.reshape(x.size, pads.size)
    h = receptance(f, distance)  # (nf, nu)
    if response_sum == "coherent":
        weights = forces
    else:
        h, weights = np.abs(h) ** 2, np.abs(forces) ** 2
    block = max(1, _BLOCK_ELEMENTS // max(1, f.size * pads.size))
    for start in tqdm(range(0, x.size, block), disable=not progress,
                      desc="response spectra", unit="block"):
        stop = min(start + block, x.size)
        values[:, start:stop] = np.einsum("fcp,fp->fc", h[:, inverse[start:stop]], weights)
    return ResponseSpectra(f, x, response_sum, values)


# --------------------------------------------------------------------------- the passage

@dataclass(frozen=True)
class Passage:
    """A synthesised passage at one receiver.

    Attributes
    ----------
    time_s : ndarray, shape (nt,)
        Time, s; 0 when the train frame origin passes the receiver section.
    offset_m : ndarray, shape (nt,)
        Observer offset from the train frame origin, ``-V t``, m.
    displacement_m, velocity_m_s : ndarray, shape (nt,)
        Vertical displacement (positive down) and velocity, its exact time derivative.
    frequency_hz : ndarray
        Synthesis harmonics, Hz.
    settings : PassageSettings
    acceleration_m_s2 : ndarray, shape (nt,), or None
        Vertical acceleration, the exact second time derivative of the displacement.
    """

    time_s: np.ndarray
    offset_m: np.ndarray
    displacement_m: np.ndarray
    velocity_m_s: np.ndarray
    frequency_hz: np.ndarray
    settings: PassageSettings
    acceleration_m_s2: np.ndarray | None = None


def passage_window(pad_position_m, max_distance_m: float,
                   settings: PassageSettings) -> tuple[np.ndarray, np.ndarray]:
    """Sample times and observer offsets of a passage.

    The default window spans the offsets where the response can be non-zero,
    ``[min(x_i) - d_max, max(x_i) + d_max]``; a set `settings.duration_s` is centred on it.

    Returns
    -------
    time_s, offset_m : ndarray
    """
    pads = np.asarray(pad_position_m, dtype=float)
    v = settings.speed_m_s
    t_first = -(pads.max() + max_distance_m) / v
    t_last = -(pads.min() - max_distance_m) / v
    duration = settings.duration_s if settings.duration_s is not None else t_last - t_first
    centre = 0.5 * (t_first + t_last)
    n = int(round(duration * settings.sample_rate_hz))
    if n < 2:
        raise ValueError(f"duration_s {duration!r} s holds fewer than 2 samples at "
                         f"{settings.sample_rate_hz} Hz")
    t = centre - 0.5 * n / settings.sample_rate_hz + np.arange(n) / settings.sample_rate_hz
    return t, -v * t


def synthesise_passage(spectra: ResponseSpectra, roughness_psd: Callable,
                       settings: PassageSettings, time_s, *,
                       progress: bool = False) -> Passage:
    """Compose displacement, velocity and acceleration at a fixed receiver for one passage.

    Parameters
    ----------
    spectra : ResponseSpectra
        Response per unit roughness over observer offsets covering ``-V * time_s``.
    roughness_psd : callable
        ``G_D(frequency_hz)``, one-sided, m^2/Hz.
    settings : PassageSettings
    time_s : array_like
        Uniform sample times at `settings.sample_rate_hz` (see `passage_window`).
    progress : bool, default: False

    Returns
    -------
    Passage
    """
    return synthesise_passages([spectra], roughness_psd, settings, time_s, progress=progress)[0]


def synthesise_passages(spectra: Sequence[ResponseSpectra], roughness_psd: Callable,
                        settings: PassageSettings, time_s, *,
                        progress: bool = False) -> list[Passage]:
    """`synthesise_passage` at several receivers of one passage, composed together.

    The receivers share the samples, harmonics and phases (one roughness realisation): their
    amplitude tables are built into one array (`amplitudes`) and composed in one pass over the
    samples (`compose`), in groups of at most `TABLE_BYTES` of tables. Same numbers as one
    `synthesise_passage` per receiver, to round-off.

    Parameters
    ----------
    spectra : sequence of ResponseSpectra
        One per receiver, all over the same offsets, covering ``-V * time_s``.
    roughness_psd, settings, time_s, progress
        As for `synthesise_passage`.

    Returns
    -------
    list of Passage, one per spectra
    """
    spectra = list(spectra)
    if not spectra:
        raise ValueError("spectra must hold at least one ResponseSpectra (one per receiver)")
    first = spectra[0]
    t = np.asarray(time_s, dtype=float)
    duration = t.size / settings.sample_rate_hz
    f_hi = first.frequency_hz[-1]
    if settings.sample_rate_hz <= 2 * f_hi:
        raise ValueError(f"sample_rate_hz must exceed twice the highest frequency "
                         f"({2 * f_hi} Hz), got {settings.sample_rate_hz} Hz")
    f = synthesis_frequencies(duration, first.frequency_hz[0], f_hi)
    phases = random_phases(f.size, settings.seed)
    offsets = -settings.speed_m_s * t
    for s in spectra:
        if offsets.min() < s.offset_m[0] - 1e-9 or offsets.max() > s.offset_m[-1] + 1e-9:
            raise ValueError(f"observer offsets [{offsets.min():.3f}, {offsets.max():.3f}] m "
                             f"leave the tabulated range [{s.offset_m[0]:.3f}, "
                             f"{s.offset_m[-1]:.3f}] m")
    logger.info("passage: %d samples, %d harmonics (df = %.4g Hz), seed %d, %s sum, %d "
                "receiver(s)", t.size, f.size, 1.0 / duration, settings.seed,
                first.response_sum, len(spectra))
    itemsize = 16 if first.response_sum == "coherent" else 8
    per_receiver = 2 * first.offset_m.size * f.size * itemsize
    group = max(1, int(TABLE_BYTES // per_receiver))
    passages = []
    for start in range(0, len(spectra), group):
        part = spectra[start:start + group]
        composed = compose(t, offsets, f, amplitudes(part, roughness_psd, f, 1.0 / duration),
                           phases, derivatives=(0, 1, 2), offset_rate_m_s=-settings.speed_m_s,
                           progress=progress)
        for u, v, a in composed:
            edge = max(abs(v[0]), abs(v[-1]))
            peak = np.max(np.abs(v))
            if peak > 0 and edge > 0.05 * peak:
                warnings.warn(
                    f"the velocity at the ends of the passage is {100 * edge / peak:.0f} % of "
                    f"its peak: the record is cut by the modelled length of the soil FRF or by "
                    f"duration_s; extend the FRF distance range or the duration", stacklevel=3)
            passages.append(Passage(t, offsets, u, v, f, settings, acceleration_m_s2=a))
        del composed
    return passages
