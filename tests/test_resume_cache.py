"""Resume and cache (issue 17): the 2.5D sweep resumes per band after kill -9, bit for bit; a cache
entry is used only for the request it answers; two runs on one empty cache do the work once."""

import dataclasses
import logging
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from coupling.soil_frf import SoilFRF
from fem.fem25d import Fem25dSettings, Material, Receiver, SectionModel, compute_section_frf

REPO = Path(__file__).resolve().parent.parent
#: Six small bands of two frequencies each: seconds per band, long enough to be killed between.
#: SuperLU, because its results are the same bit for bit in every process; PARDISO (MKL) sums in
#: an order that depends on memory alignment, and the reduced basis carries that round-off to
#: about 1e-8 of the peak (measured: the second sweep in one process against the first).
SETTINGS = dict(study_margin_m=2.0, pml_thickness_m=1.5, pml_elements=3, max_distance_m=5.0, distance_step_m=1.0,
                band_upper_edges_hz=(6.0, 12.0, 18.0, 24.0, 30.0, 36.0), solver="superlu")
FREQUENCY = [4.0, 5.0, 10.0, 11.0, 16.0, 17.0, 22.0, 23.0, 28.0, 29.0, 34.0, 35.0]


def _model():
    return SectionModel.full_space(Material("soil", 250.0, 0.3, 1900.0, 0.02), receivers=(Receiver("r", 1.0, 0.0),))


_KILLED = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    from test_resume_cache import FREQUENCY, SETTINGS, _model
    from fem.fem25d import Fem25dSettings, compute_section_frf
    compute_section_frf(_model(), FREQUENCY, settings=Fem25dSettings(**SETTINGS), progress=False,
                        checkpoint_dir=sys.argv[2])
""")


@pytest.mark.slow
def test_2p5d_sweep_killed_by_sigkill_resumes_per_band_to_the_uninterrupted_result(tmp_path, caplog):
    folder = tmp_path / "bands"
    run = subprocess.Popen([sys.executable, "-c", _KILLED, str(Path(__file__).parent), str(folder)], cwd=REPO,
                           env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and run.poll() is None and len(list(folder.glob("band_*.npz"))) < 2:
        time.sleep(0.02)
    assert run.poll() is None, f"the sweep ended before it could be killed: {run.stderr.read()}"
    os.killpg(run.pid, signal.SIGKILL)
    run.wait()
    done = sorted(folder.glob("band_*.npz"))
    assert 2 <= len(done) < 6
    stamps = {p.name: p.stat().st_mtime_ns for p in done}
    settings = Fem25dSettings(**SETTINGS)
    with caplog.at_level(logging.INFO, logger="fem.fem25d.frf"):
        resumed = compute_section_frf(_model(), FREQUENCY, settings=settings, progress=False, checkpoint_dir=folder)
    assert f"resuming, {len(done)} of 6 bands already done" in caplog.text
    assert {p.name: p.stat().st_mtime_ns for p in done} == stamps  # kept, not redone
    assert len(list(folder.glob("band_*.npz"))) == 6 and not list(folder.glob(".*tmp*"))
    uninterrupted = compute_section_frf(_model(), FREQUENCY, settings=settings, progress=False)
    np.testing.assert_array_equal(resumed.invert_m_per_n, uninterrupted.invert_m_per_n)  # bit for bit
    np.testing.assert_array_equal(resumed.receiver_m_per_n, uninterrupted.receiver_m_per_n)
    np.testing.assert_array_equal(resumed.stats["solves"], uninterrupted.stats["solves"])
    assert [b["lower_hz"] for b in resumed.stats["bands"]] == [b["lower_hz"] for b in uninterrupted.stats["bands"]]
    # a damaged checkpoint is reported and its band solved again, to the same numbers
    damaged = done[0]
    damaged.write_bytes(damaged.read_bytes()[:100])
    with caplog.at_level(logging.WARNING, logger="fem.fem25d.frf"):
        again = compute_section_frf(_model(), FREQUENCY, settings=settings, progress=False, checkpoint_dir=folder)
    assert "is damaged" in caplog.text
    np.testing.assert_array_equal(again.invert_m_per_n, uninterrupted.invert_m_per_n)
    # another request (other settings) does not read these bands
    other = Fem25dSettings(**{**SETTINGS, "distance_step_m": 0.5})
    assert compute_section_frf(_model(), FREQUENCY[:2], settings=other, progress=False,
                               checkpoint_dir=folder).distance_m.size == 11


def _site():
    from coupling import load_site

    return load_site(REPO / "sites" / "turin_full_space.toml")  # a 2.5D site (the paper's full space)


def _fake_frf(site, *, n_frequencies=None, site_hash=None):
    from fem.settings import FemSettings

    f = FemSettings.from_site(site).frequencies_hz()[:n_frequencies]
    rng = np.random.default_rng(1)
    h = -1j * (1e-10 + 1e-11 * rng.random((f.size, 3)))
    return SoilFRF(frequency_hz=f, distance_m=np.array([0.0, 1.0, 2.0]), invert_m_per_n=h,
                   attrs={"model": "fem2.5d", **({} if site_hash is None else {"site_hash": site_hash})})


def test_a_cache_entry_of_another_request_is_not_used(tmp_path, caplog):
    from fem.soil_model import cached_soil_frf, read_cache_entry, request_key

    site = _site()
    key = request_key(site)
    entry = tmp_path / key / "frf.nc"
    entry.parent.mkdir()
    _fake_frf(site, n_frequencies=16, site_hash=key).to_netcdf(entry)  # 16 frequencies for a 300-frequency request
    with caplog.at_level(logging.WARNING):
        assert cached_soil_frf(site, cache_dir=tmp_path) is None
    assert "holds 16 frequencies" in caplog.text and "this request 300" in caplog.text
    _fake_frf(site, site_hash="0123456789abcdef").to_netcdf(entry)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        assert read_cache_entry(entry, key, _fake_frf(site).frequency_hz) is None
    assert "made for site hash 0123456789abcdef" in caplog.text
    _fake_frf(site, site_hash=key).to_netcdf(entry)
    assert cached_soil_frf(site, cache_dir=tmp_path) == entry


def test_two_runs_on_one_empty_cache_compute_once_and_the_second_reuses_it(tmp_path, monkeypatch, caplog):
    import fem.fem25d
    from fem.soil_model import compute_site_soil_frf

    site = _site()
    calls = []

    def slow_compute(site_, frequency_hz, **options):
        calls.append(options.get("checkpoint_dir"))
        time.sleep(1.5)
        return _fake_frf(site_)

    monkeypatch.setattr(fem.fem25d, "compute_soil_frf", slow_compute)
    results = {}

    def run(name):
        results[name] = compute_site_soil_frf(site, cache_dir=tmp_path, progress=False)

    with caplog.at_level(logging.INFO, logger="fem.soil_model"):
        first = threading.Thread(target=run, args=("first",))
        first.start()
        time.sleep(0.3)
        run("second")  # starts while the first computes: waits for it, then reads its result
        first.join()
    assert len(calls) == 1, "the second run must reuse the first's result"
    assert "waiting for process" in caplog.text and "cache hit" in caplog.text
    np.testing.assert_array_equal(results["first"].invert_m_per_n, results["second"].invert_m_per_n)
    assert calls[0] == tmp_path / results["first"].attrs["site_hash"] / "bands"  # resumable per band


def test_soil_frf_script_cache_hit_starts_no_dask_and_says_so(tmp_path):
    from fem.soil_model import request_key

    site = _site()
    cache = tmp_path / "frf"
    entry = cache / request_key(site) / "frf.nc"
    entry.parent.mkdir(parents=True)
    fake = _fake_frf(site, site_hash=request_key(site))
    fake = dataclasses.replace(fake, attrs={**fake.attrs, "method": "test"})
    fake.to_netcdf(entry)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, str(REPO / "scripts" / "soil_frf.py"), "--frf-cache-dir", str(cache),
                           "--site", str(REPO / "sites" / "turin_full_space.toml"),
                           "--out", str(tmp_path / "out" / "frf")], cwd=REPO, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "cache hit" in done.stderr + done.stdout
    assert "distributed" not in done.stderr and "Dask" not in done.stderr  # no cluster was started
    assert (tmp_path / "out" / "frf.nc").exists()
    assert time.perf_counter() - started < 120


# ------------------------------------------------- 3D reduced sweep: resumed per expansion point

#: The confined column of `test_fem_core` (P1, 40 elements, resonances at 18.7, 56 and 93 Hz):
#: with 3 vectors per point and a 1e-10 tolerance its 1-100 Hz sweep takes 5 expansion points.
COLUMN_SWEEP = dict(tolerance=1e-10, vectors_per_point=3)
COLUMN_FREQUENCY = np.arange(1.0, 101.0)

_KILLED_COLUMN = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[1])
    from test_resume_cache import COLUMN_FREQUENCY, COLUMN_SWEEP, _column
    from fem.fem3d.parallel import BasisCheckpoint
    from fem.fem3d.reduced import ReducedSweep
    problem, rhs, solver = _column()
    factor = solver.solve
    def slow(frequency_hz, b):  # a factorisation that takes as long as a big band's, nearly
        if solver._factored_at != frequency_hz:
            time.sleep(1.0)
        return factor(frequency_hz, b)
    solver.solve = slow
    ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, rhs, checkpoint=BasisCheckpoint(sys.argv[2]))
""")


def _column():
    from fem.fem3d.solvers import make_solver
    from test_fem_core import column

    problem, load, *_ = column(1, 40)
    return problem, problem.restrict(load).astype(complex), make_solver(problem, solver="superlu")


def _same_sweep(a, b):
    """Bit for bit: the expansion points, the basis, the coefficients and the residuals."""
    assert a.expansion_hz == b.expansion_hz
    assert len(a.blocks) == len(b.blocks)
    for x, y in zip(a.blocks, b.blocks):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    np.testing.assert_array_equal(a.residual, b.residual)


def test_reduced_sweep_killed_by_sigkill_resumes_from_its_last_expansion_point_bit_for_bit(tmp_path, caplog):
    from fem.fem3d.parallel import BasisCheckpoint
    from fem.fem3d.reduced import ReducedSweep

    problem, rhs, solver = _column()
    uninterrupted = ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, rhs)
    points = len(uninterrupted.expansion_hz)
    assert points >= 3  # a kill after the second point leaves work to resume
    folder = tmp_path / "chunk"
    run = subprocess.Popen([sys.executable, "-c", _KILLED_COLUMN, str(Path(__file__).parent), str(folder)], cwd=REPO,
                           env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and run.poll() is None and not (folder / "point_002.npz").exists():
        time.sleep(0.01)
    assert run.poll() is None, f"the sweep ended before it could be killed: {run.stderr.read()}"
    os.killpg(run.pid, signal.SIGKILL)  # in the 1 s "factorisation" of the third point
    run.wait()
    kept = sorted(folder.glob("point_*.npz"))
    assert [p.name for p in kept] == ["point_001.npz", "point_002.npz"]
    stamps = {p.name: p.stat().st_mtime_ns for p in kept}
    problem, rhs, solver = _column()
    with caplog.at_level(logging.INFO, logger="fem.fem3d.parallel"):
        resumed = ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, rhs,
                                                                      checkpoint=BasisCheckpoint(folder))
    assert "resuming from 2 expansion points" in caplog.text
    assert resumed.restored_points == 2 and solver.factorizations == points - 2  # the two are not factored again
    assert {p.name: p.stat().st_mtime_ns for p in kept} == stamps
    assert len(list(folder.glob("point_*.npz"))) == points and not list(folder.glob(".*tmp*"))
    _same_sweep(uninterrupted, resumed)


def test_a_damaged_or_foreign_basis_checkpoint_is_not_used(tmp_path, caplog):
    from fem.fem3d.parallel import BasisCheckpoint
    from fem.fem3d.reduced import ReducedSweep

    problem, rhs, solver = _column()
    folder = tmp_path / "chunk"
    full = ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, rhs, checkpoint=BasisCheckpoint(folder))
    points = len(full.expansion_hz)
    second = folder / "point_002.npz"
    data = bytearray(second.read_bytes())
    data[len(data) // 2] ^= 0xFF
    second.write_bytes(bytes(data))
    problem, rhs, solver = _column()
    with caplog.at_level(logging.INFO, logger="fem.fem3d.parallel"):
        again = ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, rhs,
                                                                    checkpoint=BasisCheckpoint(folder))
    assert "point_002.npz is damaged" in caplog.text and "resuming from 1 expansion points" in caplog.text
    assert again.restored_points == 1 and solver.factorizations == points - 1
    _same_sweep(full, again)
    # another load (another problem): its checkpoint is reported and every point solved again
    caplog.clear()
    problem, rhs, solver = _column()
    with caplog.at_level(logging.WARNING, logger="fem.fem3d.parallel"):
        other = ReducedSweep(problem, solver, **COLUMN_SWEEP).sweep(COLUMN_FREQUENCY, 2.0 * rhs,
                                                                    checkpoint=BasisCheckpoint(folder))
    assert "saved for another problem" in caplog.text and other.restored_points == 0
    assert solver.factorizations == len(other.expansion_hz)
