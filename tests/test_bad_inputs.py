"""The bad-input table (issue 17): every input a hostile but fair user may bring, the expected
outcome and the message. Each row is refused before any work and before any output folder is
made, with a message naming the file or option, the value and the fix -- never a traceback.

The table grows with every input found: add a row to `CASES` (or to a table below it).
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
TURIN = (REPO / "sites" / "turin_full_space.toml").read_text()  # the full space: one layer, the lining sensor


def _script(name: str):
    """Import ``scripts/<name>.py`` as a module (its ``main(argv)`` runs in this process)."""
    spec = importlib.util.spec_from_file_location(f"_script_{name}", REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(REPO / "scripts"))
    return module


def _without(text: str, *headers: str) -> str:
    """The site file without the sections whose header line starts with one of ``headers``."""
    out, skip = [], False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line.startswith(headers)
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


def _replace(text: str, key: str, value: str) -> str:
    lines = [f"{key} = {value}" if line.split("=")[0].strip() == key else line for line in text.splitlines()]
    assert lines != text.splitlines(), key
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Case:
    """One bad input: the script and its options (``{site}`` is the site file written from
    ``site`` as text or bytes, ``{tmp}`` the folder of ``files``, name: text or bytes), and the
    words the one-line refusal must contain."""

    name: str
    argv: tuple[str, ...]
    message: tuple[str, ...]
    site: str | bytes | None = None
    script: str = "predict_site"
    files: dict = field(default_factory=dict)


CASES = [
    # site files
    Case("empty site file", ("--site", "{site}"), ("{site}", "holds no settings", "[tunnel]"), site=""),
    Case("comments only", ("--site", "{site}"), ("{site}", "holds no settings"), site="# nothing\n"),
    Case("binary site file", ("--site", "{site}"), ("{site}", "not a text (UTF-8) TOML file"),
         site=bytes(range(256))),
    Case("TOML syntax error", ("--site", "{site}"), ("{site}", "not a valid TOML", "line 1"),
         site="[tunnel\ninner_radius_m = 3\n"),
    Case("missing site file", ("--site", "{tmp}/nope.toml"), ("nope.toml", "does not exist")),
    Case("site file is a folder", ("--site", "{tmp}"), ("is a folder",)),
    Case("no [tunnel]", ("--site", "{site}"), ("[tunnel] is missing", "inner_radius_m"),
         site=_without(TURIN, "[tunnel]")),
    Case("sample rate below Nyquist", ("--site", "{site}"),
         ("sample_rate_hz = 500 Hz", "> 600 Hz"), site=_replace(TURIN, "sample_rate_hz", "500.0")),
    # options
    Case("negative workers", ("--workers", "-1", "--sweep", "roughness.sncf_a=1e-6,2e-6"),
         ("--workers must be >= 0", "-1")),
    Case("workers without a sweep", ("--workers", "2"), ("--sweep only",)),
    Case("negative duration", ("--duration-s", "-3"), ("--duration-s", "> 0 s", "-3")),
    Case("duration of one sample", ("--duration-s", "0.001"), ("fewer than 2 samples", "1024 Hz")),
    Case("negative memory limit", ("--soil", "fem", "--memory-limit-gb", "-1"),
         ("--memory-limit-gb", "> 0 GB", "-1")),
    Case("NaN memory limit", ("--memory-limit-gb", "nan"), ("--memory-limit-gb", "finite")),
    Case("--frf with --soil", ("--frf", "{tmp}/x.csv", "--soil", "fem"), ("--frf excludes --soil",)),
    Case("WAV scale for a CSV record", ("--measured", "{tmp}/r.csv", "--measured-scale", "2"),
         ("apply to a WAV record",)),
    Case("analytic grid for the FEM soil", ("--soil", "fem", "--frequency-max-hz", "100"),
         ("set the analytic soil only",)),
    Case("min above max frequency", ("--soil", "stokes", "--frequency-min-hz", "50", "--frequency-max-hz", "10"),
         ("must not exceed",)),
]

NU_HALF = _replace(TURIN, "poisson_ratio", "0.5")
IN_BORE = _replace(TURIN, "y_m", "-1.0")  # 1 m below the axis: inside the 3.4 m bore
for script in ("soil_frf", "fem25d_frf", "mesh_convergence"):  # every script loads a site the same way
    CASES += [
        Case(f"{script}: binary site file", ("--site", "{site}"), ("{site}", "not a text (UTF-8)"),
             site=bytes(range(256)), script=script),
        Case(f"{script}: TOML syntax error", ("--site", "{site}"), ("{site}", "not a valid TOML"),
             site="x = = 1\n", script=script),
        Case(f"{script}: missing site file", ("--site", "{tmp}/nope.toml"), ("does not exist",), script=script),
        Case(f"{script}: empty site file", ("--site", "{site}"), ("holds no settings",), site="", script=script),
    ]
CASES += [
    Case("soil_frf: negative memory limit", ("--memory-limit-gb", "-1"), ("--memory-limit-gb", "> 0 GB", "-1"),
         script="soil_frf"),
    Case("soil_frf: negative workers", ("--workers", "-2"), ("--workers must be >= 0", "-2"), script="soil_frf"),
    Case("soil_frf: layer interface through the tunnel (3D)", ("--site", "{site}"),
         ("cuts the tunnel", "fem2.5d"), script="soil_frf",
         site=TURIN.replace('model = "fem2.5d"', 'model = "fem3d"').replace(
             "[[soil.layers]]", "[[soil.layers]]\nname = \"top\"\nshear_wave_speed_m_s = 250.0\npoisson_ratio = 0.3\n"
             "density_kg_m3 = 1900.0\ndamping_ratio = 0.03\nbottom_y_m = -1.0\n\n[[soil.layers]]", 1)),
    Case("fem25d_frf: Poisson's ratio 0.5", ("--site", "{site}", "--workers", "0"),
         ("poisson_ratio = 0.5",), site=NU_HALF, script="fem25d_frf"),
    Case("fem25d_frf: receiver inside the bore", ("--site", "{site}", "--workers", "0"),
         ("inside the tunnel bore",), site=IN_BORE, script="fem25d_frf"),
]
SPECTRUM = {"s.csv": "band_nominal_hz,level_db_re_1e-9_m_s\n10,50\n12.5,52\n"}  # a valid measured spectrum
CASES += [  # calibrate.py: the options it uses after the prediction are checked before it
    Case("calibrate: negative workers", ("--measured-spectrum", "{tmp}/s.csv", "--workers", "-1"),
         ("--workers must be >= 0", "-1"), script="calibrate", files=SPECTRUM),
    Case("calibrate: workers with a scheduler", ("--measured-spectrum", "{tmp}/s.csv", "--workers", "2",
                                                 "--scheduler", "tcp://127.0.0.1:1"),
         ("cannot be combined with --scheduler",), script="calibrate", files=SPECTRUM),
    Case("calibrate: confidence above 1", ("--measured-spectrum", "{tmp}/s.csv", "--confidence", "1.5"),
         ("--confidence", "(0, 1)", "1.5"), script="calibrate", files=SPECTRUM),
    Case("calibrate: unknown receiver", ("--measured-spectrum", "{tmp}/s.csv", "--receiver", "nope"),
         ("--receiver 'nope'", "allowed: building, invert_sensor"), script="calibrate", files=SPECTRUM),
    Case("calibrate: bands swapped", ("--measured-spectrum", "{tmp}/s.csv", "--bands", "63,8"),
         ("--bands", "swap"), script="calibrate", files=SPECTRUM),
    Case("calibrate: binary spectrum file", ("--measured-spectrum", "{tmp}/s.bin"),
         ("s.bin", "not a text CSV"), script="calibrate", files={"s.bin": bytes(range(256))}),
    Case("calibrate: spectrum without its unit", ("--measured-spectrum", "{tmp}/s.csv"),
         ("s.csv, line 1", "header must be exactly band_nominal_hz,level_db_re_1e-9_m_s"), script="calibrate",
         files={"s.csv": "band_nominal_hz,level_db\n10,50\n"}),
]
#: Options that silence each script's progress output.
QUIET = {"predict_site": ["--quiet"], "soil_frf": [], "fem25d_frf": ["--no-progress"], "mesh_convergence": [],
         "calibrate": ["--quiet"]}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_refused_before_any_work(case: Case, tmp_path, capsys):
    site = tmp_path / "site.toml"
    if isinstance(case.site, bytes):
        site.write_bytes(case.site)
    elif case.site is not None:
        site.write_text(case.site)
    for name, content in case.files.items():  # the other files the options name
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out"
    fill = {"site": str(site), "tmp": str(tmp_path)}
    argv = [a.format(**fill) for a in case.argv] + ["--out", str(out)] + QUIET[case.script]
    main = _script(case.script).main
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code not in (0, None)
    code = exit_info.value.code
    err = capsys.readouterr().err + (code if isinstance(code, str) else "")
    assert "Traceback" not in err
    for word in case.message:
        assert word.format(**fill) in err, (word, err)
    assert not out.exists(), "a refused input must leave no output folder"


def test_missing_sections_and_a_soil_fall_back_are_loud_and_reported(tmp_path, capsys):
    """No [vehicle] and no [[receivers]]: Table 1 and the invert line are used, each said as a
    warning (kept under --quiet) and in the report; the FEM FRFs of the shipped dataset do not
    match this site, so the analytic fall-back is a warning and a report note too."""
    site = tmp_path / "site.toml"
    site.write_text(_without(TURIN, "[vehicle]", "[[receivers]]"))
    out = tmp_path / "out"
    main = _script("predict_site").main
    code = main(["--site", str(site), "--out", str(out), "--quiet", "--no-figures",
                 "--frequency-min-hz", "20", "--frequency-max-hz", "60", "--frequency-step-hz", "20"])
    assert code == 0
    # the script's console (coupling._console) writes its warnings to stderr, where a user reads them
    warned = capsys.readouterr().err.splitlines()
    report = (out / "report.md").read_text()
    for words in (("[vehicle] is missing", "Table 1"), ("[[receivers]] is missing", "invert"),
                  ("soil model fall-back", "Stokes", "--soil fem")):
        assert any(all(w in m for w in words) for m in warned), (words, warned)
        assert any(all(w in line for w in words) for line in report.splitlines()), words


# --------------------------------------------------------------------------- users' FRF files

def _turin_frf(**change):
    """The shipped Turin FRFs on every 30th frequency and the first 11 m, with ``change`` applied."""
    import dataclasses

    from coupling import SoilFRF

    soil = SoilFRF.from_netcdf(REPO / "results" / "turin_full_space" / "soil_frf.nc")
    soil = SoilFRF(frequency_hz=soil.frequency_hz[::30], distance_m=soil.distance_m[:111],
                   invert_m_per_n=soil.invert_m_per_n[::30, :111])
    return dataclasses.replace(soil, **{k: f(getattr(soil, k)) for k, f in change.items()})


FRF_CASES = [  # name, change of the Turin FRFs, words of the refusal
    ("FRF in mm/N", dict(invert_m_per_n=lambda h: 1e3 * h), ("times that of the analytic full space", "mm/N")),
    ("FRF in nm/N", dict(invert_m_per_n=lambda h: 1e9 * h), ("m/N", "nm/N")),
    ("FRF in m/kN", dict(invert_m_per_n=lambda h: 1e-3 * h), ("m/kN",)),
    ("FRF of the other time convention", dict(invert_m_per_n=np.conj),
     ("positive imaginary part", "exp(-i omega t)", "conjugate")),
    ("distances in mm", dict(distance_m=lambda d: 1e3 * d), ("distances reach 11000 m", "in mm")),
]


@pytest.mark.parametrize("change,words", [c[1:] for c in FRF_CASES], ids=[c[0] for c in FRF_CASES])
def test_implausible_frf_file_is_refused_naming_the_likely_mistake(change, words, tmp_path, capsys):
    path = tmp_path / "frf.csv"
    _turin_frf(**change).to_csv(path)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        _script("predict_site").main(["--frf", str(path), "--out", str(out), "--quiet"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    for word in words:
        assert word in err, (word, err)
    assert not out.exists()


def test_the_shipped_frfs_are_plausible_and_a_few_active_frequencies_are_a_warning():
    from coupling.soil_frf import plausibility

    assert plausibility(_turin_frf()) == []
    noisy = _turin_frf(invert_m_per_n=lambda h: np.where(np.arange(h.shape[0])[:, None] == 3, np.conj(h), h))
    (note,) = plausibility(noisy)
    assert "active" in note and "1 of 10 frequencies" in note


def test_a_record_in_mm_s_and_a_narrow_record_are_warned_about():
    from coupling.measured import VelocityRecord, comparison_range_hz, record_plausibility

    t = np.arange(0, 10, 1 / 64)
    record = VelocityRecord(t, 1e-5 * np.sin(2 * np.pi * 5 * t), 64.0, "narrow.csv")
    (note,) = record_plausibility(record, prediction_range_hz=(1.0, 300.0))
    assert "up to 32 Hz only" in note and "compared from 1 to 32 Hz" in note
    assert comparison_range_hz(record, (1.0, 300.0)) == (1.0, 32.0)
    in_mm_s = VelocityRecord(t, 1e3 * record.velocity_m_s, 64.0, "mm.csv")  # 0.01 "m/s": plausible alone
    assert record_plausibility(in_mm_s, prediction_range_hz=(1.0, 30.0)) == []
    (note,) = record_plausibility(in_mm_s, prediction_range_hz=(1.0, 30.0), predicted_ppv_m_s=2e-5)
    assert "500 times the predicted" in note and "is it in mm/s" in note
    (note,) = record_plausibility(VelocityRecord(t, 1e4 * in_mm_s.velocity_m_s, 64.0, "x"))
    assert "outside the 1e-07..0.05 m/s" in note


# --------------------------------------------------------------------------- users' band tables

#: Each bad band table, the words of the refusal (``{path}`` is the file); both readers of band
#: tables -- the building transfer and the measured spectrum -- go through `read_band_table`.
BAND_TABLE_CASES = [
    ("missing file", None, ("{path}", "does not exist", "band_nominal_hz,{column}")),
    ("binary file", bytes(range(256)), ("{path}", "not a text CSV")),
    ("empty file", "", ("{path}", "line 1", "header must be exactly band_nominal_hz,{column}", "an empty file")),
    ("unit not in the header", "band_nominal_hz,value\n10,1\n", ("{path}", "line 1", "got 'band_nominal_hz,value'",
                                                                  "convert the values to {unit}")),
    ("header only", "band_nominal_hz,{column}\n", ("{path}", "no data rows")),
    ("three cells", "band_nominal_hz,{column}\n10,1,2\n", ("{path}", "line 2", "expected two numbers", "3 cells")),
    ("a word for a value", "band_nominal_hz,{column}\n10,1\n12.5,high\n",
     ("{path}", "line 3", "column {column}", "'high' is not a number")),
    ("a word for a band", "band_nominal_hz,{column}\nten,1\n", ("{path}", "line 2", "column band_nominal_hz")),
    ("NaN value", "band_nominal_hz,{column}\n10,nan\n", ("{path}", "line 2", "column {column}", "finite")),
    ("exact, not nominal, centre", "band_nominal_hz,{column}\n10,1\n\n12.59,2\n",
     ("{path}", "line 4", "12.59 Hz is not a nominal one-third-octave centre")),
    ("band twice", "band_nominal_hz,{column}\n10,1\n16,2\n10,3\n", ("{path}", "line 4", "10 Hz", "more than once",
                                                                     "line 2")),
]
BAND_READERS = {  # reader, value column, unit
    "building transfer": ("transfer", "transfer_db", "dB"),
    "measured spectrum": ("spectrum", "level_db_re_1e-9_m_s", "dB re 1e-9 m/s"),
}


def _read_band_file(reader: str, path):
    from coupling import assessment, calibration

    if reader == "transfer":
        return assessment.BuildingTransfer.from_csv(path)
    return calibration.read_band_spectrum(path)


@pytest.mark.parametrize("reader", BAND_READERS, ids=list(BAND_READERS))
@pytest.mark.parametrize("text,words", [c[1:] for c in BAND_TABLE_CASES], ids=[c[0] for c in BAND_TABLE_CASES])
def test_bad_band_table_is_refused_naming_file_line_and_column(reader, text, words, tmp_path):
    name, column, unit = BAND_READERS[reader]
    path = tmp_path / "bands.csv"
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text.format(column=column))
    with pytest.raises(ValueError) as error:
        _read_band_file(name, path)
    for word in words:
        assert word.format(path=path, column=column, unit=unit) in str(error.value), (word, str(error.value))


def test_a_band_table_reads_in_band_order_blank_lines_and_a_spreadsheet_bom_ignored(tmp_path):
    from coupling.metrics import read_band_table

    path = tmp_path / "bands.csv"
    path.write_bytes("\ufeffband_nominal_hz, transfer_db \n\n20,-6.5\n16,-3\n\n".encode())
    nominal, values = read_band_table(path, "transfer_db", "dB")
    assert nominal.tolist() == [16.0, 20.0] and values.tolist() == [-3.0, -6.5]
