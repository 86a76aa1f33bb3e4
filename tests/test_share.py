"""Array jobs (`hosejax sweep CONFIG --share I/N`, `hosejax merge`): shares computed by independent
processes, with no coordinator, merge into the single-process result value for value; a share killed
part-way continues with --resume; a missing or unfinished share is named by number and nothing is
written; a share of another config is refused; malformed --share values end in one line."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from resultfiles import LONG, assert_identical, datasets, write_config

from hosejax import locking
from hosejax.cli import main
from hosejax.sweep.parts import parts_dir
from hosejax.sweep.share import share_files, share_path

#: equilibria and stability on a 13 x 7 grid in 10 chunks: the smallest sweep with several chunks
SMALL = """\
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.05, stop: 1.2, num: 13}}
  xi: {{start: 0.5, stop: 12.0, num: 7}}
compute: [equilibria, stability]
chunk: 10
output: {out}
"""


def _sweep(cfg_path, *flags):
    """`hosejax sweep CONFIG FLAGS` in a process of its own, with one CPU device (the reference runs
    so too: the last bit of an eigenvalue may depend on how many items a device's batch holds)."""
    return subprocess.Popen(
        [sys.executable, "-m", "hosejax", "sweep", str(cfg_path), "--quiet", *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONWARNINGS="ignore", HOSEJAX_CPU_DEVICES="1"),
    )


def _share(cfg_path, index, count, *flags):
    return _sweep(cfg_path, "--share", f"{index}/{count}", *flags)


def _finish(procs, timeout=240):
    """(exit code, stdout, stderr) of each process, waited for in turn."""
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=timeout)
        out.append((p.returncode, stdout, stderr))
    return out


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _book(path):
    with h5py.File(path, "r", locking=False) as f:
        book = f["_hosejax"]
        return book["task_share"][...].astype(bool), book["task_done"][...].astype(bool)


def test_shares_run_apart_and_merge_into_the_single_process_result(tmp_path, capsys):
    cfg_path = write_config(tmp_path, SMALL)
    out = tmp_path / "s.h5"
    single = tmp_path / "single.h5"
    # shares 0 and 2 of 3 and a single-process run, started together; each share writes its own
    # part and one line on stdout
    procs = [_share(cfg_path, 0, 3), _share(cfg_path, 2, 3), _sweep(cfg_path, "--out", single)]
    *shares, (code, _stdout, stderr) = _finish(procs)
    assert code == 0, stderr
    for (code, stdout, stderr), index in zip(shares, (0, 2), strict=True):
        assert code == 0, stderr
        lines = stdout.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"share {index} of 3: wrote "), stdout
        assert f"hosejax merge {out}" in lines[0]
    assert list(share_files(out)) == [share_path(out, 0, 3), share_path(out, 2, 3)]
    (share0, done0), (share2, done2) = _book(share_path(out, 0, 3)), _book(share_path(out, 2, 3))
    assert np.array_equal(np.flatnonzero(share0), np.arange(0, share0.size, 3))  # round robin
    assert np.array_equal(np.flatnonzero(share2), np.arange(2, share2.size, 3))
    assert np.array_equal(done0, share0) and np.array_equal(done2, share2)

    # share 1 is missing: merge names it and its command, and writes nothing
    code, stdout, err = _run(capsys, "merge", out)
    assert code == 1 and stdout == "" and err.count("\n") == 1, err
    assert "share 1 of 3 is missing" in err and "--share 1/3" in err and "Traceback" not in err
    assert not out.exists() and len(share_files(out)) == 2

    # a complete share run again without flags: nothing to do, its part unchanged
    before = share_path(out, 0, 3).read_bytes()
    code, stdout, err = _run(capsys, "sweep", cfg_path, "--share", "0/3", "--quiet")
    assert code == 0 and "share 0 of 3 is already complete" in stdout, err
    assert share_path(out, 0, 3).read_bytes() == before

    ((code, _stdout, stderr),) = _finish([_share(cfg_path, 1, 3)])
    assert code == 0, stderr
    code, stdout, err = _run(capsys, "merge", out)
    assert code == 0 and "10 chunks taken from 3 shares" in stdout, err
    assert not parts_dir(out).exists()
    assert_identical(out, datasets(single))

    # the merged result: a share run again has nothing to do and writes no part
    code, stdout, err = _run(capsys, "sweep", cfg_path, "--share", "2/3", "--quiet")
    assert code == 0 and "already complete; nothing to do" in stdout, err
    assert not parts_dir(out).exists()


def _wait_for_chunks(proc, part, minimum, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if part.exists():
            try:
                if _book(part)[1].sum() >= minimum:
                    return
            except (OSError, KeyError):  # caught while it writes: look again
                pass
        if proc.poll() is not None:
            pytest.fail(f"the share ended early: {proc.communicate()}")
        time.sleep(0.02)
    pytest.fail("the share made no progress")


def test_a_killed_share_continues_with_resume_and_merges_into_the_same_result(tmp_path, capsys):
    cfg_path = write_config(tmp_path, LONG)
    out = tmp_path / "s.h5"
    part = share_path(out, 1, 2)
    single = tmp_path / "single.h5"
    procs = [_share(cfg_path, 0, 2), _share(cfg_path, 1, 2)]
    try:
        _wait_for_chunks(procs[1], part, minimum=1)
    except BaseException:
        for p in procs:
            p.kill()
        raise
    procs[1].send_signal(signal.SIGKILL)
    reference = _sweep(cfg_path, "--out", single)  # meanwhile
    (code0, _, err0), (code1, _, _) = _finish(procs)
    assert code0 == 0, err0
    assert code1 == -signal.SIGKILL
    share, done = _book(part)
    assert 0 < done.sum() < share.sum() and not done[~share].any()

    code, _stdout, err = _run(capsys, "merge", out)
    assert code == 1 and err.count("\n") == 1, err
    assert f"share 1 of 2 is unfinished ({done.sum()} of {share.sum()} chunks)" in err
    assert "--share 1/2 --resume" in err and not out.exists()

    # run again without flags: refused, saying how to go on; with --resume: only its missing chunks
    code, _stdout, err = _run(capsys, "sweep", cfg_path, "--share", "1/2", "--quiet")
    assert code == 2 and "add --resume to continue it, or --force" in err and err.count("\n") == 1
    ((code, stdout, err), (ref_code, _, ref_err)) = _finish(
        [_share(cfg_path, 1, 2, "--resume"), reference]
    )
    assert code == 0 and ref_code == 0, err + ref_err
    assert f"wrote {share.sum() - done.sum()} chunks" in stdout
    assert f"{done.sum()} chunks kept from before" in stdout
    assert _run(capsys, "merge", out)[0] == 0
    assert_identical(out, datasets(single))


def test_a_share_of_another_config_or_at_work_is_refused(tmp_path, capsys, monkeypatch):
    from hosejax.sweep import distributed

    def no_runtime(*args, **kwargs):
        raise AssertionError("a share must not join jax.distributed")

    monkeypatch.setattr(distributed, "initialize", no_runtime)
    for key, value in {  # inside a SLURM step of two tasks: a share runs alone all the same
        "SLURM_JOB_ID": "7",
        "SLURM_STEP_NODELIST": "node01",
        "SLURM_NTASKS": "2",
        "SLURM_PROCID": "0",
        "SLURM_LOCALID": "0",
    }.items():
        monkeypatch.setenv(key, value)
    a = write_config(tmp_path, SMALL, name="a")
    out = tmp_path / "a.h5"
    b = tmp_path / "b.yaml"
    b.write_text(a.read_text().replace("stop: 12.0", "stop: 11.0"))
    assert _run(capsys, "sweep", a, "--share", "0/2", "--quiet")[0] == 0
    assert _run(capsys, "sweep", b, "--out", out, "--share", "1/2", "--quiet")[0] == 0
    with locking.hold(share_path(out, 1, 2), "hosejax sweep --share"):  # as a share at work does
        code, _stdout, err = _run(capsys, "merge", out)
    assert code == 2 and "is being written by another hosejax sweep --share" in err

    code, stdout, err = _run(capsys, "merge", out)
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert "share 1 of 2" in err and "another config" in err and "differs in: axes" in err
    assert not out.exists() and len(share_files(out)) == 2

    # the share of the right config finds a part of another one: refused without --force
    code, _stdout, err = _run(capsys, "sweep", a, "--share", "1/2", "--quiet")
    assert code == 2 and "different config" in err and "--force" in err
    assert _run(capsys, "sweep", a, "--share", "1/2", "--force", "--quiet")[0] == 0
    assert _run(capsys, "merge", out)[0] == 0

    # a share of another config over the merged result: refused without --force
    code, _stdout, err = _run(capsys, "sweep", b, "--out", out, "--share", "0/2", "--quiet")
    assert code == 2 and "written by another config" in err and err.count("\n") == 1
    assert not parts_dir(out).exists()


@pytest.mark.parametrize("value", ["3/2", "2/2", "a/b", "0/0", "1", "1/2/3", "1.0/2", ""])
def test_a_malformed_share_is_one_line_naming_the_flag_and_the_rule(tmp_path, capsys, value):
    cfg_path = write_config(tmp_path, SMALL)
    code, stdout, err = _run(capsys, "sweep", cfg_path, "--share", value)
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert err.startswith("hosejax: error: --share") and "0 <= I < N" in err
    assert not parts_dir(tmp_path / "s.h5").exists()


@pytest.mark.parametrize(
    "flags", [["--coordinator", "127.0.0.1:1234"], ["--num-processes", "2", "--process-id", "0"]]
)
def test_share_excludes_the_flags_of_a_distributed_run(tmp_path, capsys, flags):
    cfg_path = write_config(tmp_path, SMALL)
    code, _stdout, err = _run(capsys, "sweep", cfg_path, "--share", "0/2", *flags)
    assert code == 2 and err.count("\n") == 1 and f"--share excludes {flags[0]}" in err
    assert not parts_dir(tmp_path / "s.h5").exists()
