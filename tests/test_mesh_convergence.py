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


@pytest.mark.xfail(strict=True, reason=(
    "known, open (issue 16 note): since the PML stretch is error-controlled (reflection <= 1 %, not "
    "refined with the mesh), the receiver line's error at 8 Hz no longer falls monotonically over the "
    "size factors 4, 2, 1, so only 1 of 2 lines is Richardson-extrapolated; the study must hold the PML "
    "and sampling tighter than the mesh error"))
def test_turin_section_converges(tmp_path):
    """Three levels at 8 Hz: the error against the Richardson reference falls with refinement,
    at an observed order between 1 and 4, and the default run's budget names what limits it."""
    out = tmp_path / "study"
    mesh_convergence.main(["--site", str(SITE), "--model", "fem2.5d", "--f-max-hz", "8", "--frequencies-hz", "8",
                           "--size-factors", "4", "2", "1", "--max-distance-m", "5", "--out", str(out)])
    with open(out / "convergence.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["size_factor"]) for r in rows] == [4.0, 2.0, 1.0]
    dofs = [int(r["dofs"]) for r in rows]
    assert dofs[0] < dofs[1] < dofs[2]
    error = [float(r["error_8hz"]) for r in rows]
    assert 0 < error[2] < error[1] < error[0] < 0.1
    # relative to |H_ref(d)| rather than its maximum: never smaller, and it falls too
    pointwise = [float(r["pointwise_error_8hz"]) for r in rows]
    assert all(e <= p for e, p in zip(error, pointwise)) and pointwise[2] < pointwise[1] < pointwise[0] < 0.5
    assert all(float(r["solve_s_per_frequency"]) > 0 and float(r["peak_gb"]) > 0 for r in rows)
    h0 = [float(r["h0_8hz_m_per_n"]) for r in rows]  # Turin's invert near 1e-9 m/N at low frequency
    assert all(1e-10 < h < 1e-8 for h in h0)
    with open(out / "accuracy.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["lines_extrapolated"] == "2 of 2" and 0.2 < float(row["observed_order"]) < 5.0
    budget = {name: float(row[f"{name}_error"]) for name in ("mesh", "sampling", "pml")}
    assert row["limited_by"] == max(budget, key=budget.get) and all(0 < v < 0.05 for v in budget.values())
    assert float(row["mesh_error"]) == pytest.approx(error[2], rel=1e-3)
    assert (out / "convergence.png").stat().st_size > 0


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
