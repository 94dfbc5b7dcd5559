"""The main job, scripts/predict_site.py, end to end on a small case (analytic soil)."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from coupling import measured, metrics

REPO = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("predict_site", REPO / "scripts" / "predict_site.py")
predict_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predict_site)

# 5-100 Hz every 5 Hz, soil distances every 0.5 m, a 6 s record sampled at 256 Hz
SMALL = ["--soil", "stokes", "--frequency-min-hz", "5", "--frequency-max-hz", "100", "--frequency-step-hz", "5",
         "--distance-step-m", "0.5", "--duration-s", "6", "--quiet"]


def _site(tmp_path) -> Path:
    # the paper's full space: one receiver, the lining sensor (the surface default is tests/test_surface.py)
    text = (REPO / "sites" / "turin_full_space.toml").read_text()
    text = text.replace("sample_rate_hz = 1024.0", "sample_rate_hz = 256.0")
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def _read(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("main_job")
    fs = 200.0
    t = np.arange(int(8 * fs)) / fs
    record = 2e-4 * np.sin(2 * np.pi * 25.0 * t) * np.exp(-((t - 4.0) / 1.5) ** 2)
    measured.write_csv(tmp / "record.csv", t, record)
    out = tmp / "out"

    def view_hook(result, out_dir):  # where the 3D mesh view plugs in
        path = out_dir / "hook_view.png"
        path.write_bytes(b"\x89PNG placeholder of " + result.receivers[0].encode())
        return [("3D view hook", path)]

    predict_site.FIGURE_HOOKS.append(view_hook)
    try:
        code = predict_site.main(["--site", str(_site(tmp)), "--out", str(out),
                                  "--measured", str(tmp / "record.csv"), *SMALL])
    finally:
        predict_site.FIGURE_HOOKS.remove(view_hook)
    assert code == 0
    return out, record, fs


def test_outputs_exist_with_units_in_headers(run):
    out, _, _ = run
    with open(out / "forces.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == ["frequency_hz", "kind", "index", "position_m", "force_re", "force_im"]
    header, th = _read(out / "time_history.csv")
    assert header == ["time_s", "observer_offset_m", "invert_sensor_displacement_m",
                      "invert_sensor_velocity_m_s", "invert_sensor_acceleration_m_s2"]
    assert th.shape[0] == 6 * 256
    np.testing.assert_allclose(np.diff(th[:, 0]), 1 / 256, rtol=1e-6)
    np.testing.assert_allclose(th[:, 1], -10.0 * th[:, 0], atol=1e-6)
    header, _ = _read(out / "band_levels.csv")
    assert "invert_sensor_db_re_1e-9_m_s" in header and "measured_vdb_re_2.54e-8_m_s" in header
    header, psd = _read(out / "psd.csv")
    assert header[:2] == ["frequency_hz", "roughness_psd_m2_hz"]
    assert "invert_sensor_velocity_psd_coherent_m2_s2_hz" in header
    report = (out / "report.md").read_text()
    for png in ("vehicle_frf", "rail_frf", "soil_frf", "force_psd", "velocity_time_history",
                "velocity_spectrum", "third_octave_levels"):
        assert (out / f"{png}.png").stat().st_size > 10_000
        assert f"({png}.png)" in report
    assert "## Assumptions" in report and "sncf_a" in report and "measured" in report
    assert "![3D view hook](hook_view.png)" in report


def test_dataset_matches_the_csv(run):
    import xarray as xr

    out, _, _ = run
    _, th = _read(out / "time_history.csv")
    with xr.open_dataset(out / "prediction.nc") as ds:
        np.testing.assert_allclose(ds["velocity_m_s"].sel(receiver="invert_sensor"), th[:, 3],
                                   rtol=1e-6, atol=1e-15)
        np.testing.assert_allclose(ds["acceleration_m_s2"].sel(receiver="invert_sensor"),
                                   th[:, 4], rtol=1e-6, atol=1e-12)
        for averaging in ("passage", "max_slow", "max_fast"):
            assert ds[f"band_level_{averaging}_db"].attrs["averaging"] == averaging
        assert ds["band_level_db"].attrs["reference_m_s"] == 1e-9
        assert ds.attrs["band_level_vdb_reference_m_s"] == 2.54e-8
        assert ds.sizes["pad"] == 40 and ds.sizes["wheel"] == 4


def test_history_variance_agrees_with_the_independent_psd(run, tmp_path):
    """Mean square of the synthesised velocity vs the average of eq. 5 along the observer path.

    The PSD side uses CoupledResult.displacement_psd_m2_hz (the generation model's own pad sum),
    not the time-history code. One realisation: seeds 1, 2, 3 gave ratios 0.95, 1.06, 1.05.
    """
    from coupling import CouplingSite, solve_coupled
    from coupling.psd import velocity_psd

    out, _, _ = run
    _, th = _read(out / "time_history.csv")
    site = CouplingSite.from_file(_site(tmp_path))
    f = np.arange(5.0, 100.1, 5.0)
    soil = predict_site.stokes_soil_for_site(predict_site.load_site(_site(tmp_path)), site, f,
                                             distance_step_m=0.5, progress=False)
    result = solve_coupled(site.train, site.rail, site.pads, soil, f, speed_m_s=10.0,
                           progress=False)
    g_d = site.roughness.psd_m2_hz(f, 10.0)
    x = th[::16, 1]
    psd = velocity_psd(f, result.displacement_psd_m2_hz(g_d, "invert_sensor", x))  # (nf, nx)
    expected = np.mean(np.trapezoid(psd, f, axis=0))
    assert np.mean(th[:, 3] ** 2) == pytest.approx(expected, rel=0.15)


def test_measured_record_gets_the_same_metrics(run):
    out, record, fs = run
    with open(out / "metrics.csv", newline="") as stream:
        rows = {r["record"]: r for r in csv.DictReader(stream)}
    assert set(rows) == {"invert_sensor", "measured"}
    direct = metrics.vibration_metrics(record, fs).summary()
    for key, value in direct.items():
        assert float(rows["measured"][key]) == pytest.approx(value, rel=1e-5)
    assert float(rows["invert_sensor"]["ppv_mm_s"]) > 0


def test_roughness_sweep_gives_sqrt_a_scaling(tmp_path):
    """Doubling A twice scales every response by 2: +6.02 dB in every band, exactly."""
    out = tmp_path / "out"
    code = predict_site.main(["--site", str(_site(tmp_path)), "--out", str(out), "--no-figures",
                              "--sweep", "roughness.sncf_a=1e-6,4e-6", *SMALL])
    assert code == 0
    header, gains = _read(out / "sweep_roughness_sncf_a" / "insertion_gain.csv")
    assert header == ["band_nominal_hz", "roughness.sncf_a=1e-06_insertion_gain_db",
                      "roughness.sncf_a=4e-06_insertion_gain_db"]
    resolved = np.isfinite(gains[:, 2])
    assert resolved.sum() >= 12
    np.testing.assert_allclose(gains[resolved, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(gains[resolved, 2], 10 * np.log10(4.0), atol=1e-9)
    assert "Insertion gain" in (out / "sweep_roughness_sncf_a" / "report.md").read_text()
    # the assessment margins in sweep.csv: 4 x A is +6.02 dB of response, -6.02 dB of margin
    with open(out / "sweep_roughness_sncf_a" / "sweep.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    linear = [k for k in rows[0] if k.startswith("margin_db_") and "a_r" not in k
              and "verdict" not in k and np.isfinite(float(rows[0][k]))]
    assert any("uni9614_v_sor" in k for k in linear) and any("bs6472_vdv" in k for k in linear)
    for key in linear:
        change = float(rows[1][key]) - float(rows[0][key])
        assert change == pytest.approx(-10 * np.log10(4.0), abs=1e-3), key


@pytest.mark.parametrize("argv,message", [
    (["--sweep", "roughness.A=1e-6,2e-6"], "nearest valid key: roughness.sncf_a"),
    (["--sweep", "operation.speed_m_s=10"], "at least 2 comma-separated values"),
    (["--measured", "missing.csv"], "No such file"),
    (["--measured", "x.txt"], "must be .csv or .wav"),
])
def test_bad_arguments_are_reported(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        predict_site.main(["--out", str(tmp_path / "out"), "--quiet", *argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_bad_measured_csv_is_reported(tmp_path, capsys):
    (tmp_path / "gap.csv").write_text("time_s,velocity_m_s\n0,1\n0.1,2\n0.2,3\n0.5,4\n0.6,5\n")
    with pytest.raises(SystemExit):
        predict_site.main(["--out", str(tmp_path / "out"), "--quiet", "--measured",
                           str(tmp_path / "gap.csv")])
    assert "gap or jitter" in capsys.readouterr().err


def test_soil_options_conflict_and_soil_sweep_needs_a_soil_model(tmp_path, capsys):
    from coupling import stokes_soil_frf

    frf = stokes_soil_frf([10.0, 20.0], [0.0, 20.0, 40.0], shear_wave_speed_m_s=400.0,
                          poisson_ratio=0.3, density_kg_m3=2000.0, loss_factor=0.06,
                          footprint_length_m=0.2, footprint_width_m=0.3, progress=False)
    frf.to_csv(tmp_path / "frf.csv")
    base = ["--out", str(tmp_path / "out"), "--quiet", "--frf", str(tmp_path / "frf.csv")]
    with pytest.raises(SystemExit):
        predict_site.main([*base, "--soil", "stokes"])
    err = capsys.readouterr().err
    assert "--frf excludes --soil" in err, err
    with pytest.raises(SystemExit):
        predict_site.main([*base, "--sweep", "soil.layers[0].shear_wave_speed_m_s=300,400"])
    assert "changes the soil FRFs" in capsys.readouterr().err


def test_auto_soil_uses_a_shipped_fem_dataset_only_when_its_hash_matches(tmp_path):
    import dataclasses
    import shutil
    import tomllib
    import uuid

    from coupling import stokes_soil_frf

    sweep_module = pytest.importorskip("fem.fem3d.sweep", reason="the FEM package is not importable")
    from fem.soil_model import request_key
    site = tomllib.loads((REPO / "sites" / "turin.toml").read_text())
    site["name"] = f"pytest-shipped-{uuid.uuid4().hex[:8]}"
    folder = REPO / "results" / site["name"]
    soil = stokes_soil_frf([10.0, 20.0], [0.0, 20.0], shear_wave_speed_m_s=400.0,
                           poisson_ratio=0.3, density_kg_m3=2000.0, loss_factor=0.06,
                           footprint_length_m=0.2, footprint_width_m=0.3, progress=False)
    cached = REPO / sweep_module.DEFAULT_CACHE_DIR / request_key(site) / "frf.nc"
    cache = cached if cached.exists() else None  # a computed FEM result takes precedence
    try:
        folder.mkdir(parents=True)
        for key, expected in ((request_key(site), cache or folder / "soil_frf.nc"),
                              ("0123456789abcdef", cache)):
            shipped = dataclasses.replace(soil, attrs={**soil.attrs, "model": "fem2.5d",
                                                       "site_hash": key})
            shipped.to_netcdf(folder / "soil_frf.nc")
            assert predict_site._cached_fem_frf(site)[0] == expected
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_assessment_section_and_files(run):
    """The report's Assessment section, the checks CSV and the per-receiver metrics CSV agree,
    and the metrics follow from the written velocity history."""
    from coupling import assessment

    out, _, _ = run
    report = (out / "report.md").read_text()
    section = report.split("## Assessment", 1)[1].split("\n## ", 1)[0]
    assert "| receiver | standard | quantity | period | value | limit | unit | margin_db | verdict |" in section
    with open(out / "assessment.csv", newline="") as stream:
        checks = list(csv.DictReader(stream))
    assert {c["standard"] for c in checks} == {"uni9614", "fta", "din4150", "bs6472"}
    for c in checks:
        assert f"| {c['quantity']} |" in section
        value, limit, margin = (float(c[k]) for k in ("value", "limit", "margin_db"))
        if not (np.isfinite(value) and np.isfinite(margin)):
            continue
        expected = limit - value if "dB" in c["unit"] else 20 * np.log10(limit / value)
        assert margin == pytest.approx(expected, abs=1e-3)
        assert (c["verdict"] == "pass") == (value <= limit)
    with open(out / "assessment_invert_sensor.csv", newline="") as stream:
        written = {row["metric"]: float(row["value"]) for row in csv.DictReader(stream)}
    header, data = _read(out / "time_history.csv")
    settings = assessment.AssessmentSettings.from_site(predict_site.load_site(out.parent / "small.toml"))
    fs = 1 / (data[1, 0] - data[0, 0])
    again = assessment.receiver_metrics(
        "invert_sensor", data[:, header.index("invert_sensor_velocity_m_s")], fs, settings,
        acceleration_m_s2=data[:, header.index("invert_sensor_acceleration_m_s2")],
        content_range_hz=(5.0, 100.0)).summary()
    for key in ("lv_max_slow_vdb", "gbn_dba"):
        assert written[key] == pytest.approx(again[key], abs=1e-3)
    for key in ("uni9614_v_sor_mm_s2", "wb_vdv_day_m_s1_75", "kb_fmax_mm_s"):
        assert written[key] == pytest.approx(again[key], rel=1e-4)


def _two_receiver_site(tmp_path) -> Path:
    """The small full-space site with a second receiver listed first, in the soil below the sensor."""
    path = _site(tmp_path)
    text = path.read_text().replace('[[receivers]]\nname = "invert_sensor"',
                                    '[[receivers]]\nname = "soil_point"\nx_m = 0.6\ny_m = -5.0\n\n'
                                    '[[receivers]]\nname = "invert_sensor"', 1)
    assert 'name = "soil_point"' in text
    path.write_text(text)
    return path


@pytest.mark.parametrize("chosen,expected", [(None, "invert_sensor"), ("soil_point", "soil_point")])
def test_measured_record_is_drawn_beside_its_own_receiver(tmp_path, monkeypatch, chosen, expected):
    """The figures put the record beside the receiver it was taken at, not the first receiver.

    The plotting functions are replaced by recorders (no PNG is drawn); the time-history figure's
    series labels name the predicted receiver.
    """
    from coupling import plots, prediction

    drawn = []

    def recorder(path, *args, **kwargs):
        drawn.append((Path(path).name, args))
        Path(path).write_bytes(b"figure placeholder")  # the manifest hashes every figure
        return Path(path)

    for name in dir(plots):
        if name.startswith("plot_"):
            monkeypatch.setattr(plots, name, recorder)
    fs = 256.0
    t = np.arange(int(4 * fs)) / fs
    record = measured.VelocityRecord(time_s=t, velocity_m_s=1e-4 * np.sin(2 * np.pi * 20.0 * t), sample_rate_hz=fs,
                                     source="record.csv")
    site_path = _two_receiver_site(tmp_path)
    site = predict_site.load_site(site_path)
    coupling = prediction.CouplingSite.from_site(site, base_dir=site_path.parent)
    f = np.arange(5.0, 100.1, 5.0)
    soil = predict_site.stokes_soil_for_site(site, coupling, f, distance_step_m=0.5, progress=False)
    result = prediction.run_prediction(site, soil, tmp_path / "out", base_dir=site_path.parent,
                                       measured=record, measured_receiver=chosen, duration_s=6.0,
                                       progress=False)
    assert result.receivers == ("soil_point", "invert_sensor")  # the first receiver is not the sensor
    series = dict(drawn)["velocity_time_history.png"][0]
    assert series[0][0] == f"prediction, {expected}"
    np.testing.assert_array_equal(series[0][2], result.passages[expected].velocity_m_s)
    assert series[1][0].startswith("measured")


def test_unknown_measured_receiver_is_refused(tmp_path, capsys):
    fs = 200.0
    t = np.arange(int(4 * fs)) / fs
    measured.write_csv(tmp_path / "record.csv", t, 1e-4 * np.sin(2 * np.pi * 20.0 * t))
    with pytest.raises(SystemExit) as exit_info:
        predict_site.main(["--site", str(_two_receiver_site(tmp_path)), "--out", str(tmp_path / "out"),
                           "--measured", str(tmp_path / "record.csv"), "--measured-receiver", "sensor",
                           *SMALL])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "'sensor' is not a receiver" in err and "soil_point, invert_sensor" in err, err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit):
        predict_site.main(["--out", str(tmp_path / "out"), "--measured-receiver", "soil_point", "--quiet"])
    assert "--measured-receiver applies with --measured only" in capsys.readouterr().err
