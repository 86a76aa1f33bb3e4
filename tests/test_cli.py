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
