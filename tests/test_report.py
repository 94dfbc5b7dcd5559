"""report.md content: what the run used, as tables; bands without a level left blank."""

import json

import numpy as np

from coupling.prediction import soil_tables
from coupling.report import ReportContent, markdown_table, write_report
from coupling.soil_frf import SoilFRF


def _soil(attrs):
    f = np.array([1.0, 2.0, 3.0])
    return SoilFRF(frequency_hz=f, distance_m=[0.0, 10.0, 20.0],
                   invert_m_per_n=np.ones((3, 3)) * 1e-10, attrs=attrs)


def test_soil_tables_show_damping_mesh_and_timings_per_band():
    timings = {"1-2 Hz": {"dofs": 100, "build_s": [1.0, 2.5], "solve_s": 3.25},
               "3-4 Hz": {"dofs": 140, "build_s": [4.0], "solve_s": 1.5}}
    soil = _soil({"model": "fem3d", "damping": "rayleigh",
                  "mesh": "1-2 Hz: P2, 100 dofs; 3-4 Hz: P2, 140 dofs",
                  "timings": json.dumps(timings),
                  "realised_soil_damping_ratio": json.dumps([0.03, 0.05, 0.028])})
    (title, header, rows), (band_title, band_header, band_rows) = soil_tables(soil)
    values = dict(rows)
    assert values["damping used"] == "rayleigh" and values["model"] == "fem3d"
    assert values["realised_soil_damping_ratio"] == "0.028 to 0.05 over 3 frequencies"
    assert "timings" not in values and "mesh" not in values  # moved to the per-band table
    assert band_header == ["band", "mesh", "dofs", "build_s", "solve_s"]
    assert band_rows[0] == ["1-2 Hz", "P2, 100 dofs", 100, 3.5, 3.25]
    assert "timings in s" in band_title
    # a dataset without FEM provenance: one table, no per-band rows
    tables = soil_tables(_soil({"model": "stokes", "shear_wave_speed_m_s": "400.0"}))
    assert len(tables) == 1 and dict(tables[0][2])["damping used"] == "not recorded"


def test_report_renders_arrays_of_tables_and_blank_bands(tmp_path):
    nominal = np.array([1.0, 1.25, 1.6])
    content = ReportContent(
        title="t", inputs={"soil": {"layers": [{"name": "sand", "density_kg_m3": 2000.0},
                                               {"name": "clay", "thickness_m": 5.0}]},
                           "fem": {"damping": "rayleigh"}},
        assumptions=["a"], metrics={"p": {"ppv_mm_s": 1.0}}, bands_nominal_hz=nominal,
        band_levels_db={"p": np.array([40.0, np.nan, 42.0])}, figures=[], files=[],
        incomplete_bands_hz=(1.0,),
        soil_tables=[("Soil dataset", ["key", "value"], [["damping used", "hysteretic"]])])
    text = write_report(tmp_path / "report.md", content).read_text()
    assert markdown_table(["#", "name", "density_kg_m3", "thickness_m"],
                          [[0, "sand", 2000.0, ""], [1, "clay", "", 5.0]]) in text
    assert "[{" not in text  # no Python dict printed
    assert "| damping used | hysteretic |" in text
    assert "| 1.25 | - |" in text and "no level" in text
    assert "| 1* | 40 |" in text
