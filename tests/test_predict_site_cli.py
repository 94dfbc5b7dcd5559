"""The first user command: scripts/predict_site.py writes forces.csv."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coupling import CouplingSite, SoilFRF, solve_coupled, stokes_soil_frf

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "scripts" / "predict_site.py"
HEADER = ["frequency_hz", "kind", "index", "position_m", "force_re", "force_im"]


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, timeout=300)


def _read(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], rows[1:]


def test_help_explains():
    done = _run("--help")
    assert done.returncode == 0
    assert "forces.csv" in done.stdout and "--frf" in done.stdout and "Stokes" in done.stdout


def test_analytic_soil_run(tmp_path):
    # the full space (Vs 400 m/s, one receiver): the Stokes soil's own distance grid below
    done = _run("--site", REPO / "sites" / "turin_full_space.toml", "--out", tmp_path, "--soil", "stokes",
                "--frequency-min-hz", 20, "--frequency-max-hz", 60,
                "--frequency-step-hz", 20, "--no-figures", "--quiet")
    assert done.returncode == 0, done.stderr
    header, rows = _read(tmp_path / "forces.csv")
    assert header == HEADER
    assert len(rows) == 3 * (4 + 40)
    first = [r for r in rows if r[0] == "20"]
    wheels = [r for r in first if r[1] == "wheel"]
    pads = [r for r in first if r[1] == "pad"]
    assert [int(r[2]) for r in wheels] == [0, 1, 2, 3] and [int(r[2]) for r in pads] == list(range(40))
    wheel_x = np.array([float(r[3]) for r in wheels])
    assert wheel_x[0] == wheel_x.max() and np.all(np.diff(wheel_x) < 0)
    pad_x = np.array([float(r[3]) for r in pads])
    np.testing.assert_allclose(pad_x, np.arange(40) - 19.5)
    force = np.array([[float(r[4]), float(r[5])] for r in rows])
    assert np.all(np.isfinite(force))
    # The analytic soil dataset is written too and reads back with the default distance grid:
    # twice the 39 m pad window, 1 m / 3 (the largest 1 m / k below Vs / (16 f_max) = 0.42 m).
    soil = SoilFRF.from_csv(tmp_path / "soil_frf.csv")
    np.testing.assert_allclose(soil.frequency_hz, [20.0, 40.0, 60.0])
    assert soil.max_distance_m == pytest.approx(78.0) and soil.distance_m[1] == pytest.approx(1 / 3)


def test_frf_csv_run_matches_the_library(tmp_path):
    site = CouplingSite.from_file(REPO / "sites" / "turin.toml")
    frequency = np.array([5.0, 40.0, 110.0])
    soil = stokes_soil_frf(frequency, np.arange(0.0, 41.0, 1.0), shear_wave_speed_m_s=300.0,
                           poisson_ratio=0.33, density_kg_m3=1900.0, loss_factor=0.05,
                           footprint_length_m=0.2, footprint_width_m=0.3, quadrature_order=6, progress=False)
    soil.to_csv(tmp_path / "frf.csv")
    done = _run("--frf", tmp_path / "frf.csv", "--out", tmp_path / "out", "--no-figures", "--quiet")
    assert done.returncode == 0, done.stderr
    _, rows = _read(tmp_path / "out" / "forces.csv")
    result = solve_coupled(site.train, site.rail, site.pads, soil, frequency,
                           speed_m_s=site.operation.speed_m_s, progress=False)
    pad = np.array([float(r[4]) + 1j * float(r[5]) for r in rows if r[1] == "pad"]).reshape(3, 40)
    wheel = np.array([float(r[4]) + 1j * float(r[5]) for r in rows if r[1] == "wheel"]).reshape(3, 4)
    np.testing.assert_allclose(pad, result.pad_force_n_per_m, rtol=1e-8)
    np.testing.assert_allclose(wheel, result.wheel_force_n_per_m, rtol=1e-8)
    assert sorted({float(r[0]) for r in rows}) == list(frequency)


@pytest.mark.parametrize(
    "body, match",
    [
        ("1,0,1e-9,0\n1,1,nan,0\n", "line 3: receptance_re must be finite"),
        ("1,0,1e-9,0\n1,0,1e-9,0\n", "line 3: duplicate row"),
        ("1,0,1e-9,0\n1,-1,1e-9,0\n", "line 3: distance_m must be >= 0 m"),
    ],
)
def test_bad_frf_csv_is_reported(tmp_path, body, match):
    path = tmp_path / "bad.csv"
    path.write_text("frequency_hz,distance_m,receptance_re,receptance_im\n" + body)
    done = _run("--frf", path, "--out", tmp_path / "out", "--quiet")
    assert done.returncode == 2
    assert match in done.stderr and "Traceback" not in done.stderr


def test_bad_site_value_is_reported(tmp_path):
    text = (REPO / "sites" / "turin.toml").read_text().replace("speed_m_s = 10.0", "speed_m_s = -10.0")
    (tmp_path / "site.toml").write_text(text)
    done = _run("--site", tmp_path / "site.toml", "--out", tmp_path / "out", "--quiet",
                "--frequency-max-hz", 2)
    assert done.returncode == 2
    assert "[operation] speed_m_s must be > 0 m/s, got -10.0" in done.stderr


def test_site_file_parses_into_the_coupling_dataclasses():
    site = CouplingSite.from_file(REPO / "sites" / "turin.toml")
    assert site.name == "turin" and site.operation.speed_m_s == 10.0
    assert site.train.cars == 2 and site.train.vehicle.car_body_mass_kg == 15600.0
    assert site.pads.pad_count == 40 and site.rail.second_moment_m4 == 2.035e-5
    assert site.prediction.response_sum == "incoherent"
    names = [r.name for r in site.receivers]  # the building first, the paper's sensor, the surface line
    assert names[:2] == ["building", "invert_sensor"] and names[2:] == \
        [f"surface_{0.0 + 2.5 * i:g}m" for i in range(9)]
    with pytest.raises(ValueError, match=r"\[prediction\] response_sum must be one of"):
        CouplingSite.from_site({"prediction": {"response_sum": "both"}})
    with pytest.raises(ValueError, match=r"\[operation\] has unknown key\(s\) \['speed_kmh'\]"):
        CouplingSite.from_site({"operation": {"speed_kmh": 36.0}})
    with pytest.raises(ValueError, match=r"\[\[receivers\]\] names must be unique"):
        CouplingSite.from_site({"receivers": [{"name": "a", "x_m": 0, "y_m": 0}] * 2})
