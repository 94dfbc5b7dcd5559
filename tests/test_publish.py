"""A run publishes its outputs as a whole: Ctrl-C, a failed write or a full disk leave the output
folder exactly as it was (issue 17, "Results that look complete but are not")."""

import hashlib
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from coupling._atomic import MANIFEST, staged_folder, write_manifest

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "scripts" / "predict_site.py"
#: A quick analytic run (a few seconds): 3 frequencies, no figures.
QUICK = ["--site", str(REPO / "sites" / "turin_full_space.toml"), "--soil", "stokes", "--frequency-min-hz", "20", "--frequency-max-hz", "60",
         "--frequency-step-hz", "20", "--no-figures", "--quiet"]


def _snapshot(folder: Path) -> dict:
    """Relative path -> SHA-256 of every file under ``folder`` (and nothing beside it)."""
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _env():
    return {**os.environ, "PYTHONPATH": str(REPO)}


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """The folder of a finished run, plus a file no run writes (a shipped dataset, say)."""
    folder = tmp_path_factory.mktemp("finished") / "X"
    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(folder), *QUICK],
                          capture_output=True, text=True, cwd=REPO, env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    (folder / "kept.txt").write_text("a file no run writes (a shipped dataset, say)\n")
    return folder


def _earlier_run(finished: Path, folder: Path) -> dict:
    shutil.copytree(finished, folder)
    return _snapshot(folder)


def test_a_failed_body_leaves_the_target_as_it_was(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "report.md").write_text("old report\n")
    write_manifest(target, [target / "report.md"])
    before = _snapshot(target)
    with pytest.raises(KeyboardInterrupt):
        with staged_folder(target) as stage:
            (stage / "report.md").write_text("new report\n")
            raise KeyboardInterrupt
    assert _snapshot(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left


def test_publication_replaces_listed_files_keeps_unlisted_ones_and_removes_stale_stages(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    for name in ("a.csv", "gone.csv", "report.md"):
        (target / name).write_text(f"old {name}\n")
    (target / "shipped.nc").write_text("not an output of a run\n")
    write_manifest(target, [target / n for n in ("a.csv", "gone.csv", "report.md")])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.partial-{dead.pid}-deadbeef"
    stale.mkdir()
    (stale / "a.csv").write_text("half")
    with staged_folder(target) as stage:
        (stage / "a.csv").write_text("new a\n")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.csv").write_text("new b\n")
        (stage / "report.md").write_text("new report\n")
        write_manifest(stage, [stage / "a.csv", stage / "sub" / "b.csv", stage / "report.md"])
    assert sorted(_snapshot(target)) == [MANIFEST, "a.csv", "report.md", "shipped.nc", "sub/b.csv"]
    assert (target / "a.csv").read_text() == "new a\n"
    assert (target / "shipped.nc").read_text() == "not an output of a run\n"
    check = subprocess.run(["sha256sum", "-c", MANIFEST], cwd=target, capture_output=True, text=True)
    assert check.returncode == 0, check.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("limit_kib", [10, pytest.param(60, marks=pytest.mark.slow)])
def test_a_full_disk_exits_cleanly_names_the_file_and_leaves_the_folder(finished, tmp_path, limit_kib):
    folder = tmp_path / "X"
    before = _earlier_run(finished, folder)

    def small_files():  # ulimit -f: writes beyond the limit fail with EFBIG (Python ignores SIGXFSZ)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_kib * 1024, limit_kib * 1024))

    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(folder), *QUICK],
                          capture_output=True, text=True, cwd=REPO, env=_env(), timeout=300,
                          preexec_fn=small_files)
    assert done.returncode == 2, (done.returncode, done.stderr)  # an error, not a crash (139)
    last = done.stderr.strip().splitlines()[-1]
    assert "cannot write " + str(folder) in last and "left as it was" in last and "Traceback" not in done.stderr
    assert _snapshot(folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"]


def test_ctrl_c_ends_with_one_line_and_leaves_the_folder(finished, tmp_path):
    folder = tmp_path / "X"
    before = _earlier_run(finished, folder)
    # Ctrl-C pressed once the data files are written, as the report starts (a deterministic moment).
    code = textwrap.dedent(f"""
        import sys
        sys.argv[0] = {str(SCRIPT)!r}
        sys.path.insert(0, {str(REPO / 'scripts')!r})
        import predict_site
        from coupling import prediction
        def press_ctrl_c(result, out, **options):
            assert (out / "forces.csv").exists()
            raise KeyboardInterrupt
        prediction.write_report = press_ctrl_c
        sys.exit(predict_site.main(["--out", {str(folder)!r}] + {QUICK!r}))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                          env=_env(), timeout=300)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines() == [f"predict_site.py: interrupted; {folder} is left as it was"]
    assert _snapshot(folder) == before


@pytest.mark.slow
def test_sigint_during_a_real_run_leaves_the_folder(finished, tmp_path):
    folder = tmp_path / "X"
    before = _earlier_run(finished, folder)
    run = subprocess.Popen([sys.executable, str(SCRIPT), "--out", str(folder), *QUICK[:-2]],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=_env(),
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for line in run.stderr:  # interrupt once the soil is known, i.e. mid-run
        if line.startswith("soil:"):
            break
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=300)
    assert run.returncode == 130, err
    assert "Traceback" not in err
    assert _snapshot(folder) == before
