"""Calibration of the roughness against a measurement (coupling.calibration)."""

import numpy as np
import pytest
import tomllib

from coupling import calibration, ensemble
from coupling.measured import VelocityRecord
from coupling.roughness import FRARoughness, SNCFRoughness, roughness_from_site
from test_ensemble import FS_HZ, SPEED_M_S, _synthetic_setup

A0 = SNCFRoughness().sncf_a  # the roughness of the synthetic setup
TRIALS = 200


@pytest.fixture(scope="module")
def reference():
    return ensemble.run_ensemble(_synthetic_setup(stationary=False), 200)


def _measurements(setup, a_true, seeds, noise_fraction=0.05):
    """Synthetic records: passages at A = a_true with other seeds, plus white noise."""
    velocity = np.sqrt(a_true / A0) * ensemble.compose_passages(setup, seeds)
    rng = np.random.default_rng(12345)
    out = []
    for seed, v in zip(seeds, velocity):
        noisy = v + noise_fraction * np.sqrt(np.mean(v ** 2)) * rng.standard_normal(v.size)
        out.append(calibration.spectrum_of_record(
            VelocityRecord(setup.time_s, noisy, FS_HZ, f"synthetic seed {seed}")))
    return out


@pytest.fixture(scope="module")
def trials():
    setup = _synthetic_setup(stationary=False)
    return _measurements(setup, 3.0e-6, list(range(5000, 5000 + TRIALS)))


@pytest.mark.parametrize("method", ["passages", "residual"])
def test_recovers_a_known_level_and_its_interval_covers_it_90_percent(reference, trials, method):
    a_true = 3.0e-6
    fits = [calibration.calibrate(reference, m, SNCFRoughness(), method=method,
                                  band_range_hz=(2.5, 50.0)) for m in trials]
    fitted = np.array([f.sncf_a for f in fits])
    # unbiased in dB: the median fit within 0.1 dB of the truth (one fit scatters ~0.3 dB)
    assert abs(10 * np.log10(np.median(fitted) / a_true)) < 0.1
    covered = np.mean([lo <= a_true <= hi for lo, hi in (f.sncf_a_interval for f in fits)])
    # 200 trials: a binomial standard deviation of 2.1 % at 90 %; 70 % or 99.9 % fail
    assert 0.84 <= covered <= 0.96, covered
    assert all(f.confidence == 0.9 and f.method == method for f in fits)


def test_correction_spectrum_recovers_a_band_correction(reference):
    setup = _synthetic_setup(stationary=False)
    bands = reference.bands
    truth = np.where(bands.nominal_hz >= 10.0, 4.0, -2.0)  # dB, per band

    def corrected_psd(frequency_hz):
        index = np.searchsorted(bands.upper_hz, frequency_hz, side="right")
        return setup.roughness_psd(frequency_hz) * 10 ** (truth[index] / 10)

    measured_setup = ensemble.EnsembleSetup(setup.receiver, setup.time_s, setup.spectra,
                                            corrected_psd, setup.settings)
    velocity = ensemble.compose_passages(measured_setup, list(range(7000, 7040)))
    hits, errors = [], []
    for k, v in enumerate(velocity):
        spectrum = calibration.spectrum_of_record(VelocityRecord(setup.time_s, v, FS_HZ, "m"))
        fit = calibration.calibrate(reference, spectrum, SNCFRoughness(), fit="spectrum",
                                    band_range_hz=(4.0, 40.0))
        use = fit.fitted
        errors.append(fit.correction_db[use] - truth[use])
        lo, hi = fit.correction_interval_db[:, use]
        hits.append((lo <= truth[use]) & (truth[use] <= hi))
        np.testing.assert_allclose(fit.residual_db[use], 0.0, atol=1e-9)
    assert abs(np.mean(errors)) < 0.15
    assert 0.82 <= np.mean(hits) <= 0.97
    # the ISO 3095 table: the site's level plus the correction, on V / f
    wavelength, level = calibration.effective_roughness_table(fit, SNCFRoughness(), SPEED_M_S)
    np.testing.assert_allclose(wavelength, SPEED_M_S / bands.exact_hz, rtol=1e-12)
    np.testing.assert_allclose(level - SNCFRoughness().band_level_db_re_1um(wavelength),
                               fit.correction_db, atol=1e-12)


def test_fit_scales_with_ten_log_a_exactly(reference):
    """A measurement equal to the ensemble mean level plus 6 dB gives A = 4 A0 exactly."""
    spectrum = calibration.BandSpectrum(reference.bands.nominal_hz,
                                        reference.band_level_db.mean(axis=0) + 6.0, "exact")
    fit = calibration.calibrate(reference, spectrum, SNCFRoughness(), band_range_hz=(2.5, 50.0))
    assert fit.sncf_a == pytest.approx(A0 * 10 ** 0.6, rel=1e-12)
    assert fit.sncf_a_interval[0] < fit.sncf_a < fit.sncf_a_interval[1]
    np.testing.assert_allclose(fit.residual_db[fit.fitted], 0.0, atol=1e-9)


def test_files_and_calibrated_site(reference, tmp_path):
    spectrum = calibration.BandSpectrum(reference.bands.nominal_hz,
                                        reference.band_level_db.mean(axis=0) + 3.0, "m.csv")
    fit = calibration.calibrate(reference, spectrum, SNCFRoughness(), band_range_hz=(2.5, 50.0))
    names = [name for _, name in calibration.write_calibration(fit, tmp_path)]
    assert names == ["calibration.csv", "calibration.png", "calibration_residual.png"]
    header = (tmp_path / "calibration.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["band_nominal_hz", "measured_db_re_1e-9_m_s",
                          "predicted_before_db_re_1e-9_m_s", "predicted_after_db_re_1e-9_m_s"]
    text = ("# my site\n[roughness]\nmodel = \"sncf\"  # the paper's\nsncf_a = 1e-6\n"
            "sncf_b_rad_m = 0.36\n\n[operation]\nspeed_m_s = 10.0  # keep me\n")
    written = calibration.calibrated_site_text(text, fit)
    assert "# my site" in written and "# keep me" in written and "calibrated against" in written
    site = tomllib.loads(written)
    assert site["roughness"]["sncf_a"] == pytest.approx(fit.sncf_a, rel=1e-5)
    assert roughness_from_site(site).sncf_a == pytest.approx(fit.sncf_a, rel=1e-5)
    # a correction spectrum becomes a table roughness that the site parser accepts
    fit = calibration.calibrate(reference, spectrum, SNCFRoughness(), fit="spectrum",
                                band_range_hz=(2.5, 50.0))
    wavelength, level = calibration.effective_roughness_table(fit, SNCFRoughness(), SPEED_M_S)
    table = tmp_path / "roughness_calibrated.csv"
    np.savetxt(table, np.column_stack([wavelength, level]), delimiter=",",
               header="wavelength_m,level_db_re_1um", comments="")
    site = tomllib.loads(calibration.calibrated_site_text(text, fit, table_file=table.name))
    assert site["roughness"] == {"model": "table", "table_file": table.name}
    model = roughness_from_site(site, base_dir=tmp_path)
    np.testing.assert_allclose(model.band_level_db_re_1um(wavelength), level, atol=1e-9)


def test_band_spectrum_csv(tmp_path):
    path = tmp_path / "spectrum.csv"
    path.write_text("band_nominal_hz,level_db_re_1e-9_m_s\n10,50.5\n8,48\n")
    spectrum = calibration.read_band_spectrum(path)
    np.testing.assert_array_equal(spectrum.nominal_hz, [8.0, 10.0])
    np.testing.assert_array_equal(spectrum.level_db, [48.0, 50.5])
    for text, match in (("band_hz,level_db\n10,1\n", "header must be"),
                        ("band_nominal_hz,level_db_re_1e-9_m_s\n11,1\n", "not a nominal"),
                        ("band_nominal_hz,level_db_re_1e-9_m_s\n10,x\n", "two numbers"),
                        ("band_nominal_hz,level_db_re_1e-9_m_s\n10,1\n10,2\n", "more than once")):
        path.write_text(text)
        with pytest.raises(ValueError, match=match):
            calibration.read_band_spectrum(path)


def test_bad_inputs(reference):
    nominal = reference.bands.nominal_hz
    spectrum = calibration.BandSpectrum(nominal, reference.band_level_db.mean(axis=0), "m")
    short = calibration.BandSpectrum(nominal[nominal <= 20], spectrum.level_db[nominal <= 20], "m")
    cases = [
        (dict(measured=short, band_range_hz=(4.0, 40.0)), ValueError,
         r"\[25.0, 31.5, 40.0\] Hz are not in the measurement"),
        (dict(band_range_hz=(1.0, 315.0)), ValueError, "beyond the predicted frequency range"),
        (dict(band_range_hz=(4.0, 41.0)), ValueError, "high = 41 Hz must be a nominal"),
        (dict(band_range_hz=(40.0, 4.0)), ValueError, "low <= high"),
        (dict(fit="level"), ValueError, "fit must be one of"),
        (dict(method="bootstrap"), ValueError, "method must be one of"),
        (dict(fit="spectrum", method="residual"), ValueError, "fit='sncf_a' only"),
        (dict(confidence=90), ValueError, r"confidence must be a fraction in \(0, 1\)"),
        (dict(roughness=FRARoughness()), ValueError, "use fit='spectrum'"),
    ]
    for options, error, match in cases:
        kwargs = dict(measured=spectrum, roughness=SNCFRoughness())
        kwargs.update(options)
        with pytest.raises(error, match=match):
            calibration.calibrate(reference, **kwargs)
