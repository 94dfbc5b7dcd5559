"""Vibration metrics of a vertical velocity record.

What a user reads at the end of a prediction (docs/physics.md, "What a user reads at the end"),
computed the same way for a predicted and for a measured record:

- **PPV**, the peak particle velocity ``max |v(t)|``.
- **Running RMS** with exponential time weighting (ISO 2631-1:1997 §6.3.1, its exponential form; ISO 8041)

  .. math:: v_\\tau(t) = \\Big[\\frac{1}{\\tau}\\int_{-\\infty}^{t} v^2(\\xi)\\,
            e^{-(t-\\xi)/\\tau}\\,d\\xi\\Big]^{1/2},

  with ``tau = 1 s`` ("slow") and ``tau = 0.125 s`` ("fast"), and its maximum (MTVV). The
  integral is evaluated as the first-order recursion ``y[n] = a y[n-1] + (1-a) v[n]^2`` with
  ``a = exp(-dt/tau)``, which is its exact value for a signal held constant over each sample
  (the filter has unit gain at 0 Hz, so the RMS of a steady signal is preserved).
- **Spectra**: the one-sided amplitude spectrum ``2|V_k|/N`` (m/s; a sine of amplitude A on a
  bin reads A) and the one-sided PSD by Welch's method (m^2/s^2/Hz), both from scipy.
- **One-third-octave band levels** over the IEC 61260-1 base-10 bands, exact mid-band
  frequencies ``f_m = 1000 * 10**(x/10)`` Hz and edges ``f_m * 10**(+-1/20)``, nominal 1 Hz
  (x = -30) to 315 Hz (x = -5); ``10 log10(v_band^2 / v_ref^2)`` in dB re 1e-9 m/s and in VdB
  re 1e-6 in/s = 2.54e-8 m/s. The band mean square comes from the rectangular-window DFT of the
  whole record (no taper), the one-sided power ``2|V_k|^2/N^2`` of bin ``k`` spread uniformly
  over its cell ``[f_k - df/2, f_k + df/2]`` and integrated over the band edges (an ideal,
  sharp-edged band filter; a cell cut by an edge is shared in proportion). By Parseval the band
  mean squares add up to the record's mean square (for content inside the band table, the
  0 Hz mean excluded) for any signal, and the DFT magnitudes of an event inside the record do
  not depend on where it sits: a tapered periodogram weights the record by ``w(t)^2`` and
  biases a transient by its position (a Hann window: +4 dB for a burst in the middle, -12 dB at
  1/8 of the record). An IEC 61260 filter bank was not chosen because its overlapping skirts do
  not add up to the mean square. Averaging times (``averaging=``): the whole record (default,
  ``L_eq`` over ``T``), the passage (``L_eq`` over the span where the fast running level of the
  record is within 10 dB of its maximum), and the maximum slow or fast running band level (the
  band signal ``irfft(sqrt(w_k) V_k)``, exponential running RMS, maximum); see
  docs/prediction.md for the reasons.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.signal

logger = logging.getLogger(__name__)

#: Reference velocity of the dB levels (ISO 1683), m/s.
REFERENCE_VELOCITY_DB_M_S = 1.0e-9
#: Reference velocity of VdB levels, 1 micro-inch per second, m/s.
REFERENCE_VELOCITY_VDB_M_S = 2.54e-8
#: Time constants of the exponential running RMS, s.
SLOW_TIME_CONSTANT_S = 1.0
FAST_TIME_CONSTANT_S = 0.125

#: Nominal mid-band frequencies of the IEC 61260-1 one-third-octave bands, 1 Hz to 315 Hz.
NOMINAL_BAND_CENTRES_HZ = (
    1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5,
    40.0, 50.0, 63.0, 80.0, 100.0, 125.0, 160.0, 200.0, 250.0, 315.0,
)
_BAND_INDEX_FIRST = -30  # x of the 1 Hz band: 1000 * 10**(-30/10) = 1 Hz


def _check_record(velocity_m_s, sample_rate_hz: float) -> np.ndarray:
    v = np.asarray(velocity_m_s)
    if v.ndim != 1 or v.size < 2:
        raise ValueError(
            f"velocity_m_s must be a 1-D array of at least 2 samples, got shape {v.shape}")
    if not np.issubdtype(v.dtype, np.floating) and not np.issubdtype(v.dtype, np.integer):
        raise TypeError(f"velocity_m_s must be real numbers (m/s), got dtype {v.dtype}")
    if not np.all(np.isfinite(v)):
        raise ValueError("velocity_m_s contains NaN or infinite samples")
    if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ValueError(f"sample_rate_hz must be finite and > 0 Hz, got {sample_rate_hz!r}")
    return v.astype(float)


def third_octave_bands(f_low_hz: float = 1.0, f_high_hz: float = 315.0):
    """IEC 61260-1 base-10 one-third-octave bands between two nominal mid-band frequencies.

    Parameters
    ----------
    f_low_hz, f_high_hz : float, default: 1.0, 315.0
        Nominal mid-band frequencies of the first and last band, Hz; both must be in
        `NOMINAL_BAND_CENTRES_HZ`.

    Returns
    -------
    nominal_hz, exact_hz, lower_hz, upper_hz : ndarray
        Nominal and exact mid-band frequencies and the band edges, Hz.
    """
    nominal = np.asarray(NOMINAL_BAND_CENTRES_HZ)
    for name, value in (("f_low_hz", f_low_hz), ("f_high_hz", f_high_hz)):
        if value not in NOMINAL_BAND_CENTRES_HZ:
            raise ValueError(f"{name} must be a nominal band centre in Hz "
                             f"{NOMINAL_BAND_CENTRES_HZ}, got {value!r}")
    if f_high_hz < f_low_hz:
        raise ValueError(f"f_high_hz ({f_high_hz} Hz) must be >= f_low_hz ({f_low_hz} Hz)")
    keep = (nominal >= f_low_hz) & (nominal <= f_high_hz)
    x = _BAND_INDEX_FIRST + np.flatnonzero(keep)
    exact = 1000.0 * 10.0 ** (x / 10.0)
    return nominal[keep], exact, exact * 10.0 ** (-1 / 20), exact * 10.0 ** (1 / 20)


#: Averaging times of the band levels (`band_levels` ``averaging=``).
BAND_AVERAGINGS = ("record", "passage", "max_slow", "max_fast")
#: The passage is the span where the fast running level is within this many dB of its maximum.
PASSAGE_THRESHOLD_DB = 10.0


@dataclass(frozen=True)
class BandLevels:
    """One-third-octave band levels of a velocity record.

    Attributes
    ----------
    nominal_hz, exact_hz, lower_hz, upper_hz : ndarray
        Band centres (nominal and exact) and edges, Hz.
    rms_m_s : ndarray
        Band RMS velocity over the averaging time, m/s.
    level_db : ndarray
        ``20 log10(rms / 1e-9 m/s)``, dB re 1e-9 m/s.
    level_vdb : ndarray
        ``20 log10(rms / 2.54e-8 m/s)``, VdB re 1e-6 in/s.
    resolved : ndarray of bool
        False where the band has no level: it is narrower than the frequency resolution
        ``1/T`` of the record (too short), reaches above Nyquist, or lies wholly outside
        ``content_range_hz`` (a prediction knows nothing there). Its RMS and levels are then
        NaN rather than a misleading number.
    complete : ndarray of bool
        False where the band reaches beyond the frequency range the record is known to contain
        (``content_range_hz``, e.g. the 1-300 Hz of a prediction): its level is a lower bound.
    averaging : str, default: "record"
        The averaging time, one of `BAND_AVERAGINGS`.
    averaging_time_s : float, default: nan
        The record duration (``"record"``), the passage duration (``"passage"``) or the time
        constant of the running RMS (``"max_slow"``, ``"max_fast"``), s.
    span_s : (float, float) or None, default: None
        For ``"record"`` and ``"passage"``: start and end of the averaged span, s from the
        first sample (end exclusive).
    """

    nominal_hz: np.ndarray
    exact_hz: np.ndarray
    lower_hz: np.ndarray
    upper_hz: np.ndarray
    rms_m_s: np.ndarray
    level_db: np.ndarray
    level_vdb: np.ndarray
    resolved: np.ndarray
    complete: np.ndarray
    averaging: str = "record"
    averaging_time_s: float = float("nan")
    span_s: tuple[float, float] | None = None


def _cell_weights(frequency_hz: np.ndarray, df_hz: float, lower_hz: float,
                  upper_hz: float) -> np.ndarray:
    """Fraction of each DFT cell ``[f_k - df/2, f_k + df/2]`` inside ``[lower, upper)``.

    The 0 Hz bin (the record's mean) belongs to no band.
    """
    left = np.maximum(frequency_hz - df_hz / 2, lower_hz)
    right = np.minimum(frequency_hz + df_hz / 2, upper_hz)
    w = np.clip((right - left) / df_hz, 0.0, 1.0)
    w[0] = 0.0
    return w


def band_cell_weights(frequency_hz: np.ndarray, df_hz: float, lower_hz, upper_hz) -> np.ndarray:
    """`_cell_weights` of every band, shape (nb, nbins): one row per band edge pair."""
    return np.array([_cell_weights(frequency_hz, df_hz, a, b) for a, b in zip(lower_hz, upper_hz)])


def record_band_mean_square(spectrum, n: int, cells: np.ndarray) -> np.ndarray:
    """Band mean squares over the whole record from its rfft (last axis), m^2/s^2.

    ``spectrum`` of shape (..., nbins) of records of ``n`` samples, ``cells`` the band cell
    weights (`band_cell_weights`); returns shape (..., nb). The one-sided power of each bin
    (Parseval: the sum over all bins is the mean square), shared among the bands by ``cells``.
    """
    power = 2.0 * np.abs(spectrum) ** 2 / n ** 2
    power[..., 0] /= 2.0
    if n % 2 == 0:
        power[..., -1] /= 2.0
    return power @ cells.T


def _check_content_range(content_range_hz) -> tuple[float, float] | None:
    if content_range_hz is None:
        return None
    try:
        lo, hi = (float(c) for c in content_range_hz)
    except (TypeError, ValueError):
        raise TypeError(f"content_range_hz must be a pair (low_hz, high_hz), got "
                        f"{content_range_hz!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"content_range_hz must be (low, high) with 0 <= low < high Hz, "
                         f"got {content_range_hz!r}")
    return lo, hi


def passage_span(velocity_m_s, sample_rate_hz: float, *,
                 threshold_db: float = PASSAGE_THRESHOLD_DB) -> tuple[int, int]:
    """Sample span of the passage: the fast running level within `threshold_db` of its maximum.

    The fast (0.125 s) exponential running RMS of the broadband record (ISO 2631-1:1997 §6.3.1, exponential form)
    follows the event closely; the passage runs from its first to its last sample at or above
    ``max - threshold_db``, the "10 dB down" duration of an event.

    Returns
    -------
    start, stop : int
        Sample indices, stop exclusive.
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    if not (np.isfinite(threshold_db) and threshold_db > 0):
        raise ValueError(f"threshold_db must be finite and > 0 dB, got {threshold_db!r}")
    fast = running_rms(v, sample_rate_hz, time_constant_s=FAST_TIME_CONSTANT_S)
    if fast.max() == 0:
        return 0, v.size
    above = np.flatnonzero(fast >= fast.max() * 10 ** (-threshold_db / 20))
    return int(above[0]), int(above[-1]) + 1


def band_levels(velocity_m_s, sample_rate_hz: float, *, f_low_hz: float = 1.0,
                f_high_hz: float = 315.0,
                content_range_hz: tuple[float, float] | None = None,
                averaging: str = "record",
                passage_s: tuple[float, float] | None = None) -> BandLevels:
    """One-third-octave band levels of a velocity record (module docstring).

    Parameters
    ----------
    velocity_m_s : array_like, shape (n,)
        Velocity samples, m/s, uniformly sampled.
    sample_rate_hz : float
        Sampling rate, Hz.
    f_low_hz, f_high_hz : float, default: 1.0, 315.0
        Nominal centres of the first and last band, Hz.
    content_range_hz : (float, float), optional
        Frequency range the record contains (a synthesised history is band limited); bands
        not wholly inside it are flagged incomplete, bands wholly outside it get NaN. Default:
        the whole band table is complete.
    averaging : str, default: "record"
        One of `BAND_AVERAGINGS`:

        - ``"record"``: mean square over the whole record, ``L_eq,T``. The default because it
          is the only one whose band mean squares add up to the record's mean square exactly
          and that needs no threshold; compare records of like duration.
        - ``"passage"``: mean square of the band signal over the passage, the span where the
          fast running level is within 10 dB of its maximum (`passage_span`), or `passage_s`.
          Independent of the quiet time around the event.
        - ``"max_slow"``, ``"max_fast"``: maximum of the exponential running RMS (1 s, 0.125 s)
          of the band signal, as a running-level analyser reads (the record starts from rest).
    passage_s : (float, float), optional
        Explicit passage span for ``averaging="passage"``, s from the first sample.

    Returns
    -------
    BandLevels

    Notes
    -----
    The band signals of ``"passage"`` and ``"max_*"`` are the inverse DFT of ``sqrt(w_k) V_k``,
    ``w_k`` the fraction of cell ``k`` in the band: their mean squares over the record equal the
    ``"record"`` levels, and the record is treated as periodic (it is, for a synthesised
    passage: its harmonics are ``k / T``).
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    if averaging not in BAND_AVERAGINGS:
        raise ValueError(f"averaging must be one of {BAND_AVERAGINGS}, got {averaging!r}")
    if passage_s is not None and averaging != "passage":
        raise ValueError(f"passage_s is only used with averaging='passage', got "
                         f"averaging={averaging!r}; drop passage_s or set averaging='passage'")
    content = _check_content_range(content_range_hz)
    nominal, exact, lower, upper = third_octave_bands(f_low_hz, f_high_hz)
    n = v.size
    duration = n / sample_rate_hz
    spectrum = np.fft.rfft(v)
    f = np.fft.rfftfreq(n, d=1.0 / sample_rate_hz)
    df = 1.0 / duration
    resolved = ((upper - lower) >= df * (1 - 1e-9)) & (upper <= sample_rate_hz / 2)
    if content is None:
        complete = np.ones(nominal.size, dtype=bool)
    else:
        lo, hi = content
        complete = (lower >= lo * (1 - 1e-9)) & (upper <= hi * (1 + 1e-9))
        resolved &= (upper > lo) & (lower < hi)
    span = None
    cells = band_cell_weights(f, df, lower, upper)  # (nb, nbins)
    if averaging == "record":
        mean_square = record_band_mean_square(spectrum, n, cells)
        span, time_s = (0.0, duration), duration
    else:
        if averaging == "passage":
            if passage_s is None:
                start, stop = passage_span(v, sample_rate_hz)
            else:
                start, stop = _span_samples(passage_s, n, sample_rate_hz)
            span = (start / sample_rate_hz, stop / sample_rate_hz)
            time_s = (stop - start) / sample_rate_hz
        else:
            time_s = SLOW_TIME_CONSTANT_S if averaging == "max_slow" else FAST_TIME_CONSTANT_S
        # every band signal in one inverse FFT of the (bands, bins) array
        bands = np.fft.irfft(np.sqrt(cells) * spectrum, n, axis=-1)
        if averaging == "passage":
            mean_square = np.mean(bands[:, start:stop] ** 2, axis=-1)
        else:
            mean_square = _running_mean_square(bands, sample_rate_hz, time_s).max(axis=-1)
    rms = np.where(resolved, np.sqrt(mean_square), np.nan)
    with np.errstate(divide="ignore"):
        level_db = 20 * np.log10(rms / REFERENCE_VELOCITY_DB_M_S)
        level_vdb = 20 * np.log10(rms / REFERENCE_VELOCITY_VDB_M_S)
    return BandLevels(nominal, exact, lower, upper, rms, level_db, level_vdb, resolved, complete,
                      averaging=averaging, averaging_time_s=float(time_s), span_s=span)


def _span_samples(passage_s, n: int, sample_rate_hz: float) -> tuple[int, int]:
    try:
        t0, t1 = (float(t) for t in passage_s)
    except (TypeError, ValueError):
        raise TypeError(f"passage_s must be a pair (start_s, end_s), got {passage_s!r}") from None
    duration = n / sample_rate_hz
    if not (np.isfinite(t0) and np.isfinite(t1) and 0 <= t0 < t1 <= duration * (1 + 1e-12)):
        raise ValueError(f"passage_s must be (start, end) with 0 <= start < end <= "
                         f"{duration:g} s (the record), got {passage_s!r}")
    start = int(round(t0 * sample_rate_hz))
    stop = max(start + 1, min(n, int(round(t1 * sample_rate_hz))))
    return start, stop


def running_rms(velocity_m_s, sample_rate_hz: float, *,
                time_constant_s: float = SLOW_TIME_CONSTANT_S) -> np.ndarray:
    """Exponentially weighted running RMS (ISO 2631-1:1997 §6.3.1, exponential form), starting from rest.

    Parameters
    ----------
    velocity_m_s : array_like, shape (n,)
        Velocity samples, m/s.
    sample_rate_hz : float
        Sampling rate, Hz.
    time_constant_s : float, default: 1.0
        Time constant tau, s: 1 s "slow", 0.125 s "fast".

    Returns
    -------
    ndarray, shape (n,)
        Running RMS velocity, m/s.
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    if not (np.isfinite(time_constant_s) and time_constant_s > 0):
        raise ValueError(f"time_constant_s must be finite and > 0 s, got {time_constant_s!r}")
    return np.sqrt(_running_mean_square(v, sample_rate_hz, time_constant_s))


def _running_mean_square(records: np.ndarray, sample_rate_hz: float,
                         time_constant_s: float) -> np.ndarray:
    """The recursion of `running_rms` (its square) along the last axis of ``records``."""
    a = np.exp(-1.0 / (sample_rate_hz * time_constant_s))
    return scipy.signal.lfilter([1.0 - a], [1.0, -a], records * records, axis=-1)


def amplitude_spectrum(velocity_m_s, sample_rate_hz: float):
    """One-sided amplitude spectrum ``2|V_k|/N`` (DC and Nyquist bins not doubled).

    Returns
    -------
    frequency_hz, amplitude_m_s : ndarray
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    n = v.size
    amplitude = np.abs(np.fft.rfft(v)) / n
    amplitude[1:(n + 1) // 2] *= 2.0
    return np.fft.rfftfreq(n, d=1.0 / sample_rate_hz), amplitude


def velocity_psd(velocity_m_s, sample_rate_hz: float, *, segment_s: float = 1.0):
    """One-sided PSD by Welch's method (Hann, 50 % overlap).

    Parameters
    ----------
    segment_s : float, default: 1.0
        Segment length, s (the frequency resolution is its inverse); shortened to the record.

    Returns
    -------
    frequency_hz, psd_m2_s2_hz : ndarray
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    if not (np.isfinite(segment_s) and segment_s > 0):
        raise ValueError(f"segment_s must be finite and > 0 s, got {segment_s!r}")
    nperseg = min(v.size, max(2, int(round(segment_s * sample_rate_hz))))
    return scipy.signal.welch(v, fs=sample_rate_hz, window="hann", nperseg=nperseg,
                              detrend=False, scaling="density")


@dataclass(frozen=True)
class VibrationMetrics:
    """All the metrics of one velocity record (see the module docstring).

    Attributes
    ----------
    sample_rate_hz : float
    ppv_m_s : float
        Peak particle velocity, m/s.
    rms_m_s : float
        RMS over the whole record, m/s.
    running_rms_slow_m_s, running_rms_fast_m_s : ndarray
        Exponential running RMS, tau = 1 s and 0.125 s, m/s.
    max_rms_slow_m_s, max_rms_fast_m_s : float
        Their maxima, m/s.
    spectrum_frequency_hz, spectrum_amplitude_m_s : ndarray
        One-sided amplitude spectrum.
    psd_frequency_hz, psd_m2_s2_hz : ndarray
        Welch PSD.
    bands : BandLevels
        Band levels over the whole record (``averaging="record"``).
    band_sets : dict of str to BandLevels
        The band levels for every averaging of `BAND_AVERAGINGS`, keyed by it.
    """

    sample_rate_hz: float
    ppv_m_s: float
    rms_m_s: float
    running_rms_slow_m_s: np.ndarray
    running_rms_fast_m_s: np.ndarray
    max_rms_slow_m_s: float
    max_rms_fast_m_s: float
    spectrum_frequency_hz: np.ndarray
    spectrum_amplitude_m_s: np.ndarray
    psd_frequency_hz: np.ndarray
    psd_m2_s2_hz: np.ndarray
    bands: BandLevels
    band_sets: dict = field(default_factory=dict)

    @property
    def max_rms_slow_vdb(self) -> float:
        """Maximum slow running RMS in VdB re 1e-6 in/s (the FTA overall level)."""
        return float(20 * np.log10(self.max_rms_slow_m_s / REFERENCE_VELOCITY_VDB_M_S))

    def summary(self) -> dict[str, float]:
        """Scalar metrics keyed by name with unit, for CSV and report tables."""
        return {
            "ppv_mm_s": 1e3 * self.ppv_m_s,
            "rms_mm_s": 1e3 * self.rms_m_s,
            "max_rms_slow_mm_s": 1e3 * self.max_rms_slow_m_s,
            "max_rms_fast_mm_s": 1e3 * self.max_rms_fast_m_s,
            "max_rms_slow_vdb_re_2.54e-8_m_s": self.max_rms_slow_vdb,
            "max_rms_slow_db_re_1e-9_m_s": float(
                20 * np.log10(self.max_rms_slow_m_s / REFERENCE_VELOCITY_DB_M_S)),
        }


def vibration_metrics(velocity_m_s, sample_rate_hz: float, *, psd_segment_s: float = 1.0,
                      f_low_hz: float = 1.0, f_high_hz: float = 315.0,
                      content_range_hz: tuple[float, float] | None = None) -> VibrationMetrics:
    """Compute every metric of a uniformly sampled vertical velocity record.

    Parameters
    ----------
    velocity_m_s : array_like, shape (n,)
        Velocity, m/s.
    sample_rate_hz : float
        Sampling rate, Hz.
    psd_segment_s : float, default: 1.0
        Welch segment length, s.
    f_low_hz, f_high_hz : float, default: 1.0, 315.0
        Nominal centres of the first and last one-third-octave band, Hz.
    content_range_hz : (float, float), optional
        See `band_levels`.

    Returns
    -------
    VibrationMetrics
    """
    v = _check_record(velocity_m_s, sample_rate_hz)
    slow = running_rms(v, sample_rate_hz, time_constant_s=SLOW_TIME_CONSTANT_S)
    fast = running_rms(v, sample_rate_hz, time_constant_s=FAST_TIME_CONSTANT_S)
    f_amp, amp = amplitude_spectrum(v, sample_rate_hz)
    f_psd, psd = velocity_psd(v, sample_rate_hz, segment_s=psd_segment_s)
    sets = {a: band_levels(v, sample_rate_hz, f_low_hz=f_low_hz, f_high_hz=f_high_hz,
                           content_range_hz=content_range_hz, averaging=a)
            for a in BAND_AVERAGINGS}
    return VibrationMetrics(
        sample_rate_hz=float(sample_rate_hz),
        ppv_m_s=float(np.max(np.abs(v))),
        rms_m_s=float(np.sqrt(np.mean(v * v))),
        running_rms_slow_m_s=slow,
        running_rms_fast_m_s=fast,
        max_rms_slow_m_s=float(slow.max()),
        max_rms_fast_m_s=float(fast.max()),
        spectrum_frequency_hz=f_amp,
        spectrum_amplitude_m_s=amp,
        psd_frequency_hz=f_psd,
        psd_m2_s2_hz=psd,
        bands=sets["record"],
        band_sets=sets,
    )


# ------------------------------------------------------------------------------ band tables (CSV)

def read_band_table(path, value_column: str, unit: str, *, what: str = "band table") -> tuple[np.ndarray, np.ndarray]:
    """Read a two-column one-third-octave CSV ``band_nominal_hz,<value_column>``.

    The one reader of the band tables users bring (a building transfer, a measured band
    spectrum): the header must be exactly ``band_nominal_hz,<value_column>`` (the unit lives in
    the column's name, and is never guessed), one row per band, each band a nominal centre of
    `NOMINAL_BAND_CENTRES_HZ`, each value finite, no band twice, blank lines ignored, a UTF-8
    byte-order mark (spreadsheet exports) accepted. Range checks of the values are the caller's.

    Parameters
    ----------
    path : str or path-like
    value_column : str
        The second column's exact name, e.g. ``"transfer_db"``.
    unit : str
        The second column's unit, for the messages, e.g. ``"dB"``.
    what : str, default: "band table"
        What the file is, for the messages (e.g. ``"[assessment] transfer_file"``).

    Returns
    -------
    nominal_hz, values : ndarray
        Band centres (Hz) in increasing order, and their values.

    Raises
    ------
    ValueError
        Naming the file, the line (1 is the header) and the column of the first problem.
    """
    path = Path(path)
    expected = f"band_nominal_hz,{value_column}"
    units = f"band_nominal_hz in Hz, {value_column} in {unit}"
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} does not exist (or is not a file); give a CSV with the "
                         f"header {expected} ({units})")
    try:
        with path.open(newline="", encoding="utf-8-sig") as stream:
            lines = [(number, row) for number, row in enumerate(csv.reader(stream), start=1)
                     if any(cell.strip() for cell in row)]
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{what} {path} is not a text CSV ({type(error).__name__}: {error}); give a CSV "
                         f"with the header {expected} ({units})") from None
    if not lines or [cell.strip() for cell in lines[0][1]] != ["band_nominal_hz", value_column]:
        got = ",".join(lines[0][1]) if lines else "an empty file"
        raise ValueError(f"{path}, line {lines[0][0] if lines else 1}: the header must be exactly {expected} "
                         f"({units}), got {got!r}; convert the values to {unit} and name the columns so")
    rows: dict[float, tuple[int, float]] = {}
    for number, row in lines[1:]:
        if len(row) != 2:
            raise ValueError(f"{path}, line {number}: expected two numbers ({units}), got {len(row)} "
                             f"cells {','.join(row)!r}")
        numbers = []
        for name, cell, cell_unit in zip(("band_nominal_hz", value_column), row, ("Hz", unit)):
            try:
                numbers.append(float(cell))
            except ValueError:
                raise ValueError(f"{path}, line {number}, column {name}: {cell.strip()!r} is not a number; "
                                 f"expected two numbers ({units})") from None
            if not math.isfinite(numbers[-1]):
                raise ValueError(f"{path}, line {number}, column {name}: must be a finite number of "
                                 f"{cell_unit}, got {cell.strip()!r}")
        centre, value = numbers
        if centre not in NOMINAL_BAND_CENTRES_HZ:
            raise ValueError(f"{path}, line {number}, column band_nominal_hz: {centre:g} Hz is not a nominal "
                             f"one-third-octave centre (IEC 61260-1); allowed: {NOMINAL_BAND_CENTRES_HZ}")
        if centre in rows:
            raise ValueError(f"{path}, line {number}, column band_nominal_hz: the band {centre:g} Hz is given "
                             f"more than once (also on line {rows[centre][0]}); one row per band")
        rows[centre] = (number, value)
    if not rows:
        raise ValueError(f"{path}: no data rows after the header {expected}; give one row per band ({units})")
    nominal = np.array(sorted(rows))
    return nominal, np.array([rows[c][1] for c in nominal])
