"""Every numeric flag of every command has a declared range, and every value outside it (nan, inf,
-inf, a finite value past a bound) ends the command with one line naming the flag and exit 2, before
anything is computed; sizes larger than the machine are refused before they are allocated; damaged
or misplaced input files end in one line.

The flags are found by walking the real parsers (`hosejax.cli.build_parser`), so a numeric flag added
without a range (a plain ``type=float``/``int``, or a numeric default without a `Bounded` type) makes
`test_every_numeric_flag_declares_its_range` fail, and a new flag with a range is tested by the
parametrized tests below without being named here."""

from __future__ import annotations

import argparse
import math
import struct
import warnings
import zlib
from pathlib import Path

import h5py
import numpy as np
import pytest

from hosejax.cli import build_parser, main
from hosejax.cli.common import Bounded, Range, count, number


def _commands():
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _flags():
    """(command, flag, action) for every optional flag of every command."""
    for name, sub in _commands():
        for action in sub._actions:
            if action.option_strings and not isinstance(action, argparse._HelpAction):
                yield name, action.option_strings[-1], action


NUMERIC = [(c, f, a) for c, f, a in _flags() if isinstance(a.type, Bounded)]
IDS = [f"{c} {f}" for c, f, _ in NUMERIC]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(code, err, *needles):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hosejax: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# ---- the declaration ------------------------------------------------------------------------------


def test_the_walk_finds_the_numeric_flags_of_every_kind():
    found = {(c, f) for c, f, _ in NUMERIC}
    for expected in [
        ("flutter", "--u-max"),
        ("flutter", "--num"),
        ("flutter", "--gamma"),  # generated from a model parameter
        ("flutter", "--modes"),  # generated from a model option
        ("point", "--h"),
        ("scan", "--from"),
        ("track", "--dt"),
        ("synth", "--seed"),
        ("sweep", "--startup-timeout"),
        ("koopman", "--rank"),
    ]:
        assert expected in found, expected
    assert len(NUMERIC) > 60


def test_every_numeric_flag_declares_its_range():
    """A flag with any `type` must be `Bounded` (number/count or a model's declaration), and a flag
    whose default is a number must have a type: no numeric flag without a range."""
    bare = []
    for command, flag, action in _flags():
        numeric_default = isinstance(action.default, int | float) and not isinstance(
            action.default, bool
        )
        if action.type is not None and not isinstance(action.type, Bounded):
            bare.append(f"{command} {flag}: type {action.type!r}")
        elif action.type is None and numeric_default and action.nargs != 0:
            bare.append(f"{command} {flag}: default {action.default!r} without a type")
    assert not bare, "numeric flags without a declared range: " + "; ".join(bare)


@pytest.mark.parametrize("command,flag,action", NUMERIC, ids=IDS)
def test_the_help_says_the_range_and_the_default_is_inside_it(command, flag, action):
    assert action.type.help() in action.help, (flag, action.help)
    if action.default is not None and action.type.checked_by is None:
        assert action.type(str(action.default)) == action.default


# ---- values outside the range: one line, exit 2, naming the flag ---------------------------------


@pytest.mark.parametrize("command,flag,action", NUMERIC, ids=IDS)
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_value_is_one_line_naming_the_flag(capsys, command, flag, action, value):
    code, out, err = run(capsys, command, f"{flag}={value}")
    line = _one_line_error(code, err, flag)
    assert out == ""
    assert "whole number" in line if action.type.range.whole else "finite number" in line


@pytest.mark.parametrize("command,flag,action", NUMERIC, ids=IDS)
def test_a_value_past_a_bound_is_one_line_naming_the_flag(capsys, command, flag, action):
    kind = action.type
    outside = kind.range.outside()
    if not outside:
        assert not kind.range.whole and kind.range.lo is None and kind.range.hi is None
        return  # any finite value (the non-finite ones are tested above)
    for value in outside:
        text = str(int(value)) if kind.range.whole else repr(float(value))
        if kind.checked_by is None:  # refused while parsing, before anything runs
            code, out, err = run(capsys, command, f"{flag}={text}")
            _one_line_error(code, err, flag, kind.range.rule(), "got")
        else:  # a model option: refused by the model, before it computes anything
            argv = _model_argv(command, flag)
            code, out, err = run(capsys, *argv, f"{flag}={text}")
            _one_line_error(code, err, flag)
        assert out == ""


def _model_argv(command: str, flag: str) -> list[str]:
    """A command line that reaches the model owning option `flag` (its required options given)."""
    from hosejax.cli import flags
    from hosejax.settings import REQUIRED

    capability = {"point": "point", "scan": "scan", "flutter": "critical_flows"}[command]
    key = flag.removeprefix("--").replace("-", "_")
    model = next(m for m in flags.offering(capability) if key in {s.key for s in m.point_options})
    argv = [command, "--model", model.name]
    if command == "scan":
        argv += ["--axis", next(iter(model.parameters)), "--from", "0.1", "--to", "0.2"]
    for s in model.point_options:  # required ones (a None or REQUIRED default) at their minimum + 1
        if s.key != key and (s.default is None or s.default is REQUIRED) and s.kind == "whole":
            argv += ["--" + s.key.replace("_", "-"), str(int(s.minimum or 0) + 1)]
    return argv


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["flutter", "--gamma", "nan"], "--gamma must be a finite number, got nan"),
        (["flutter", "--alpha", "inf"], "--alpha must be a finite number >= 0, got inf"),
        (["flutter", "--sigma", "nan"], "--sigma must be a finite number >= 0, got nan"),
        (["flutter", "--u-max", "inf"], "--u-max must be a finite number > 0, got inf"),
        (["flutter", "--model", "articulated", "--e", "nan"], "--e must be a finite number"),
        (["flutter", "--num", "-5"], "--num must be at least 2, got -5"),
        (["flutter", "--num", "0"], "--num must be at least 2, got 0"),
        (["track", "--dt", "inf"], "--dt must be a finite number > 0, got inf"),
        (["track", "--smooth", "nan"], "--smooth must be a finite number >= 0, got nan"),
        (["synth", "--omega", "nan"], "--omega must be a finite number, got nan"),
        (["synth", "--dt", "inf"], "--dt must be a finite number > 0, got inf"),
        (["synth", "--amplitude", "inf"], "--amplitude must be a finite number >= 0, got inf"),
        (["synth", "--noise", "nan"], "--noise must be a finite number >= 0, got nan"),
        (["synth", "--angle", "0"], "--angle must be > 0 and < 180, got 0.0"),
        (["synth", "--seed", "-1"], "--seed must be at least 0, got -1"),
        (["synth", "--frames", "2.5"], "--frames must be a whole number >= 3, got 2.5"),
        (["point", "--h", "-1"], "--h must be > 0, got -1.0 for h (rest length of one segment"),
        (["koopman", "x.h5", "--energy", "1.5"], "--energy must be > 0 and <= 1, got 1.5"),
        (["koopman", "x.h5", "--rank", "0"], "--rank must be at least 1, got 0"),
        (
            ["sweep", "c.yaml", "--startup-timeout", "0"],
            "--startup-timeout must be > 0 and <= 1,000,000, got 0.0",
        ),
    ],
)
def test_the_reported_values_are_refused_with_their_range(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    _one_line_error(code, err, needle)
    assert out == ""


def test_whole_numbers_take_the_exponent_form():
    assert count(2)("1e3") == 1000 and count(0)("7") == 7
    assert number(0, exclusive=True).range == Range(0, None, lo_open=True)
    r = number(0, 1, exclusive="lo").range
    assert r.rule() == "> 0 and <= 1" and r.text() == "a finite number > 0 and <= 1"
    assert not r.inside(0.0) and r.inside(1.0) and not r.inside(math.nan)
    assert Range(0, None, True).union(Range(-1, 3)) == Range(-1, None)


def test_a_model_parameter_outside_the_chosen_models_own_range_is_refused(capsys):
    """The parse-level range is the loosest of the models that have the parameter; the chosen
    model's own is checked once --model is known (vi's oscillator has k > 0, the circle k >= 0)."""
    from hosejax.cli import flags
    from hosejax.models import MODELS

    tight = MODELS["oscillator"].parameters["k"]
    loose = MODELS["circle"].parameters["k"]
    kind = flags.parameter_type(loose, [tight])
    assert kind(str(0.0)) == 0.0  # inside the union

    class Args:
        _parameters = ("k",)
        param_k = 0.0

    with pytest.raises(Exception, match=r"--k must be > 0 for --model oscillator, got 0.0"):
        flags.parameter_values(Args, MODELS["oscillator"])


# ---- cross-flag rules, before any computation and without numpy warnings ------------------------


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--from=-1e308", "--to", "1e308"], "wider than float64 can hold"),
        (["--from", "1", "--to", "1.0000000000000002", "--num", "3"], "closer than float64"),
        (["--from", "-1", "--to", "1", "--axis", "h"], "leaves the valid range of h"),
    ],
)
def test_a_scan_range_that_cannot_be_sampled_is_refused_first(capsys, argv, needle):
    if "--axis" not in argv:
        argv = ["--axis", "u0", *argv]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would end the command here
        code, out, err = run(capsys, "scan", *argv)
    _one_line_error(code, err, needle)


# ---- sizes the machine cannot hold: refused before they are allocated ----------------------------


def _frames(folder: Path, n: int = 3, size=(8, 6)) -> Path:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        Image.new("L", size, 4).save(folder / f"f{i}.png")
    return folder


def _experiment(tmp_path: Path, n: int = 3) -> list[str]:
    from PIL import Image

    left, right = _frames(tmp_path / "left", n), _frames(tmp_path / "right", n)
    Image.new("L", (8, 6), 4).save(tmp_path / "rest_left.png")
    Image.new("L", (8, 6), 4).save(tmp_path / "rest_right.png")
    return [
        "--left", left, "--right", right, "--rest-left", tmp_path / "rest_left.png",
        "--rest-right", tmp_path / "rest_right.png",
    ]  # fmt: skip


@pytest.mark.parametrize(
    "argv,needle",
    [
        (
            ["scan", "--axis", "u0", "--from", "0", "--to", "1", "--num", "1e10"],
            "--num 10,000,000,000",
        ),
        (["point", "--model", "mpoint", "--n-segments", "3", "--starts", "1e11"], "--starts"),
        (["flutter", "--model", "articulated", "--joints", "1e5"], "--joints 100,000"),
        (["synth", "--frames", "1e8"], "--frames 100,000,000"),
        (["track", "--dt", "1", "--points", "1e9"], "--points 1,000,000,000"),
    ],
)
def test_a_size_larger_than_memory_is_refused_before_it_is_allocated(
    capsys, monkeypatch, tmp_path, argv, needle
):
    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", "1G")
    if argv[0] == "synth":
        argv = [*argv, "--out", tmp_path / "exp"]
    if argv[0] == "track":
        argv = [*argv, *_experiment(tmp_path), "--out", tmp_path / "s.h5"]
    code, out, err = run(capsys, *argv)
    _one_line_error(code, err, needle, "of memory, more than this machine can hold", "1.07 GB")
    assert out == ""
    assert not (tmp_path / "exp").exists() and not (tmp_path / "s.h5").exists()


def test_more_modes_than_the_galerkin_basis_resolves_is_a_hard_limit(capsys):
    from hosejax.models.pipes.cantilever import MAX_MODES, beam_roots

    code, out, err = run(capsys, "flutter", "--modes", "1e5")
    _one_line_error(code, err, f"--modes is 100,000, more than the {MAX_MODES} hosejax allows")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the last allowed mode's root is still finite, no overflow
        assert np.isfinite(beam_roots(MAX_MODES)).all()
        with pytest.raises(RuntimeWarning, match="overflow"):  # one more overflows cosh
            beam_roots.__wrapped__(MAX_MODES + 1)


# ---- image files: decompression bombs and frames larger than memory ------------------------------


def _png_header(path: Path, width: int, height: int) -> Path:
    """A tiny PNG whose header says width x height (8-bit grey): what Pillow checks on open."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    head = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    body = chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)
    return path


def test_a_decompression_bomb_frame_is_one_line_naming_the_file(capsys, tmp_path):
    argv = _experiment(tmp_path)
    bomb = _png_header(tmp_path / "left" / "f0.png", 30000, 30000)
    assert bomb.stat().st_size < 200
    code, out, err = run(capsys, "track", *argv, "--dt", "1", "--out", tmp_path / "s.h5", "--quiet")
    _one_line_error(code, err, str(bomb), "decompression bomb", "900,000,000 pixels")
    assert not (tmp_path / "s.h5").exists()


def test_a_frame_larger_than_memory_is_refused_from_its_header(monkeypatch, tmp_path):
    from hosejax.camera.images import read_image
    from hosejax.limits import SizeError

    monkeypatch.setenv("HOSEJAX_MEMORY_LIMIT", "10M")
    big = _png_header(tmp_path / "big.png", 4000, 4000)  # 16 M pixels: below Pillow's bomb limit
    with pytest.raises(
        SizeError, match=r"big\.png \(4000x4000 pixels\) needs .* crop or downscale"
    ):
        read_image(big)


# ---- damaged or misplaced input files ------------------------------------------------------------


def _snapshot_file(path: Path, dt: float | None = 0.5) -> Path:
    """A minimal snapshot file, as `hosejax.camera.pipeline.read_snapshots` reads it."""
    rng = np.random.default_rng(1)
    with h5py.File(path, "w") as f:
        f.attrs["hosejax_kind"] = "snapshots"
        f.attrs["units"] = "px"
        if dt is not None:
            f.attrs["dt"] = dt
        f["xyz"] = rng.normal(size=(1, 12, 4, 3))
        f["valid"] = np.ones((1, 12, 4), dtype=bool)
        f["time"] = np.arange(12) * (dt or 1.0)
    return path


def test_a_snapshot_file_without_its_dt_is_one_line(capsys, tmp_path):
    snaps = _snapshot_file(tmp_path / "snap.h5", dt=None)
    code, out, err = run(capsys, "koopman", snaps, "--out", tmp_path / "k.h5")
    _one_line_error(
        code, err, f"{snaps}: not a complete hosejax snapshot file: no 'dt' attribute", "--force"
    )
    assert not (tmp_path / "k.h5").exists()
    bad = _snapshot_file(tmp_path / "bad.h5", dt=-1.0)
    code, out, err = run(capsys, "koopman", bad, "--out", tmp_path / "k.h5")
    _one_line_error(code, err, "its 'dt' attribute is", "not a time step > 0")


def test_a_complete_minimal_snapshot_file_is_analysed(capsys, tmp_path):
    """The minimal file of the test above, with its dt, is a snapshot file (the test can fail)."""
    snaps = _snapshot_file(tmp_path / "snap.h5")
    code, out, err = run(capsys, "koopman", snaps, "--out", tmp_path / "k.h5")
    assert code == 0, err
    assert (tmp_path / "k.h5").exists()


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("result")
    config = folder / "c.yaml"
    config.write_text(
        "model: tube3\ngrid:\n  u0: {start: 0.1, stop: 1, num: 3}\n"
        + f"output: {folder / 'r.h5'}\n"
    )
    assert main(["sweep", str(config), "--quiet"]) == 0
    return folder / "r.h5"


def test_a_result_without_its_status_is_one_line(capsys, result, tmp_path):
    assert run(capsys, "info", result)[0] == 0
    damaged = tmp_path / "r.h5"
    damaged.write_bytes(result.read_bytes())
    with h5py.File(damaged, "a") as f:
        del f.attrs["status"]
    for command in (["info", damaged], ["plot", damaged, "--out", tmp_path]):
        code, out, err = run(capsys, *command)
        _one_line_error(
            code, err, f"{damaged}: not a complete hosejax sweep result: no 'status' attribute"
        )
        assert out == ""
    assert not list(tmp_path.glob("*.png"))


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["info", ""], "an empty file name ('') is not a result file"),
        (["info", "{dir}/"], "is a folder, not a result file"),
        (["plot", "{dir}/"], "is a folder, not a result file"),
        (["koopman", "{dir}/"], "is a folder, not a snapshot file"),
        (["merge", "{dir}/"], "is a folder, not a result file"),
    ],
)
def test_a_folder_given_as_a_file_is_one_line(capsys, tmp_path, argv, needle):
    argv = [a.format(dir=tmp_path) for a in argv]
    code, out, err = run(capsys, *argv)
    _one_line_error(code, err, needle)


def _wide_config(tmp_path: Path) -> Path:
    source = Path(__file__).parents[1] / "configs" / "fig3_6.yaml"
    text = source.read_text().replace(
        "u0: {start: 0.01, stop: 1.0, num: 200}", "u0: {start: -1e308, stop: 1e308, num: 200}"
    )
    assert "-1e308" in text
    config = tmp_path / "wide.yaml"
    config.write_text(text + f"output: {tmp_path / 'wide.h5'}\n")
    return config


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the next test's subject
def test_a_config_axis_of_unbounded_width_is_one_line(capsys, tmp_path):
    code, out, err = run(capsys, "sweep", _wide_config(tmp_path), "--quiet")
    _one_line_error(code, err, "wide.yaml:", "grid.u0")
    assert "wider than float64 can hold" in err
    assert not (tmp_path / "wide.h5").exists()


def test_a_config_axis_of_unbounded_width_prints_no_numpy_warning(capsys, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code, out, err = run(capsys, "sweep", _wide_config(tmp_path), "--quiet")
    _one_line_error(code, err, "wide.yaml:", "grid.u0")
    assert "wider than float64 can hold" in err


# ---- hosejax sweep --startup-timeout -------------------------------------------------------------


def test_startup_timeout_reaches_the_distributed_start(capsys, monkeypatch, tmp_path):
    from hosejax.cli.common import UsageError
    from hosejax.sweep import distributed, runner

    assert build_parser().parse_args(["sweep", "c.yaml"]).startup_timeout == 120.0
    seen = {}

    def initialize(*args, **kwargs):
        seen.update(kwargs)
        return None  # one process

    def run_sweep(*args, **kwargs):
        raise UsageError("stop here")

    monkeypatch.setattr(distributed, "initialize", initialize)
    monkeypatch.setattr(runner, "run_sweep", run_sweep)
    config = tmp_path / "c.yaml"
    config.write_text("model: tube3\ngrid:\n  u0: {start: 0.1, stop: 1, num: 3}\n")
    code, out, err = run(capsys, "sweep", config, "--startup-timeout", "7.5", "--quiet")
    assert code == 2 and "stop here" in err
    assert seen["init_timeout_s"] == 8  # whole seconds for the runtime, rounded up
