"""``scripts/soil_frf.py --mesh-only`` on a small site: files, picture, summary CSV, cache reuse."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
SCRIPT = ROOT / "scripts" / "soil_frf.py"


@pytest.fixture(scope="module")
def tiny_site(tmp_path_factory):
    text = (ROOT / "sites" / "turin_full_space.toml").read_text()
    for old, new in (("inner_radius_m = 3.4", "inner_radius_m = 1.0"),
                     ("element_order = 2 ", "element_order = 1 "),
                     ("lining_thickness_m = 0.30", "lining_thickness_m = 0.5"),
                     ("study_radial_m = 5.0", "study_radial_m = 2.0"),
                     ("study_length_m = 10.0", "study_length_m = 3.0"),
                     ('absorbing_thickness_m = "auto"', "absorbing_thickness_m = 1.5"),
                     ('name = "turin_full_space"', 'name = "tiny"')):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path_factory.mktemp("site") / "tiny.toml"
    path.write_text(text)
    return path


def run(*args, cwd):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_mesh_only_writes_report_mesh_and_summary(tiny_site, tmp_path):
    out = tmp_path / "out"
    cache = tmp_path / "cache"
    args = ("--mesh-only", "--site", tiny_site, "--out", out, "--f-max-hz", "40",
            "--cache-dir", cache)
    first = run(*args, "--picture", cwd=ROOT)
    assert first.returncode == 0, first.stderr
    assert "metrovib mesh report (tunnel)" in first.stdout
    for name in ("mesh_40hz.vtu", "report_40hz.txt", "report_40hz.json", "mesh_summary.csv"):
        assert (out / name).is_file(), name
    assert (out / "mesh_40hz.png").stat().st_size > 10_000  # a rendered picture, not a blank
    with open(out / "mesh_summary.csv") as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["f_max_hz"]) == 40.0 and float(row["band_min_hz"]) == 1.0  # [fem] grid
    assert float(row["bound_m"]) == pytest.approx(400.0 / (8 * 40.0))
    assert int(row["nodes"]) > 1000 and row["cached"] == "False"
    second = run(*args, cwd=ROOT)
    assert second.returncode == 0 and "[from cache]" in second.stdout


def test_bad_site_value_is_a_clear_error(tiny_site, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(tiny_site.read_text().replace("inner_radius_m = 1.0", "inner_radius_m = -1.0"))
    result = run("--mesh-only", "--site", bad, "--out", tmp_path, "--cache-dir", tmp_path,
                 cwd=ROOT)
    assert result.returncode != 0
    assert "tunnel.inner_radius_m = -1.0 is invalid: must be > 0 (m)" in result.stderr
    assert "Traceback" not in result.stderr
