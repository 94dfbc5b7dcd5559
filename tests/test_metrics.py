"""Vibration metrics: band levels, running RMS, spectra, against exact values."""

import numpy as np
import pytest
from scipy.special import erf, sici

from coupling import metrics

FS = 1024.0


def _tone(frequency_hz, amplitude_m_s, duration_s, fs=FS, phase=0.3):
    t = np.arange(int(round(duration_s * fs))) / fs
    return amplitude_m_s * np.sin(2 * np.pi * frequency_hz * t + phase)


def test_band_table_is_iec_61260_base_10():
    nominal, exact, lower, upper = metrics.third_octave_bands()
    assert nominal.size == 26 and nominal[0] == 1.0 and nominal[-1] == 315.0
    np.testing.assert_allclose(exact[[0, 10, 20]], [1.0, 10.0, 100.0], rtol=1e-12)
    # contiguous bands, a third of a decade each, nominal within 3 % of exact
    np.testing.assert_allclose(upper[:-1], lower[1:], rtol=1e-12)
    np.testing.assert_allclose(upper / lower, 10 ** 0.1, rtol=1e-12)
    assert np.all(np.abs(nominal / exact - 1) < 0.03)


@pytest.mark.parametrize("band_hz", [1.0, 4.0, 31.5, 100.0, 250.0, 315.0])
def test_pure_tone_lands_in_its_band_at_its_level(band_hz):
    nominal, exact, _, _ = metrics.third_octave_bands()
    k = int(np.flatnonzero(nominal == band_hz)[0])
    amplitude = 2.0e-4  # 0.2 mm/s
    v = _tone(exact[k], amplitude, duration_s=40.0)
    bands = metrics.band_levels(v, FS)
    expected_db = 20 * np.log10(amplitude / np.sqrt(2) / 1e-9)
    assert bands.level_db[k] == pytest.approx(expected_db, abs=0.05)
    assert bands.level_vdb[k] == pytest.approx(expected_db - 20 * np.log10(25.4), abs=0.05)
    # no taper: a 40 s cut of a tone off the DFT grid leaks its sinc^2 skirt, an energy
    # fraction ~ 1/(pi^2 m) beyond m bins; 18 bins to the edges of the 4 Hz band: -27 dB
    neighbours = np.abs(np.arange(bands.level_db.size) - k) == 1
    assert np.all(bands.level_db[neighbours] < expected_db - 25.0)
    others = np.abs(np.arange(bands.level_db.size) - k) > 1
    assert np.all(bands.level_db[others] < expected_db - 30.0)


def test_band_mean_squares_add_up_to_the_record_mean_square():
    rng = np.random.default_rng(3)
    # noise limited to 2-200 Hz so that every bin of it lies inside the 1-315 Hz bands
    n = 16384
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / FS)
    spectrum[(f < 2) | (f > 200)] = 0
    v = np.fft.irfft(spectrum, n)
    bands = metrics.band_levels(v, FS)
    assert np.sum(bands.rms_m_s ** 2) == pytest.approx(np.mean(v ** 2), rel=1e-6)


# ----------------------------------------------------------------- transients, independent refs
# A record of duration T read as a finite-energy signal: the band mean square is
# (2/T) int_band |V(f)|^2 df with V the continuous Fourier transform, derived here in closed form.

T_REC = 20.0


def _gaussian_burst(t, f0, sigma_s, t0, amplitude):
    return amplitude * np.exp(-0.5 * ((t - t0) / sigma_s) ** 2) * np.cos(2 * np.pi * f0 * (t - t0))


def _gaussian_burst_band_mean_square(f0, sigma_s, amplitude, lower, upper):
    """|V|^2 = C^2 [g(f - f0) + g(f + f0)]^2, g(x) = exp(-2 pi^2 s^2 x^2), C = A s sqrt(2 pi)/2;
    the three Gaussian terms of the square integrate to error functions."""
    c = amplitude * sigma_s * np.sqrt(2 * np.pi) / 2
    alpha = 4 * np.pi ** 2 * sigma_s ** 2

    def gauss(centre):
        r = np.sqrt(alpha)
        return np.sqrt(np.pi / alpha) / 2 * (erf(r * (upper - centre)) - erf(r * (lower - centre)))

    return 2 / T_REC * c ** 2 * (gauss(f0) + gauss(-f0) + 2 * np.exp(-alpha * f0 ** 2) * gauss(0.0))


@pytest.mark.parametrize("f0,sigma_s", [(5.0, 0.4), (50.0, 0.05), (200.0, 0.02)])
@pytest.mark.parametrize("position", [0.125, 0.5, 0.875])
def test_gaussian_burst_anywhere_in_the_record_matches_its_fourier_transform(f0, sigma_s,
                                                                             position):
    t = np.arange(int(T_REC * FS)) / FS
    v = _gaussian_burst(t, f0, sigma_s, position * T_REC, 1e-3)
    bands = metrics.band_levels(v, FS)
    exact = _gaussian_burst_band_mean_square(f0, sigma_s, 1e-3, bands.lower_hz, bands.upper_hz)
    occupied = exact > 1e-3 * exact.max()
    error_db = 10 * np.log10(bands.rms_m_s[occupied] ** 2 / exact[occupied])
    assert np.max(np.abs(error_db)) < 0.5
    assert np.sum(bands.rms_m_s ** 2) == pytest.approx(np.mean(v ** 2), rel=1e-6)


def test_logarithmic_chirp_matches_its_stationary_phase_spectrum():
    """A slow sweep puts in each band the energy of the time it spends there: a(t)^2/2 dt."""
    t = np.arange(int(T_REC * FS)) / FS
    f1, f2, t1, t2 = 2.0, 300.0, 2.0, 18.0
    rate = np.log(f2 / f1) / (t2 - t1)
    tau = np.clip(t - t1, 0.0, t2 - t1)
    envelope = np.sin(np.pi / 2 * np.clip(np.minimum(t - t1, t2 - t), 0.0, 1.0)) ** 2
    v = 1e-3 * envelope * np.sin(2 * np.pi * f1 / rate * np.expm1(rate * tau))
    bands = metrics.band_levels(v, FS)
    instantaneous = f1 * np.exp(rate * tau)
    expected = np.array([np.sum((1e-3 * envelope) ** 2 / 2 * ((instantaneous >= lo)
                                                               & (instantaneous < hi)))
                         for lo, hi in zip(bands.lower_hz, bands.upper_hz)]) / FS / T_REC
    # bands swept at full amplitude, and whose width holds many cycles of the sweep rate
    swept = (bands.nominal_hz >= 6.3) & (bands.nominal_hz <= 250.0)
    error_db = 10 * np.log10(bands.rms_m_s[swept] ** 2 / expected[swept])
    assert np.max(np.abs(error_db)) < 0.5
    assert np.sum(bands.rms_m_s ** 2) == pytest.approx(np.mean(v ** 2), rel=1e-3)


@pytest.mark.parametrize("t0", [5.0, 7.3, 15.0])
def test_step_matches_its_fourier_transform(t0):
    """v = c for t >= t0 to the end of the record: |V|^2 = c^2 sin^2(pi f L)/(pi f)^2,
    L = T - t0, whose integral is in sine and cosine integrals."""
    fs = 4096.0  # the step is not band limited: keep its aliases 30 dB down at 315 Hz
    t = np.arange(int(T_REC * fs)) / fs
    c, length = 1e-3, T_REC - t0
    v = np.where(t >= t0, c, 0.0)
    bands = metrics.band_levels(v, fs)
    a = 2 * np.pi * length

    def antiderivative(f):  # of (1 - cos(a f)) / (2 pi^2 f^2)
        si, _ = sici(a * f)
        return (-1 / f + np.cos(a * f) / f + a * si) / (2 * np.pi ** 2)

    exact = 2 / T_REC * c ** 2 * (antiderivative(bands.upper_hz) - antiderivative(bands.lower_hz))
    error_db = 10 * np.log10(bands.rms_m_s ** 2 / exact)
    assert np.max(np.abs(error_db)) < 0.5


def test_hann_periodogram_would_fail_the_burst_test():
    """The check above can fail: the tapered estimate it replaces is off by several dB."""
    import scipy.signal

    t = np.arange(int(T_REC * FS)) / FS
    v = _gaussian_burst(t, 50.0, 0.05, T_REC / 8, 1e-3)
    f, pxx = scipy.signal.periodogram(v, fs=FS, window="hann")
    bands = metrics.band_levels(v, FS)
    k = int(np.flatnonzero(bands.nominal_hz == 50.0)[0])
    inside = (f >= bands.lower_hz[k]) & (f < bands.upper_hz[k])
    hann = np.sum(pxx[inside]) * (f[1] - f[0])
    exact = _gaussian_burst_band_mean_square(50.0, 0.05, 1e-3, bands.lower_hz[k],
                                             bands.upper_hz[k])
    assert abs(10 * np.log10(hann / exact)) > 5.0
    assert abs(10 * np.log10(bands.rms_m_s[k] ** 2 / exact)) < 0.01


# ----------------------------------------------------------------- averaging times

def test_passage_level_does_not_depend_on_the_silence_around_the_event():
    levels = {}
    for duration in (10.0, 20.0):
        t = np.arange(int(duration * FS)) / FS
        v = _gaussian_burst(t, 31.5, 0.3, 0.3 * duration, 1e-3)
        levels[duration] = {a: metrics.band_levels(v, FS, averaging=a)
                            for a in ("record", "passage", "max_fast")}
    k = int(np.flatnonzero(levels[10.0]["record"].nominal_hz == 31.5)[0])
    record = [levels[d]["record"].level_db[k] for d in (10.0, 20.0)]
    assert record[0] - record[1] == pytest.approx(10 * np.log10(2.0), abs=1e-6)
    for a in ("passage", "max_fast"):
        assert levels[10.0][a].level_db[k] == pytest.approx(levels[20.0][a].level_db[k],
                                                            abs=0.05)
    # the passage holds nearly all the energy: its level is the record's times T / T_p
    p = levels[20.0]["passage"]
    assert p.averaging_time_s == pytest.approx(p.span_s[1] - p.span_s[0])
    assert p.level_db[k] == pytest.approx(
        record[1] + 10 * np.log10(20.0 / p.averaging_time_s), abs=0.3)


def test_max_running_band_level_of_a_tone_burst():
    """A tone switched on for D seconds: the running mean square reaches rms^2 (1 - e^(-D/tau))."""
    amplitude, on_s = 1e-3, 0.5
    t = np.arange(int(8.0 * FS)) / FS
    f0 = 100.0  # exact centre of the 100 Hz band, a whole number of cycles in 0.5 s
    v = np.where((t >= 3.0) & (t < 3.0 + on_s), amplitude * np.sin(2 * np.pi * f0 * t), 0.0)
    k = int(np.flatnonzero(metrics.third_octave_bands()[0] == 100.0)[0])
    for averaging, tau in (("max_slow", 1.0), ("max_fast", 0.125)):
        b = metrics.band_levels(v, FS, averaging=averaging)
        expected = amplitude ** 2 / 2 * (1 - np.exp(-on_s / tau))
        assert b.rms_m_s[k] ** 2 == pytest.approx(expected, rel=0.03)
        assert b.averaging_time_s == tau
    # a steady tone: every averaging reads its RMS
    steady = _tone(100.0, amplitude, duration_s=20.0)
    for averaging in metrics.BAND_AVERAGINGS:
        b = metrics.band_levels(steady, FS, averaging=averaging)
        assert b.rms_m_s[k] == pytest.approx(amplitude / np.sqrt(2), rel=0.01)


def test_vibration_metrics_carry_every_averaging():
    v = _tone(20.0, 1e-3, duration_s=4.0)
    m = metrics.vibration_metrics(v, FS)
    assert tuple(m.band_sets) == metrics.BAND_AVERAGINGS
    assert m.bands is m.band_sets["record"]
    assert m.bands.span_s == (0.0, 4.0)


def test_bands_beyond_the_content_range_are_flagged():
    v = _tone(50.0, 1e-3, duration_s=4.0)
    bands = metrics.band_levels(v, FS, content_range_hz=(1.0, 300.0))
    nominal = list(bands.nominal_hz)
    # 1 Hz band starts at 0.891 Hz, 315 Hz band ends at 354.8 Hz: both only partly inside
    assert not bands.complete[0] and not bands.complete[-1]
    assert bands.complete[nominal.index(1.25)] and bands.complete[nominal.index(250.0)]
    assert metrics.band_levels(v, FS).complete.all()
    with pytest.raises(ValueError, match="content_range_hz"):
        metrics.band_levels(v, FS, content_range_hz=(300.0, 1.0))


def test_bands_outside_the_content_range_are_nan():
    v = _tone(50.0, 1e-3, duration_s=4.0) + _tone(150.0, 1e-9, duration_s=4.0)
    bands = metrics.band_levels(v, FS, content_range_hz=(5.0, 100.0))
    above = bands.lower_hz >= 100.0
    below = bands.upper_hz <= 5.0
    assert above.any() and below.any()
    for a in metrics.BAND_AVERAGINGS:
        b = metrics.band_levels(v, FS, content_range_hz=(5.0, 100.0), averaging=a)
        assert np.all(np.isnan(b.level_db[above | below])) and not b.resolved[above].any()
        assert np.all(np.isfinite(b.level_db[~(above | below)]))
    # the 100 Hz band (89-112 Hz) is partly covered: a number, marked incomplete
    k = nominal_index = list(bands.nominal_hz).index(100.0)
    assert np.isfinite(bands.level_db[nominal_index]) and not bands.complete[k]


def test_unresolved_band_is_nan_not_zero():
    v = _tone(50.0, 1e-3, duration_s=0.5)  # df = 2 Hz: the 1 Hz band holds no bin
    bands = metrics.band_levels(v, FS)
    assert not bands.resolved[0] and np.isnan(bands.rms_m_s[0])
    assert bands.resolved[-1]


def test_running_rms_time_constant_from_step():
    c = 3e-3
    v = np.full(int(5 * FS), c)
    for tau in (metrics.SLOW_TIME_CONSTANT_S, metrics.FAST_TIME_CONSTANT_S):
        r = metrics.running_rms(v, FS, time_constant_s=tau)
        t = (np.arange(v.size) + 1) / FS
        np.testing.assert_allclose(r, c * np.sqrt(1 - np.exp(-t / tau)), rtol=1e-10)


@pytest.mark.parametrize("tau,frequency_hz", [(1.0, 2.0), (1.0, 20.0), (0.125, 8.0),
                                              (0.125, 63.0)])
def test_running_rms_of_steady_sine_is_its_rms(tau, frequency_hz):
    amplitude = 1e-3
    v = _tone(frequency_hz, amplitude, duration_s=12 * tau + 4.0)
    r = metrics.running_rms(v, FS, time_constant_s=tau)
    steady = r[int((10 * tau + 2.0) * FS):]
    rms = amplitude / np.sqrt(2)
    # the exponential weighting passes the 2f part of v^2 with gain 1/sqrt(1 + (4 pi f tau)^2)
    ripple = 1 / np.sqrt(1 + (4 * np.pi * frequency_hz * tau) ** 2)
    mean_square = steady ** 2 / rms ** 2
    assert np.mean(mean_square) == pytest.approx(1.0, abs=0.01 * ripple + 1e-4)
    half_range = (mean_square.max() - mean_square.min()) / 2
    assert half_range == pytest.approx(ripple, rel=0.03)


def test_ppv_rms_and_spectra_of_a_sine():
    amplitude, f0 = 5e-4, 40.0
    v = _tone(f0, amplitude, duration_s=4.0)  # 40 Hz on a bin of the 0.25 Hz grid
    m = metrics.vibration_metrics(v, FS)
    assert m.ppv_m_s == pytest.approx(amplitude, rel=1e-4)
    assert m.rms_m_s == pytest.approx(amplitude / np.sqrt(2), rel=1e-9)
    k = np.argmax(m.spectrum_amplitude_m_s)
    assert m.spectrum_frequency_hz[k] == pytest.approx(f0)
    assert m.spectrum_amplitude_m_s[k] == pytest.approx(amplitude, rel=1e-9)
    df = m.psd_frequency_hz[1] - m.psd_frequency_hz[0]
    assert np.sum(m.psd_m2_s2_hz) * df == pytest.approx(amplitude ** 2 / 2, rel=0.01)
    s = m.summary()
    assert s["ppv_mm_s"] == pytest.approx(0.5, rel=1e-4)
    assert s["max_rms_slow_vdb_re_2.54e-8_m_s"] == pytest.approx(
        20 * np.log10(m.max_rms_slow_m_s / 2.54e-8))


@pytest.mark.parametrize("bad,match", [
    (np.zeros((3, 3)), "1-D"),
    (np.array([0.0]), "at least 2"),
    (np.array([0.0, np.nan, 1.0]), "NaN"),
    (np.array([1 + 1j, 2j]), "real"),
])
def test_bad_records_are_rejected(bad, match):
    with pytest.raises((ValueError, TypeError), match=match):
        metrics.vibration_metrics(bad, FS)


def test_bad_parameters_are_rejected():
    v = _tone(10.0, 1e-3, 2.0)
    with pytest.raises(ValueError, match="sample_rate_hz"):
        metrics.band_levels(v, -1.0)
    with pytest.raises(ValueError, match="time_constant_s"):
        metrics.running_rms(v, FS, time_constant_s=0.0)
    with pytest.raises(ValueError, match="f_low_hz"):
        metrics.band_levels(v, FS, f_low_hz=1.1)
    with pytest.raises(ValueError, match="f_high_hz"):
        metrics.band_levels(v, FS, f_low_hz=10.0, f_high_hz=5.0)
    with pytest.raises(ValueError, match="segment_s"):
        metrics.velocity_psd(v, FS, segment_s=-2.0)
    with pytest.raises(ValueError, match="averaging must be one of"):
        metrics.band_levels(v, FS, averaging="leq")
    with pytest.raises(ValueError, match="passage_s is only used"):
        metrics.band_levels(v, FS, passage_s=(0.0, 1.0))
    with pytest.raises(ValueError, match=r"passage_s must be \(start, end\)"):
        metrics.band_levels(v, FS, averaging="passage", passage_s=(1.0, 5.0))
    with pytest.raises(TypeError, match="passage_s must be a pair"):
        metrics.band_levels(v, FS, averaging="passage", passage_s=3.0)
    with pytest.raises(ValueError, match="threshold_db"):
        metrics.passage_span(v, FS, threshold_db=0.0)
