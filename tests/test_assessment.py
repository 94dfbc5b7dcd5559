"""Assessment metrics against closed forms on tones, bursts and steps; settings; building transfer."""

import math

import numpy as np
import pytest

from coupling import assessment as A
from coupling import metrics
from coupling.weighting import KB, W_B, W_M

FS = 1024.0


def _t(duration_s, fs=FS):
    return np.arange(int(round(duration_s * fs))) / fs


def test_vdv_of_a_tone_and_of_a_burst():
    amplitude, duration = 0.3, 8.0
    t = _t(duration)
    tone = amplitude * np.sin(2 * np.pi * 10.0 * t)
    assert A.vdv(tone, FS) == pytest.approx(amplitude * (3 * duration / 8) ** 0.25, rel=1e-9)
    burst = np.where((t >= 2.0) & (t < 3.0), tone, 0.0)  # one second of the tone in silence
    assert A.vdv(burst, FS) == pytest.approx(amplitude * (3 * 1.0 / 8) ** 0.25, rel=1e-9)
    assert A.vdv_total(0.1, 16) == pytest.approx(0.2, rel=1e-12)  # (16 x 0.1^4)^(1/4)


def test_vdv_through_w_b_of_a_tone():
    amplitude, f = 0.5, 8.0
    t = _t(60.0)
    weighted = W_B.apply(amplitude * np.sin(2 * np.pi * f * t), FS)
    steady = weighted[t > 20.0]
    expected = amplitude * W_B.magnitude([f])[0] * (3 * 40.0 / 8) ** 0.25
    assert A.vdv(steady, FS) == pytest.approx(expected, rel=1e-4)


def test_kb_fmax_of_a_5_6_hz_tone():
    # |H_KB(5.6 Hz)| = 1/sqrt 2, so the weighted tone has RMS v0/2; the fast exponential average
    # of its square keeps a ripple of relative amplitude g = 1/sqrt(1 + (4 pi f tau)^2)
    v0, f, tau = 2e-3, 5.6, 0.125
    t = _t(12.0)
    kb = A.kb_f(v0 * np.sin(2 * np.pi * f * t), FS)
    g = 1 / math.sqrt(1 + (4 * math.pi * f * tau) ** 2)
    late = kb[t > 6.0]
    assert late.max() == pytest.approx(v0 / 2 * math.sqrt(1 + g), rel=2e-3)
    assert late.min() == pytest.approx(v0 / 2 * math.sqrt(1 - g), rel=2e-3)


# DIN 45669-1:2010 Table 9: the KB_F(t) (its time mean, in the steady state) and KB_Fmax a meter of the building working
# range shows for a 1 mm/s sine, printed to 3 decimals (typed from the public transcription
# KB_TEST_INDICATIONS in jmrplens/phonometry, src/phonometry/vibration/immission/vibration_meter.py).
DIN_45669_1_TABLE_9 = {1.0: (0.103, 0.130), 5.6: (0.500, 0.528), 31.5: (0.693, 0.700),
                       80.0: (0.594, 0.597), 315.0: (0.071, 0.071)}


@pytest.mark.parametrize("f", sorted(DIN_45669_1_TABLE_9))
def test_kb_f_of_a_1_mm_s_sine_against_din_45669_1_table_9(f):
    kb_f_mean, kb_fmax = DIN_45669_1_TABLE_9[f]
    t = _t(24.0)
    kb_mm_s = 1e3 * A.kb_f(1e-3 * np.sin(2 * np.pi * f * t), FS)
    late = kb_mm_s[t > 12.0]
    # within one unit of the last printed digit (5.6 Hz: 0.5274 printed 0.528)
    assert late.mean() == pytest.approx(kb_f_mean, abs=1e-3)
    assert late.max() == pytest.approx(kb_fmax, abs=1e-3)


def test_kb_f_step_response_gives_the_fast_time_constant():
    # a weighted signal switched on: mean square rises as 1 - exp(-t/tau) (tau = 0.125 s)
    t = _t(2.0)
    x = np.where(t >= 0.5, 1.0, 0.0)
    rms = metrics.running_rms(x, FS, time_constant_s=0.125)
    k = np.searchsorted(t, 0.5 + 0.125)
    assert rms[k] ** 2 == pytest.approx(1 - math.exp(-1), rel=1e-2)


def test_kb_ftm_and_kb_ftr():
    fs = 10.0
    kb = np.zeros(int(90 * fs))
    kb[5], kb[300 + 7], kb[600 + 9] = 0.5e-3, 0.05e-3, 0.2e-3  # cycle maxima 0.5, 0.05, 0.2 mm/s
    ftm, cycles = A.kb_ftm(kb, fs)
    assert cycles == 3
    assert ftm == pytest.approx(math.sqrt((0.5e-3 ** 2 + 0 + 0.2e-3 ** 2) / 3), rel=1e-12)
    assert A.kb_ftr(1e-3, 240, "night") == pytest.approx(1e-3 * math.sqrt(240 * 30 / (8 * 3600)))
    with pytest.raises(ValueError, match="exceed the day period"):
        A.kb_ftr(1e-3, 2000, "day")


def test_uni9614_statistic():
    assert A.uni9614_statistic([1.0, 2.0, 3.0]) == pytest.approx(2.0 + 1.8 * 1.0)
    assert A.uni9614_statistic([4.0]) == 4.0
    with pytest.raises(ValueError, match="a_w_max_m_s2"):
        A.uni9614_statistic([])


def test_band_level_maximum_of_a_tone_at_a_band_centre():
    amplitude = 1e-3
    exact = metrics.third_octave_bands()[1]
    k = list(metrics.NOMINAL_BAND_CENTRES_HZ).index(31.5)
    t = _t(20.0)
    f = round(exact[k] * 20.0) / 20.0  # a harmonic of the record at the band's exact centre
    m = A.receiver_metrics("r", amplitude * np.sin(2 * np.pi * f * t), FS, A.AssessmentSettings())
    ripple = 1 / math.sqrt(1 + (4 * math.pi * f * 1.0) ** 2)  # slow running RMS of a steady tone
    expected = 20 * math.log10(amplitude / math.sqrt(2) * math.sqrt(1 + ripple) / 2.54e-8)
    assert m.band_lv_max_slow_vdb[k] == pytest.approx(expected, abs=0.01)
    others = np.delete(m.band_lv_max_slow_vdb, k)
    assert np.all(others[np.isfinite(others)] < expected - 60)


def test_a_weighting_and_ground_borne_noise():
    # IEC 61672-1:2013 Table 3, A-weighting at nominal frequencies (dB, rounded to 0.1 dB)
    table = {16: -56.7, 31.5: -39.4, 63: -26.2, 125: -16.1, 250: -8.6, 1000: 0.0}
    exact = {16: 15.85, 31.5: 31.62, 63: 63.10, 125: 125.89, 250: 251.19, 1000: 1000.0}
    for f, value in table.items():
        assert A.a_weighting_db([exact[f]])[0] == pytest.approx(value, abs=0.06)
    levels = np.full(3, -np.inf)
    levels[1] = 60.0
    centres = np.array([20.0, 31.62, 40.0])
    total, band = A.ground_borne_noise_dba(levels, centres, radiation_factor_db=-2.0)
    assert total == pytest.approx(60.0 - 2.0 + A.a_weighting_db([31.62])[0], abs=1e-9)
    # two equal bands add 3.01 dB
    total2, _ = A.ground_borne_noise_dba([50.0, 50.0], [1000.0, 1000.0])
    assert total2 == pytest.approx(50.0 + A.a_weighting_db([1000.0])[0] + 10 * math.log10(2), abs=1e-9)


def test_building_transfer_fta_and_csv(tmp_path):
    transfer = A.BuildingTransfer.fta("large_masonry_on_spread_footings", floors_above_grade=7)
    assert set(transfer.transfer_db) == {-13.0 - 2 * 5 - 1 * 2 + 6.0}
    t = _t(4.0)
    tone = np.sin(2 * np.pi * 20.0 * t)
    assert np.allclose(transfer.apply(tone, FS), 10 ** (-19.0 / 20) * tone, atol=1e-12)
    path = tmp_path / "transfer.csv"
    path.write_text("band_nominal_hz,transfer_db\n16,-3\n20,-6\n25,-9\n")
    with pytest.warns(UserWarning, match="covers 16-25 Hz"):
        user = A.BuildingTransfer.from_csv(path)
    assert np.allclose(user.apply(tone, FS), 10 ** (-6 / 20) * tone, atol=1e-12)
    path.write_text("frequency,db\n16,-3\n")
    with pytest.raises(ValueError, match="header must be exactly"):
        A.BuildingTransfer.from_csv(path)
    path.write_text("band_nominal_hz,transfer_db\n17,-3\n")
    with pytest.raises(ValueError, match="not a nominal one-third-octave centre"):
        A.BuildingTransfer.from_csv(path)
    with pytest.raises(ValueError, match="does not exist"):
        A.BuildingTransfer.from_csv(tmp_path / "missing.csv")


@pytest.mark.parametrize("table, match", [
    ({"fta_category": "category_4"}, "fta_category must be one of"),
    ({"fta_category": "residential"}, "fta_category must be one of 'category_1'"),
    ({"fta_detailed_use": "category_2"}, "fta_detailed_use must be one of 'workshop'"),
    ({"din4150_area": "housing"}, "din4150_area must be one of"),
    ({"passages_day": -1}, "passages_day must be an integer >= 0"),
    ({"passages_day": 1.5}, "passages_day must be an integer"),
    ({"floors_above_grade": 12}, "floors_above_grade must be <= 10"),
    ({"building": "user"}, "needs transfer_file"),
    ({"standards": ["iso"]}, "standards entry must be one of"),
    ({"radiation_factor_db": 100.0}, "radiation_factor_db must be a finite number of dB"),
    ({"passages_dya": 3}, "did you mean 'passages_dya' -> 'passages_day'"),
])
def test_bad_assessment_settings(table, match):
    with pytest.raises((ValueError, TypeError), match=match):
        A.AssessmentSettings.from_site({"assessment": table})


def test_checks_of_a_tone_against_hand_computed_margins():
    # a steady 16 Hz tone of 0.1 mm/s amplitude, 30 s, 100 passages by day, none at night
    v0, f = 1e-4, 16.0
    t = _t(30.0)
    s = A.AssessmentSettings(passages_day=100, passages_night=0)
    m = A.receiver_metrics("r", v0 * np.sin(2 * np.pi * f * t), FS, s)
    lv = 20 * math.log10(v0 / math.sqrt(2) / 2.54e-8)
    assert m.lv_max_slow_vdb == pytest.approx(lv, abs=0.05)
    a_w = 2 * math.pi * f * v0 * W_M.magnitude([f])[0] / math.sqrt(2)
    assert m.uni9614_a_w_max_mm_s2 == pytest.approx(1e3 * a_w, rel=5e-3)
    kb_steady = v0 * KB.magnitude([f])[0] / math.sqrt(2)
    assert m.kb_fmax_mm_s == pytest.approx(1e3 * kb_steady, rel=0.02)
    checks = {(c.key, c.period): c for c in A._checks_of(m, s)}
    gbv = checks["fta_gbv", "any"]
    assert gbv.limit == 72.0  # 100 passages a day > 70: frequent events, category 2
    assert gbv.margin_db == pytest.approx(gbv.limit - m.lv_max_slow_vdb)
    uni = checks["uni9614_v_sor", "night"]
    assert uni.margin_db == pytest.approx(20 * math.log10(3.6 / m.uni9614_v_sor_mm_s2))
    assert checks["bs6472_vdv", "night"].value == 0.0 and checks["bs6472_vdv", "night"].passed


def test_assess_a_prediction_with_and_without_a_building():
    """Through `assess`: the FTA transfer of a large masonry building on spread footings at the
    ground floor (-13 + 6 = -7 dB) raises every amplitude and level margin by 7 dB."""
    from types import SimpleNamespace

    t = _t(20.0)
    velocity = 2e-3 * np.sin(2 * np.pi * 25.0 * t) * np.exp(-((t - 10.0) / 3.0) ** 2)
    passage = SimpleNamespace(velocity_m_s=velocity, acceleration_m_s2=None)
    site = {"assessment": {"passages_day": 300, "passages_night": 40}}
    prediction = SimpleNamespace(site=site, passages={"house": passage},
                                 settings=SimpleNamespace(sample_rate_hz=FS))
    bare = A.assess(prediction)
    site_b = {"assessment": {**site["assessment"], "building": "large_masonry_on_spread_footings"}}
    built = A.assess(SimpleNamespace(**{**vars(prediction), "site": site_b}))
    assert "Building transfer" in " ".join(built.notes)
    pairs = [(a, b) for a, b in zip(bare.checks, built.checks)
             if np.isfinite(a.margin_db) and a.key not in ("din4150_verdict", "din4150_a_r")]
    assert {a.key for a, _ in pairs} >= {"fta_gbv", "fta_gbn", "uni9614_v_sor", "bs6472_vdv",
                                          "din4150_a_u"}
    for a, b in pairs:
        assert b.margin_db - a.margin_db == pytest.approx(7.0, abs=1e-6), a.key
    with pytest.raises(ValueError, match="not receivers of this prediction"):
        A.assess(prediction, A.AssessmentSettings(receivers=("flat",)))


def test_acceleration_of_a_record_without_its_own():
    t = _t(4.0)
    f = 12.5
    a = A._acceleration_m_s2(np.sin(2 * np.pi * f * t), FS)
    assert np.allclose(a, 2 * np.pi * f * np.cos(2 * np.pi * f * t), atol=1e-9)


def test_report_section_lists_every_check_or_the_decisive_ones():
    from types import SimpleNamespace

    t = _t(8.0)
    names = [f"surface_{k}m" for k in range(5)]
    passages = {n: SimpleNamespace(velocity_m_s=(k + 1) * 1e-4 * np.sin(2 * np.pi * 20.0 * t),
                                   acceleration_m_s2=None) for k, n in enumerate(names)}
    site = {"assessment": {"passages_day": 300, "passages_night": 40}}
    few = SimpleNamespace(site=site, passages={n: passages[n] for n in names[:2]},
                          settings=SimpleNamespace(sample_rate_hz=FS))
    full = A.report_section(A.assess(few))
    assessed = A.assess(few)
    rows = [line for line in full.splitlines() if line.startswith("| surface_0m |")]
    assert len(rows) == sum(c.receiver == "surface_0m" for c in assessed.checks)
    many = A.assess(SimpleNamespace(**{**vars(few), "passages": passages}))
    compact = A.report_section(many)
    for n in names:  # one row per standard: fta, din4150 (its verdict), uni9614, bs6472
        assert sum(line.startswith(f"| {n} |") for line in compact.splitlines()) == 4
    uni = [c for c in many.checks if c.receiver == "surface_4m" and c.standard == "uni9614"]
    smallest = min(uni, key=lambda c: c.margin_db)
    assert f"| {smallest.period} | {smallest.value:.4g} |" in compact


def test_bad_metric_inputs():
    with pytest.raises(ValueError, match="vdv_per_event_m_s1_75 must be >= 0"):
        A.vdv_total(-1.0, 3)
    with pytest.raises(ValueError, match="cycle_s must be > 0 s"):
        A.kb_ftm(np.ones(10), 10.0, cycle_s=0.0)
    with pytest.raises(ValueError, match="frequency_hz must be finite and > 0 Hz"):
        A.a_weighting_db([0.0])
    with pytest.raises(ValueError, match="equal length"):
        A.ground_borne_noise_dba([1.0, 2.0], [31.5])
    with pytest.raises(ValueError, match="period must be one of"):
        A.kb_ftr(1e-3, 1, "evening")


def test_limit_lines_for_plots():
    s = A.AssessmentSettings(passages_day=100)
    (label, value), = A.velocity_limit_lines_db(s).items()
    assert "72 VdB" in label and value == pytest.approx(72.0 + 20 * math.log10(2.54e-8 / 1e-9))
    curves = A.band_limit_curves_db(s, metrics.NOMINAL_BAND_CENTRES_HZ)
    day = curves["FTA limit, residential day"]
    nominal = np.array(metrics.NOMINAL_BAND_CENTRES_HZ)
    assert np.all(np.isnan(day[(nominal < 8) | (nominal > 80)]))
    assert np.allclose(day[(nominal >= 8) & (nominal <= 80)], 78.0 + 20 * math.log10(25.4))
    assert A.velocity_limit_lines_db(A.AssessmentSettings(standards=["uni9614"])) == {}
