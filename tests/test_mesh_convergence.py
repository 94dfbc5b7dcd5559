"""scripts/mesh_convergence.py: the 2.5D study converges on a tiny case, the levels scale the
section mesh, and bad options are refused with messages that name them."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fem.fem25d import Fem25dSettings

REPO = Path(__file__).resolve().parents[1]
SITE = REPO / "sites" / "turin_full_space.toml"
spec = importlib.util.spec_from_file_location("mesh_convergence", REPO / "scripts" / "mesh_convergence.py")
mesh_convergence = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mesh_convergence)


def test_size_factor_scales_every_element_size():
    base = Fem25dSettings()
    half = mesh_convergence.scaled_settings(base, 0.5)
    assert half.nodes_per_wavelength == 2 * base.nodes_per_wavelength
    assert half.max_element_size_m == 0.5 * base.max_element_size_m and half.grading == 0.5 * base.grading
    assert (half.lining_elements, half.footprint_elements, half.pml_elements) == (
        2 * base.lining_elements, 2 * base.footprint_elements, 2 * base.pml_elements)
    # counts go to the nearest integer, at least one element
    odd = mesh_convergence.scaled_settings(base, 0.75)
    assert (odd.lining_elements, odd.pml_elements) == (3, 11)
    assert mesh_convergence.scaled_settings(base, 10.0).lining_elements == 1
    assert mesh_convergence.scaled_settings(base, 1 / 3).lining_elements == 6
    assert mesh_convergence.scaled_settings(base, 1.0) == base


def test_mesh_levels_hold_sampling_and_pml_tighter_and_the_sub_studies_put_them_back():
    default = Fem25dSettings()
    tight = mesh_convergence.tightened(default, 10.0)
    assert tight.sampling.transform_tolerance == pytest.approx(default.sampling.transform_tolerance / 10)
    assert tight.sampling.footprint_periods == 1.5 * default.sampling.footprint_periods
    assert tight.pml_reflection_tolerance == pytest.approx(default.pml_reflection_tolerance / 10)
    assert tight.reduced_tolerance == pytest.approx(default.reduced_tolerance / 10)
    # the mesh is not touched: the same element sizes and counts
    assert mesh_convergence.scaled_settings(tight, 0.5).pml_elements == 16
    subs = mesh_convergence.sub_study_settings(tight, default)
    assert subs["sampling"].sampling == default.sampling and subs["sampling"].pml_reflection_tolerance == \
        tight.pml_reflection_tolerance
    assert subs["pml"].pml_reflection_tolerance == default.pml_reflection_tolerance and \
        subs["pml"].sampling == tight.sampling
    assert [mesh_convergence.counts_scale_exactly(default, s) for s in (2, 1, 2 / 3, 0.5, 0.75, 4)] == \
        [True, True, True, True, False, False]
    # the production bands below f_max, then f_max
    assert mesh_convergence.band_edges(300.0) == default.band_upper_edges_hz
    assert mesh_convergence.band_edges(8.0) == (2.0, 4.0, 8.0)
    assert mesh_convergence.band_edges(50.0) == (2.0, 4.0, 8.0, 16.0, 32.0, 50.0)


def _run_study(out, frequencies, factors, max_distance):
    mesh_convergence.main(["--site", str(SITE), "--model", "fem2.5d", "--f-max-hz", str(max(frequencies)),
                           "--frequencies-hz", *map(str, frequencies), "--size-factors", *map(str, factors),
                           "--max-distance-m", str(max_distance), "--out", str(out)])
    with open(out / "convergence.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(out / "accuracy.csv", newline="") as fh:
        accuracy = list(csv.DictReader(fh))
    return rows, accuracy


@pytest.mark.slow
def test_turin_section_converges(tmp_path):
    """Three levels at 8 Hz (factors 2, 1, 1/2: every element count scales exactly): the error
    against the Richardson reference falls with refinement, both lines (invert and
    `invert_sensor`) are extrapolated, at an observed order near P2's (measured 2.3 for the
    invert line and 1.95 for the sensor 0.45 m from the footprint's edge, where the traction
    jumps: h^2 there, not the h^3 of a smooth field), and the budget names what limits it.
    Slow: about 40 minutes on the loaded shared machine (the 50k-unknown level)."""
    out = tmp_path / "study"
    rows, (row,) = _run_study(out, [8], [2, 1, 0.5], 5)
    assert [float(r["size_factor"]) for r in rows] == [2.0, 1.0, 0.5]
    assert all(r["counts_exact"] == "True" for r in rows)
    dofs = [int(r["dofs_top_band"]) for r in rows]
    assert dofs[0] < dofs[1] < dofs[2]
    error = [float(r["error_8hz"]) for r in rows]
    assert 0 < error[2] < error[1] < error[0] < 0.1
    # the order: each halving divides the error by about 2^p
    assert 3.0 < error[0] / error[1] < 12.0 and 3.0 < error[1] / error[2] < 12.0
    # relative to |H_ref(d)| rather than its maximum: never smaller, and it falls too
    pointwise = [float(r["pointwise_error_8hz"]) for r in rows]
    assert all(e <= p for e, p in zip(error, pointwise)) and pointwise[2] < pointwise[1] < pointwise[0] < 0.5
    assert all(float(r["solve_s_per_frequency"]) > 0 and float(r["peak_gb"]) > 0 for r in rows)
    h0 = [float(r["h0_8hz_m_per_n"]) for r in rows]  # Turin's invert near 1e-9 m/N at low frequency
    assert all(1e-10 < h < 1e-8 for h in h0)
    assert row["lines_extrapolated"] == "2 of 2" and 1.7 < float(row["observed_order"]) < 3.5
    budget = {name: float(row[f"{name}_error"]) for name in ("mesh", "sampling", "pml")}
    assert row["limited_by"] == max(budget, key=budget.get) and all(0 < v < 0.05 for v in budget.values())
    assert float(row["mesh_error"]) == pytest.approx(error[1], rel=1e-3)  # the default level, factor 1
    assert (out / "convergence.png").stat().st_size > 0


@pytest.mark.slow
def test_turin_section_converges_in_the_top_band(tmp_path):
    """150 and 300 Hz (the top of the 121-150 and 271-300 Hz bands), factors 2, 1, 2/3: the
    observed order and the extrapolated reference hold at the top of the model's band (9 min on
    the shared machine, 100 s of CPU)."""
    rows, accuracy = _run_study(tmp_path / "study", [150, 300], [2, 1, 2 / 3], 10)
    for f, row in zip((150, 300), accuracy):
        error = [float(r[f"error_{f}hz"]) for r in rows]
        assert 0 < error[2] < error[1] < error[0] < 0.1
        assert row["lines_extrapolated"] == "2 of 2" and 1.7 < float(row["observed_order"]) < 3.5
        assert float(row["mesh_error"]) < 0.01


def test_observed_order_and_richardson_recover_a_known_expansion():
    """H(h) = H* + C h^p: the order comes back exactly and the extrapolation gives H*."""
    h = np.array([2.0, 1.5, 1.0, 0.7])
    exact = np.array([[[1.0 + 2.0j, 0.5 - 0.1j]], [[0.3j, 2.0]]])  # (nf, nlines, nd)
    c = np.array([[[0.1, -0.05j]], [[0.02 + 0.02j, 0.07]]])
    for p in (1.5, 2.0, 3.0):
        lines = np.array([exact + c * hi ** p for hi in h])
        order = mesh_convergence.observed_order(h, lines)
        np.testing.assert_allclose(order, p, rtol=1e-9)
        reference = mesh_convergence.extrapolated_reference(h, lines, order)
        np.testing.assert_allclose(reference, exact, rtol=1e-9, atol=1e-12)
    # oscillating levels have no order: NaN, and the finest level is the reference
    lines = np.array([exact + c * (-1) ** k for k in range(4)])
    order = mesh_convergence.observed_order(h, lines)
    assert np.all(np.isnan(order))
    np.testing.assert_array_equal(mesh_convergence.extrapolated_reference(h, lines, order), lines[-1])


def test_default_frequencies_span_the_band_to_f_max():
    assert mesh_convergence._default_frequencies(300.0) == [37.5, 75.0, 150.0, 300.0]


@pytest.mark.parametrize("options, message", [
    (["--model", "fem2.5d", "--f-max-hz", "30", "--frequencies-hz", "40"],
     "--frequencies-hz must lie in (0, --f-max-hz = 30] Hz"),
    (["--model", "fem2.5d", "--size-factors", "1"], "--size-factors must be at least two distinct"),
    (["--model", "fem2.5d", "--size-factors", "1", "-0.5"], "--size-factors must be at least two distinct"),
    (["--model", "fem2.5d", "--max-distance-m", "0"], "--max-distance-m must be a finite number > 0 m"),
    (["--model", "fem2.5d", "--f-max-hz", "nan"], "--f-max-hz must be a finite number > 0 Hz"),
    (["--model", "fem3d", "--max-distance-m", "20"], "--max-distance-m applies to --model fem2.5d only"),
    (["--model", "fem3d", "--tolerance-divisor", "10"], "--tolerance-divisor applies to --model fem2.5d only"),
    (["--model", "fem2.5d", "--tolerance-divisor", "0.5"], "--tolerance-divisor must be a finite number >= 1"),
])
def test_bad_options_are_refused(options, message, tmp_path):
    with pytest.raises(SystemExit) as excinfo:
        mesh_convergence.main(["--site", str(SITE), "--out", str(tmp_path), *options])
    assert message in str(excinfo.value.code)
    assert not (tmp_path / "convergence.csv").exists()


def test_unknown_model_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        mesh_convergence.main(["--site", str(SITE), "--model", "fem2d", "--out", str(tmp_path)])
    assert "invalid choice: 'fem2d'" in capsys.readouterr().err
    path = tmp_path / "site.toml"
    path.write_text(SITE.read_text().replace('model = "fem2.5d"', 'model = "bem"'))
    with pytest.raises(SystemExit) as excinfo:
        mesh_convergence.main(["--site", str(path), "--out", str(tmp_path)])
    assert "bem" in str(excinfo.value.code)
