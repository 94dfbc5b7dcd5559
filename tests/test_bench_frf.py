"""scripts/bench_frf.py: the 3D band plan, the 3D / 2.5D ratio, the summary table and the options
(no timing: the benchmark itself is run by hand, docs/fem25d.md)."""

from __future__ import annotations

import csv
import importlib.util
import math
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "sites" / "turin_full_space.toml"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_frf", ROOT / "scripts" / "bench_frf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _site() -> dict:
    with open(SITE, "rb") as handle:
        return tomllib.load(handle)


def _band(edge, frequencies, seconds=None, cpu=None, peak=None):
    band = {"band_hz": edge, "f_min_hz": 1.0, "f_max_hz": edge, "frequencies": frequencies,
            "estimated_nodes": 1000, "estimated_dofs": 3000, "estimated_memory_gb": 1.5}
    if seconds is None:
        band["why_not"] = "not run: needs about 50.0 GB > 16.0 GB"
    else:
        band["result"] = {"status": "ok", "seconds": seconds, "cpu_s": cpu, "peak_gib": peak,
                          "frequencies": frequencies, "f_min_hz": 1.0, "f_max_hz": edge, "model": "fem3d"}
    return band


def _run25d(frequencies, seconds, cpu, peak):
    return {"status": "ok", "seconds": seconds, "cpu_s": cpu, "peak_gib": peak, "frequencies": frequencies,
            "f_min_hz": 1.0, "f_max_hz": float(frequencies), "model": "fem2.5d"}


def test_the_3d_variants_force_the_3d_model_without_touching_the_site(bench):
    site = _site()
    assert site["fem"]["model"] == "fem2.5d"  # the Turin file's choice: the bench must override it
    assert bench.with_model(site, "fem3d")["fem"]["model"] == "fem3d"
    assert bench._limited_site(site, 20.0)["fem"]["model"] == "fem3d"
    assert bench._limited_site(site, 20.0)["fem"]["bands_hz"] == [20.0]
    assert site["fem"]["model"] == "fem2.5d"


def test_ratio_is_taken_on_the_frequencies_both_paths_computed(bench):
    bands = [_band(60.0, 60, seconds=120.0, cpu=200.0, peak=8.0), _band(150.0, 90, seconds=600.0, cpu=900.0, peak=12.0),
             _band(300.0, 150)]
    ratios = bench.compare_paths(bands, _run25d(150, seconds=40.0, cpu=72.0, peak=1.6))
    assert ratios["frequencies"] == 150
    assert ratios["wall"] == pytest.approx(720.0 / 40.0)
    assert ratios["cpu"] == pytest.approx(1100.0 / 72.0)
    assert ratios["peak_memory"] == pytest.approx(12.0 / 1.6)  # the largest 3D band's peak


def test_no_ratio_without_a_common_frequency_and_an_error_for_different_ones(bench):
    assert bench.compare_paths([_band(300.0, 150)], _run25d(150, 40.0, 72.0, 1.6)) is None
    failed = _band(60.0, 60, seconds=1.0, cpu=1.0, peak=1.0)
    failed["result"]["status"] = "refused by the memory guard after meshing: ..."
    assert bench.compare_paths([failed], _run25d(60, 40.0, 72.0, 1.6)) is None
    with pytest.raises(ValueError, match="not the same frequencies"):
        bench.compare_paths([_band(60.0, 60, seconds=1.0, cpu=1.0, peak=1.0)], _run25d(59, 40.0, 72.0, 1.6))


def test_summary_table_and_csv_carry_units_and_say_what_was_not_run(bench, tmp_path):
    bands = [_band(60.0, 60, seconds=120.0, cpu=200.0, peak=8.0), _band(300.0, 150)]
    rows = bench.summary_rows(_run25d(300, 250.0, 480.0, 1.7), bands, _run25d(60, 20.0, 36.0, 1.2))
    assert [(r["path"], r["run"]) for r in rows] == [("2.5D", "yes"), ("3D", "yes"), ("3D", "no"), ("2.5D", "yes")]
    assert rows[2]["model"].startswith("not run") and rows[2]["wall_s"] == ""
    assert rows[2]["estimated_memory_gb"] == 1.5
    text = bench.format_table(rows)
    header = text.splitlines()[0].split()
    assert header == list(bench.SUMMARY_COLUMNS) and len(text.splitlines()) == 5
    quantities = [c for c in bench.SUMMARY_COLUMNS if c not in ("path", "variant", "frequencies", "run", "model",
                                                                "estimated_nodes", "estimated_dofs")]
    assert all(c.rsplit("_", 1)[-1] in ("hz", "gb", "gib", "s") for c in quantities)
    bench.write_csv(rows, tmp_path / "summary.csv")
    with open(tmp_path / "summary.csv", newline="") as handle:
        read = list(csv.DictReader(handle))
    assert [float(r["wall_s"]) if r["wall_s"] else math.nan for r in read][:2] == [250.0, 120.0]


def test_band_plan_follows_the_memory_limit(bench):
    site = _site()
    generous = bench.plan_3d_bands(site, 1e15)
    assert [b["band_hz"] for b in generous] == [60.0, 150.0, 300.0]
    assert all(b["fits"] for b in generous)
    assert sum(b["frequencies"] for b in generous) == 300
    assert generous[0]["estimated_dofs"] < generous[1]["estimated_dofs"] < generous[2]["estimated_dofs"]
    assert not any(b["fits"] for b in bench.plan_3d_bands(site, 1e6))


@pytest.mark.parametrize("argv, message", [
    (["--f-max-hz", "0"], "--f-max-hz must be a finite number > 0, got 0.0"),
    (["--f-max-hz", "0.5"], "--f-max-hz must be >= 1 Hz"),
    (["--full", "--workers", "-1"], "--workers must be >= 0"),
    (["--full", "--memory-limit-gb", "nan"], "--memory-limit-gb must be a finite number > 0"),
    (["--obvious-sample", "0"], "--obvious-sample must be >= 1"),
    (["--full", "--timeout-3d-s", "-5"], "--timeout-3d-s must be a finite number > 0"),
    (["--skip-part1"], "leaves nothing to run"),
    (["--skip-3d"], "--skip-3d applies to part 2"),
])
def test_bad_options_are_refused_by_name(bench, argv, message, capsys):
    with pytest.raises(SystemExit):
        bench.main(["--site", str(SITE), *argv])
    assert message in capsys.readouterr().err
