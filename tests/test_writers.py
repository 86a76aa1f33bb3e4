"""Nothing lost, nothing crashes, for whoever writes a result: full disks (a real small tmpfs where the
tests run as root), a `--force` run killed at random moments (the old result stays intact), two
writers on one output (exactly one wins), and multi-process start-up that fails with one line (a port
in use, a process 0 that never comes, a process that never joins)."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from resultfiles import LONG, assert_identical, datasets

from hosejax.cli import main
from hosejax.locking import lock_path
from hosejax.sweep import store
from hosejax.sweep.lifecycle import pending_path

#: three chunks of the 3-point tube's surface (small: it fits a 4 MB filesystem)
SMALL = """\
model: tube3
grid:
  u0: {{start: 0.01, stop: 1.0, num: 60}}
  xi: {{start: 0.5, stop: 12.0, num: 50}}
compute: [equilibria, stability, folds]
fold_axis: u0
chunk: 1000
output: {out}
"""


def _config(folder: Path, body: str, out: Path, name: str = "c") -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(textwrap.dedent(body).format(out=out))
    return path


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _env():
    return dict(os.environ, PYTHONWARNINGS="ignore")


def _hosejax(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hosejax", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        **kw,
    )


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """A complete LONG result and its datasets (the reference every interrupted run must reach)."""
    folder = tmp_path_factory.mktemp("long")
    out = folder / "ref.h5"
    assert main(["sweep", str(_config(folder, LONG, out)), "--quiet"]) == 0
    return out, datasets(out)


# -- a full disk -----------------------------------------------------------------------------------


@contextlib.contextmanager
def _tmpfs(tmp_path: Path, size: str):
    """A real small filesystem (tmpfs), mounted for the test; skipped where it cannot be."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root (the full-disk tests run as root in CI)")
    where = tmp_path / "small_disk"
    where.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _fill(folder: Path, leave: int = 0) -> Path:
    """Fill the filesystem of `folder` up to `leave` free bytes."""
    filler = folder / "filler"
    free = shutil.disk_usage(folder).free - leave
    with open(filler, "wb") as f:
        with contextlib.suppress(OSError):
            while free > 0:
                n = min(free, 1 << 20)
                f.write(b"\0" * n)
                free -= n
    return filler


def test_a_sweep_onto_a_full_disk_is_refused_before_anything_is_written(tmp_path, capsys):
    with _tmpfs(tmp_path, "1m") as disk:
        out = disk / "r.h5"
        config = _config(tmp_path, SMALL, out)
        assert main(["sweep", str(config), "--quiet"]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert f"{out}: the result needs" in err and "of disk space" in err and "free" in err
        assert list(disk.iterdir()) == []  # no result, no temporary file, no lock


def test_a_result_created_on_a_small_disk_resumes_after_the_disk_fills(tmp_path, capsys):
    """The space a result needs is reserved when it is created: a run stopped half-way continues to
    the same result although the disk is full by then."""
    reference_out = tmp_path / "ref.h5"
    assert main(["sweep", str(_config(tmp_path, SMALL, reference_out, "ref")), "--quiet"]) == 0
    reference = datasets(reference_out)
    with _tmpfs(tmp_path, "4m") as disk:
        out = disk / "r.h5"
        config = _config(tmp_path, SMALL, out)
        assert main(["sweep", str(config), "--quiet"]) == 0
        with h5py.File(out, "r+") as f:  # as if stopped after the first chunk
            done = f["_hosejax"]["task_done"]
            done[1:] = 0
            f.attrs["status"] = "incomplete"
        _fill(disk)
        assert shutil.disk_usage(disk).free < 64 << 10
        capsys.readouterr()
        assert main(["sweep", str(config), "--resume", "--quiet"]) == 0
        assert_identical(out, reference)


def test_a_disk_that_fills_during_a_run_keeps_the_result_resumable(tmp_path, capsys, monkeypatch):
    """Where the space could not be reserved (a part, a filesystem without it), a write that finds
    the disk full ends the run with exit 1 and one line; the chunks written so far are kept and the
    resumed result equals an uninterrupted run."""
    reference_out = tmp_path / "ref.h5"
    assert main(["sweep", str(_config(tmp_path, SMALL, reference_out, "ref")), "--quiet"]) == 0
    reference = datasets(reference_out)
    out = tmp_path / "r.h5"
    config = _config(tmp_path, SMALL, out)
    real_write = store.ResultWriter.write
    calls = []

    def write_then_fill(self, *args, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(self, *args, **kw)

    monkeypatch.setattr(store.ResultWriter, "write", write_then_fill)
    capsys.readouterr()
    assert main(["sweep", str(config), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "the disk is full" in err and "1 of 53 chunks are saved" in err and "--resume" in err
    monkeypatch.setattr(store.ResultWriter, "write", real_write)  # space is freed
    assert main(["info", str(out)]) == 0
    assert "INCOMPLETE (1 of 53 chunks written" in capsys.readouterr().out
    assert main(["sweep", str(config), "--resume", "--quiet"]) == 0
    assert_identical(out, reference)


def test_force_onto_a_full_disk_keeps_the_old_result(tmp_path, capsys):
    with _tmpfs(tmp_path, "4m") as disk:
        out = disk / "r.h5"
        config = _config(tmp_path, SMALL, out)
        assert main(["sweep", str(config), "--quiet"]) == 0
        before = _sha(out)
        _fill(disk)
        capsys.readouterr()
        assert main(["sweep", str(config), "--force", "--quiet"]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "the result needs" in err
        assert _sha(out) == before and sorted(p.name for p in disk.iterdir()) == ["filler", "r.h5"]


def test_plot_onto_a_full_disk_leaves_no_empty_image(tmp_path, capsys):
    with _tmpfs(tmp_path, "4m") as disk:
        out = disk / "r.h5"
        config = _config(tmp_path, SMALL, out)
        assert main(["sweep", str(config), "--quiet"]) == 0
        _fill(disk)
        capsys.readouterr()
        assert main(["plot", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "the disk is full" in err and ".png" in err
        assert not [p for p in disk.iterdir() if p.suffix == ".png" or "writing" in p.name]


# -- --force keeps the old result until the new one is complete -----------------------------------


def test_force_killed_at_random_moments_leaves_the_old_result_intact(tmp_path, long_run):
    reference_out, reference = long_run
    out = tmp_path / "r.h5"
    shutil.copyfile(reference_out, out)
    config = _config(tmp_path, LONG, out)
    before = _sha(out)
    rng = np.random.default_rng(15)
    killed_midway = 0
    # killed at random moments: early (start-up), and at random times after the replacement appeared
    for when, delay in [("start", rng.uniform(0.2, 1.0))] + [
        ("writing", d) for d in rng.uniform(0.0, 0.8, size=3)
    ]:
        run = _hosejax("sweep", str(config), "--force", "--quiet")
        deadline = time.monotonic() + 60
        while when == "writing" and not pending_path(out).exists() and run.poll() is None:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(delay)
        if run.poll() is None:
            killed_midway += pending_path(out).exists()
            run.send_signal(signal.SIGKILL)
            run.communicate(timeout=60)
            assert _sha(out) == before, f"the old result changed (killed {when}, {delay:.2f} s)"
        else:  # it finished first: the new result is in place, complete
            assert run.communicate()[0] is not None and run.returncode == 0
            assert_identical(out, reference)
            before = _sha(out)
    assert killed_midway >= 1  # at least one kill found the replacement half-written
    # the replacement is finished by --resume (or started over by --force), and then takes its place
    if pending_path(out).exists():
        assert main(["sweep", str(config), "--quiet"]) == 2  # says: --resume or --force
        assert main(["sweep", str(config), "--resume", "--quiet"]) == 0
    assert not pending_path(out).exists()
    assert_identical(out, reference)


def test_force_interrupted_says_the_old_result_is_unchanged(tmp_path, long_run, capsys):
    reference_out, _ = long_run
    out = tmp_path / "r.h5"
    shutil.copyfile(reference_out, out)
    before = _sha(out)
    run = _hosejax("sweep", str(_config(tmp_path, LONG, out)), "--force", "--quiet")
    deadline = time.monotonic() + 60
    while not pending_path(out).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert f"the replacement of {out} (which is unchanged until it completes)" in err
    assert _sha(out) == before


# -- one writer per output -------------------------------------------------------------------------


def test_two_sweeps_started_together_on_one_output_one_wins(tmp_path, long_run):
    _, reference = long_run
    out = tmp_path / "r.h5"
    config = _config(tmp_path, LONG, out)
    runs = [_hosejax("sweep", str(config), "--quiet") for _ in range(2)]
    ends = [(r.wait(timeout=240), r.communicate()[1]) for r in runs]
    codes = sorted(code for code, _ in ends)
    assert codes == [0, 2], ends
    loser = next(err for code, err in ends if code == 2)
    assert loser.count("\n") == 1 and "Traceback" not in loser
    assert "is being written by another hosejax sweep" in loser or "exists" in loser
    assert_identical(out, reference)
    assert not lock_path(out).exists()


def test_force_and_resume_while_another_sweep_writes_are_refused(tmp_path, long_run, capsys):
    _, reference = long_run
    out = tmp_path / "r.h5"
    config = _config(tmp_path, LONG, out)
    first = _hosejax("sweep", str(config), "--quiet")
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline:  # created once the lock is held
        time.sleep(0.05)
    for flag in ("--force", "--resume"):
        capsys.readouterr()
        code = main(["sweep", str(config), flag, "--quiet"])
        if first.poll() is not None:
            first.communicate()
            pytest.skip("the first sweep ended before the second started (a very fast machine)")
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert f"{out} is being written by another hosejax sweep (process {first.pid}" in err
        assert "--force" not in err.split(";", 1)[1]  # it says wait, not overwrite
    _, first_err = first.communicate(timeout=240)
    assert first.returncode == 0, first_err
    assert_identical(out, reference)


# -- multi-process start-up ------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _multi(config, port, process_id, *extra):
    return [
        "sweep",
        str(config),
        "--quiet",
        "--coordinator",
        f"127.0.0.1:{port}",
        "--num-processes",
        "2",
        "--process-id",
        str(process_id),
        *extra,
    ]


def test_a_coordinator_port_in_use_is_one_line(tmp_path, capsys):
    config = _config(tmp_path, SMALL, tmp_path / "r.h5")
    with socket.socket() as busy:
        busy.bind(("", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(_multi(config, port, 0)) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith("hosejax: error:") and f"port {port} is in use on this host" in err
    assert not (tmp_path / "r.h5").exists()


@pytest.mark.parametrize(
    "process_id, needle",
    [(1, "process 0 did not answer at"), (0, "process(es) 1 did not join the 2-process run")],
)
def test_a_process_that_never_comes_ends_the_start_with_one_line(
    tmp_path, capsys, process_id, needle
):
    config = _config(tmp_path, SMALL, tmp_path / "r.h5")
    t0 = time.monotonic()
    assert main(_multi(config, _free_port(), process_id, "--startup-timeout", "2")) == 2
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert err.splitlines()[-1].startswith("hosejax: error:") and needle in err
    assert "within 2 s (--startup-timeout to wait longer)" in err
    assert not (tmp_path / "r.h5").exists()


def test_track_onto_a_full_disk_writes_nothing_and_says_so(tmp_path, capsys):
    frames = tmp_path / "exp"
    assert main(["synth", "--out", str(frames), "--frames", "6"]) == 0
    with _tmpfs(tmp_path, "1m") as disk:
        _fill(disk, leave=8 << 10)
        capsys.readouterr()
        out = disk / "snapshots.h5"
        code = main(
            ["track", "--left", str(frames / "left"), "--right", str(frames / "right"),
             "--rest-left", str(frames / "rest_left.png"), "--rest-right",
             str(frames / "rest_right.png"), "--dt", "1", "--out", str(out), "--quiet"]
        )  # fmt: skip
        err = capsys.readouterr().err
        assert code == 1 and err.count("\n") == 1 and "Traceback" not in err, err
        assert f"{out}: the file needs" in err and "free" in err
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]
