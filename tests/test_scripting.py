"""Scripting hosejax: config overrides on the command line, the resolved config, a config on stdin,
several files for info and plot, JSON from every command that reports, and a `--help` that does not
start JAX. Numbers are checked against the files themselves (read with h5py), not against the
command's own text."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from hosejax.cli import main
from hosejax.errors import ConfigError
from hosejax.sweep.config import load_config, parse_config, resolved_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

SMALL = """\
model: tube3
grid:
  u0: {start: 0.0, stop: 2.0, num: 9}
compute: [equilibria, folds]
"""


def _same_sweep(a, b) -> None:
    """Two configs describe the same sweep: model, axes, fixed parameters, kinds, settings, output."""
    assert a.model == b.model and a.name == b.name and a.output == b.output
    assert a.compute == b.compute and a.chunk == b.chunk and a.compress == b.compress
    assert a.params == b.params
    assert [(x.name, tuple(np.asarray(x.values))) for x in a.axes] == [
        (x.name, tuple(np.asarray(x.values))) for x in b.axes
    ]
    assert _plain(a.settings) == _plain(b.settings)
    assert _plain(a.trajectories) == _plain(b.trajectories)
    assert a.fold_axis == b.fold_axis and a.fold_samples == b.fold_samples


def _plain(value):
    """Dataclasses, arrays and containers as nested lists and dicts (comparable with ==)."""
    import dataclasses

    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


# ---- overrides ------------------------------------------------------------------------------------


def test_override_equals_editing_the_file(tmp_path):
    edited = SMALL.replace("num: 9", "num: 400") + "params: {rho: 9}\ncompute: [equilibria]\n"
    edited = edited.replace("compute: [equilibria, folds]\n", "", 1)
    (tmp_path / "small.yaml").write_text(SMALL)
    (tmp_path / "edited").mkdir()
    (tmp_path / "edited" / "small.yaml").write_text(edited)
    got = load_config(
        tmp_path / "small.yaml", ["grid.u0.num=400", "params.rho=9", "compute=[equilibria]"]
    )
    _same_sweep(got, load_config(tmp_path / "edited" / "small.yaml"))
    assert got.axes[0].num == 400 and got.params["rho"] == 9.0
    assert "grid.u0.num=400" in got.source  # the result records what ran


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("grid.u0.num=abc", "override grid.u0.num=abc: grid.u0.num: expected a number"),
        ("params.rho=-1", "override params.rho=-1: params.rho: rho"),
        ("grid=3", "override grid=3: grid: expected a mapping"),
        ("compute=[nothing]", "override compute=[nothing]: compute"),
        ("grid.u0.num.deeper=3", "override grid.u0.num.deeper=3: grid.u0.num is int"),
        ("plot.bogus=1", "override plot.bogus=1: plot"),
    ],
)
def test_override_errors_name_the_override(tmp_path, override, message):
    (tmp_path / "small.yaml").write_text(SMALL)
    with pytest.raises(ConfigError) as err:
        load_config(tmp_path / "small.yaml", [override])
    assert message in str(err.value)
    assert not re.search(
        r"small\.yaml:\d", str(err.value)
    )  # no line: the value is not from the file


def test_an_error_in_the_file_keeps_its_line(tmp_path):
    (tmp_path / "bad.yaml").write_text(SMALL.replace("num: 9", "num: -9"))
    with pytest.raises(ConfigError, match=r"bad\.yaml:3: grid\.u0") as err:
        load_config(tmp_path / "bad.yaml", ["params.rho=9"])
    assert "override" not in str(err.value)


@pytest.mark.parametrize("bad", ["grid.u0.num", "=3", "1grid=3", "grid..u0=3", "a=[1,"])
def test_malformed_override_is_a_usage_error(tmp_path, capsys, bad):
    (tmp_path / "small.yaml").write_text(SMALL)
    assert main(["sweep", str(tmp_path / "small.yaml"), bad, "--print-config"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "override" in err and bad.split("=")[0] in err


def test_overrides_after_flags_and_print_config(tmp_path, capsys):
    (tmp_path / "small.yaml").write_text(SMALL)
    argv = ["sweep", str(tmp_path / "small.yaml"), "--force", "grid.u0.num=5", "--print-config"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "num: 5" in out and not (tmp_path / "sweeps").exists()  # printed, nothing ran


@pytest.mark.parametrize(
    "config",
    sorted(p.name for p in CONFIGS.glob("*.yaml") if not p.name.startswith("fit_")),
)
def test_print_config_reads_back_as_the_same_sweep(config, tmp_path):
    """The resolved config of every shipped sweep config, read back, is the same sweep."""
    cfg = load_config(CONFIGS / config)
    again = parse_config(resolved_config(cfg), source=str(tmp_path / config), path=None)
    _same_sweep(cfg, again)


def test_config_on_stdin_is_the_file(tmp_path):
    text = (CONFIGS / "fig3_2.yaml").read_text()
    run = subprocess.run(
        [sys.executable, "-m", "hosejax", "sweep", "-", "grid.u0.num=11", "--print-config"],
        input=text,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    from_stdin = parse_config(run.stdout)
    _same_sweep(from_stdin, load_config(CONFIGS / "fig3_2.yaml", ["grid.u0.num=11"]))
    empty = subprocess.run(
        [sys.executable, "-m", "hosejax", "sweep", "-"],
        input="",
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert empty.returncode == 2 and "standard input" in empty.stderr
    assert not (tmp_path / "sweeps").exists()


# ---- several files, JSON -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("scripting")
    paths = []
    for k, rho in enumerate((9, 11)):
        (root / f"r{k}.yaml").write_text(
            SMALL + f"params: {{rho: {rho}}}\noutput: {root}/r{k}.h5\n"
        )
        assert main(["sweep", str(root / f"r{k}.yaml"), "--quiet"]) == 0
        paths.append(root / f"r{k}.h5")
    return paths


def test_sweep_json_summary_matches_the_file(results, tmp_path, capsys):
    config = results[0].with_suffix(".yaml")
    out = tmp_path / "again.h5"
    assert main(["sweep", str(config), "--out", str(out), "--json", "--quiet"]) == 0
    record = json.loads(capsys.readouterr().out)
    with h5py.File(out) as f:
        assert record["points"] == f["u0"].size == 9
        assert record["status"] == f.attrs["status"] == "complete"
        assert record["computed_tasks"] == int(np.sum(f["_hosejax/task_done"][...]))
    assert record["path"] == str(out) and record["kind"] == "sweep"


def test_info_several_files_globs_and_json(results, capsys):
    pattern = str(results[0].parent / "r*.h5")
    assert main(["info", pattern, "--json"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    for line, path in zip(lines, results, strict=True):
        rec = json.loads(line)
        with h5py.File(path) as f:
            u0 = f["u0"][...]
            assert rec["axes"]["u0"] == {
                "num": u0.size,
                "spacing": "linear",
                "start": float(u0[0]),
                "stop": float(u0[-1]),
            }
            assert rec["params"]["rho"] == float(f.attrs["param_rho"])
            assert rec["variables"]["x_eq"]["units"] == f["x_eq"].attrs["units"]
            assert rec["variables"]["x_eq"]["dims"] == ["u0", "branch"]
        assert rec["status"] == "complete" and rec["path"] == str(path)


def test_info_goes_on_past_a_missing_file(results, capsys):
    missing = results[0].parent / "absent.h5"
    assert main(["info", str(results[0]), str(missing), str(results[1])]) == 2
    captured = capsys.readouterr()
    assert captured.out.count(": complete") == 2
    assert captured.err.count("\n") == 1 and "absent.h5" in captured.err


def test_a_glob_that_matches_nothing(results, capsys):
    assert main(["info", str(results[0].parent / "nothing*.h5")]) == 2
    assert "no file matches" in capsys.readouterr().err


def test_plot_several_results(results, tmp_path, capsys):
    assert main(["plot", *map(str, results), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == 2 and all(Path(p).is_file() for p in printed)
    assert {Path(p).parent for p in printed} == {tmp_path}


def test_track_and_koopman_json_match_their_files(tmp_path, capsys):
    exp, snaps, koop = tmp_path / "exp", tmp_path / "s.h5", tmp_path / "k.h5"
    assert main(["synth", "--out", str(exp), "--frames", "5", "--quiet"]) == 0
    track = ["track", "--left", exp / "left", "--right", exp / "right"]
    track += ["--rest-left", exp / "rest_left.png", "--rest-right", exp / "rest_right.png"]
    track += ["--dt", "1", "--points", "16", "--out", snaps, "--json", "--quiet"]
    capsys.readouterr()
    assert main([str(a) for a in track]) == 0
    rec = json.loads(capsys.readouterr().out)
    with h5py.File(snaps) as f:
        assert (rec["trials"], rec["frames"], rec["points"]) == f["xyz"].shape[:3]
    assert main(["koopman", str(snaps), "--out", str(koop), "--json", "--quiet"]) == 0
    rec = json.loads(capsys.readouterr().out)
    with h5py.File(koop) as f:
        eigs = f["eig_re"][...] + 1j * f["eig_im"][...]
        for t, trial in enumerate(rec["trials"]):
            for mode in trial["leading_modes"]:
                lam = eigs[t, mode["mode"]]
                assert mode["eigenvalue"] == pytest.approx([lam.real, lam.imag], rel=1e-12)
                assert mode["abs"] == pytest.approx(abs(lam), rel=1e-12)
    assert rec["kind"] == "koopman" and rec["dt"] == 1.0


# ---- start-up -------------------------------------------------------------------------------------

_LOADED = """
import sys
from hosejax.cli import main
try:
    main([{arg!r}])
except SystemExit:
    pass
print(sorted({{m.split(".")[0] for m in sys.modules}} & {{"jax", "jaxlib", "matplotlib", "h5py"}}))
"""


@pytest.mark.parametrize("arg", ["--help", "--version"])
def test_help_and_version_do_not_start_jax(arg):
    run = subprocess.run(
        [sys.executable, "-c", _LOADED.format(arg=arg)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert run.stdout.strip().splitlines()[-1] == "[]"


_X64 = """
import {first}
import {second}
import jax.numpy as jnp, jax
print(jnp.zeros(1).dtype, jax.config.jax_enable_x64)
"""


@pytest.mark.parametrize(("first", "second"), [("hosejax", "jax"), ("jax", "hosejax")])
def test_float64_whichever_is_imported_first(first, second):
    """hosejax imports nothing heavy, but JAX runs in float64 however the two are imported."""
    run = subprocess.run(
        [sys.executable, "-c", _X64.format(first=first, second=second)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert run.stdout.split() == ["float64", "True"]


def test_fit_from_stdin_json_matches_its_record(tmp_path):
    """A fit config on stdin (its data file found from the current folder); its JSON outcome is the
    record file's (read with yaml)."""
    import shutil

    import yaml

    # the shipped data fit (no event scan to start from: the cheaper of the two shipped fits)
    (tmp_path / "data").mkdir()
    shutil.copy(CONFIGS / "data" / "equilibria_xi2.csv", tmp_path / "data")
    out = tmp_path / "fit.yaml"
    run = subprocess.run(
        [sys.executable, "-m", "hosejax", "fit", "-", "--out", str(out), "--json", "--quiet"],
        input=(CONFIGS / "fit_equilibria.yaml").read_text(),
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    rec = json.loads(run.stdout)
    written = yaml.safe_load(out.read_text())
    assert rec["status"] == "converged" and rec["path"] == str(out)
    assert rec["fitted"]["xi"] == pytest.approx(float(written["fitted"]["xi"]), rel=1e-12)
    sigma = float(written["uncertainty"]["xi"])
    assert rec["uncertainty"]["xi"] == pytest.approx(sigma, rel=1e-12, abs=0)


@pytest.mark.parametrize("value", ["-1e9", "-2e0", "-0.5", "-.25", "-1E-3"])
def test_a_negative_number_is_a_flag_value_in_every_form(capsys, value):
    """`--u0 -1e9` is the value -1e9 (argparse alone takes it for a flag), the same as `--u0=-1e9`."""
    assert main(["point", "--u0", value, "--json"]) == 0
    spaced = json.loads(capsys.readouterr().out)
    assert main(["point", f"--u0={value}", "--json"]) == 0
    assert spaced == json.loads(capsys.readouterr().out)
    assert spaced["params"]["u0"] == float(value)
