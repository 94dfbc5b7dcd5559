"""scripts/calibrate.py end to end on a small case (analytic soil): fit, files, calibrated site."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import tomllib

from coupling import measured

REPO = Path(__file__).resolve().parent.parent


def _load(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


calibrate_script = _load("calibrate")
predict_site = calibrate_script.predict_site
SOIL = ["--soil", "stokes", "--frequency-min-hz", "5", "--frequency-max-hz", "100",
        "--frequency-step-hz", "5", "--distance-step-m", "0.5", "--quiet"]
A_TRUE = 4.0e-6


def _site(folder: Path, *, sncf_a: float = 1.0e-6, seed: int = 1) -> Path:
    text = (REPO / "sites" / "turin.toml").read_text()
    text = text.replace("sample_rate_hz = 1024.0", "sample_rate_hz = 256.0")
    for old, new in (("sncf_a = 1.0e-6 ", f"sncf_a = {sncf_a!r} "), ("\nseed = 1", f"\nseed = {seed}")):
        assert old in text, old
        text = text.replace(old, new)
    path = folder / "small.toml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _levels(path: Path) -> np.ndarray:
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    column = rows[0].index("invert_sensor_db_re_1e-9_m_s")
    return np.array([float(r[column]) for r in rows[1:]])


@pytest.fixture(scope="module")
def synthetic_record(tmp_path_factory):
    """A 'measurement': the prediction with A = 4e-6 and seed 77, as a time_s,velocity_m_s CSV."""
    tmp = tmp_path_factory.mktemp("truth")
    out = tmp / "truth"
    assert predict_site.main(["--site", str(_site(tmp / "site", sncf_a=A_TRUE, seed=77)),
                              "--out", str(out), "--duration-s", "6", "--no-figures",
                              *SOIL]) == 0
    with (out / "time_history.csv").open(newline="") as stream:
        rows = list(csv.reader(stream))
    data = np.array(rows[1:], dtype=float)
    column = rows[0].index("invert_sensor_velocity_m_s")
    path = tmp / "record.csv"
    measured.write_csv(path, data[:, 0], data[:, column])
    return path


def test_calibrate_writes_a_site_that_predicts_with_the_fit(synthetic_record, tmp_path):
    site = _site(tmp_path / "site")
    out = tmp_path / "cal"
    assert calibrate_script.main(["--site", str(site), "--measured", str(synthetic_record),
                                  "--passages", "40", "--bands", "6.3,80", "--out", str(out),
                                  "--receiver", "invert_sensor",
                                  *SOIL]) == 0
    for name in ("calibration.csv", "calibration.png", "ensemble_band_levels.csv",
                 "ensemble_statistics.csv", "report.md", "small_calibrated.toml", "SHA256SUMS"):
        assert (out / name).exists(), name
    written = (out / "small_calibrated.toml").read_text()
    assert "# metrovib site file: Turin metro line 1" in written  # the user's comments kept
    fitted = tomllib.loads(written)["roughness"]["sncf_a"]
    rows = list(csv.reader((out / "calibration.csv").open()))
    assert rows[0][0] == "band_nominal_hz"
    report = (out / "report.md").read_text()
    low, high = (float(v) for v in report.split("90 % interval ")[1].split(";")[0].split(" to "))
    assert low < fitted < high
    half_width_db = 10 * np.log10(high / low) / 2
    assert abs(10 * np.log10(fitted / A_TRUE)) < 3 * half_width_db
    # every later prediction uses the fit: levels move by 10 log10(A_fit / A_0) in every band
    before, after = tmp_path / "before", tmp_path / "after"
    common = ["--duration-s", "6", "--no-figures", *SOIL]
    assert predict_site.main(["--site", str(site), "--out", str(before), *common]) == 0
    assert predict_site.main(["--site", str(out / "small_calibrated.toml"), "--out", str(after),
                              *common]) == 0
    gain = _levels(after / "band_levels.csv") - _levels(before / "band_levels.csv")
    finite = np.isfinite(gain)
    np.testing.assert_allclose(gain[finite], 10 * np.log10(fitted / 1e-6), atol=1e-6)


def test_spectrum_fit_writes_a_table_site(synthetic_record, tmp_path):
    site = _site(tmp_path / "site")
    out = tmp_path / "cal"
    assert calibrate_script.main(["--site", str(site), "--measured", str(synthetic_record),
                                  "--passages", "20", "--fit", "spectrum", "--out", str(out),
                                  "--receiver", "invert_sensor",
                                  "--no-figures", *SOIL]) == 0
    written = tomllib.loads((out / "small_calibrated.toml").read_text())
    assert written["roughness"] == {"model": "table", "table_file": "roughness_calibrated.csv"}
    assert predict_site.main(["--site", str(out / "small_calibrated.toml"), "--out",
                              str(tmp_path / "after"), "--duration-s", "6", "--no-figures",
                              *SOIL]) == 0


def test_bad_arguments(synthetic_record, tmp_path, capsys):
    site = _site(tmp_path / "site")
    for extra, match in ((["--bands", "4,500"], "must be a nominal"),
                         (["--bands", "four"], "--bands must read LOW_HZ,HIGH_HZ"),
                         (["--bands", "1,100"], "beyond the predicted frequency range"),
                         (["--passages", "1"], "--passages must be an integer >= 2"),
                         (["--duration-s", "5"], "--duration-s applies to --measured-spectrum")):
        with pytest.raises(SystemExit):
            calibrate_script.main(["--site", str(site), "--measured", str(synthetic_record),
                                   "--out", str(tmp_path / "x"), *extra, *SOIL])
        assert match in capsys.readouterr().err, extra


def test_predict_site_passages_and_uncertainty_options(tmp_path, capsys):
    site = _site(tmp_path / "site")
    out = tmp_path / "out"
    common = ["--site", str(site), "--out", str(out), "--duration-s", "6", "--no-figures", *SOIL]
    assert predict_site.main([*common, "--passages", "12"]) == 0
    folder = out / "ensemble" / "invert_sensor"  # one folder per receiver (building, invert)
    assert (out / "ensemble" / "building" / "ensemble_passages.csv").exists()
    rows = np.loadtxt(folder / "ensemble_passages.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(rows[:, 0], np.arange(1, 13))  # seeds seed .. seed + N - 1
    header = (folder / "ensemble_passages.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["seed", "ppv_mm_s", "rms_mm_s", "max_rms_slow_mm_s", "max_rms_fast_mm_s"]
    assert "uni9614_a_w_max_mm_s2" in header and "kb_fmax_mm_s" in header  # the assessment's
    # passage 0 is the single prediction: its metrics and its assessment (files at 6 digits)
    with (out / "metrics.csv").open(newline="") as stream:
        single = next(r for r in csv.DictReader(stream) if r["record"] == "invert_sensor")
    assert rows[0, 1] == pytest.approx(float(single["ppv_mm_s"]), rel=1e-5)
    with (out / "assessment_invert_sensor.csv").open(newline="") as stream:
        assessed = {r["metric"]: float(r["value"]) for r in csv.DictReader(stream)}
    for name in ("uni9614_a_w_max_mm_s2", "kb_fmax_mm_s", "wb_vdv_passage_m_s1_75"):
        assert rows[0, header.index(name)] == pytest.approx(assessed[name], rel=1e-5), name
    assert "ensemble_statistics.csv" in (folder / "SHA256SUMS").read_text()
    study = tmp_path / "study.toml"
    study.write_text('samples = 5\nseed = 3\n[[parameters]]\nkey = "roughness.sncf_a"\n'
                     'distribution = "lognormal"\nmedian = 1e-6\nlog_std = 0.3\n')
    assert predict_site.main([*common, "--uncertainty", str(study), "--workers", "0"]) == 0
    samples = (out / "uncertainty" / "uncertainty_samples.csv").read_text().splitlines()
    assert samples[0].startswith("sample,roughness.sncf_a,ppv_mm_s") and len(samples) == 6
    study.write_text('samples = 5\n[[parameters]]\nkey = "operation.speed_m_s"\n'
                     'distribution = "normal"\nmean = 10.0\nstd = 1.0\n')
    with pytest.raises(SystemExit):
        predict_site.main([*common, "--uncertainty", str(study)])
    assert "positive but the support reaches lower = -inf" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        predict_site.main([*common, "--passages", "1"])
    assert "--passages must be an integer >= 2" in capsys.readouterr().err
