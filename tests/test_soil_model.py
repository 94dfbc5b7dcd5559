"""fem.soil_model: the site's choice of soil model, its content hash and its cache."""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fem.settings import FemSettings

from fem import soil_model as sm

REPO = Path(__file__).resolve().parents[1]


def _turin():
    return tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text())


def _small_25d():
    """Turin at two frequencies, a short distance range: one 2.5D band, a few seconds."""
    site = _turin()
    site["fem"].update(model="fem2.5d", frequency_min_hz=20.0, frequency_max_hz=25.0,
                       frequency_step_hz=5.0, distance_step_m=1.0)
    return site


def test_model_choice_defaults_to_the_papers_3d_model():
    site = _turin()
    assert sm.soil_model(site) == "fem2.5d"
    del site["fem"]["model"]
    assert sm.soil_model(site) == "fem3d"
    site["fem"]["model"] = "fem2d"
    with pytest.raises(ValueError, match="fem.model must be one of 'fem3d' | 'fem2.5d', got 'fem2d'"):
        sm.soil_model(site)


def _key_with(site, **fem):
    """The request key of ``site`` with its ``[fem]`` keys set (``None``: removed)."""
    changed = copy.deepcopy(site)
    for name, value in fem.items():
        if value is None:
            changed["fem"].pop(name, None)
        else:
            changed["fem"][name] = value
    return sm.request_key(changed)


def test_request_key_follows_what_changes_the_result():
    site = _turin()
    key = sm.request_key(site)
    other = copy.deepcopy(site)
    other["fem"]["model"] = "fem3d"
    assert sm.request_key(other) != key
    softer = copy.deepcopy(site)
    softer["soil"]["layers"][0]["shear_wave_speed_m_s"] = 300.0
    assert sm.request_key(softer) != key
    # Vehicle and roughness do not change the soil FRFs.
    faster = copy.deepcopy(site)
    faster["operation"]["speed_m_s"] = 12.0
    faster["roughness"]["sncf_a"] = 2e-6
    assert sm.request_key(faster) == key
    # The PML check, a site key of its own: off leaves the key as it was, on changes it.
    unchecked = _key_with(site, pml_max_refinements=None)
    assert _key_with(site, pml_max_refinements=0) == unchecked
    checked = copy.deepcopy(site)
    checked["fem"]["pml_max_refinements"] = 2
    assert sm.request_key(checked) != unchecked
    assert sm.settings_25d(FemSettings.from_site(checked)).pml_max_refinements == 2
    # a new method of the check changes the checked datasets' key only
    before = sm.request_key(checked)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sm, "PML_CHECK_VERSION", sm.PML_CHECK_VERSION + "-next")
        assert sm.request_key(checked) != before
        checked["fem"]["pml_max_refinements"] = 0
        assert sm.request_key(checked) == unchecked
        checked["fem"]["pml_max_refinements"] = 2
    checked3 = copy.deepcopy(checked)
    checked3["fem"]["model"] = "fem3d"  # a 2.5D key: the 3D FRFs do not depend on it
    unchecked3 = copy.deepcopy(checked3)
    del unchecked3["fem"]["pml_max_refinements"]
    assert sm.request_key(checked3) == sm.request_key(unchecked3)
    # the section's element order is part of the key; the default 2 keeps it as it was
    assert _key_with(site, section_element_order=2) == key and _key_with(site, section_element_order=3) != key
    ordered = copy.deepcopy(site)
    ordered["fem"]["section_element_order"] = 3
    assert sm.settings_25d(FemSettings.from_site(ordered)).element_order == 3
    for bad in (0, 4, 2.0, True):
        ordered["fem"]["section_element_order"] = bad
        with pytest.raises(ValueError, match=r"fem.section_element_order must be 1, 2 or 3"):
            FemSettings.from_site(ordered)
    for bad in (-1, 7, 1.5, True):
        checked["fem"]["pml_max_refinements"] = bad
        with pytest.raises(ValueError, match=r"fem.pml_max_refinements must be an integer in 0..6"):
            FemSettings.from_site(checked)


@pytest.mark.parametrize("name", ["turin", "turin_full_space"])
def test_shipped_turin_datasets_match_their_site_files(name):
    """Both shipped datasets: the default (ground surface, building, surface line) and the paper's
    full space. A site file edited without regenerating its dataset fails here, with the command."""
    from coupling.soil_frf import SoilFRF

    shipped = SoilFRF.from_netcdf(REPO / "results" / name / "soil_frf.nc")
    assert shipped.attrs["model"] == "fem2.5d"
    site = tomllib.loads((REPO / "sites" / f"{name}.toml").read_text())
    assert shipped.attrs["site_hash"] == sm.request_key(site), (
        f"results/{name}/soil_frf.nc is stale: python scripts/soil_frf.py --site sites/{name}.toml "
        f"--out results/{name}/soil_frf --single-precision")
    # The whole pad window (39 m between the outer pads) and 1-300 Hz.
    assert shipped.max_distance_m >= 39.0
    assert shipped.frequency_hz[0] == 1.0 and shipped.frequency_hz[-1] == 300.0
    # Receptance decays with distance at the driving-point scale of a 400 m/s soil.
    h0 = abs(shipped.invert_at([10.0], [0.0])[0, 0])
    h10 = abs(shipped.invert_at([10.0], [10.0])[0, 0])
    assert 1e-10 < h0 < 1e-8 and h10 < 0.2 * h0
    assert shipped.receiver_names[0] == site["receivers"][0]["name"]  # the report's lead receiver


def test_2p5d_dataset_is_cached_and_a_corrupt_entry_recomputed(tmp_path, monkeypatch):
    site = _small_25d()
    frf = sm.compute_site_soil_frf(site, cache_dir=tmp_path, progress=False)
    assert frf.attrs["model"] == "fem2.5d" and frf.attrs["site_hash"] == sm.request_key(site)
    np.testing.assert_array_equal(frf.frequency_hz, [20.0, 25.0])
    entry = sm.cached_soil_frf(site, cache_dir=tmp_path)
    assert entry is not None

    import fem.fem25d

    def refuse(*args, **kwargs):
        raise AssertionError("a cache hit must not recompute")

    monkeypatch.setattr(fem.fem25d, "compute_soil_frf", refuse)
    again = sm.compute_site_soil_frf(site, cache_dir=tmp_path, progress=False)
    np.testing.assert_array_equal(again.invert_m_per_n, frf.invert_m_per_n)
    monkeypatch.undo()

    entry.write_bytes(entry.read_bytes()[: entry.stat().st_size // 2])  # truncated file
    redone = sm.compute_site_soil_frf(site, cache_dir=tmp_path, progress=False)
    np.testing.assert_allclose(redone.invert_m_per_n, frf.invert_m_per_n, rtol=1e-10)
