"""A run writes the same bytes twice: the reference run in results/ stays clean under git.

Two runs of the main job into the same folder (the README's first command does this to
results/turin/) must leave every file byte for byte as it was: CSVs (fixed float formats), the
netCDF (no timestamps), the PNGs (no software version or date in their metadata), report.md and
SHA256SUMS.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("predict_site", REPO / "scripts" / "predict_site.py")
predict_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predict_site)

SMALL = ["--soil", "stokes", "--frequency-min-hz", "5", "--frequency-max-hz", "100",
         "--frequency-step-hz", "5", "--distance-step-m", "0.5", "--duration-s", "4", "--quiet"]


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_two_runs_write_identical_bytes(tmp_path):
    site = tmp_path / "small.toml"
    site.write_text((REPO / "sites" / "turin.toml").read_text()
                    .replace("sample_rate_hz = 1024.0", "sample_rate_hz = 256.0"))
    out = tmp_path / "out"
    argv = ["--site", str(site), "--out", str(out), *SMALL]
    assert predict_site.main(argv) == 0
    first = _snapshot(out)
    assert {"forces.csv", "prediction.nc", "report.md", "SHA256SUMS", "soil_frf.png"} <= set(first)
    assert predict_site.main(argv) == 0
    second = _snapshot(out)
    assert set(second) == set(first)
    changed = [name for name in first if first[name] != second[name]]
    assert not changed, f"a second run rewrote {changed} with other bytes"


def test_png_metadata_carries_no_software_version(tmp_path):
    from coupling import plots

    path = plots.plot_psds(tmp_path / "a.png", [1.0, 2.0], {"x": [1.0, 2.0]}, title="t", ylabel="y")
    assert b"Software" not in path.read_bytes()[:4096]
