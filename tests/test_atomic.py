"""Nothing lost: result files are written atomically with checksums; damage is detected, reported
and recomputed, never read as data; two writers of one cache entry leave one whole entry."""

import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import mesh
from coupling.soil_frf import CorruptFileError, SoilFRF
from mesh import cache as mesh_cache
from mesh.atomic import atomic_path

REPO = Path(__file__).resolve().parents[1]


def _frf(scale=1.0) -> SoilFRF:
    f = np.array([1.0, 2.0, 3.0])
    d = np.array([0.0, 0.5, 1.0, 1.5])
    rng = np.random.default_rng(0)
    invert = scale * (rng.normal(size=(3, 4)) + 1j * rng.normal(size=(3, 4)))
    receiver = scale * (rng.normal(size=(3, 1, 4)) + 1j * rng.normal(size=(3, 1, 4)))
    return SoilFRF(frequency_hz=f, distance_m=d, invert_m_per_n=invert, receiver_names=("r",),
                   receiver_xy_m=[[0.5, -3.3]], receiver_m_per_n=receiver, attrs={"model": "test"})


def _flip_byte(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def test_atomic_path_leaves_the_old_file_on_failure(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as temporary:
            temporary.write_text("half a fi")
            raise RuntimeError("killed mid-write")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]  # no temporary left
    with atomic_path(target) as temporary:
        assert temporary.suffix == ".csv" and temporary.parent == tmp_path
        temporary.write_text("new\n")
    assert target.read_text() == "new\n" and len(list(tmp_path.iterdir())) == 1


def test_netcdf_carries_its_checksum_and_round_trips(tmp_path):
    frf = _frf()
    frf.to_netcdf(tmp_path / "frf.nc")
    back = SoilFRF.from_netcdf(tmp_path / "frf.nc")
    assert back.attrs == frf.attrs  # the checksum is checked, not handed back as provenance
    np.testing.assert_array_equal(back.invert_m_per_n, frf.invert_m_per_n)
    import xarray as xr

    with xr.open_dataset(tmp_path / "frf.nc", engine="h5netcdf") as ds:
        assert len(ds.attrs["sha256"]) == 64


def test_netcdf_with_changed_data_is_refused(tmp_path):
    import xarray as xr

    path = tmp_path / "frf.nc"
    _frf().to_netcdf(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    ds["invert_re"][0, 1] += 1e-12  # one value changed, the stored checksum kept
    ds.to_netcdf(tmp_path / "changed.nc", engine="h5netcdf")
    with pytest.raises(CorruptFileError, match=r"changed\.nc: the data do not match their SHA-256"):
        SoilFRF.from_netcdf(tmp_path / "changed.nc")


def test_truncated_netcdf_is_refused(tmp_path):
    path = tmp_path / "frf.nc"
    _frf().to_netcdf(path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(CorruptFileError, match="not a readable SoilFRF netCDF file"):
        SoilFRF.from_netcdf(path)
    with pytest.raises(FileNotFoundError):
        SoilFRF.from_netcdf(tmp_path / "absent.nc")


def test_csv_sidecar_checksum(tmp_path):
    path = tmp_path / "frf.csv"
    _frf().to_csv(path)
    sidecar = tmp_path / "frf.csv.sha256"
    assert sidecar.read_text().split() == [mesh.atomic.file_digest(path), "frf.csv"]
    SoilFRF.from_csv(path)
    text = path.read_text()
    path.write_text(text[:-2] + ("2" if text[-2] == "1" else "1") + "\n")  # one digit changed
    with pytest.raises(CorruptFileError, match=r"frf\.csv: does not match its checksum frf\.csv\.sha256"):
        SoilFRF.from_csv(path)
    sidecar.unlink()  # a CSV without a checksum (a user's file) is read as it is
    assert SoilFRF.from_csv(path).frequency_hz.size == 3


# ---------------------------------------------------------------------------- mesh cache

DOMAIN = mesh.FullSpaceDomain(mesh.Material("soil", 2e8, 0.3, 2000.0, 0.03), study_radius_m=1.0,
                              absorbing_thickness_m=1.0)


def test_damaged_mesh_cache_entry_is_reported_and_rebuilt(tmp_path, caplog):
    first = mesh.build_full_space(DOMAIN, 40.0, cache_dir=tmp_path)
    folder = first.path.parent
    assert mesh_cache.verify(folder) is None
    assert (folder / "SHA256SUMS").read_text().count("  ") == 2
    _flip_byte(folder / "mesh.msh", (folder / "mesh.msh").stat().st_size // 2)
    assert "mesh.msh does not match" in mesh_cache.verify(folder)
    with caplog.at_level(logging.WARNING, logger="mesh.cache"):
        again = mesh.build_full_space(DOMAIN, 40.0, cache_dir=tmp_path)
    assert "is damaged (mesh.msh does not match its SHA-256" in caplog.text
    assert not again.report.cached  # meshed again, not read
    assert mesh_cache.verify(folder) is None
    assert again.skfem.nelements == first.skfem.nelements
    truncated = folder / "report.json"
    truncated.write_text(truncated.read_text()[:10])
    assert mesh_cache.lookup(tmp_path, again.report.key) is None and not folder.exists()


def test_entry_from_before_the_checksums_is_adopted(tmp_path):
    built = mesh.build_full_space(DOMAIN, 40.0, cache_dir=tmp_path)
    (built.path.parent / "SHA256SUMS").unlink()
    assert mesh_cache.lookup(tmp_path, built.report.key) == built.path.parent
    assert (built.path.parent / "SHA256SUMS").exists()


_WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import mesh
    start = Path(sys.argv[2])
    while not start.exists():
        time.sleep(0.01)
    domain = mesh.FullSpaceDomain(mesh.Material("soil", 2e8, 0.3, 2000.0, 0.03), study_radius_m=1.0,
                                  absorbing_thickness_m=1.0)
    tm = mesh.build_full_space(domain, 60.0, cache_dir=sys.argv[1])
    print(tm.report.cached, tm.skfem.nelements)
""")


def test_two_processes_storing_the_same_mesh_entry(tmp_path):
    cache, start = tmp_path / "cache", tmp_path / "go"
    runs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(cache), str(start)], cwd=REPO,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    start.touch()  # both mesh at the same moment and race to store the entry
    outputs = [run.communicate(timeout=120) for run in runs]
    assert [run.returncode for run in runs] == [0, 0], [err for _, err in outputs]
    entries = list(cache.iterdir())
    assert len(entries) == 1, entries  # one entry, no staging or damaged directories left over
    assert mesh_cache.verify(entries[0]) is None
    counts = {out.split()[1] for out, _ in outputs}
    assert len(counts) == 1
    reread = mesh.build_full_space(DOMAIN, 60.0, cache_dir=cache)
    assert reread.report.cached and str(reread.skfem.nelements) in counts


_NETCDF_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    sys.path.insert(0, sys.argv[3])
    from test_atomic import _frf
    frf = _frf(float(sys.argv[2]))
    for _ in range(15):
        frf.to_netcdf(sys.argv[1])
""")


def test_two_processes_writing_one_netcdf_leave_one_whole_file(tmp_path):
    path = tmp_path / "frf.nc"
    runs = [subprocess.Popen([sys.executable, "-c", _NETCDF_WRITER, str(path), scale,
                              str(Path(__file__).parent)], cwd=REPO, stderr=subprocess.PIPE, text=True)
            for scale in ("1.0", "2.0")]
    seen = set()
    while any(run.poll() is None for run in runs):
        if path.exists():  # a reader during the writes sees one whole file or the other
            seen.add(float(np.abs(SoilFRF.from_netcdf(path).invert_m_per_n[0, 0])))
    assert [run.wait() for run in runs] == [0, 0], [run.stderr.read() for run in runs]
    final = SoilFRF.from_netcdf(path)
    reference = {abs(_frf(s).invert_m_per_n[0, 0]) for s in (1.0, 2.0)}
    assert abs(final.invert_m_per_n[0, 0]) in reference and seen <= reference
    assert [p.name for p in tmp_path.iterdir()] == ["frf.nc"]


def test_a_dataset_is_written_while_a_dask_client_is_the_default_scheduler(tmp_path):
    """xarray guards netCDF writes with a distributed lock named after the target while a client
    is active; the in-memory build must not ask for one (it failed at the end of a 2.5D sweep)."""
    distributed = pytest.importorskip("distributed")
    frf = SoilFRF(frequency_hz=np.array([1.0, 2.0]), distance_m=np.array([0.0, 1.0]),
                  invert_m_per_n=np.array([[1e-9 - 1e-10j, 5e-10 - 1e-10j]] * 2),
                  receiver_names=(), receiver_xy_m=np.zeros((0, 2)),
                  receiver_m_per_n=np.zeros((2, 0, 2), dtype=complex), attrs={"model": "csv"})
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1,
                            dashboard_address=":0"):
        frf.to_netcdf(tmp_path / "frf.nc")
    back = SoilFRF.from_netcdf(tmp_path / "frf.nc")
    np.testing.assert_array_equal(back.invert_m_per_n, frf.invert_m_per_n)
