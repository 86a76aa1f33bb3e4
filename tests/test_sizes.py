"""Every size a config asks for is checked against what the machine can hold before anything is
allocated: refused with exit 2, one line naming the key, no output file, at once; and a chunk that
would not fit is made smaller (with the same results) where the config leaves its size automatic."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
from resultfiles import datasets

from hosejax import limits
from hosejax.errors import UserError
from hosejax.models import MODELS
from hosejax.settings import ConfigSizeError
from hosejax.sweep import tasks
from hosejax.sweep.config import load_config, parse_config

#: the memory the bombs are judged against, and the address space their processes may map (so that a
#: regression fails instead of eating the machine)
MEMORY_LIMIT = "2G"
ADDRESS_SPACE = 8 << 30

#: runs every case's command in one process (under the memory cap) and prints, as JSON, each one's
#: exit code and stderr
DRIVER = """\
import contextlib, io, json, resource, sys
cap = int(sys.argv[2])
resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
import hosejax.cli
results = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = hosejax.cli.main(argv)
    results.append({"rc": rc, "stderr": err.getvalue()})
print(json.dumps(results))
"""

TUBE = "model: tube3\ngrid:\n  u0: {start: 0.01, stop: 1.0, num: 20}\n"
MPOINT = "model: mpoint\nn_segments: 3\ngrid:\n  u0: {start: 0.1, stop: 0.5, num: 3}\n"
PIPE = "model: articulated\ngrid:\n  beta: {values: [0.2, 0.5]}\n"
FIT = """\
model: mpoint
n_segments: 3
params: {rho: 11.0}
free:
  xi: {init: 1.0, min: 0.1, max: 10.0}
target_fold: {axis: u0, value: 0.5}
"""

# (name, command, config, the key the message names, a word of the message)
BOMBS = [
    ("axis_num", "sweep", TUBE.replace("num: 20", "num: 1e12"), "grid.u0.num", "memory"),
    (
        "fold_samples",
        "sweep",
        TUBE + "  xi: {values: [1.0, 2.0]}\ncompute: [folds]\nfold_axis: u0\nfold_samples: 1e10\n",
        "fold_samples",
        "memory",
    ),
    ("max_folds", "sweep", TUBE + "compute: [folds]\nmax_folds: 1e12\n", "max_folds", "allows"),
    (
        "saveat_num",
        "sweep",
        TUBE + "compute: [trajectories]\ntrajectories: {t1: 1.0, saveat: {num: 1e10}}\n",
        "trajectories.saveat.num",
        "memory",
    ),
    (
        "saveat_num_per_trajectory",  # passes the reader; one trajectory alone does not fit
        "sweep",
        TUBE + "compute: [trajectories]\ntrajectories: {t1: 1.0, saveat: {num: 2e7}}\n",
        "trajectories.saveat.num",
        "one trajectory",
    ),
    (
        "initial_conditions",
        "sweep",
        TUBE + "compute: [trajectories]\n"
        "trajectories: {t1: 1.0, x0: {start: 0, stop: 1, num: 1e12}}\n",
        "trajectories.x0.num",
        "memory",
    ),
    (
        "steps",
        "sweep",
        "model: oscillator\nintegrate: {h: 0.5, steps: 1e12}\n",
        "integrate.steps",
        "memory",
    ),
    (
        "steps_per_point",
        "sweep",
        "model: oscillator\nintegrate: {h: 0.5, steps: 2e7}\n",
        "integrate.steps",
        "one parameter point",
    ),
    ("starts", "sweep", MPOINT + "search: {starts: 1e12}\n", "search.starts", "memory"),
    (
        "starts_per_point",
        "sweep",
        MPOINT + "search: {starts: 20000}\n",
        "search.starts",
        "one point",
    ),
    (
        "grid_starts",
        "sweep",
        MPOINT.replace("n_segments: 3", "n_segments: 200") + "search: {method: grid}\n",
        "search.method",
        "2^64",
    ),
    (
        "max_roots",
        "sweep",
        MPOINT + "search: {max_roots: 1e12}\n",
        "search.max_roots",
        "allows",
    ),
    ("n_joints", "sweep", PIPE + "n_joints: 1e5\n", "n_joints", "allows"),
    ("n_joints_per_point", "sweep", PIPE + "n_joints: 5000\n", "n_joints", "one point"),
    (
        "n_modes",
        "sweep",
        PIPE.replace("articulated", "continuum") + "n_modes: 1e6\n",
        "n_modes",
        "allows",
    ),
    (
        "critical_flow_samples",
        "sweep",
        PIPE + "critical_flow: {samples: 1e12}\n",
        "critical_flow.samples",
        "memory",
    ),
    (
        "limit_cycle_samples",
        "sweep",
        PIPE + "compute: [limit_cycle]\nlimit_cycle: {samples: 1e12}\n",
        "limit_cycle.samples",
        "memory",
    ),
    (
        "n_segments",
        "sweep",
        MPOINT.replace("n_segments: 3", "n_segments: 1e6") + "search: {method: grid}\n",
        "n_segments",
        "allows",
    ),
    (
        "n_segments_study",
        "sweep",
        MPOINT.replace("n_segments: 3", "study: refinement\nn_segments: [2, 1e6]"),
        "n_segments.1",
        "allows",
    ),
    (
        "grid_points",  # five modest axes: more points than int64 counts
        "sweep",
        "model: tube3\ngrid:\n"
        + "".join(
            f"  {p}: {{start: 0.5, stop: 1.0, num: 10000}}\n" for p in ("u0", "xi", "rho", "h", "T")
        ),
        "grid",
        "allows",
    ),
    (
        "explicit_chunk",
        "sweep",
        "model: tube3\ngrid:\n  u0: {start: 0.01, stop: 1.0, num: 2000}\n"
        "  xi: {start: 0.01, stop: 15.0, num: 2000}\nchunk: 4000000\n",
        "chunk",
        "one chunk",
    ),
    ("fit_starts", "fit", FIT + "search: {starts: 5000}\n", "search.starts", "memory"),
    (
        "fit_steps",
        "fit",
        FIT + "optimizer: {steps: 1e12}\n",
        "optimizer.steps",
        "memory",
    ),
    (
        "fit_n_segments",
        "fit",
        FIT.replace("n_segments: 3", "n_segments: 1e6"),
        "n_segments",
        "allows",
    ),
]


def _argv(folder: Path, command: str, text: str) -> list[str]:
    config = folder / "x.yaml"
    config.write_text(text)
    if command == "fit":
        config.write_text(text + f"output: {folder / 'out' / 'fit.yaml'}\n")
        return ["fit", str(config)]
    return ["sweep", str(config), "--out", str(folder / "out" / "x.h5"), "--quiet"]


@pytest.fixture(scope="module")
def bomb_results(tmp_path_factory):
    """Every bomb run once, all in one process capped at `ADDRESS_SPACE` with `MEMORY_LIMIT` (so that
    a regression that allocates fails instead of eating the machine): name -> (folder, rc, stderr)."""
    folders = {name: tmp_path_factory.mktemp(name) for name, *_ in BOMBS}
    argvs = [_argv(folders[name], command, text) for name, command, text, _, _ in BOMBS]
    env = {
        **os.environ,
        "HOSEJAX_MEMORY_LIMIT": MEMORY_LIMIT,
        "HOSEJAX_CACHE_DIR": "off",
        "JAX_PLATFORMS": "cpu",
    }
    proc = subprocess.run(
        [sys.executable, "-c", DRIVER, json.dumps(argvs), str(ADDRESS_SPACE)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    return {
        name: (folders[name], r["rc"], r["stderr"])
        for (name, *_), r in zip(BOMBS, results, strict=True)
    }


@pytest.mark.parametrize(
    "name, key, word", [(b[0], b[3], b[4]) for b in BOMBS], ids=[b[0] for b in BOMBS]
)
def test_a_size_too_large_is_refused_at_once_with_one_line(bomb_results, name, key, word):
    folder, rc, stderr = bomb_results[name]
    assert rc == 2, stderr[-2000:]
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith(f"hosejax: error: {folder / 'x.yaml'}:"), line
    assert f": {key}: " in line, line
    assert word in line, line
    assert "Traceback" not in stderr
    out = folder / "out"
    assert not out.exists() or not any(out.iterdir())


def test_the_checks_name_the_file_line_and_key_like_other_config_errors(tmp_path, monkeypatch):
    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", MEMORY_LIMIT)
    path = tmp_path / "x.yaml"
    path.write_text(TUBE.replace("num: 20", "num: 1e12"))
    with pytest.raises(ConfigSizeError) as err:
        load_config(path)
    assert isinstance(err.value, limits.SizeError) and isinstance(err.value, UserError)
    assert str(err.value).startswith(f"{path}:3: grid.u0.num: grid.u0.num = 1,000,000,000,000 ")
    assert "lower grid.u0.num or split the axis" in str(err.value)


def test_one_item_too_large_is_refused_at_layout_naming_the_key(tmp_path, monkeypatch):
    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", MEMORY_LIMIT)
    path = tmp_path / "x.yaml"
    path.write_text(MPOINT + "search: {starts: 20000}\n")
    cfg = load_config(path)  # the reader lets it pass: the start points alone fit
    with pytest.raises(ConfigSizeError, match=r"x\.yaml:5: search\.starts: with search\.starts"):
        tasks.layout(cfg)


# ---- chunks made smaller to fit, with the same results -------------------------------------------

SMALL = {
    "grid_and_trajectories": """\
        model: tube3
        grid:
          u0: {start: 0.05, stop: 1.0, num: 8}
          xi: {start: 0.5, stop: 5.0, num: 3}
        compute: [equilibria, stability, trajectories]
        trajectories: {t1: 1.0, saveat: {num: 5}, x0: {values: [0.0]}, xdot0: {values: [1.0, -1.0]}}
        """,
    "folds": """\
        model: tube3
        grid:
          u0: {start: 0.05, stop: 1.0, num: 8}
          xi: {start: 0.5, stop: 5.0, num: 6}
        compute: [equilibria, folds]
        fold_axis: u0
        fold_samples: 64
        """,
}


def _items(cfg) -> dict[str, int]:
    model, lay = MODELS[cfg.model], tasks.layout(cfg)
    sizes = {c.name: len(c.values) for c in lay.coords}
    return {g.name: model.memory_per_item(cfg, g, sizes) for g in lay.groups}


#: how many of the largest item the memory limit leaves room for, per config (enough for the small
#: items of the other groups and the bookkeeping, too few for the default chunks)
ROOM = {"grid_and_trajectories": 8, "folds": 2.5}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_a_chunk_too_large_is_made_smaller_with_the_same_results(tmp_path, monkeypatch, name):
    from hosejax.sweep.runner import run_sweep

    cfg = parse_config(textwrap.dedent(SMALL[name]), source=str(tmp_path / "c.yaml"))
    default = tasks.layout(cfg)
    items = _items(cfg)
    biggest = max(items.values())
    room = ROOM[name] * biggest
    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", str(int(room / limits.MEMORY_SHARE)))
    small = tasks.layout(cfg)
    shrunk = [
        g.name for g, d in zip(small.groups, default.groups, strict=True) if g.per_task < d.per_task
    ]
    assert shrunk, (items, [g.per_task for g in default.groups])
    for g in small.groups:
        assert 1 <= g.per_task and g.per_task * items[g.name] <= room + 1
    run_sweep(cfg, tmp_path / "small.h5")
    monkeypatch.delenv("HOSEJAX_MEMORY_LIMIT")
    run_sweep(cfg, tmp_path / "default.h5")

    with h5py.File(tmp_path / "small.h5", "r") as f:
        plan = {p["group"]: p["per_task"] for p in json.loads(f["_hosejax"].attrs["plan"])}
    assert plan == {g.name: g.per_task for g in small.groups}
    a, b = datasets(tmp_path / "small.h5"), datasets(tmp_path / "default.h5")
    for data in (a, b):  # the bookkeeping differs (more chunks), the numbers must not
        for key in [k for k in data if k.startswith("_hosejax")]:
            data.pop(key)
    assert sorted(a) == sorted(b)
    for key in a:  # equal; floats to rounding (XLA vectorizes a smaller batch differently)
        if a[key].dtype.kind == "f" and key.startswith("traj_"):
            # an adaptive solve: its step sizes are a power of the error norm, which XLA evaluates
            # to 1 ulp differently at other vector widths; the steps move, the samples by ~10 ulp
            scale = np.nanmax(np.abs(b[key]))
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-13 * scale, err_msg=key)
        elif a[key].dtype.kind == "f":
            np.testing.assert_allclose(a[key], b[key], rtol=4 * np.finfo(float).eps, err_msg=key)
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_given_chunk_is_refused_not_changed_and_an_existing_plan_is_kept(monkeypatch):
    text = textwrap.dedent(SMALL["grid_and_trajectories"])
    cfg = parse_config(text + "chunk: 24\n", source="c.yaml")
    item = _items(cfg)["grid"]
    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", str(int(16 * item / limits.MEMORY_SHARE)))
    with pytest.raises(ConfigSizeError, match=r"^c\.yaml:\d+: chunk: one chunk of 24 points .*"):
        tasks.layout(cfg)
    auto = parse_config(text, source="c.yaml")
    assert tasks.layout(auto).group("grid").per_task == 16
    assert tasks.layout(auto, per_task={"grid": 3}).group("grid").per_task == 3  # a resumed plan
    with pytest.raises(limits.SizeError, match="a chunk of the existing result"):
        tasks.layout(auto, per_task={"grid": 24})


def test_result_bytes_counts_every_dataset_at_full_size(tmp_path):
    from hosejax.sweep.runner import run_sweep

    cfg = parse_config(textwrap.dedent(SMALL["grid_and_trajectories"]))
    lay = tasks.layout(cfg)
    expected = 0
    sizes = {c.name: len(c.values) for c in lay.coords}
    for g in lay.groups:
        for v in g.variables:
            expected += int(np.prod([sizes[d] for d in (*g.base_dims, *v.dims)])) * v.dtype.itemsize
    expected += sum(c.values.nbytes for c in lay.coords)
    expected += sum(np.asarray(d).nbytes for _, _, d, _ in lay.statics) + lay.n_tasks
    assert lay.data_bytes == expected
    run_sweep(cfg, tmp_path / "r.h5")
    on_disk = (tmp_path / "r.h5").stat().st_size
    assert lay.data_bytes <= on_disk <= lay.data_bytes + (1 << 20)


def test_result_bytes_of_a_huge_grid_does_not_overflow():
    text = "model: tube3\ngrid:\n" + "".join(
        f"  {p}: {{start: 0.5, stop: 1.0, num: 10000}}\n" for p in ("u0", "xi", "rho")
    )
    cfg = parse_config(text)
    lay = tasks.layout(cfg)
    assert lay.data_bytes > 10**12 * 8 * 4  # x_eq alone: 10^12 points x 4 branches
