"""The site file is checked before any work starts (`fem.site_check.check_site`).

A table of bad inputs, each a change to the Turin site and the message it must produce: the key,
the value, the allowed range and the unit. Then the cross-section checks (receivers, pad window,
memory) and the estimates behind the memory guard.
"""

import copy
import tomllib
import warnings
from pathlib import Path

import pytest

import mesh
from coupling.coupled import SoilRangeWarning
from fem import memory
from fem.site_check import SiteError, check_site
from mesh.estimate import estimate_tunnel_mesh

REPO = Path(__file__).resolve().parents[1]
TURIN = tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text())
TURIN["fem"].pop("model", None)  # the checks of the 3D model (the default), whatever the site file picks
BIG = 1e15  # a memory limit that never binds, bytes


def _site(path: str, value):
    """A copy of the Turin site with ``path`` ("section.key", "soil.layers.0.key") set to ``value``;
    ``value=DELETE`` removes the key instead."""
    site = copy.deepcopy(TURIN)
    *parents, last = path.split(".")
    node = site
    for part in parents:
        node = node[int(part)] if part.isdigit() else node.setdefault(part, {})
    if last.isdigit():
        last = int(last)
    node[last] = value
    return site


CASES = [
    # unknown names, with the nearest valid one
    ("fme.solver", "auto", r"unknown site section \[fme\] \(did you mean \[fem\]\?\)"),
    ("vehicle.car_body_mass", 15600.0,
     r"\[vehicle\] has unknown key\(s\) \['car_body_mass'\] \(did you mean 'car_body_mass' -> 'car_body_mass_kg'\?\)"),
    ("tunnel.inner_radius", 3.4,
     r"unknown key\(s\) \['inner_radius'\] in site section \[tunnel\] \(did you mean 'inner_radius' -> 'inner_radius_m'\?\)"),
    ("soil.layers.0.shear_wave_speed", 400.0,
     r"\[soil.layers\[0\]\] \(did you mean 'shear_wave_speed' -> 'shear_wave_speed_m_s'\?\)"),
    ("fem.solvr", "auto", r"unknown key 'solvr' in site section \[fem\] \(did you mean 'solver'\?\)"),
    ("mesh.elements_per_wavelenght", 8.0, r"did you mean 'elements_per_wavelenght' -> 'elements_per_wavelength'"),
    ("receivers.0.xm", 0.6, r"\[\[receivers\]\] entry 0 has unknown key\(s\) \['xm'\] \(did you mean 'xm' -> 'x_m'\?\)"),
    ("operation.speed_kmh", 36.0, r"\[operation\] has unknown key\(s\) \['speed_kmh'\] \(did you mean 'speed_kmh' -> 'speed_m_s'\?\)"),
    # wrong types
    ("operation.speed_m_s", "fast", r"\[operation\] speed_m_s must be a real number in m/s, got 'fast' \(str\)"),
    ("mesh.element_order", 1.5, r"mesh.element_order must be an integer, got 1.5 \(float\)"),
    ("train.cars", 2.0, r"\[train\] cars must be an integer >= 1, got 2.0 \(float\)"),
    ("soil.layers.0.density_kg_m3", "2000", r"density_kg_m3 must be a real number in kg/m\^3, got '2000' \(str\)"),
    # non-physical values
    ("vehicle.car_body_mass_kg", -15600.0, r"\[vehicle\] car_body_mass_kg must be > 0 kg, got -15600.0"),
    ("vehicle.wheel_mass_kg", 0.0, r"\[vehicle\] wheel_mass_kg must be > 0 kg, got 0.0"),
    ("rail.mass_per_length_kg_m", -63.0, r"mass_per_length_kg_m must be > 0 kg/m, got -63.0"),
    ("rail.youngs_modulus_pa", -2.1e11, r"\[rail\] youngs_modulus_pa must be > 0 Pa, got -210000000000.0"),
    ("tunnel.lining_youngs_modulus_pa", -3e10,
     r"tunnel.lining_youngs_modulus_pa = -30000000000.0 is invalid: must be > 0 \(Pa\)"),
    ("soil.layers.0.shear_wave_speed_m_s", -400.0,
     r"soil.layers\[0\]: shear_wave_speed_m_s = -400.0 is invalid: must be > 0 \(m/s\)"),
    ("soil.layers.0.poisson_ratio", 0.5,
     r"soil.layers\[0\]: poisson_ratio = 0.5 is invalid: must lie in \(-1, 0.5\) \(-\)"),
    ("soil.layers.0.poisson_ratio", -0.2,
     r"soil.layers\[0\].poisson_ratio = -0.2 is invalid for a soil or a concrete lining: must lie in \(0, 0.5\) \(-\)"),
    ("tunnel.lining_poisson_ratio", 0.0,
     r"tunnel.lining_poisson_ratio = 0.0 is invalid for a soil or a concrete lining: must lie in \(0, 0.5\) \(-\)"),
    ("soil.layers.0.damping_ratio", 1.0, r"soil.layers\[0\]: damping_ratio = 1.0 is invalid: must lie in \[0, 1\) \(-\)"),
    ("tunnel.lining_damping_ratio", -0.01,
     r"tunnel.lining_damping_ratio = -0.01 is invalid: must lie in \[0, 1\) \(-\)"),
    ("operation.speed_m_s", 0.0, r"\[operation\] speed_m_s must be > 0 m/s, got 0.0"),
    ("operation.speed_m_s", -10.0, r"\[operation\] speed_m_s must be > 0 m/s, got -10.0"),
    ("rail.pad_stiffness_per_length_n_m2", -1.5e8, r"pad_stiffness_per_length_n_m2 must be > 0 N/m\^2, got -150000000.0"),
    ("mesh.size_factor", 1.5, r"mesh.size_factor = 1.5 is invalid: must lie in \(0, 1\] \(-\)"),
    ("fem.frequency_max_hz", 0.5, r"fem.frequency_max_hz = 0.5 Hz must be >= fem.frequency_min_hz = 1.0 Hz"),
    ("fem.frequency_step_hz", 0.0, r"fem.frequency_step_hz must be in \(0, inf\] Hz, got 0.0"),
    ("prediction.sample_rate_hz", -1.0, r"\[prediction\] sample_rate_hz must be > 0 Hz, got -1.0"),
    ("model.study_length_m", -10.0, r"model.study_length_m = -10.0 is invalid: must be > 0 \(m\)"),
    # the cross-section point and the pad window
    ("receivers.0.x_m", -0.6, r"receivers\[invert_sensor\].x_m = -0.6 is invalid: must be >= 0 \(m \(quarter model: x >= 0\)\)"),
    ("receivers.0.y_m", -3.0,
     r"receiver 'invert_sensor' at \(x_m, y_m\) = \(0.6, -3.0\) m, radius 3.059 m, is inside the tunnel bore: "
     r"the radius must lie in \[3.4, 8.7\] m"),
    ("receivers.0.y_m", -12.0,
     r"receiver 'invert_sensor' at \(x_m, y_m\) = \(0.6, -12.0\) m, radius 12.01 m, is beyond the study area: "
     r"the radius must lie in \[3.4, 8.7\] m; enlarge model.study_radial_m"),
    ("rail.pad_count", 10, r"the axles span \[-11.535, 11.535\] m but the pads only \[-4.5, 4.5\] m: increase pad_count"),
]


@pytest.mark.parametrize("path,value,message", CASES, ids=[f"{c[0]}={c[1]!r}" for c in CASES])
def test_bad_site_is_refused_with_a_message_naming_key_value_range_and_unit(path, value, message):
    with pytest.raises(SiteError, match=message) as caught:
        check_site(_site(path, value), memory_limit_bytes=BIG)
    assert len(caught.value.problems) == 1, caught.value.problems


def test_turin_passes_and_every_problem_is_reported_at_once():
    assert check_site(TURIN).warnings == ()  # the analytic-soil default: nothing to warn about
    site = _site("operation.speed_m_s", -1.0)
    site["mesh"]["size_factor"] = 2.0
    site["fem"]["solvr"] = "auto"
    with pytest.raises(SiteError) as caught:
        check_site(site, source="sites/bad.toml")
    problems = caught.value.problems
    assert len(problems) == 3
    assert str(caught.value).startswith("sites/bad.toml: 3 problem(s):\n  - ")
    assert any("speed_m_s" in p for p in problems) and any("size_factor" in p for p in problems)
    assert any("solvr" in p for p in problems)


def test_receiver_on_the_lining_surface_is_inside_the_model():
    site = _site("receivers.0.y_m", -(3.4**2 - 0.6**2) ** 0.5 + 5e-4)  # 0.5 mm into the bore: tolerated
    check_site(site)


def test_pad_window_longer_than_the_fem_frfs_is_a_warning_or_in_strict_mode_an_error():
    """The paper's configuration: 10 m of FEM, 40 pads at 1 m (39 m window)."""
    with pytest.warns(SoilRangeWarning, match=r"the soil FRF data end at 10.0 m but the pads span 39.0 m"):
        result = check_site(TURIN, fem=True, memory_limit_bytes=BIG)
    assert "54 % of the pad pairs" in result.warnings[0]
    with pytest.raises(SiteError, match=r"\(strict\) the soil FRF data end at 10.0 m"):
        check_site(TURIN, fem=True, memory_limit_bytes=BIG, strict=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_site(TURIN, frf_max_distance_m=40.0).warnings == ()  # a long enough dataset
        assert check_site(_site("model.study_length_m", 40.0), fem=True, memory_limit_bytes=BIG).warnings == ()


def test_a_band_that_would_not_fit_in_memory_is_refused_with_its_estimate_and_what_fits():
    site = _site("fem.frequency_max_hz", 150.0)
    site["fem"]["bands_hz"] = [60.0, 150.0]
    site["mesh"]["element_order"] = 1  # P1 at the bound: about 1.1 GB for the 60 Hz band, 4.3 GB for 150 Hz
    with pytest.raises(SiteError) as caught:
        check_site(site, fem=True, memory_limit_bytes=3e9)
    (problem,) = [p for p in caught.value.problems if "150 Hz" in p]
    assert "the FEM band <= 150 Hz (" in problem and "dofs, solver amg) needs about" in problem
    assert "more than the memory limit of 3.0 GB" in problem
    assert "the highest band edge that fits is about" in problem
    assert "run it on a Dask worker with at least" in problem and '[fem] model = "fem2.5d"' in problem
    fits = float(problem.split("fits is about ")[1].split(" Hz")[0])
    assert 60.0 < fits < 150.0
    site["fem"]["bands_hz"] = [60.0, 150.0, 300.0]  # no frequency above 150 Hz: the last band is empty
    with pytest.warns(SoilRangeWarning):
        bands = check_site(site, fem=True, memory_limit_bytes=BIG).bands
    assert [b.f_max_hz for b in bands] == [60.0, 150.0] and bands[0].memory_bytes < bands[1].memory_bytes


def test_memory_limit_from_the_environment(monkeypatch):
    monkeypatch.setenv(memory.ENVIRONMENT_VARIABLE, "2.5")
    assert memory.memory_limit_bytes() == 2.5e9
    assert memory.memory_limit_bytes(1e9) == 1e9
    monkeypatch.setenv(memory.ENVIRONMENT_VARIABLE, "lots")
    with pytest.raises(ValueError, match="METROVIB_MEMORY_LIMIT_GB must be a number of GB, got 'lots'"):
        memory.memory_limit_bytes()
    monkeypatch.setenv(memory.ENVIRONMENT_VARIABLE, "-1")
    with pytest.raises(ValueError, match=r"METROVIB_MEMORY_LIMIT_GB must be in \(0, inf\] GB, got -1.0"):
        memory.memory_limit_bytes()


def test_memory_model_reproduces_its_measurement_and_scales_as_n_to_four_thirds():
    assert memory.pardiso_bytes(412_135) == pytest.approx(6.35e9)
    assert memory.pardiso_bytes(8 * 412_135) == pytest.approx(16 * 6.35e9)
    assert memory.pardiso_bytes(412_135, precision="single") == pytest.approx(0.5 * 6.35e9)
    assert memory.solve_memory_bytes(412_135, solver="pardiso") == ("pardiso", pytest.approx(14e3 * 412_135 + 6.35e9))
    assert memory.solve_memory_bytes(412_135, solver="auto", limit_bytes=8e9)[0] == "amg"
    assert memory.dofs_from_nodes(1000) == 3000 and memory.dofs_from_nodes(1000, order=2) == 22200
    with pytest.raises(memory.InsufficientMemoryError, match=r"band X needs about 12.0 GB, more than the memory "
                                                             r"limit of 10.0 GB .*; lower f"):
        memory.check_memory("band X", 12e9, limit_bytes=10e9, change="lower f")
    memory.check_memory("band X", 9e9, limit_bytes=10e9)


@pytest.mark.parametrize("band_min_hz,f_max_hz,measured_nodes,tolerance",
                         [(1.0, 15.0, 11_985, 0.30), (1.0, 60.0, 19_655, 0.25),
                          (60.0, 150.0, 145_056, 0.06), (150.0, 300.0, 1_005_482, 0.06)])
def test_mesh_size_estimate_of_the_turin_meshes(band_min_hz, f_max_hz, measured_nodes, tolerance):
    """The P1 node counts of docs/mesh.md (Gmsh HXT, size factor 0.57, structured lining),
    estimated without meshing: close for the big bands the memory guard is for."""
    site = copy.deepcopy(TURIN)
    site["mesh"].update(element_order=1, size_factor=0.57)  # the meshes as they were measured
    site["model"]["absorbing"] = "graded"
    domain, settings = mesh.TunnelDomain.from_site(site), mesh.MeshSettings.from_site(site)
    estimate = estimate_tunnel_mesh(domain, f_max_hz, settings=settings, band_min_hz=band_min_hz)
    assert estimate["nodes"] == pytest.approx(measured_nodes, rel=tolerance)


def test_main_job_checks_the_site_before_any_work(tmp_path, capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("predict_site", REPO / "scripts" / "predict_site.py")
    predict_site = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(predict_site)
    bad = tmp_path / "bad.toml"
    bad.write_text((REPO / "sites" / "turin_full_space.toml").read_text().replace("y_m = -3.3467", "y_m = -3.0"))
    with pytest.raises(SystemExit):
        predict_site.main(["--site", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    assert "is inside the tunnel bore" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing was computed or written
    site = tmp_path / "fem.toml"
    text = (REPO / "sites" / "turin_full_space.toml").read_text().replace("frequency_max_hz = 300.0", "frequency_max_hz = 299.0")
    text = text.replace("element_order = 2", "element_order = 1")  # the P1 meshes of docs/mesh.md
    site.write_text(text.replace('model = "fem2.5d"', 'model = "fem3d"'))  # the 3D model's memory guard
    with pytest.raises(SystemExit):  # an FEM run that would not fit in 1.5 GB is refused up front
        predict_site.main(["--site", str(site), "--soil", "fem", "--memory-limit-gb", "1.5", "--quiet",
                           "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert "the FEM band <= 150 Hz" in err and "more than the memory limit of 1.5 GB" in err
    assert "the FEM band <= 60 Hz" not in err  # 16k nodes, 1.4 GB with the reduced basis: it fits
