"""Parameter studies: parsing against the site file, values applied, insertion gains."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from coupling import sweep

SITE = tomllib.loads((Path(__file__).parents[1] / "sites" / "turin_full_space.toml").read_text())


def test_parse_roughness_sweep_of_the_paper():
    s = sweep.parse_sweep("roughness.sncf_a=1e-6,2e-6,4e-6", SITE)
    assert s.key == "roughness.sncf_a" and s.values == (1e-6, 2e-6, 4e-6)
    assert not s.needs_soil_frf
    assert s.labels()[1] == "roughness.sncf_a = 2e-06"


def test_values_take_the_type_of_the_setting():
    assert sweep.parse_sweep("operation.speed_m_s=8,10", SITE).values == (8.0, 10.0)
    assert isinstance(sweep.parse_sweep("operation.speed_m_s=8,10", SITE).values[0], float)
    assert sweep.parse_sweep("rail.pad_count=20,40", SITE).values == (20, 40)
    assert sweep.parse_sweep("rail.pad_damping=viscous,hysteretic", SITE).values == (
        "viscous", "hysteretic")
    assert sweep.parse_sweep("fem.rayleigh_band_hz=[5.0, 300.0],[2.0, 200.0]", SITE).values == (
        [5.0, 300.0], [2.0, 200.0])
    s = sweep.parse_sweep("soil.layers[0].shear_wave_speed_m_s=300,400", SITE)
    assert s.needs_soil_frf and s.values == (300.0, 400.0)


def test_apply_copies_and_sets():
    updated = sweep.apply(SITE, "soil.layers[0].shear_wave_speed_m_s", 300.0)
    assert updated["soil"]["layers"][0]["shear_wave_speed_m_s"] == 300.0
    assert SITE["soil"]["layers"][0]["shear_wave_speed_m_s"] == 400.0
    assert sweep.apply(SITE, "roughness.sncf_a", 4e-6)["roughness"]["sncf_a"] == 4e-6
    optional = sweep.apply(SITE, "vehicle.pitch_inertia_kg_m2", 2e5)
    assert optional["vehicle"]["pitch_inertia_kg_m2"] == 2e5


def test_optional_key_accepted_when_declared():
    s = sweep.parse_sweep("vehicle.pitch_inertia_kg_m2=2e5,3e5", SITE,
                          optional_keys=("vehicle.pitch_inertia_kg_m2",))
    assert s.values == (2e5, 3e5)


@pytest.mark.parametrize("spec,match", [
    ("roughness.A=1e-6,2e-6", "nearest valid key: roughness.sncf_a"),
    ("operation.sped_m_s=8,10", "nearest valid key: operation.speed_m_s"),
    ("vehicle.pitch_inertia_kg_m2=2e5,3e5", "not a setting of this site"),
    ("roughness.sncf_a", "section.key=v1,v2"),
    ("roughness.sncf_a=1e-6", "at least 2"),
    ("roughness.sncf_a=1e-6,,2e-6", "at least 2"),
])
def test_bad_sweeps_get_clear_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        sweep.parse_sweep(spec, SITE)


@pytest.mark.parametrize("spec,match", [
    ("rail.pad_count=20,40.5", "must be an integer"),
    ("operation.speed_m_s=fast,slow", "must be a float"),
    ("rail.pad_damping=1,2", "must be a str"),
])
def test_sweep_values_of_the_wrong_type(spec, match):
    with pytest.raises(TypeError, match=match):
        sweep.parse_sweep(spec, SITE)


def test_insertion_gains_against_first_run():
    levels = np.array([[60.0, 70.0], [66.0, 70.0], [54.0, 80.0]])
    np.testing.assert_allclose(sweep.insertion_gains(levels), [[0, 0], [6, 0], [-6, 10]])
    with pytest.raises(ValueError, match="nruns, nbands"):
        sweep.insertion_gains([1.0, 2.0])
