"""Frequency weightings of human-response vibration standards, from their analog definitions.

Each weighting is written once, as the analog transfer function its standard defines, and used
both ways: as a **band weight** (its magnitude at a frequency, e.g. a one-third-octave centre) and
as a **filter on a time history**. No maintained Python package gives these weightings: pyfar
(IEC 61260 fractional-octave banks, A/C weighting) and endaq-calc do not implement ISO 2631 /
BS 6841 / DIN 4150-2 ``KB``, so they are written here on `scipy.signal` (`scipy.signal.freqs`
evaluates the polynomials).

ISO 2631-1:1997 Annex A (and ISO 2631-2:2003 Annex A, ISO 2631-4:2001, BS 6841:1987) define each
weighting as the product of four second-order factors, ``s = j 2 pi f``, ``w_i = 2 pi f_i``:

- band-limiting high pass ``H_h = 1 / (1 + sqrt(2) w1/s + (w1/s)^2)``,
- band-limiting low pass  ``H_l = 1 / (1 + sqrt(2) s/w2 + (s/w2)^2)``,
- acceleration-velocity transition ``H_t = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)``,
- upward step ``H_s = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2) (w5/w6)^2``,

times a constant gain ``K``: 1.024 for W_b, 1 for the others (ISO 8041-1:2017 Table 3, the master
parameters of all its weightings). Its Table B.1 tabulates W_b as 1.024 times the product of the
four factors (the ratio is 1.0240 +- 0.0005 in all 37 bands
0.1-400 Hz), and BS 6841:1987 writes W_b with the plateau 0.4 below 2 Hz:
``K (w5/w6)^2 = 1.024 x 0.390625 = 0.400``.

DIN 4150-2:1999 (section 6.2) weights the vibration *velocity* with the first-order high pass
``H_KB = 1 / sqrt(1 + (f0/f)^2)``, ``f0 = 5.6 Hz``, in the meter of DIN 45669-1:2010 (Formulae (3),
(4)): after the band limiting of the building working range 1-80 Hz, a Butterworth pair at
``0.8 x 1 Hz`` (high pass) and at ``80 Hz / 0.8 = 100 Hz`` (low pass), so
``H = H_h(0.8 Hz) H_l(100 Hz) s / (s + 2 pi f0)``.

As a filter, `Weighting.apply` multiplies the discrete Fourier transform of the record by the
analog transfer function at the bin frequencies, after zero padding by ``settle_s`` (the time
the slowest pole needs to decay by e^-40): this is the causal, linear convolution with the
analog impulse response, without the frequency warping of a bilinear (digital) design, so a
tone is weighted by exactly ``|H(f)|`` with phase ``arg H(f)`` at any sample rate above twice
the content. The analog response sampled on the DFT grid (and cut at Nyquist) is causal to within
a small pre-echo: within 0.5 s of an abrupt record end a tone near Nyquist errs by up to 2 % of its
weighted amplitude (0.0005 % at 6 Hz); elsewhere by less than 1e-4. A passage ends quiet.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.signal

logger = logging.getLogger(__name__)

__all__ = ["Weighting", "WEIGHTINGS", "W_K", "W_D", "W_B", "W_M", "KB", "weighting"]


def _poly_second_order(w: float, q: float) -> np.ndarray:
    """Coefficients (descending powers of s) of ``s^2 + s w/q + w^2``."""
    return np.array([1.0, w / q, w * w])


@dataclass(frozen=True)
class Weighting:
    """One frequency weighting, defined by its analog parameters.

    Attributes
    ----------
    name : str
        ``"W_k"``, ``"W_d"``, ``"W_b"``, ``"W_m"``, ``"KB"``.
    standard : str
        Where the definition comes from (document, clause or table).
    input_quantity : {"acceleration", "velocity"}
        The quantity the weighting applies to (m/s^2 or m/s).
    highpass_hz, lowpass_hz : float or None
        Band-limiting corner frequencies ``f1``, ``f2``, Hz (None: no such filter).
    velocity_corner_hz : float or None
        Corner ``f0`` of the first-order high pass ``s / (s + 2 pi f0)`` of KB, Hz.
    transition_f3_hz, transition_f4_hz, transition_q4 : float or None
        Acceleration-velocity transition ``f3``, ``f4`` (Hz) and ``Q4``.
    step_f5_hz, step_q5, step_f6_hz, step_q6 : float or None
        Upward step ``f5`` (Hz), ``Q5``, ``f6`` (Hz), ``Q6``.
    gain_factor : float, default: 1.0
        Constant factor ``K`` of the whole weighting, dimensionless (1.024 for W_b).
    """

    name: str
    standard: str
    input_quantity: str
    highpass_hz: float | None = None
    lowpass_hz: float | None = None
    velocity_corner_hz: float | None = None
    transition_f3_hz: float | None = None
    transition_f4_hz: float | None = None
    transition_q4: float | None = None
    step_f5_hz: float | None = None
    step_q5: float | None = None
    step_f6_hz: float | None = None
    step_q6: float | None = None
    gain_factor: float = 1.0

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of ``H(s)`` in descending powers of ``s`` (s in rad/s)."""
        num, den = np.array([self.gain_factor]), np.array([1.0])
        sqrt2 = math.sqrt(2.0)
        if self.highpass_hz is not None:
            w1 = 2 * math.pi * self.highpass_hz   # s^2 / (s^2 + sqrt2 w1 s + w1^2)
            num, den = np.polymul(num, [1.0, 0.0, 0.0]), np.polymul(den, [1.0, sqrt2 * w1, w1 * w1])
        if self.velocity_corner_hz is not None:   # s / (s + w0)
            w0 = 2 * math.pi * self.velocity_corner_hz
            num, den = np.polymul(num, [1.0, 0.0]), np.polymul(den, [1.0, w0])
        if self.lowpass_hz is not None:    # w2^2 / (s^2 + sqrt2 w2 s + w2^2)
            w2 = 2 * math.pi * self.lowpass_hz
            num, den = np.polymul(num, [w2 * w2]), np.polymul(den, [1.0, sqrt2 * w2, w2 * w2])
        if self.transition_f4_hz is not None:
            # (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2) = w4^2 (s/w3 + 1) / (s^2 + s w4/Q4 + w4^2)
            w3 = 2 * math.pi * self.transition_f3_hz
            w4 = 2 * math.pi * self.transition_f4_hz
            num = np.polymul(num, [w4 * w4 / w3, w4 * w4])
            den = np.polymul(den, _poly_second_order(w4, self.transition_q4))
        if self.step_f5_hz is not None:
            # (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)
            #   = (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2)
            w5 = 2 * math.pi * self.step_f5_hz
            w6 = 2 * math.pi * self.step_f6_hz
            num = np.polymul(num, _poly_second_order(w5, self.step_q5))
            den = np.polymul(den, _poly_second_order(w6, self.step_q6))
        return num, den

    def transfer(self, frequency_hz) -> np.ndarray:
        """Complex ``H(j 2 pi f)`` at ``frequency_hz`` (>= 0 Hz; 0 Hz gives the DC gain)."""
        f = np.asarray(frequency_hz, dtype=float)
        if np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ValueError(f"frequency_hz must be finite and >= 0 Hz, got {f[~np.isfinite(f) | (f < 0)].ravel()[0]!r}")
        num, den = self.polynomials()
        _, h = scipy.signal.freqs(num, den, worN=2 * np.pi * f.ravel())
        return h.reshape(f.shape)

    def magnitude(self, frequency_hz) -> np.ndarray:
        """``|H|`` at ``frequency_hz`` (the band weight, a factor)."""
        return np.abs(self.transfer(frequency_hz))

    def gain_db(self, frequency_hz) -> np.ndarray:
        """``20 log10 |H|`` at ``frequency_hz``, dB."""
        with np.errstate(divide="ignore"):
            return 20 * np.log10(self.magnitude(frequency_hz))

    @property
    def settle_s(self) -> float:
        """Time for the slowest pole of ``H`` to decay by ``e^-40``, s (the zero padding)."""
        _, den = self.polynomials()
        slowest = np.min(-np.real(np.roots(den)))
        return float(40.0 / slowest)

    def apply(self, signal, sample_rate_hz: float) -> np.ndarray:
        """Weight a uniformly sampled record of `input_quantity` (causal, from rest).

        Parameters
        ----------
        signal : array_like, shape (n,)
            Acceleration in m/s^2 (ISO weightings) or velocity in m/s (KB).
        sample_rate_hz : float
            Sampling rate, Hz, > 0.

        Returns
        -------
        ndarray, shape (n,)
            The weighted record, same unit.
        """
        x = np.asarray(signal, dtype=float)
        if x.ndim != 1 or x.size < 2:
            raise ValueError(f"signal must be a 1-D array of at least 2 samples, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("signal contains NaN or infinite samples")
        if isinstance(sample_rate_hz, bool) or not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be finite and > 0 Hz, got {sample_rate_hz!r}")
        n_fft = scipy.fft.next_fast_len(x.size + int(math.ceil(self.settle_s * sample_rate_hz)), real=True)
        spectrum = scipy.fft.rfft(x, n_fft)
        h = self.transfer(np.fft.rfftfreq(n_fft, d=1.0 / sample_rate_hz))
        return scipy.fft.irfft(spectrum * h, n_fft)[: x.size]


#: ISO 2631-1:1997 Annex A, W_k: vertical whole-body, seated/standing/recumbent.
W_K = Weighting("W_k", "ISO 2631-1:1997 Annex A (transfer-function parameters)", "acceleration", highpass_hz=0.4,
                lowpass_hz=100.0, transition_f3_hz=12.5, transition_f4_hz=12.5, transition_q4=0.63,
                step_f5_hz=2.37, step_q5=0.91, step_f6_hz=3.35, step_q6=0.91)
#: ISO 2631-1:1997 Annex A, W_d: horizontal whole-body.
W_D = Weighting("W_d", "ISO 2631-1:1997 Annex A (transfer-function parameters)", "acceleration", highpass_hz=0.4,
                lowpass_hz=100.0, transition_f3_hz=2.0, transition_f4_hz=2.0, transition_q4=0.63)
#: BS 6841:1987 W_b (the weighting of BS 6472-1:2008 clause 3.3 for vertical vibration in
#: buildings; ISO 2631-4:2001 and ISO 8041-1:2017 use the same parameters), with the gain
#: K = 1.024 of ISO 8041-1:2017 Table 3 (its Table B.1 factors are 1.024 x the four factors).
W_B = Weighting("W_b", "BS 6841:1987 / ISO 2631-4:2001 / ISO 8041-1:2017 (K = 1.024), used by "
                "BS 6472-1:2008 3.3", "acceleration",
                highpass_hz=0.4, lowpass_hz=100.0, transition_f3_hz=16.0, transition_f4_hz=16.0,
                transition_q4=0.55, step_f5_hz=2.5, step_q5=0.9, step_f6_hz=4.0, step_q6=0.95,
                gain_factor=1.024)
#: ISO 2631-2:2003 Annex A, W_m: vibration in buildings, any direction (UNI 9614:2017 uses it).
W_M = Weighting("W_m", "ISO 2631-2:2003 Annex A", "acceleration", highpass_hz=0.7943,
                lowpass_hz=100.0, transition_f3_hz=5.684, transition_f4_hz=5.684, transition_q4=0.5)
#: DIN 4150-2:1999 6.2: KB, the weighted velocity ("bewertete Schwingstaerke"), f0 = 5.6 Hz, with
#: the 1-80 Hz band limiting of the meter (DIN 45669-1:2010 Formulae (3), (4)).
KB = Weighting("KB", "DIN 4150-2:1999 6.2 (H_KB = 1/sqrt(1 + (f0/f)^2), f0 = 5.6 Hz) in the "
               "DIN 45669-1:2010 meter (band limiting 1-80 Hz: Butterworth pairs at 0.8 and 100 Hz)",
               "velocity", highpass_hz=0.8, lowpass_hz=100.0, velocity_corner_hz=5.6)

WEIGHTINGS = {w.name: w for w in (W_K, W_D, W_B, W_M, KB)}


def weighting(name: str) -> Weighting:
    """The weighting called ``name`` (one of `WEIGHTINGS`)."""
    if name not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {sorted(WEIGHTINGS)}, got {name!r}")
    return WEIGHTINGS[name]
