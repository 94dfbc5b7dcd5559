"""Passage ensembles over roughness realisations (coupling.ensemble)."""

import functools

import numpy as np
import pytest

from coupling import ensemble, metrics, timehistory
from coupling.roughness import SNCFRoughness

FS_HZ = 256.0
DURATION_S = 4.0
SPEED_M_S = 10.0


def _synthetic_setup(*, stationary: bool, seed: int = 3) -> ensemble.EnsembleSetup:
    """A response table 2-60 Hz whose power varies smoothly with frequency (and offset)."""
    f = np.linspace(2.0, 60.0, 59)
    x = np.arange(-30.0, 30.0 + 1e-9, 0.05)
    shape = (1.0 + (f[:, None] / 15.0) ** 2) ** -1 * 1e-2
    envelope = np.ones_like(x) if stationary else np.exp(-(x / 8.0) ** 2)
    spectra = timehistory.ResponseSpectra(f, x, "incoherent", shape * envelope[None, :])
    settings = timehistory.PassageSettings(speed_m_s=SPEED_M_S, sample_rate_hz=FS_HZ,
                                           seed=seed, duration_s=DURATION_S)
    t = (np.arange(int(DURATION_S * FS_HZ)) - DURATION_S * FS_HZ / 2) / FS_HZ
    psd = functools.partial(SNCFRoughness().psd_m2_hz, speed_m_s=SPEED_M_S)
    return ensemble.EnsembleSetup("synthetic", t, spectra, psd, settings)


def _exact_band_mean_square(setup) -> np.ndarray:
    """Expectation over random phases of `metrics.band_levels`' band mean squares, exactly.

    The band mean square B is a quadratic form of the record; the record is
    v = Re sum_k c_k exp(i phi_k) with independent uniform phases, so
    E[B(v)] = sum_k (B(Re c_k) + B(Im c_k)) / 2: the cross terms average to zero. Each
    harmonic's deterministic velocity c_k(t_n) = (i omega_k A_k - V A_k') exp(i omega_k t_n),
    A_k' the slope along the offset (the convective term), goes through band_levels itself,
    whatever its window or band filter.
    """
    s = setup.settings
    f = setup.harmonics_hz
    amplitude = setup.spectra.amplitude(setup.roughness_psd, f, 1 / DURATION_S)
    a, slope = amplitude(f, -s.speed_m_s * setup.time_s, order=(0, 1))  # (nt, nf) each
    total = 0.0
    for k, fk in enumerate(f):
        c = (2j * np.pi * fk * a[:, k] - s.speed_m_s * slope[:, k]) \
            * np.exp(2j * np.pi * fk * setup.time_s)
        for part in (c.real, c.imag):
            total = total + np.nan_to_num(metrics.band_levels(part, FS_HZ).rms_m_s ** 2) / 2
    return total


def test_members_are_the_single_passages():
    setup = _synthetic_setup(stationary=False)
    together = ensemble.compose_passages(setup, [3, 11, 12])
    for row, seed in zip(together, (3, 11, 12)):
        settings = timehistory.PassageSettings(speed_m_s=SPEED_M_S, sample_rate_hz=FS_HZ,
                                               seed=seed, duration_s=DURATION_S)
        alone = timehistory.synthesise_passage(setup.spectra, setup.roughness_psd, settings,
                                               setup.time_s).velocity_m_s
        np.testing.assert_allclose(row, alone, rtol=0, atol=1e-12 * np.abs(alone).max())
    assert np.abs(together[1] - together[2]).max() > 0.1 * np.abs(together[1]).max()


def test_ensemble_mean_converges_at_the_monte_carlo_rate():
    setup = _synthetic_setup(stationary=False)
    run = ensemble.run_ensemble(setup, 400)
    exact = _exact_band_mean_square(setup)
    bands = run.bands
    # bands holding at least 4 harmonics, inside 2-60 Hz
    use = (bands.lower_hz >= 2.0) & (bands.upper_hz <= 60.0) \
        & ((bands.upper_hz - bands.lower_hz) * DURATION_S >= 4)
    assert use.sum() >= 10
    for n in (100, 400):
        sample = run.band_mean_square_m2_s2[:n, use]
        standard_error = sample.std(axis=0, ddof=1) / np.sqrt(n)
        z = (sample.mean(axis=0) - exact[use]) / standard_error
        assert np.abs(z).max() < 4.5, (n, z)
        assert 0.2 < np.mean(z ** 2) < 3.0, (n, z)
    # the test can fail: a 10 % error in the expectation is seen at N = 400
    sample = run.band_mean_square_m2_s2[:, use]
    z_wrong = (sample.mean(axis=0) - 1.1 * exact[use]) / (sample.std(axis=0, ddof=1) / 20)
    assert np.abs(z_wrong).max() > 4.5


def test_psd_expectation_is_the_exact_expectation_when_stationary():
    setup = _synthetic_setup(stationary=True)
    bands = metrics.band_levels(np.ones(setup.time_s.size), FS_HZ)
    expected = ensemble.expected_band_mean_square(setup, bands.lower_hz, bands.upper_hz)
    exact = _exact_band_mean_square(setup)
    use = (bands.lower_hz >= 2.0) & (bands.upper_hz <= 60.0) \
        & ((bands.upper_hz - bands.lower_hz) * DURATION_S >= 16)
    # harmonics at a band edge: the band filter shares (untapered DFT) or leaks (Hann) them
    np.testing.assert_allclose(expected[use], exact[use], rtol=0.03)
    # and the total is the PSD line sum sum_k G_D df omega^2 P exactly
    f = setup.harmonics_hz
    power = np.interp(f, setup.spectra.frequency_hz, setup.spectra.values[:, 0])
    line_sum = np.sum(setup.roughness_psd(f) / DURATION_S * (2 * np.pi * f) ** 2 * power)
    total = ensemble.expected_band_mean_square(setup, [1.0], [61.0])
    np.testing.assert_allclose(total, line_sum, rtol=1e-9)


@pytest.mark.slow  # a Dask cluster's start-up (10-40 s on the shared machine)
def test_reproducible_and_same_on_a_dask_cluster():
    from coupling.distributed import dask_client

    setup = _synthetic_setup(stationary=False)
    first = ensemble.run_ensemble(setup, 60)
    again = ensemble.run_ensemble(setup, 60)
    np.testing.assert_array_equal(first.velocity_m_s, again.velocity_m_s)
    with dask_client(workers=2) as client:
        remote = ensemble.run_ensemble(setup, 60, client=client)
    np.testing.assert_array_equal(first.velocity_m_s, remote.velocity_m_s)
    np.testing.assert_array_equal(first.band_mean_square_m2_s2, remote.band_mean_square_m2_s2)
    for name in ensemble.SCALARS:
        np.testing.assert_array_equal(first.scalars[name], remote.scalars[name])


def test_statistics_and_files(tmp_path):
    run = ensemble.run_ensemble(_synthetic_setup(stationary=False), 40)
    stats = run.scalar_statistics()
    ppv = run.scalars["ppv_mm_s"]
    entry = stats["ppv_mm_s"]
    assert entry["p5"] <= entry["p50"] <= entry["p95"]
    assert entry["uni9614_mean_plus_1.8std"] == pytest.approx(ppv.mean() + 1.8 * ppv.std(ddof=1))
    assert entry["p50"] == pytest.approx(np.median(ppv))
    files = dict((name, d) for d, name in ensemble.write_ensemble(run, tmp_path))
    for name in ("ensemble_passages.csv", "ensemble_statistics.csv", "ensemble_band_levels.csv",
                 "ensemble_envelope.csv", "ensemble_envelope.png", "ensemble_band_levels.png"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert name in files
    header = (tmp_path / "ensemble_band_levels.csv").read_text().splitlines()[0]
    assert "p95_db_re_1e-9_m_s" in header and "expected_from_psd_db_re_1e-9_m_s" in header
    rows = np.loadtxt(tmp_path / "ensemble_passages.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(rows[:, 0], run.seeds)


def test_bad_inputs():
    setup = _synthetic_setup(stationary=False)
    with pytest.raises(ValueError, match="passages must be an integer >= 2"):
        ensemble.run_ensemble(setup, 1)
    with pytest.raises(TypeError, match="passages"):
        ensemble.run_ensemble(setup, 10.5)
