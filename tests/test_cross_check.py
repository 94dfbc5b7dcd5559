"""scripts/cross_check_3d.py: the comparison figures and the option parsing (no FEM run)."""

import argparse
import importlib.util
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("cross_check_3d", REPO / "scripts" / "cross_check_3d.py")
cross_check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cross_check)


def test_relative_differences_of_a_known_pair():
    d = np.arange(0.0, 12.01, 0.1)
    h25 = np.exp(-0.3 * d) * np.exp(-1j * d)
    h3 = h25 * np.where(d < 6.0, 1.1, 1.0)  # 10 % high up to 6 m, equal beyond
    out = cross_check.relative_differences(d, h3, h25, study_length_m=10.0)
    assert out["ratio_driving"] == pytest.approx(1.1)
    assert out["diff_max"] == pytest.approx(0.1)  # at d = 0, where |H2.5D| is largest
    assert out["diff_at_2.5m"] == pytest.approx(0.1)
    assert out["diff_at_7.5m"] == pytest.approx(0.0, abs=1e-15)
    # beyond the study area nothing counts: a wild value at 11 m changes nothing
    h3[d > 10.5] = 100.0
    assert cross_check.relative_differences(d, h3, h25, study_length_m=10.0)["diff_max"] == pytest.approx(0.1)


def test_frequency_and_setting_options():
    np.testing.assert_allclose(cross_check.parse_frequencies("1:5:2"), [1.0, 3.0, 5.0])
    np.testing.assert_allclose(cross_check.parse_frequencies("10,40"), [10.0, 40.0])
    for bad in ("5:1:1", "1:5:0", "ten"):
        with pytest.raises(argparse.ArgumentTypeError, match="--frequencies-hz"):
            cross_check.parse_frequencies(bad)
    assert cross_check.parse_setting("model.absorbing_thickness_cap_m=20") == (
        "model", "absorbing_thickness_cap_m", 20)
    with pytest.raises(argparse.ArgumentTypeError, match="SECTION.KEY=VALUE"):
        cross_check.parse_setting("cap=20")
