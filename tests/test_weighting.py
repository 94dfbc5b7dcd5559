"""Frequency weightings against their standards' tables, their definitions, tones and running RMS."""

import math

import numpy as np
import pytest

from coupling import metrics, weighting
from coupling.weighting import KB, W_B, W_D, W_K, W_M

# ISO 2631-1:1997 Table 3 (principal frequency weightings, band limiting included), factor x 1000
# at the nominal one-third-octave centres 0.1-80 Hz. Typed from the standard's table.
# W_d at 10 Hz reads 212 in one public copy we compared with; the standard's formula and its
# neighbours (253 at 8 Hz, 161 at 12.5 Hz) give 202 (-13.89 dB), the value typed here.
ISO_NOMINAL_HZ = [0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0,
                  2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0,
                  63.0, 80.0]
ISO_2631_1_TABLE_3_WK = [31.2, 48.6, 79.0, 121, 182, 263, 352, 418, 459, 477, 482, 484, 494, 531,
                         631, 804, 967, 1039, 1054, 1036, 988, 902, 768, 636, 513, 405, 314, 246,
                         186, 132]
ISO_2631_1_TABLE_3_WD = [62.4, 97.3, 158, 243, 365, 530, 713, 853, 944, 992, 1011, 1008, 968, 890,
                         776, 642, 512, 409, 323, 253, 202, 161, 125, 100, 80.0, 63.2, 49.4, 38.8,
                         29.5, 21.1]


# ISO 8041-1:2017 Annex B, design-goal weighting factors (band limiting included) at the exact
# one-third-octave centres 10^(n/10) Hz, n = -10 ... 26 (0.1-398 Hz), 4 significant figures:
# Table B.1 (W_b) and Table B.9 (W_m). Typed from the public transcription of those tables in
# jmrplens/phonometry, tests/reference_data/vibration.py (ISO8041_1_ANNEX_B_FACTORS). Table B.1 is
# 1.024 x the product of W_b's four factors (the gain K = 1.024 of `W_B`).
ISO_8041_1_BAND_N = list(range(-10, 27))
ISO_8041_1_TABLE_B1_WB = [0.02494, 0.03941, 0.06198, 0.09645, 0.1464, 0.2113, 0.28, 0.3347, 0.3666,
                          0.3808, 0.3853, 0.3864, 0.3916, 0.4168, 0.496, 0.6653, 0.885, 1.026, 1.054,
                          1.026, 0.9745, 0.9042, 0.8144, 0.7088, 0.5973, 0.4906, 0.395, 0.3118, 0.2389,
                          0.1734, 0.1154, 0.06929, 0.03818, 0.01999, 0.0102, 0.005154, 0.002591]
ISO_8041_1_TABLE_B9_WM = [0.01584, 0.0251, 0.03976, 0.06293, 0.09941, 0.1563, 0.243, 0.3684, 0.5304,
                          0.7003, 0.8329, 0.9071, 0.9342, 0.9319, 0.9101, 0.8721, 0.8184, 0.7498,
                          0.6692, 0.5819, 0.4941, 0.4114, 0.3375, 0.2738, 0.2203, 0.176, 0.1396,
                          0.1093, 0.08336, 0.06036, 0.04013, 0.02407, 0.01326, 0.006937, 0.003541,
                          0.001788, 0.000899]


@pytest.mark.parametrize("w, table", [(W_B, ISO_8041_1_TABLE_B1_WB), (W_M, ISO_8041_1_TABLE_B9_WM)])
def test_iso_8041_1_annex_b_within_0_01_db(w, table):
    # 4 significant figures: the printed factors are exact to 0.0005 / 0.0100 = 0.04 dB at worst
    exact_hz = 10.0 ** (np.array(ISO_8041_1_BAND_N) / 10.0)
    expected_db = 20 * np.log10(np.array(table))
    assert np.max(np.abs(w.gain_db(exact_hz) - expected_db)) < 0.01


def test_wb_plateau_is_bs_6841_0_4():
    # BS 6841:1987: W_b = 0.4 below 2 Hz (asymptote); the realisable filter's low-frequency
    # plateau is K (f5/f6)^2 = 1.024 (2.5/4)^2 = 0.4 (band limiting excluded)
    assert W_B.gain_factor * (W_B.step_f5_hz / W_B.step_f6_hz) ** 2 == pytest.approx(0.4, rel=1e-12)


@pytest.mark.parametrize("w, table", [(W_K, ISO_2631_1_TABLE_3_WK), (W_D, ISO_2631_1_TABLE_3_WD)])
def test_iso_2631_1_table_3_within_0_1_db(w, table):
    expected_db = 20 * np.log10(np.array(table) / 1000.0)
    assert np.max(np.abs(w.gain_db(ISO_NOMINAL_HZ) - expected_db)) < 0.1


def _definition(w, f):
    """The standard's four factors evaluated directly in complex arithmetic (not via polynomials)."""
    s = 2j * np.pi * np.asarray(f, float)
    h = np.full_like(s, w.gain_factor)
    if w.highpass_hz is not None:
        w1 = 2 * np.pi * w.highpass_hz
        h *= 1 / (1 + math.sqrt(2) * w1 / s + (w1 / s) ** 2)
    if w.velocity_corner_hz is not None:
        h *= 1 / (1 + 2 * np.pi * w.velocity_corner_hz / s)
    if w.lowpass_hz is not None:
        w2 = 2 * np.pi * w.lowpass_hz
        h *= 1 / (1 + math.sqrt(2) * s / w2 + (s / w2) ** 2)
    if w.transition_f4_hz is not None:
        w3, w4 = 2 * np.pi * w.transition_f3_hz, 2 * np.pi * w.transition_f4_hz
        h *= (1 + s / w3) / (1 + s / (w.transition_q4 * w4) + (s / w4) ** 2)
    if w.step_f5_hz is not None:
        w5, w6 = 2 * np.pi * w.step_f5_hz, 2 * np.pi * w.step_f6_hz
        h *= ((1 + s / (w.step_q5 * w5) + (s / w5) ** 2) / (1 + s / (w.step_q6 * w6) + (s / w6) ** 2)
              * (w5 / w6) ** 2)
    return h


@pytest.mark.parametrize("w", [W_K, W_D, W_B, W_M, KB])
def test_transfer_equals_the_definition(w):
    f = np.logspace(-1, np.log10(400), 200)
    assert np.allclose(w.transfer(f), _definition(w, f), rtol=1e-10, atol=0)


def test_closed_forms_of_kb_and_wm():
    f = metrics.third_octave_bands()[1]
    # DIN 4150-2: |H_KB| = 1 / sqrt(1 + (5.6/f)^2), times the DIN 45669-1 band limiting
    # 1 / sqrt(1 + (0.8/f)^4) / sqrt(1 + (f/100)^4)
    kb_band = 1 / np.sqrt(1 + (0.8 / f) ** 4) / np.sqrt(1 + (f / 100.0) ** 4)
    assert np.allclose(KB.magnitude(f), kb_band / np.sqrt(1 + (5.6 / f) ** 2), rtol=1e-12)
    # ISO 2631-2 W_m: Q4 = 0.5 and f3 = f4 reduce the transition to 1 / (1 + s/w3)
    band = 1 / np.sqrt(1 + (0.7943 / f) ** 4) / np.sqrt(1 + (f / 100.0) ** 4)
    assert np.allclose(W_M.magnitude(f), band / np.sqrt(1 + (f / 5.684) ** 2), rtol=1e-10)


@pytest.mark.parametrize("w, f_hz", [(W_K, 6.25), (W_M, 16.0), (W_B, 31.25), (KB, 5.625),
                                     (W_K, 250.0), (W_M, 300.0)])
def test_tone_response_is_magnitude_and_phase(w, f_hz):
    fs, duration = 1024.0, 16.0
    t = np.arange(int(duration * fs)) / fs
    out = w.apply(np.sin(2 * np.pi * f_hz * t), fs)
    h = w.transfer([f_hz])[0]
    expected = abs(h) * np.sin(2 * np.pi * f_hz * t + np.angle(h))
    # after the start transient and before the last 0.5 s, where the analog H sampled on the
    # DFT grid (causal up to its truncation at Nyquist) feels the record's abrupt end
    inside = (t > w.settle_s / 2) & (t < duration - 0.5)
    assert np.max(np.abs(out[inside] - expected[inside])) < 2e-4 * abs(h)


@pytest.mark.parametrize("w, f_hz", [(W_K, 8.0), (W_M, 31.5), (W_D, 2.0)])
def test_running_rms_of_a_weighted_tone_converges_to_weight_times_rms(w, f_hz):
    fs, amplitude = 512.0, 0.02
    t = np.arange(int(40 * fs)) / fs
    out = w.apply(amplitude * np.sin(2 * np.pi * f_hz * t), fs)
    rms = metrics.running_rms(out, fs, time_constant_s=1.0)
    late = rms[t > 30.0]
    assert late.mean() == pytest.approx(w.magnitude([f_hz])[0] * amplitude / math.sqrt(2), rel=2e-3)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="weighting must be one of"):
        weighting.weighting("W_x")
    with pytest.raises(ValueError, match="sample_rate_hz"):
        W_K.apply(np.zeros(10), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        W_K.apply(np.array([0.0, np.nan]), 100.0)
    with pytest.raises(ValueError, match="frequency_hz"):
        W_K.transfer([-1.0])


@pytest.mark.parametrize("w", [W_M, W_K, KB])
def test_band_weights_and_filter_agree_on_broadband_noise(w):
    # the two uses of one weighting: filtering the record, or weighting its band mean squares
    # by |H(f_m)|^2 at the exact band centres; random noise with content in 2-250 Hz only
    fs = 1024.0
    n = int(60 * fs)
    rng = np.random.default_rng(7)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / fs)
    spectrum[(f < 2.0) | (f > 250.0)] = 0.0
    x = np.fft.irfft(spectrum, n)
    filtered = np.sqrt(np.mean(w.apply(x, fs)[int(5 * fs):] ** 2))
    nominal, exact, lower, upper = metrics.third_octave_bands()
    power = np.abs(spectrum) ** 2
    band_ms = np.array([power[(f >= lo) & (f < hi)].sum() for lo, hi in zip(lower, upper)])
    band_ms *= np.mean(x ** 2) / power.sum()
    from_bands = np.sqrt(np.sum(band_ms * w.magnitude(exact) ** 2))
    assert from_bands == pytest.approx(filtered, rel=0.02)
