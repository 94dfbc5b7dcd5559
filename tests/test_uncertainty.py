"""Parameter uncertainty studies (coupling.uncertainty)."""

import importlib.util
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

from coupling import CouplingSite, prediction, uncertainty
from coupling.distributed import dask_client

REPO = Path(__file__).resolve().parents[1]
SITE = tomllib.loads((REPO / "sites" / "turin.toml").read_text())
SITE["prediction"]["sample_rate_hz"] = 256.0
FREQUENCY_HZ = np.arange(5.0, 81.0, 5.0)

_spec = importlib.util.spec_from_file_location("predict_site", REPO / "scripts" / "predict_site.py")
predict_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predict_site)


def _stokes_for(site):  # module level: picklable for Dask
    return predict_site.stokes_soil_for_site(site, CouplingSite.from_site(site), FREQUENCY_HZ,
                                             distance_step_m=0.5, progress=False)


def _study(entries, samples=8, seed=4):
    return uncertainty.study_from_table({"samples": samples, "seed": seed, "parameters": entries},
                                        SITE, optional_keys=prediction.optional_site_keys())


VS = {"key": "soil.layers[0].shear_wave_speed_m_s", "distribution": "normal", "mean": 400.0,
      "std": 40.0, "lower": 320.0, "upper": 480.0}
KR = {"key": "rail.pad_stiffness_per_length_n_m2", "distribution": "lognormal",
      "median": 150e6, "log_std": 0.05}
A = {"key": "roughness.sncf_a", "distribution": "lognormal", "median": 1e-6, "log_std": 0.7}
SPEED = {"key": "operation.speed_m_s", "distribution": "uniform", "lower": 9.5, "upper": 10.5}


def test_latin_hypercube_strata_truncation_and_seed():
    study = _study([VS, KR, SPEED], samples=40)
    x = study.draw()
    np.testing.assert_array_equal(x, study.draw())
    assert not np.array_equal(x, _study([VS, KR, SPEED], samples=40, seed=5).draw())
    for j, p in enumerate(study.parameters):
        frozen = p._frozen()
        lo, hi = frozen.cdf(p.lower), frozen.cdf(p.upper)
        u = (frozen.cdf(x[:, j]) - lo) / (hi - lo)
        # one sample in each of the 40 equal-probability strata
        np.testing.assert_array_equal(np.sort(np.floor(u * 40).astype(int)), np.arange(40))
        assert np.all((x[:, j] >= p.lower) & (x[:, j] <= p.upper))
    # the truncated normal against scipy's truncnorm: mean of 2000 stratified samples
    big = _study([VS], samples=2000).draw()[:, 0]
    expected = scipy.stats.truncnorm(-2, 2, loc=400, scale=40).mean()
    assert abs(big.mean() - expected) < 0.05
    assert abs(big.std() - scipy.stats.truncnorm(-2, 2, loc=400, scale=40).std()) < 0.1


@pytest.mark.parametrize("entry, error, match", [
    ({**SPEED, "lower": 11.0, "upper": 9.0}, ValueError, "support .* is empty"),
    ({**VS, "lower": 1000.0, "upper": 2000.0}, ValueError, "no support"),
    ({**VS, "lower": -10.0}, ValueError, "positive but the support reaches lower = -10"),
    ({k: v for k, v in VS.items() if k not in ("lower", "upper")}, ValueError,
     "positive but the support reaches lower = -inf"),
    ({**KR, "lower": -1.0}, ValueError, "negative bound lower = -1.0 on a positive key"),
    ({**VS, "std": 0.0}, ValueError, "std must be > 0"),
    ({**VS, "key": "soil.layers[0].shear_speed"}, ValueError,
     "nearest valid key: soil.layers\\[0\\].shear_wave_speed_m_s"),
    ({**VS, "key": "rail.pad_count"}, TypeError, "is an integer"),
    ({**VS, "key": "rail.pad_damping"}, TypeError, "not a number"),
    ({**VS, "distribution": "beta"}, ValueError, "distribution must be one of"),
    ({"key": VS["key"], "distribution": "normal", "mean": 400.0}, ValueError, "needs \\['std'\\]"),
    ({**VS, "median": 3.0}, ValueError, "do not apply to a normal"),
    ({"key": SPEED["key"], "distribution": "uniform", "lower": 9.0}, ValueError,
     "needs finite lower and upper"),
])
def test_bad_distributions(entry, error, match):
    with pytest.raises(error, match=match):
        _study([entry])


def test_bad_studies():
    with pytest.raises(ValueError, match="more than once"):
        _study([VS, VS])
    with pytest.raises(ValueError, match="samples must be an integer >= 3"):
        _study([VS], samples=2)
    with pytest.raises(ValueError, match="at least one"):
        _study([])
    with pytest.raises(ValueError, match="unknown key"):
        uncertainty.study_from_table({"sample": 3, "parameters": [VS]}, SITE)
    soil = _stokes_for(SITE)
    with pytest.raises(ValueError, match="change the soil FRFs"):
        uncertainty.run_study(SITE, _study([VS]), soil)


def test_study_ranks_the_driving_input_and_writes_its_files(tmp_path):
    soil = _stokes_for(SITE)
    study = _study([A, KR, SPEED], samples=8)
    result = uncertainty.run_study(SITE, study, soil, duration_s=4.0)
    # A spans a factor ~10 (levels scale with 10 log10 A); K_R and the speed +-5 %
    ranking = [row for row in result.sensitivity() if row[0] == "rms_mm_s"]
    assert ranking[0][1] == "roughness.sncf_a" and ranking[0][2] > 0.8
    stats = result.statistics()["ppv_mm_s"]
    assert stats["p5"] <= stats["p50"] <= stats["p95"] and stats["p95_standard_error"] > 0
    names = [n for _, n in uncertainty.write_study(result, tmp_path)]
    for name in names:
        assert (tmp_path / name).stat().st_size > 50
    header = (tmp_path / "uncertainty_samples.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["sample", A["key"], KR["key"], SPEED["key"]]
    rows = (tmp_path / "uncertainty_sensitivity.csv").read_text().splitlines()
    assert rows[0] == "metric,rank,input_key,spearman_rho,p_value"


@pytest.mark.slow  # a Dask cluster's start-up (10-40 s on the shared machine)
@pytest.mark.parametrize("third", [SPEED, VS], ids=["speed", "soil_vs"])
def test_study_is_the_same_on_dask(third):
    soil = _stokes_for(SITE)
    study = _study([A, KR, third], samples=6)
    options = dict(soil_for=_stokes_for, duration_s=4.0)
    serial = uncertainty.run_study(SITE, study, soil, **options)
    with dask_client(workers=2) as client:
        remote = uncertainty.run_study(SITE, study, soil, client=client, **options)
    np.testing.assert_array_equal(serial.inputs, remote.inputs)
    # workers run BLAS single-threaded: sums in another order change the last bits only
    for name in serial.outputs:
        np.testing.assert_allclose(remote.outputs[name], serial.outputs[name], rtol=1e-10)
