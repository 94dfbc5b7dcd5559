"""The FEM full space against the Stokes dynamic Green's function (coarse, fast case)."""

import numpy as np
import pytest

from fem.fem3d.validation import StokesCase, comparison_points, run_stokes

pytest.importorskip("gmsh", reason="the validation mesh needs gmsh")


@pytest.fixture(scope="module")
def coarse():
    # P2, 8 elements per shear wavelength, 3 m study area, 80 Hz: about 13k dofs, ~10 s.
    return run_stokes(StokesCase(frequencies_hz=(80.0,), study_radius_m=3.0), progress=False)


def test_fem_matches_stokes_at_every_point_of_the_study_area(coarse):
    summary, = coarse.summary()
    assert summary["max_relative_error"] < 0.08
    assert summary["rms_relative_error"] < 0.045
    # The comparison is meaningful: the field varies by a factor > 2 in amplitude and turns in
    # phase over the points, so a constant or static answer cannot pass.
    exact = coarse.exact_m_per_n
    assert np.abs(exact).max() / np.abs(exact).min() > 2
    assert np.ptp(np.unwrap(np.angle(exact[:5]))) > 1.0


def test_absorbing_zone_reflection_bound_is_small(coarse):
    summary, = coarse.summary()
    assert summary["reflection_bound"] < 0.3


def test_csv_has_the_documented_header(coarse, tmp_path):
    coarse.write_csv(tmp_path / "stokes.csv")
    lines = (tmp_path / "stokes.csv").read_text().splitlines()
    assert lines[0] == "frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im"
    assert len(lines) == 1 + len(comparison_points(3.0, 1.0, 0.5))


@pytest.mark.slow
def test_stokes_error_decreases_with_refinement():
    errors = [run_stokes(StokesCase(frequencies_hz=(80.0,), study_radius_m=3.0, elements_per_wavelength=n),
                         progress=False).summary()[0]["rms_relative_error"] for n in (6.0, 10.0)]
    assert errors[1] < 0.7 * errors[0]
