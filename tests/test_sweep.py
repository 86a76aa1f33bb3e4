"""The sweep engine: HDF5 contents vs direct calls, xarray, resume after SIGKILL, refusals, folds, memory."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import jax
import numpy as np
import pytest
import xarray as xr

from hosejax.cli import main
from hosejax.grid import flat_range_slabs
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.events import scan
from hosejax.models.tube3.params import Tube3Params
from hosejax.sweep.config import load_config
from hosejax.sweep.lifecycle import SweepError
from hosejax.sweep.results import open_result
from hosejax.sweep.runner import run_sweep

VARS = ("x_eq", "x_eq_imag", "eig_re", "eig_im", "stable")


def _config(tmp_path, body, name="s"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(body).format(out=tmp_path / f"{name}.h5"))
    return path


SMALL = """\
name: small
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.01, stop: 1.2, num: 37}}
  xi: {{start: 0.05, stop: 12.0, num: 23}}
compute: [equilibria, stability, folds]
fold_axis: u0
fold_samples: 512
chunk: 100
output: {out}
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    cfg = load_config(_config(tmp, SMALL))
    summary = run_sweep(cfg)
    return cfg, summary


def test_file_contents_equal_direct_kernel_calls(small):
    cfg, summary = small
    assert summary.status == "complete" and summary.computed_tasks > 5  # many chunks, one compile
    rng = np.random.default_rng(3)
    with h5py.File(summary.path, "r") as f:
        u0, xi = f["u0"][...], f["xi"][...]
        for _ in range(25):
            i, j = rng.integers(len(u0)), rng.integers(len(xi))
            an = tube3.analyze(Tube3Params(u0=u0[i], xi=xi[j], rho=9.0))
            real = np.asarray(an.kind) == 0
            np.testing.assert_allclose(
                f["x_eq"][i, j], np.where(real, an.x, np.nan), rtol=1e-13, equal_nan=True
            )
            np.testing.assert_allclose(
                f["x_eq_imag"][i, j], an.x_imag, rtol=1e-13, atol=1e-14, equal_nan=True
            )
            np.testing.assert_allclose(
                f["eig_re"][i, j], an.eig_re, rtol=1e-12, atol=1e-13, equal_nan=True
            )
            np.testing.assert_allclose(
                f["eig_im"][i, j], an.eig_im, rtol=1e-12, atol=1e-13, equal_nan=True
            )
            np.testing.assert_array_equal(f["stable"][i, j], an.stable)


def test_xarray_opens_it_with_named_dimensions(small):
    _, summary = small
    ds = xr.open_dataset(summary.path, engine="h5netcdf")
    try:
        assert ds["x_eq"].dims == ("u0", "xi", "branch")
        assert ds["eig_re"].dims == ("u0", "xi", "branch", "mode")
        assert ds["stable"].dtype == np.int8
        assert ds["fold_u0"].dims == ("xi", "fold")
        assert ds.sizes == {"u0": 37, "xi": 23, "branch": 4, "mode": 2, "fold": 4}
        assert ds.attrs["status"] == "complete" and ds.attrs["model"] == "tube3"
        for key in (
            "hosejax_version",
            "config",
            "created",
            "jax_version",
            "devices",
            "elapsed_s",
            "points_per_s",
        ):
            assert key in ds.attrs
        assert ds.attrs["param_rho"] == 9.0 and "param_u0" not in ds.attrs
        assert ds["u0"].attrs["units"] == "m/s"
        sel = ds["x_eq"].sel(u0=ds.u0[5], xi=ds.xi[7], branch=0)
        assert float(sel) == 0.0
    finally:
        ds.close()


def test_folds_in_the_file_agree_with_scan(small):
    cfg, summary = small
    with h5py.File(summary.path, "r") as f:
        xi = f["xi"][...]
        folds = f["fold_u0"][...]
        counts = f["fold_u0_count"][...]
    checked = 0
    for j in (0, 5, 11, 22):
        events = scan(Tube3Params(xi=xi[j], rho=9.0), "u0", 0.01, 1.2, num=2001)
        expected = [e.value for e in events if e.type == "fold"]
        got = folds[j][np.isfinite(folds[j])]
        assert counts[j] == len(expected)
        np.testing.assert_allclose(got, expected, rtol=1e-10)
        checked += len(expected)
    assert checked >= 2


def test_no_recompile_per_chunk(tmp_path, monkeypatch):
    calls = []
    original = tube3.analyze_unstacked

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(tube3, "analyze_unstacked", counting)
    cfg = load_config(_config(tmp_path, SMALL.replace("chunk: 100", "chunk: 37")))
    summary = run_sweep(cfg)
    assert summary.computed_tasks > 20 and len(calls) == 1  # traced once for the whole run


def test_existing_output_is_not_overwritten_and_resume_checks_the_config(small, tmp_path, capsys):
    cfg, summary = small
    before = Path(summary.path).read_bytes()
    with pytest.raises(SweepError, match="exists; add --resume"):
        run_sweep(cfg)
    assert Path(summary.path).read_bytes() == before
    other = load_config(_config(tmp_path, SMALL.replace("num: 23", "num: 24")))
    with pytest.raises(SweepError, match=r"refusing to resume.*differs in: axes"):
        run_sweep(other, summary.path, resume=True)
    # resuming a complete file does nothing
    again = run_sweep(cfg, resume=True)
    assert again.computed_tasks == 0 and Path(summary.path).read_bytes() == before
    code = main(["sweep", str(cfg.path)])
    assert code == 2 and "--force" in capsys.readouterr().err


def test_flat_ranges_cover_exactly_their_elements(rng):
    for _ in range(500):
        shape = tuple(int(s) for s in rng.integers(1, 6, rng.integers(1, 5)))
        n = int(np.prod(shape))
        a = int(rng.integers(0, n + 1))
        b = int(rng.integers(a, n + 1))
        arr = np.full(shape, -1)
        for index, offset, block in flat_range_slabs(shape, a, b):
            arr[index] = np.arange(a, b)[offset : offset + int(np.prod(block))].reshape(block)
        expected = np.full(n, -1)
        expected[a:b] = np.arange(a, b)
        np.testing.assert_array_equal(arr.reshape(-1), expected)


# ---- interruption and resume -----------------------------------------------------------------

LONG = """\
name: long
model: tube3
grid:
  u0: {{start: 0.01, stop: 1.0, num: 1000}}
  xi: {{start: 0.01, stop: 15.0, num: 600}}
compute: [equilibria, stability, folds]
fold_axis: u0
fold_samples: 256
chunk: 6000
output: {out}
"""


def _tasks_done(path):
    try:
        with h5py.File(path, "r", locking=False) as f:
            return int(f["_hosejax"]["task_done"][...].sum()), f["_hosejax"]["task_done"].size
    except (OSError, KeyError):
        return 0, None


def _start(cfg_path, *extra):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.Popen(
        [sys.executable, "-m", "hosejax", "sweep", str(cfg_path), "--quiet", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_for_progress(proc, path, minimum, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        done, total = _tasks_done(path)
        if done >= minimum:
            return done, total
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before it could be interrupted: {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail("the sweep made no progress")


def _read_all(path):
    with h5py.File(path, "r") as f:
        return {k: f[k][...] for k in f if isinstance(f[k], h5py.Dataset)}


@pytest.fixture(scope="module")
def reference_long(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    cfg = load_config(_config(tmp, LONG, name="ref"))
    run_sweep(cfg)
    return _read_all(cfg.output)


def test_sigkill_then_resume_gives_identical_data(tmp_path, reference_long):
    cfg_path = _config(tmp_path, LONG)
    out = tmp_path / "s.h5"
    proc = _start(cfg_path)
    done, total = _wait_for_progress(proc, out, minimum=3)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    done, total = _tasks_done(out)
    assert 0 < done < total
    with open_result(out) as r:
        assert not r.complete and r.attrs["status"] == "incomplete"
    assert main(["plot", str(out)]) == 2  # an interrupted file is refused, not drawn
    resumed = subprocess.run(
        [sys.executable, "-m", "hosejax", "sweep", str(cfg_path), "--resume", "--quiet"],
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "chunks kept from before" in resumed.stdout
    with open_result(out) as r:
        assert r.complete
    data = _read_all(out)
    assert data.keys() == reference_long.keys()
    for k in data:
        np.testing.assert_array_equal(data[k], reference_long[k], err_msg=k)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_exits_cleanly_and_says_how_to_resume(tmp_path, reference_long, sig):
    cfg_path = _config(tmp_path, LONG)
    out = tmp_path / "s.h5"
    proc = _start(cfg_path)
    _wait_for_progress(proc, out, minimum=2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "--resume" in err and "Traceback" not in err
    done, total = _tasks_done(out)
    assert done < total
    summary = run_sweep(load_config(cfg_path), resume=True)
    assert summary.status == "complete" and summary.skipped_tasks >= done
    data = _read_all(out)
    for k in data:
        np.testing.assert_array_equal(data[k], reference_long[k], err_msg=k)


def _peak_rss_mb(cfg_path):
    code = (
        "import resource, sys; from hosejax.cli import main; rc = main(['sweep', sys.argv[1], '--quiet', '--force']);"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024); sys.exit(rc)"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(cfg_path)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    return float(res.stdout.strip().splitlines()[-1])


def test_memory_is_bounded_by_the_chunk_not_the_grid(tmp_path):
    def write(name, n):
        path = tmp_path / f"{name}.yaml"
        path.write_text(
            "model: tube3\n"
            "grid:\n"
            f"  u0: {{start: 0.01, stop: 1.0, num: {n}}}\n"
            "  xi: {start: 0.01, stop: 15.0, num: 1000}\n"
            "compute: [equilibria, stability]\n"
            "chunk: 20000\n"
            f"output: {tmp_path / name}.h5\n"
        )
        return path

    small_mb = _peak_rss_mb(write("m1", 100))
    big_mb = _peak_rss_mb(write("m2", 2000))
    file_mb = (tmp_path / "m2.h5").stat().st_size / 2**20
    assert file_mb > 300  # 2e6 points: far more than the growth allowed below
    assert big_mb - small_mb < 120, (small_mb, big_mb)


def test_info_and_plot_commands(small, tmp_path, capsys):
    _, summary = small
    assert main(["info", str(summary.path)]) == 0
    out = capsys.readouterr().out
    assert "complete" in out and "x_eq" in out and "(u0, xi, branch)" in out
    assert main(["plot", str(summary.path), "--out", str(tmp_path / "png")]) == 0
    paths = [Path(p) for p in capsys.readouterr().out.split()]
    assert {p.name for p in paths} == {"small.png", "small_folds.png"}
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert main(["info", str(tmp_path / "nope.h5")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_json_provenance_is_the_config(small):
    _, summary = small
    with open_result(summary.path) as r:
        semantic = json.loads(r.file["_hosejax"].attrs["semantic"])
        assert semantic["compute"] == ["equilibria", "folds", "stability"]
        assert "model: tube3" in r.attrs["config"]
        assert jax.__version__ == r.attrs["jax_version"]
