"""The `hosejax` command: JSON output against independent references, and exit codes on bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import reference as ref

from hosejax.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_point_json_matches_numpy_roots(capsys):
    code, out, err = run(capsys, "point", "--json")
    assert code == 0 and err == ""
    result = json.loads(out)
    assert result["model"] == "tube3"
    assert result["params"] == dict(ref.THESIS)
    xs = [e["x"] for e in result["equilibria"]]
    assert xs == sorted(xs)
    roots = np.roots(ref.cubic(**ref.THESIS))
    np.testing.assert_allclose(sorted(xs), sorted([0.0, *roots.real]), rtol=1e-12, atol=1e-15)
    for e in result["equilibria"]:
        assert set(e) >= {"x", "stable", "eigenvalues"}
        c2, c1, c0 = ref.char_coeffs(e["x"], **ref.THESIS)
        expected = np.roots([c2, c1, c0])
        got = np.array([complex(re, im) for re, im in e["eigenvalues"]])
        np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(expected), rtol=1e-10)
        assert e["stable"] == bool(np.all(expected.real < 0))


def test_point_flags_change_the_parameters(capsys):
    code, out, _ = run(capsys, "point", "--u0", "0.2", "--xi", "2", "--json")
    result = json.loads(out)
    assert code == 0 and result["params"]["u0"] == 0.2 and result["params"]["xi"] == 2.0
    pv = dict(ref.THESIS, u0=0.2, xi=2.0)
    roots = np.roots(ref.cubic(**pv))
    real = sorted([0.0, *roots[np.abs(roots.imag) < 1e-12].real])
    np.testing.assert_allclose([e["x"] for e in result["equilibria"]], real, rtol=1e-12, atol=1e-15)


def test_point_table(capsys):
    code, out, _ = run(capsys, "point")
    assert code == 0
    assert "stable focus" in out and "saddle" in out and "8.00676098" in out


def test_scan_json_events(capsys):
    code, out, _ = run(capsys, "scan", "--axis", "u0", "--from", "0.01", "--to", "2", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["axis"] == "u0" and "u0" not in result["params"]
    events = result["events"]
    assert [e["value"] for e in events] == sorted(e["value"] for e in events)
    folds = [e for e in events if e["type"] == "fold"]
    assert len(folds) == 1 and abs(folds[0]["value"] - 0.3008947074) < 1e-10
    assert folds[0]["branch"] == [2, 3]
    changes = [e for e in events if e["type"] == "stability_change"]
    assert sorted(e["branch"] for e in changes) == [0, 1]
    assert all(abs(e["value"] - 0.1213828827) < 1e-10 for e in changes)
    assert all(set(e) >= {"value", "type", "x", "branch"} for e in events)


def test_scan_table_says_when_nothing_happens(capsys):
    code, out, _ = run(
        capsys, "scan", "--axis", "alpha", "--from", "0.01", "--to", "100", "--u0", "1"
    )
    assert code == 0 and "no folds or stability changes" in out


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["point", "--u0", "abc"], "expected a number"),
        (["point", "--bogus", "1"], "unrecognized arguments"),
        (["point", "--h", "-1"], "h (rest length"),
        (["point", "--rho", "0"], "rho (fluid density"),
        (["point", "--xi", "nan"], "xi (stretch stiffness"),
        (["point", "--alpha", "-0.5"], "alpha"),
        (["scan", "--axis", "gamma", "--from", "0", "--to", "1"], "not a parameter"),
        (["scan", "--axis", "u0", "--from", "1", "--to", "0.5"], "--from must be less than --to"),
        (["scan", "--axis", "u0", "--from", "1", "--to", "1"], "--from must be less than --to"),
        (["scan", "--axis", "u0", "--from", "0", "--to", "x"], "expected a number"),
        (["scan", "--axis", "u0", "--from", "0", "--to", "1", "--num", "1"], "--num"),
        (["scan", "--axis", "u0", "--from", "0", "--to", "1", "--u0", "2"], "scanned axis"),
        (["scan", "--axis", "beta", "--from", "-1", "--to", "1"], "valid range of beta"),
        (["scan", "--axis", "u0"], "required"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hosejax: error:")
    assert needle in lines[0]
    assert "Traceback" not in err


def test_console_script_exit_codes():
    exe = Path(sys.executable).with_name("hosejax")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "hosejax"]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    bad = subprocess.run([*cmd, "point", "--u0", "fast"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().count("\n") == 0
    good = subprocess.run([*cmd, "point", "--json"], capture_output=True, text=True, env=env)
    assert good.returncode == 0 and json.loads(good.stdout)["model"] == "tube3"
    helped = subprocess.run([*cmd, "scan", "--help"], capture_output=True, text=True, env=env)
    assert helped.returncode == 0 and "--axis" in helped.stdout


# ---- the command line generated from the registry ------------------------------------------------


def _help(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as done:
        main([*argv, "--help"])
    assert done.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize(
    "command,capability", [("point", "point"), ("scan", "scan"), ("flutter", "critical_flows")]
)
def test_help_lists_every_parameter_and_option_of_the_models_offering_the_command(
    capsys, command, capability
):
    from hosejax.cli import flags
    from hosejax.cli.flutter import SEARCHED

    models = flags.offering(capability)
    assert models, f"no registered model offers {capability}"
    text = _help(capsys, command)
    assert f"--model {{{','.join(m.name for m in models)}}}" in text
    assert f"default {models[0].name}" in text
    for m in models:
        for name in m.parameters:
            if command == "flutter" and name == SEARCHED:
                assert f"--{name} " not in text
                continue
            assert f"--{name} V" in text, (m.name, name)
        for s in m.point_options:
            assert "--" + s.key.replace("_", "-") in text, (m.name, s.key)


def test_every_command_has_help(capsys):
    from hosejax.cli import COMMANDS

    for command in COMMANDS:
        name = command.__name__.rsplit(".", 1)[-1]
        assert "usage: hosejax " + name in _help(capsys, name)


def test_a_flag_of_another_model_is_a_one_line_usage_error(capsys):
    from hosejax.cli import flags

    models = flags.offering("point")
    first = models[0]
    foreign = [
        s
        for m in models[1:]
        for s in m.point_options
        if s.key not in {o.key for o in first.point_options}
    ]
    assert foreign, "the point models should have options of their own"
    flag = "--" + foreign[0].key.replace("_", "-")
    code, out, err = run(capsys, "point", flag, "3")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"hosejax: error: {flag} is not an option of --model {first.name}")
    params = [n for m in models[1:] for n in m.parameters if n not in first.parameters]
    if params:
        code, out, err = run(capsys, "point", f"--{params[0]}", "1")
        assert code == 2 and f"--{params[0]} is not a parameter of --model {first.name}" in err


@pytest.mark.parametrize(
    "argv,needle",
    [
        (
            ["point", "--model", "mpoint"],
            "--model mpoint needs --n-segments N (a whole number >= 2)",
        ),
        (
            ["point", "--model", "mpoint", "--n-segments", "1"],
            "--n-segments must be at least 2 (got 1)",
        ),
        (
            ["point", "--model", "mpoint", "--n-segments", "3", "--starts", "0"],
            "--starts and --max-roots must be at least 1",
        ),
        (
            ["point", "--model", "mpoint", "--n-segments", "3", "--box", "-1"],
            "--box must be a positive number (got -1.0)",
        ),
        (
            ["point", "--model", "mpoint", "--n-segments", "3", "--mu-closure", "x"],
            "invalid choice",
        ),
        (["flutter", "--alpha", "-1"], "--alpha must be >= 0, got -1.0"),
        (["flutter", "--u-max", "0"], "--u-max must be > 0, got 0.0"),
        (["flutter", "--num", "1"], "--num must be at least 2"),
    ],
)
def test_model_option_errors_keep_their_messages(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("hosejax: error: ") and needle in err


def _user_errors() -> set[type]:
    import hosejax.camera.images
    import hosejax.drawing
    import hosejax.h5files
    import hosejax.inverse.fit
    import hosejax.koopman.files
    import hosejax.models.mpoint.report
    import hosejax.models.pipes.report
    import hosejax.sweep.distributed
    import hosejax.sweep.lifecycle
    import hosejax.sweep.runner
    import hosejax.sweep.store  # noqa: F401
    from hosejax.errors import UserError

    found, todo = set(), [UserError]
    while todo:
        for sub in todo.pop().__subclasses__():
            if sub not in found:
                found.add(sub)
                todo.append(sub)
    return found


def test_every_user_error_ends_the_command_with_its_own_exit_code(capsys, monkeypatch):
    import hosejax.cli.info as info

    errors = {cls.__name__: cls for cls in _user_errors()}
    expected = {
        "UsageError", "ParameterError", "ConfigError", "SweepError", "ResultError",
        "DistributedError", "PlotError", "CameraError", "OutputError", "KoopmanError", "FitError",
        "SweepIncomplete", "SweepInterrupted", "SizeError", "DiskSpaceError", "LockedError",
    }  # fmt: skip
    assert expected <= set(errors)
    codes = {"SweepIncomplete": 1, "SweepInterrupted": 130, "DiskSpaceError": 1}
    for name, cls in sorted(errors.items()):
        assert cls.exit_code == codes.get(name, 2), name

        def boom(args, cls=cls):
            raise cls(f"a {cls.__name__}")

        monkeypatch.setattr(info, "run", boom)
        code, out, err = run(capsys, "info", "x.h5")
        assert code == cls.exit_code and out == ""
        prefix = "hosejax: error: " if code == 2 else "hosejax: "
        assert err == f"{prefix}a {cls.__name__}\n", name
    for exc, code, text in [
        (KeyboardInterrupt(), 130, "hosejax: interrupted\n"),
        (FileNotFoundError("gone"), 1, "hosejax: error: gone\n"),
    ]:
        monkeypatch.setattr(info, "run", lambda args, exc=exc: (_ for _ in ()).throw(exc))
        assert run(capsys, "info", "x.h5")[::2] == (code, text)


# ---- hosejax schema ------------------------------------------------------------------------------


def _schema(capsys, tmp_path):
    code, out, err = run(capsys, "schema")
    assert code == 0 and err == ""
    schema = json.loads(out)
    path = tmp_path / "sweep.schema.json"
    assert run(capsys, "schema", "--out", str(path))[0] == 0
    assert json.loads(path.read_text()) == schema
    return schema


def test_schema_is_json_and_lists_every_model(capsys, tmp_path):
    from hosejax.models import MODELS

    schema = _schema(capsys, tmp_path)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["properties"]["model"]["enum"] == list(MODELS)
    per_model = {b["if"]["properties"]["model"]["const"]: b["then"] for b in schema["allOf"]}
    assert list(per_model) == list(MODELS)
    for name, model in MODELS.items():
        then = per_model[name]["properties"]
        assert set(then["params"]["properties"]) == set(model.parameters)
        assert {s.key for s in model.settings} <= set(then)


def test_every_sweep_config_validates_against_the_schema(capsys, tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    from hosejax.errors import ConfigError
    from hosejax.models import MODELS
    from hosejax.sweep.config import load_config

    schema = _schema(capsys, tmp_path)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    root = Path(__file__).resolve().parents[1] / "configs"
    sweeps = 0
    for path in sorted(root.glob("*.yaml")):
        try:
            load_config(path)
        except ConfigError:
            continue  # not a sweep (a fit config)
        data = yaml.safe_load(path.read_text())
        errors = [
            f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
            for e in validator.iter_errors(data)
        ]
        assert not errors, (path.name, errors)
        sweeps += 1
    assert sweeps >= 10

    good = {"model": "tube3", "params": {"rho": 11}, "grid": {"u0": {"start": 0.1, "stop": 1, "num": 5}},
            "compute": ["equilibria", "stability"]}  # fmt: skip
    assert validator.is_valid(good)
    for bad in [
        {**good, "colour": "red"},  # an unknown top-level key
        {**good, "params": {"gamma": 1.0}},  # not a parameter of the model
        {**good, "params": {"rho": 0}},  # out of the parameter's range
        {**good, "compute": ["flutter"]},  # not a compute kind of the model
        {**good, "grid": {"u0": {"start": 0.1, "num": 5}}},  # an axis without stop
        {key: value for key, value in good.items() if key != "model"},
    ]:
        assert not validator.is_valid(bad), bad
    foreign = sorted({s.key for m in MODELS.values() for s in m.settings if s.kind == "whole"})
    if foreign:  # another model's setting is refused too, however valid its value
        assert not validator.is_valid({**good, foreign[0]: 3})
