"""Multi-process sweeps (jax.distributed on 127.0.0.1, CPU, gloo): the merged result equals a
single-process run value for value; a killed process leaves its chunks missing and --resume (with the
same layout, or one process) recomputes exactly those; `hosejax merge`; refusals."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import types

import h5py
import pytest
from resultfiles import LONG, assert_identical, datasets, write_config

from hosejax.cli import main
from hosejax.sweep import distributed
from hosejax.sweep.config import load_config
from hosejax.sweep.parts import part_files, parts_dir
from hosejax.sweep.results import open_result
from hosejax.sweep.runner import run_sweep

#: equilibria, stability and folds over a (u0, xi) grid and adaptive trajectories per grid point:
#: every kind of chunk the tube3 engine has, several of each
MIXED = """\
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.05, stop: 1.2, num: 13}}
  xi: {{start: 0.5, stop: 12.0, num: 7}}
compute: [equilibria, stability, folds, trajectories]
fold_axis: u0
fold_samples: 256
chunk: 20
trajectories:
  t1: 2.0
  saveat: {{num: 11}}
  x0: {{values: [0.0, 1.0]}}
  xdot0: {{start: 5.0, stop: -5.0, num: 3}}
  rtol: 1e-9
  atol: 1e-9
  chunk: 40
output: {out}
"""

#: the m-point tube: multi-start searches on one device per process, a branch dimension that shrinks
#: to the most equilibria found anywhere once the result is complete
MPOINT = """\
model: mpoint
n_segments: 3
grid:
  u0: {{start: 0.05, stop: 1.0, num: 12}}
  xi: {{start: 0.5, stop: 5.0, num: 3}}
compute: [equilibria, stability]
chunk: 8
output: {out}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    # one CPU device per process: 2 processes x 1 device on the 2 cores
    return dict(os.environ, PYTHONWARNINGS="ignore", HOSEJAX_CPU_DEVICES="1")


def _launch(cfg_path, n, *extra, heartbeat=3):
    port = _free_port()
    return [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hosejax",
                "sweep",
                str(cfg_path),
                "--quiet",
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                str(n),
                "--process-id",
                str(i),
                "--heartbeat-timeout",
                str(heartbeat),
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        for i in range(n)
    ]


def _finish(procs, timeout=240):
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=timeout)
        out.append((p.returncode, stdout, stderr))
    return out


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    cfg = load_config(write_config(tmp, LONG, name="ref"))
    run_sweep(cfg)
    return datasets(cfg.output)


@pytest.mark.parametrize("body", [MIXED, MPOINT], ids=["tube3", "mpoint"])
def test_two_processes_give_the_single_process_result_value_for_value(tmp_path, body):
    cfg_path = write_config(tmp_path, body)
    reference = tmp_path / "single.h5"
    single = run_sweep(load_config(cfg_path), reference)  # this process: both CPU devices
    assert single.status == "complete"
    results = _finish(_launch(cfg_path, 2))
    for code, _stdout, stderr in results:
        assert code == 0, stderr
    assert "process 1 of 2: wrote" in results[1][1] and "process 0 assembles" in results[1][1]
    assert "wrote" in results[0][1] and "2 processes, 2 devices" in results[0][1]
    # stdout carries hosejax's own line alone (the runtime's C++ chatter, gloo's, goes to stderr)
    for (_code, stdout, _stderr), own in zip(results, ("wrote ", "process 1 of 2: "), strict=True):
        lines = stdout.splitlines()
        assert len(lines) == 1 and lines[0].startswith(own), stdout
    out = tmp_path / "s.h5"
    with open_result(out) as r:
        assert r.complete and r.attrs["devices"] == "2 processes, 2 devices (cpu)"
    assert not parts_dir(out).exists()  # assembled, then the parts were removed
    assert_identical(out, datasets(reference))
    if body is MPOINT:
        return
    # a second run without --resume or --force is refused by every process, with nothing changed
    before = out.read_bytes()
    for code, _stdout, stderr in _finish(_launch(cfg_path, 2)):
        assert code == 2 and "exists; add --resume" in stderr and "Traceback" not in stderr
    assert out.read_bytes() == before


def _wait_for_part_chunks(procs, out, process_id, minimum, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        for path in part_files(out):
            if f"process-{process_id:03d}-" in path.name:
                try:
                    with h5py.File(path, "r", locking=False) as f:
                        if int(f["_hosejax"]["task_done"][...].sum()) >= minimum:
                            return
                except (OSError, KeyError):
                    pass
        if any(p.poll() is not None for p in procs):
            pytest.fail(f"a process ended early: {[p.communicate() for p in procs]}")
        time.sleep(0.02)
    pytest.fail("process made no progress")


def _shares(out):
    masks = {}
    for path in part_files(out):
        with h5py.File(path, "r") as f:
            book = f["_hosejax"]
            masks[int(book.attrs["process_id"])] = (
                book["task_share"][...].astype(bool),
                book["task_done"][...].astype(bool),
            )
    return masks


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A 2-process run of LONG whose process 1 is killed once it has written a chunk: the exit codes
    and process 0's stderr, and a copy of the folder (config, incomplete result, parts) as the kill left
    it, which `restore` puts back in place (the same paths) for each way of resuming below."""
    tmp = tmp_path_factory.mktemp("killed")
    cfg_path = write_config(tmp, LONG)
    out = tmp / "s.h5"
    procs = _launch(cfg_path, 2)
    _wait_for_part_chunks(procs, out, process_id=1, minimum=1)
    procs[1].send_signal(signal.SIGKILL)
    (code0, _, err0), (code1, _, _) = _finish(procs)
    saved = tmp_path_factory.mktemp("killed-as-left")
    shutil.copytree(tmp, saved, dirs_exist_ok=True)

    def restore():
        shutil.rmtree(tmp)
        shutil.copytree(saved, tmp)

    return types.SimpleNamespace(
        cfg_path=cfg_path, out=out, code0=code0, err0=err0, code1=code1, restore=restore
    )


@pytest.mark.parametrize("resume_with", [2, 1], ids=["resume-2-processes", "resume-1-process"])
def test_killed_process_leaves_its_chunks_missing_and_resume_recomputes_exactly_those(
    killed_run, long_reference, resume_with
):
    # the one killed run, as the kill left it (each resume starts from it: the kill costs a 2-process
    # start, and the state after it is the same files whichever way it is resumed)
    killed_run.restore()
    cfg_path, out = killed_run.cfg_path, killed_run.out
    code0, err0, code1 = killed_run.code0, killed_run.err0, killed_run.code1
    assert code1 == -signal.SIGKILL
    # process 0 finished its share, saw process 1 gone, and assembled what there is
    assert code0 == 1, err0
    assert "incomplete" in err0 and "process(es) 1 stopped" in err0 and "--resume" in err0
    assert "Traceback" not in err0
    shares = _shares(out)
    assert sorted(shares) == [0, 1]
    (share0, done0), (share1, done1) = shares[0], shares[1]
    assert not (share0 & share1).any() and (share0 | share1).all()  # disjoint, covering
    assert done0[share0].all() and not done0[~share0].any()  # process 0 did all its own chunks
    assert 0 < done1.sum() < share1.sum()  # process 1 was killed in the middle of its own
    missing = int((share1 & ~done1).sum())
    with open_result(out) as r:
        assert not r.complete and r.tasks == (int(done0.sum() + done1.sum()), share0.size)
    assert main(["plot", str(out)]) == 2  # an incomplete result is refused, not drawn
    assert main(["plot", str(part_files(out)[0])]) == 2  # a part is not a result

    # `hosejax merge` assembles the same incomplete result from the parts alone
    out.unlink()
    assert main(["merge", str(out)]) == 1
    with open_result(out) as r:
        assert r.tasks == (int(done0.sum() + done1.sum()), share0.size)

    if resume_with == 2:
        results = _finish(_launch(cfg_path, 2, "--resume"))
        for code, _stdout, stderr in results:
            assert code == 0, stderr
        summary = results[0][1]
    else:
        res = subprocess.run(
            [sys.executable, "-m", "hosejax", "sweep", str(cfg_path), "--resume", "--quiet"],
            capture_output=True,
            text=True,
            env=_env(),
        )
        assert res.returncode == 0, res.stderr
        summary = res.stdout
    kept = share0.size - missing
    assert f"{kept} chunks kept from before" in summary  # exactly the missing ones recomputed
    with open_result(out) as r:
        assert r.complete
    assert not parts_dir(out).exists()
    assert_identical(out, long_reference)


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--coordinator", "127.0.0.1:1234"], "missing --num-processes, --process-id"),
        (
            ["--coordinator", "127.0.0.1", "--num-processes", "2", "--process-id", "0"],
            "give HOST:PORT",
        ),
        (
            ["--coordinator", "localhost:99999", "--num-processes", "2", "--process-id", "0"],
            "give HOST:PORT",
        ),
        (
            ["--coordinator", "127.0.0.1:1234", "--num-processes", "2", "--process-id", "2"],
            "--process-id must be between 0 and 1",
        ),
        (
            ["--coordinator", "127.0.0.1:1234", "--num-processes", "0", "--process-id", "0"],
            "--num-processes must be at least 1",
        ),
        (
            ["--single-process", "--coordinator", "127.0.0.1:1234"],
            "exclude each other",
        ),
    ],
)
def test_bad_multi_process_flags_exit_2_with_one_line(tmp_path, capsys, flags, needle):
    cfg_path = write_config(tmp_path, LONG)
    assert main(["sweep", str(cfg_path), "--quiet", *flags]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1
    assert not (tmp_path / "s.h5").exists()


def test_processes_with_different_configs_are_refused(tmp_path):
    a = write_config(tmp_path, LONG, name="a")
    b = tmp_path / "b.yaml"
    b.write_text(a.read_text().replace("num: 600", "num: 601"))
    port = _free_port()
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hosejax",
                "sweep",
                str(path),
                "--quiet",
                "--out",
                str(tmp_path / "a.h5"),
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                "2",
                "--process-id",
                str(i),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )  # fmt: skip
        for i, path in enumerate((a, b))
    ]
    for code, _stdout, stderr in _finish(procs):
        assert code == 2 and "another config or output than process 0" in stderr
    assert not (tmp_path / "a.h5").exists()


def test_merge_without_parts_is_refused(tmp_path, capsys):
    assert main(["merge", str(tmp_path / "none.h5")]) == 2
    assert "no part files to merge" in capsys.readouterr().err


def test_cluster_environment_is_read_from_srun_and_mpirun(monkeypatch):
    for key in list(os.environ):
        if key.startswith(("SLURM_", "OMPI_")):
            monkeypatch.delenv(key)
    assert distributed.cluster_environment() is None
    slurm = {
        "SLURM_JOB_ID": "77",
        "SLURM_STEP_NODELIST": "node[01-02]",
        "SLURM_NTASKS": "4",
        "SLURM_PROCID": "2",
        "SLURM_LOCALID": "0",
    }
    for k, v in slurm.items():
        monkeypatch.setenv(k, v)
    assert distributed.cluster_environment() == ("SLURM", 4)
    monkeypatch.setenv("SLURM_NTASKS", "1")  # a one-task job step is a single-process run
    assert distributed.cluster_environment() is None
    for k in slurm:
        monkeypatch.delenv(k)
    monkeypatch.setenv("OMPI_MCA_orte_hnp_uri", "1234.0;tcp://10.0.0.1:5678")
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "3")
    assert distributed.cluster_environment() == ("Open MPI", 3)
