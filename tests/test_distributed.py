"""Dask distributed: parameter studies as tasks give the serial numbers; clients and options."""

import copy
import importlib.util
import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from coupling import sweep
from coupling.distributed import dask_client, local_workers

REPO = Path(__file__).resolve().parents[1]
SITE = tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text())
SITE["prediction"]["sample_rate_hz"] = 256.0

_spec = importlib.util.spec_from_file_location("predict_site", REPO / "scripts" / "predict_site.py")
predict_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predict_site)


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def soil():
    from coupling import CouplingSite

    frequency = np.arange(5.0, 81.0, 5.0)
    return predict_site.stokes_soil_for_site(SITE, CouplingSite.from_site(SITE), frequency,
                                             distance_step_m=0.5, progress=False)


def _stokes_for(site):  # a soil model that follows the swept setting (module level: picklable)
    from coupling import CouplingSite

    return predict_site.stokes_soil_for_site(site, CouplingSite.from_site(site),
                                             np.arange(5.0, 81.0, 5.0), distance_step_m=0.5,
                                             progress=False)


# Workers run their BLAS single-threaded (Dask's nanny sets MKL_NUM_THREADS=1), this process may
# not: sums are then added in another order, which changes the last bits and nothing else.
ROUND_OFF = 1e-12


def _same(serial, distributed):
    assert len(serial) == len(distributed)
    for a, b in zip(serial, distributed):
        name = a.receivers[0]
        np.testing.assert_allclose(b.coupled.pad_force_n_per_m, a.coupled.pad_force_n_per_m, rtol=ROUND_OFF)
        velocity = a.passages[name].velocity_m_s
        np.testing.assert_allclose(b.passages[name].velocity_m_s, velocity, rtol=0,
                                   atol=ROUND_OFF * np.abs(velocity).max())
        np.testing.assert_allclose(b.metrics[name].bands.level_db, a.metrics[name].bands.level_db,
                                   rtol=ROUND_OFF)


def _same_csv(a: Path, b: Path):
    assert a.read_text().splitlines()[0] == b.read_text().splitlines()[0]
    np.testing.assert_allclose(np.loadtxt(b, delimiter=",", skiprows=1),
                               np.loadtxt(a, delimiter=",", skiprows=1), rtol=1e-8)


@pytest.mark.parametrize("spec", ["operation.speed_m_s=8,10,12",
                                  "soil.layers[0].shear_wave_speed_m_s=300,400"])
def test_sweep_on_dask_equals_the_serial_sweep(client, soil, tmp_path, spec):
    study = sweep.parse_sweep(spec, SITE)
    options = dict(soil_for=_stokes_for, duration_s=4.0, progress=False, figures=False)
    serial = sweep.run_sweep(SITE, study, soil, tmp_path / "serial", **options)
    distributed = sweep.run_sweep(SITE, study, soil, tmp_path / "dask", client=client, **options)
    _same(serial, distributed)
    for name in ("band_levels.csv", "insertion_gain.csv", "sweep.csv"):
        _same_csv(tmp_path / "serial" / name, tmp_path / "dask" / name)
    manifest = (tmp_path / "dask" / "SHA256SUMS").read_text()
    assert all(name in manifest for name in ("sweep.csv", "report.md"))


def test_the_base_soil_travels_once_per_worker(client, soil, tmp_path, monkeypatch):
    """Scattered with broadcast: one copy on each worker, whatever the number of values."""
    # Keep the scattered futures alive: once run_sweep drops its own, the scheduler releases the
    # replicas asynchronously, and counting them afterwards would race with that release. The
    # scheduler's active memory manager (its ReduceReplicas policy, on by default) also drops,
    # every 2 s, each replica that no waiting task needs: once the sweep is done that is all copies
    # but one, so it is paused until they are counted (a CI run counted one copy of two).
    scattered = []
    scatter = client.scatter

    def recording_scatter(*args, **kwargs):
        future = scatter(*args, **kwargs)
        scattered.append(future)
        return future

    monkeypatch.setattr(client, "scatter", recording_scatter)
    study = sweep.parse_sweep("roughness.sncf_a=1e-6,2e-6,3e-6,4e-6", SITE)
    client.amm.stop()
    try:
        sweep.run_sweep(SITE, study, soil, tmp_path, duration_s=4.0, progress=False, figures=False,
                        client=client)
        assert len(scattered) == 1, scattered  # once for the whole study, not once per value
        holders = client.who_has(scattered)
    finally:
        client.amm.start()
    soil_keys = [k for k in holders if "SoilFRF" in str(k)]
    assert soil_keys, holders
    assert all(len(holders[k]) == len(client.scheduler_info()["workers"]) for k in soil_keys)


def test_main_job_sweep_on_a_local_cluster_matches_serial(tmp_path):
    site = tmp_path / "small.toml"
    site.write_text((REPO / "sites" / "turin_full_space.toml").read_text().replace("sample_rate_hz = 1024.0",
                                                                         "sample_rate_hz = 256.0"))
    small = ["--site", str(site), "--soil", "stokes", "--no-figures", "--sweep", "roughness.sncf_a=1e-6,4e-6",
             "--frequency-min-hz", "5", "--frequency-max-hz", "60", "--frequency-step-hz", "5",
             "--distance-step-m", "0.5", "--duration-s", "4", "--quiet"]
    assert predict_site.main([*small, "--out", str(tmp_path / "serial"), "--workers", "0"]) == 0
    assert predict_site.main([*small, "--out", str(tmp_path / "dask"), "--workers", "2"]) == 0
    for name in ("band_levels.csv", "insertion_gain.csv", "sweep.csv"):
        _same_csv(tmp_path / "serial" / "sweep_roughness_sncf_a" / name,
                  tmp_path / "dask" / "sweep_roughness_sncf_a" / name)


def test_client_options_are_checked(tmp_path):
    assert local_workers() >= 1
    with pytest.raises(ValueError, match=r"workers must be an integer >= 1, got 0"):
        with dask_client(workers=0):
            pass
    with pytest.raises(ValueError, match="cannot be combined with scheduler='tcp://127.0.0.1:1'"):
        with dask_client("tcp://127.0.0.1:1", workers=2):
            pass
    with pytest.raises(ValueError, match=r"scheduler must be an address such as 'tcp://host:8786'"):
        with dask_client(str(tmp_path / "no-such-file")):
            pass


def test_existing_scheduler_by_address_and_by_file(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        with dask_client(cluster.scheduler_address) as c:
            assert c.submit(sum, [1, 2]).result() == 3
        scheduler_file = tmp_path / "scheduler.json"
        import json

        scheduler_file.write_text(json.dumps({"address": cluster.scheduler_address}))
        with dask_client(scheduler_file) as c:
            assert len(c.scheduler_info()["workers"]) == 1


# ------------------------------------------------------------------------------ FEM sweeps on Dask

def tiny_fem_site(*, sweep="reduced", reuse_iterations=0):
    """Turin's file on a small tunnel (1 m radius, 1.5 m study area, 2 m long): one band, 20-60 Hz.

    The reduced sweep by default (deterministic within a chunk). The per-frequency sweep runs
    without factorisation reuse unless asked: whether PARDISO reuses a factor depends on measured
    times (`fem.fem3d.solvers.PardisoSolver`), so with reuse two runs agree to the GMRES tolerance only.
    """
    site = copy.deepcopy(tomllib.loads((REPO / "sites" / "turin_full_space.toml").read_text()))
    site["tunnel"].update(inner_radius_m=1.0, lining_thickness_m=0.5)
    site["model"].update(study_radial_m=1.5, study_length_m=2.0, absorbing_thickness_m=1.5)
    site["mesh"]["element_order"] = 1  # P1: the small test model (Turin itself uses P2)
    site["receivers"][0].update(x_m=0.6, y_m=-0.8)
    site["fem"].update(frequency_min_hz=20.0, frequency_max_hz=60.0, frequency_step_hz=4.0, bands_hz=[60.0],
                       sweep=sweep, reuse_iterations=reuse_iterations)
    return site


@pytest.fixture(scope="module")
def fem_serial(tmp_path_factory):
    from fem.fem3d.sweep import compute_soil_frf

    mesh_cache = tmp_path_factory.mktemp("mesh")
    site = tiny_fem_site()
    frf = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False, chunk_frequencies=3)
    return site, frf, mesh_cache


def _same_frf(a, b, tolerance=1e-11):
    """Equal to round-off (PARDISO with 1 or 2 threads sums in another order), relative to the peak."""
    for x, y in ((a.invert_m_per_n, b.invert_m_per_n), (a.receiver_m_per_n, b.receiver_m_per_n)):
        np.testing.assert_allclose(y, x, rtol=0, atol=tolerance * np.abs(x).max())


def test_fem_sweep_on_dask_equals_serial_and_models_are_built_once_per_worker(client, fem_serial):
    from fem.fem3d.sweep import compute_soil_frf

    site, serial, mesh_cache = fem_serial
    distributed = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False,
                                   chunk_frequencies=3, client=client)
    _same_frf(serial, distributed)
    (timing,) = json.loads(distributed.attrs["timings"]).values()
    assert timing["chunks"] == 4  # 11 frequencies in chunks of 3
    assert 1 <= len(timing["build_s"]) <= 2  # assembled once per worker, not once per chunk


_KILLED_SWEEP = textwrap.dedent("""
    import sys, json
    sys.path.insert(0, sys.argv[1])
    from test_distributed import tiny_fem_site
    from fem.fem3d.sweep import compute_soil_frf
    site = tiny_fem_site()
    site["fem"]["frequency_step_hz"] = 1.0  # 41 frequencies: long enough to be killed in the middle
    if sys.argv[4] == "dask":
        from coupling.distributed import dask_client
        with dask_client(workers=2) as client:
            compute_soil_frf(site, cache_dir=sys.argv[2], mesh_cache_dir=sys.argv[3], progress=False,
                             chunk_frequencies=3, client=client)
    else:
        compute_soil_frf(site, cache_dir=sys.argv[2], mesh_cache_dir=sys.argv[3], progress=False,
                         chunk_frequencies=3)
""")


@pytest.mark.parametrize("mode", ["serial", pytest.param("dask", marks=pytest.mark.slow)])  # ~110 s each
def test_sweep_killed_by_sigkill_resumes_to_the_uninterrupted_result(fem_serial, tmp_path, mode):
    from fem.fem3d.sweep import compute_soil_frf, request_key

    site, _, mesh_cache = fem_serial
    site = copy.deepcopy(site)
    site["fem"]["frequency_step_hz"] = 1.0
    cache = tmp_path / "frf"
    folder = cache / request_key(site)
    run = subprocess.Popen([sys.executable, "-c", _KILLED_SWEEP, str(Path(__file__).parent), str(cache),
                            str(mesh_cache), mode], cwd=REPO, start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and run.poll() is None and len(list(folder.glob("f_*.npz"))) < 6:
        time.sleep(0.02)
    assert run.poll() is None, f"the sweep ended before it could be killed: {run.stderr.read()}"
    os.killpg(run.pid, signal.SIGKILL)  # the script and, in dask mode, its scheduler and workers
    run.wait()
    done = sorted(folder.glob("f_*.npz"))
    assert 6 <= len(done) < 41 and not (folder / "frf.nc").exists()
    stamps = {p.name: p.stat().st_mtime_ns for p in done}
    resumed = compute_soil_frf(site, cache_dir=cache, mesh_cache_dir=mesh_cache, progress=False,
                               chunk_frequencies=3)
    assert {p.name: p.stat().st_mtime_ns for p in done} == stamps  # what was done is kept, not redone
    assert not list(folder.glob(".*tmp*"))  # no temporary file left behind by the kill is read or kept
    assert not (folder / "chunks").exists()  # the chunks' kept bases are removed with the sweep done
    uninterrupted = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False,
                                     chunk_frequencies=3)
    _same_frf(uninterrupted, resumed)


class _Stop(Exception):
    """Stands for a kill right after a chunk's first expansion point was kept."""


def test_a_reduced_chunk_interrupted_after_an_expansion_point_resumes_from_its_kept_basis(fem_serial, tmp_path,
                                                                                          monkeypatch):
    """The sweep's wiring of `fem.fem3d.parallel.BasisCheckpoint` (the bit-for-bit kill -9 test of the
    checkpoint itself is `tests/test_resume_cache.py`): stopped when the second chunk's basis is
    kept, the next run takes that basis instead of factoring again, and gives the serial numbers."""
    from fem.fem3d import parallel
    from fem.fem3d.sweep import compute_soil_frf, request_key

    site, serial, mesh_cache = fem_serial
    folder = tmp_path / request_key(site)
    store = parallel.BasisCheckpoint.store

    def stop_in_the_second_chunk(self, blocks, reduced, expansion_hz):
        store(self, blocks, reduced, expansion_hz)
        if len(list(folder.glob("f_*.npz"))) == 3:  # the first chunk is written, the second has a point
            raise _Stop

    monkeypatch.setattr(parallel.BasisCheckpoint, "store", stop_in_the_second_chunk)
    with pytest.raises(_Stop):
        compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False, chunk_frequencies=3)
    (kept,) = (folder / "chunks").iterdir()  # the first chunk's basis went with its frequencies
    assert [p.name for p in kept.glob("point_*.npz")] == ["point_001.npz"]
    monkeypatch.setattr(parallel.BasisCheckpoint, "store", store)
    resumed = compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False,
                               chunk_frequencies=3)
    (timing,) = json.loads(resumed.attrs["timings"]).values()
    assert timing["chunks"] == 3 and timing["restored_points"] == 1
    assert not (folder / "chunks").exists() and (folder / "frf.nc").exists()
    _same_frf(serial, resumed)


def test_killing_a_dask_worker_mid_sweep_changes_nothing(client, fem_serial, tmp_path):
    import threading

    from fem.fem3d.sweep import compute_soil_frf, request_key

    site, serial, mesh_cache = fem_serial
    folder = tmp_path / request_key(site)
    outcome = {}

    def sweep():
        outcome["frf"] = compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False,
                                          chunk_frequencies=3, client=client)

    thread = threading.Thread(target=sweep)
    thread.start()
    while thread.is_alive() and not list(folder.glob("f_*.npz")):
        time.sleep(0.02)
    victim = next(iter(client.run(os.getpid).values()))
    os.kill(victim, signal.SIGKILL)  # its nanny restarts it; the scheduler reruns its task elsewhere
    thread.join(timeout=300)
    assert "frf" in outcome
    assert victim not in client.run(os.getpid).values()
    _same_frf(serial, outcome["frf"])


def test_fem_memory_guard_refuses_before_assembly(fem_serial, tmp_path):
    from fem.memory import InsufficientMemoryError
    from fem.fem3d.sweep import compute_soil_frf

    site, _, mesh_cache = fem_serial
    with pytest.raises(InsufficientMemoryError, match=r"the FEM band <= 60 Hz \(.* nodes, about .* dofs, solver "
                                                      r"\w+\) needs about .* GB, more than the memory limit of 0.0 GB"
                                                      r".*a Dask worker with at least 1 GB that declares it.*"
                                                      r"\[fem\] model = \"fem2.5d\".*lower fem.frequency_max_hz"):
        compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False,
                         memory_limit_bytes=1e6)


def test_damaged_fem_checkpoint_and_cached_dataset_are_recomputed(fem_serial, tmp_path, caplog):
    from fem.fem3d.sweep import compute_soil_frf, request_key

    site, serial, mesh_cache = fem_serial
    compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False, chunk_frequencies=3)
    folder = tmp_path / request_key(site)
    (folder / "frf.nc").write_bytes((folder / "frf.nc").read_bytes()[:1000])  # truncated
    checkpoint = sorted(folder.glob("f_*.npz"))[0]
    data = bytearray(checkpoint.read_bytes())
    data[len(data) // 2] ^= 0xFF
    checkpoint.write_bytes(bytes(data))
    with caplog.at_level(logging.WARNING):
        again = compute_soil_frf(site, cache_dir=tmp_path, mesh_cache_dir=mesh_cache, progress=False,
                                 chunk_frequencies=3)
    assert "frf.nc is damaged" in caplog.text and f"{checkpoint.name} is damaged" in caplog.text
    _same_frf(serial, again)


def test_with_factorisation_reuse_dask_and_serial_agree_to_the_gmres_tolerance(client, fem_serial):
    from fem.fem3d.sweep import compute_soil_frf

    _, _, mesh_cache = fem_serial
    site = tiny_fem_site(sweep="per_frequency", reuse_iterations=30)
    runs = [compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False, chunk_frequencies=3,
                             client=c) for c in (None, client)]
    _same_frf(*runs, tolerance=1e-7)  # GMRES stops at a relative residual of 1e-8


# ---------------------------------------------------------------------------- routing bands by memory

def _memory_cluster(*memory_bytes):
    """A local cluster of single-threaded worker processes, each declaring its MEMORY resource."""
    from distributed import Nanny, Scheduler, SpecCluster

    workers = {f"w{i}": {"cls": Nanny, "options": {"nthreads": 1, "resources": {"MEMORY": m}}}
               for i, m in enumerate(memory_bytes)}
    return SpecCluster(workers=workers, scheduler={"cls": Scheduler, "options": {"dashboard_address": ":0"}})


@pytest.mark.slow  # two worker processes solve six frequencies of the tiny band: 100 s on the shared machine
def test_a_band_runs_only_on_the_worker_that_declares_the_memory_it_needs(fem_serial):
    """Two workers, 1 MB and 1 TB declared: every chunk of the tiny band goes to the big one, and
    gives the serial numbers."""
    from distributed import Client

    from fem.fem3d.sweep import compute_soil_frf

    site, serial, mesh_cache = fem_serial
    with _memory_cluster(1e6, 1e12) as cluster, Client(cluster) as c:
        resources = {address: info["resources"]["MEMORY"]
                     for address, info in c.scheduler_info(n_workers=-1)["workers"].items()}
        big = max(resources, key=resources.get)
        first = serial.frequency_hz[:6]  # the serial run's first two chunks
        routed = compute_soil_frf(site, cache_dir=None, mesh_cache_dir=mesh_cache, progress=False,
                                  chunk_frequencies=3, client=c, frequencies_hz=first)
    (timing,) = json.loads(routed.attrs["timings"]).values()
    assert timing["chunks"] == 2 and timing["workers"] == big
    np.testing.assert_allclose(routed.invert_m_per_n, serial.invert_m_per_n[:6], rtol=0,
                               atol=1e-11 * np.abs(serial.invert_m_per_n).max())


class _StubClient:
    """What `fem.fem3d.parallel.band_resources` reads of a client: the scheduler's view of its workers."""

    def __init__(self, workers):
        self.workers = workers

    def scheduler_info(self, n_workers=5):
        return {"workers": self.workers}


def _tiny_band(fem_serial):
    import mesh as mesh_pkg
    from fem.fem3d.parallel import BandJob
    from fem.settings import FemSettings

    site, _, mesh_cache = fem_serial
    domain = mesh_pkg.TunnelDomain.from_site(site)
    band_mesh = mesh_pkg.build(domain, 60.0, settings=mesh_pkg.MeshSettings.from_site(site), band_min_hz=20.0,
                               cache_dir=mesh_cache)
    settings = FemSettings.from_site(site)
    job = BandJob(key="tiny", f_max_hz=60.0, order=1, damping=settings.damping_model, solver="pardiso",
                  precision="double", reuse_iterations=0, distance_m=np.array([0.0]), footprint_length_m=0.2,
                  footprint_width_m=0.3, receiver_xy_m=np.zeros((0, 2)))
    return job, band_mesh


def test_band_resources_state_the_estimate_and_refuse_what_no_worker_holds(fem_serial):
    from fem.memory import InsufficientMemoryError
    from fem.fem3d.parallel import band_memory, band_resources

    job, band_mesh = _tiny_band(fem_serial)
    _, dofs, required = band_memory(job, band_mesh, 1e12)
    assert dofs == 3 * band_mesh.skfem.nvertices
    declared = {"tcp://a:1": {"resources": {"MEMORY": 0.5 * required}, "memory_limit": 4e9},
                "tcp://b:1": {"resources": {"MEMORY": 2.0 * required}, "memory_limit": 4e9},
                "tcp://c:1": {"resources": {}, "memory_limit": 64e9}}
    assert band_resources(job, band_mesh, _StubClient(declared)) == {"MEMORY": required}
    small = {k: v for k, v in declared.items() if k != "tcp://b:1"}
    gigabytes = max(1, int(np.ceil(required / 1e9)))
    with pytest.raises(InsufficientMemoryError,
                       match=rf"needs about {required / 1e9:.1f} GB, more than any Dask worker declares: the "
                             rf"largest MEMORY resource of the 1 workers that declare one is "
                             rf"{0.5 * required / 1e9:.1f} GB \(of 2 workers\); run it on a Dask worker with at "
                             rf"least {gigabytes} GB .*--resources MEMORY={gigabytes}e9.*fem2.5d"):
        band_resources(job, band_mesh, _StubClient(small))
    # no worker declares MEMORY: no resource, checked against the largest Dask memory limit
    undeclared = {"tcp://a:1": {"resources": {}, "memory_limit": 2.0 * required}}
    assert band_resources(job, band_mesh, _StubClient(undeclared)) is None
    undeclared["tcp://a:1"]["memory_limit"] = 0.5 * required
    with pytest.raises(InsufficientMemoryError, match="more than the memory limit .*fem2.5d"):
        band_resources(job, band_mesh, _StubClient(undeclared))


def test_local_cluster_workers_declare_their_memory_limit():
    with dask_client(workers=1, memory_limit=3e9) as c:
        (info,) = c.scheduler_info(n_workers=-1)["workers"].values()
    assert info["resources"] == {"MEMORY": 3e9} and info["memory_limit"] == 3e9


def _page_faults_of_repeated_allocations(repeats=40, megabytes=16):
    """Minor page faults of allocating, filling and freeing the same large array ``repeats`` times."""
    import resource

    import numpy as np

    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeats):
        a = np.empty(megabytes * 2**20 // 8)
        a.fill(1.0)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def test_local_workers_keep_glibc_dynamic_mmap_threshold(client):
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_, which makes glibc map and fault every large array
    # afresh (a 2.5D band 2.3x slower, coupling.distributed.UNSET_WORKER_ENVIRONMENT)
    environments = client.run(lambda: dict(os.environ))
    for environment in environments.values():
        assert "MALLOC_TRIM_THRESHOLD_" not in environment
        assert environment.get("OMP_NUM_THREADS") == "1"  # the rest of Dask's worker environment stays
    # from glibc's heap the array's pages are faulted in once; mapped afresh, they are faulted in
    # on every one of the 40 allocations (measured here: 907 faults, and 20,800 with Dask's
    # MALLOC_TRIM_THRESHOLD_)
    pages = 16 * 2**20 // 4096
    for faults in client.run(_page_faults_of_repeated_allocations).values():
        assert faults < 2 * pages, (faults, pages)
