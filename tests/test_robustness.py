"""Hostile inputs that must end in one line and exit 2, writing nothing (issue: nothing lost, nothing
crashes): duplicate YAML keys, alias bombs, outputs that are not results, negative numbers in
exponent form, and a damaged fingerprint."""

from __future__ import annotations

import json
import time

import h5py
import pytest

from hosejax.cli import main
from hosejax.sweep.config import ConfigError, parse_config

BASE = "model: tube3\ngrid:\n  u0: {start: 0.1, stop: 1, num: 3}\n"


@pytest.mark.parametrize(
    "text, needle",
    [
        (BASE + "chunk: 4\nchunk: 5\n", "c.yaml:5: chunk: given twice (also on line 4)"),
        ("model: tube3\ngrid: {u0: {values: [0.5]}, u0: {values: [0.6]}}\n", "u0: given twice"),
        (BASE + "params: {rho: 9, rho: 11}\n", "rho: given twice"),
    ],
)
def test_a_key_given_twice_is_refused_with_both_lines(text, needle):
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        parse_config(text, source="c.yaml")


def test_a_yaml_alias_bomb_is_refused_at_once():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="a0: unknown key"):
        parse_config("model: tube3\n" + "\n".join(lines) + "\n", source="bomb.yaml")
    assert time.perf_counter() - t0 < 5.0  # (10^10 expanded nodes if walked)


def test_an_output_that_is_not_a_result_or_is_the_config_is_refused(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    config = tmp_path / "c.yaml"
    config.write_text(BASE + f"output: {notes}\n")
    assert main(["sweep", str(config), "--force", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "output: give a file name ending in .h5 or .nc" in err and err.count("\n") == 1
    assert notes.read_text() == "my notes\n"
    own = tmp_path / "own.h5"
    own.write_text(BASE + f"output: {own}\n")
    with pytest.raises(ConfigError, match="would overwrite this config"):
        from hosejax.sweep.config import load_config

        load_config(own)


def test_negative_numbers_in_exponent_form_are_values(capsys):
    assert main(["point", "--mu0", "-2e0", "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["point", "--mu0=-2", "--json"]) == 0
    assert a == json.loads(capsys.readouterr().out) and a["params"]["mu0"] == -2.0
    assert main(["scan", "--axis", "u0", "--from", "-1e-3", "--to", "0.5", "--num", "11"]) == 0


def test_a_damaged_fingerprint_says_so_on_resume(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    out = tmp_path / "r.h5"
    config.write_text(BASE + f"output: {out}\n")
    assert main(["sweep", str(config), "--quiet"]) == 0
    with h5py.File(out, "r+") as f:
        f["_hosejax"].attrs["fingerprint"] = "0" * 64
    assert main(["sweep", str(config), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "differs in: its stored fingerprint" in err and "differs in: )" not in err


def _result(tmp_path):
    config = tmp_path / "c.yaml"
    out = tmp_path / "r.h5"
    config.write_text(BASE + f"output: {out}\ncompute: [equilibria, stability]\n")
    assert main(["sweep", str(config), "--quiet"]) == 0
    return config, out


def test_damaged_chunk_flags_are_reported_not_counted(tmp_path, capsys):
    config, out = _result(tmp_path)
    with h5py.File(out, "r+") as f:
        f["_hosejax"]["task_done"][0] = 7
    capsys.readouterr()
    assert main(["info", str(out)]) == 2
    assert (
        "damaged bookkeeping: task_done holds values other than 0 and 1" in capsys.readouterr().err
    )
    assert main(["sweep", str(config), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "damaged bookkeeping" in err and err.count("\n") == 1


def test_a_result_with_a_variable_deleted_is_not_resumed_as_complete(tmp_path, capsys):
    config, out = _result(tmp_path)
    with h5py.File(out, "r+") as f:
        del f["eig_re"]
    capsys.readouterr()
    assert main(["sweep", str(config), "--resume", "--quiet"]) == 2
    assert "the variable(s) eig_re are missing" in capsys.readouterr().err
    assert main(["sweep", str(config), "--force", "--quiet"]) == 0  # --force starts over


def test_a_fit_parameter_both_fixed_and_free_is_refused():
    from hosejax.inverse.config import parse_fit

    text = (
        "model: tube3\nparams: {xi: 2.0}\nfree:\n  xi: {init: 1.0, min: 0.1, max: 10}\n"
        "target_fold: {axis: u0, value: 0.5, range: [0.1, 1.0]}\n"
    )
    with pytest.raises(ConfigError, match="free.xi: xi is also fixed under params"):
        parse_fit(text, source="f.yaml")
