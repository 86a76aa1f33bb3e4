"""Config validation: every class of mistake exits 2, names the key (and line), and writes nothing."""

import textwrap

import numpy as np
import pytest

from hosejax.cli import main
from hosejax.sweep.config import ConfigError, load_config, parse_config

GOOD = """\
name: demo
model: tube3
params: {rho: 11.0, F1: 2.0}
grid:
  u0: {start: 0.01, stop: 1.0, num: 20}
  xi: {start: 0.01, stop: 15.0, num: 10}
compute: [equilibria, stability, folds]
fold_axis: u0
chunk: 64
"""


def _write(tmp_path, text, name="c.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_the_annotated_example_parses(tmp_path):
    cfg = load_config(_write(tmp_path, GOOD))
    assert cfg.name == "demo" and cfg.shape == (20, 10) and cfg.fold_axis == "u0"
    assert cfg.params["rho"] == 11.0 and cfg.params["h"] == 0.1  # thesis default filled in
    assert str(cfg.output) == "sweeps/demo.h5"
    np.testing.assert_allclose(cfg.axes[0].values, np.linspace(0.01, 1.0, 20), rtol=0, atol=0)


def test_numbers_written_like_1e_minus_8_are_numbers(tmp_path):
    cfg = load_config(
        _write(tmp_path, GOOD.replace("start: 0.01, stop: 15.0", "start: 1e-8, stop: 15"))
    )
    assert cfg.axes[1].values[0] == 1e-8
    cfg = load_config(_write(tmp_path, GOOD.replace("chunk: 64", "chunk: 1e3")))
    assert cfg.chunk == 1000


def test_log_spacing_and_explicit_values(tmp_path):
    text = GOOD.replace(
        "{start: 0.01, stop: 15.0, num: 10}", "{start: 0.1, stop: 100, num: 4, spacing: log}"
    )
    cfg = load_config(_write(tmp_path, text))
    np.testing.assert_allclose(cfg.axes[1].values, [0.1, 1.0, 10.0, 100.0], rtol=1e-14)
    text = GOOD.replace("{start: 0.01, stop: 15.0, num: 10}", "{values: [3, 5, 11]}")
    cfg = load_config(_write(tmp_path, text))
    assert list(cfg.axes[1].values) == [3.0, 5.0, 11.0] and cfg.axes[1].spacing == "values"


BAD = [
    # (replace this, with that, expected key in the message, expected line)
    ("chunk: 64", "chunk: 64\nbogus: 1", "bogus: unknown key", 10),
    ("model: tube3", "model: tube9", "model: unknown model 'tube9'", 2),
    (
        "params: {rho: 11.0, F1: 2.0}",
        "params: {rho: heavy, F1: 2.0}",
        "params.rho: expected a number",
        3,
    ),
    (
        "params: {rho: 11.0, F1: 2.0}",
        "params: {gamma: 1.0}",
        "params.gamma: not a parameter of tube3",
        3,
    ),
    ("params: {rho: 11.0, F1: 2.0}", "params: {rho: -1.0}", "params.rho: rho (fluid density", 3),
    (
        "  xi: {start: 0.01, stop: 15.0, num: 10}",
        "  zeta: {start: 0.01, stop: 15.0, num: 10}",
        "grid.zeta: not a parameter of tube3",
        6,
    ),
    ("num: 10}", "num: 0}", "grid.xi.num: expected a whole number >= 1", 6),
    ("num: 10}", "num: 2.5}", "grid.xi.num: expected a whole number >= 1", 6),
    ("num: 10}", "num: 10, step: 1}", "grid.xi.step: unknown key", 6),
    (
        "{start: 0.01, stop: 15.0, num: 10}",
        "{start: 15.0, stop: 0.01, num: 10}",
        "grid.xi.stop: expected stop > start",
        6,
    ),
    (
        "{start: 0.01, stop: 15.0, num: 10}",
        "{start: -1.0, stop: 15.0, num: 10}",
        "grid.xi: a value leaves the parameter's valid range: xi (stretch stiffness",
        6,
    ),
    (
        "{start: 0.01, stop: 15.0, num: 10}",
        "{start: 0.0, stop: 15.0, num: 10, spacing: log}",
        "grid.xi.start: log spacing needs start > 0",
        6,
    ),
    (
        "{start: 0.01, stop: 15.0, num: 10}",
        "{values: [3, 2]}",
        "grid.xi.values: values must be strictly increasing",
        6,
    ),
    (
        "{start: 0.01, stop: 15.0, num: 10}",
        "{start: 0.01, num: 10}",
        "grid.xi: missing key 'stop'",
        6,
    ),
    (
        "compute: [equilibria, stability, folds]",
        "compute: [equilibria, trajectories2]",
        "compute.1: unknown kind 'trajectories2'",
        7,
    ),
    ("fold_axis: u0", "fold_axis: rho", "fold_axis: 'rho' is not swept", 8),
    ("fold_axis: u0", "", "compute: folds need fold_axis", 7),
    (
        "params: {rho: 11.0, F1: 2.0}",
        "params: {u0: 0.5}",
        "grid.u0: u0 is also fixed under params",
        5,
    ),
    (
        "grid:\n  u0: {start: 0.01, stop: 1.0, num: 20}\n  xi: {start: 0.01, stop: 15.0, num: 10}\n",
        "grid: [u0, xi]\n",
        "grid: expected a mapping",
        4,
    ),
    ("chunk: 64", "chunk: 0", "chunk: expected a whole number >= 1", 9),
    ("chunk: 64", "chunk: 64\nplot: {kind: pie}", "plot.kind: unknown plot kind 'pie'", 10),
    ("name: demo", "name: my sweep!", "name: use letters, digits", 1),
]


@pytest.mark.parametrize("old,new,needle,line", BAD)
def test_each_mistake_names_the_key_and_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch, old, new, needle, line
):
    monkeypatch.chdir(tmp_path)
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert needle in message
    assert message.startswith(f"{path}:{line}: ")
    code = main(["sweep", str(path)])
    out, errtext = capsys.readouterr()
    assert code == 2 and errtext.count("\n") == 1 and "Traceback" not in errtext
    assert not (tmp_path / "sweeps").exists()
    assert list(tmp_path.iterdir()) == [path]


def test_unreadable_and_malformed_files(tmp_path, capsys):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="is a folder"):
        load_config(tmp_path)
    with pytest.raises(ConfigError, match=r"c.yaml:4: not valid YAML"):
        load_config(_write(tmp_path, "model: tube3\ngrid:\n  u0: {start: [0.1\n"))
    with pytest.raises(ConfigError, match="empty"):
        load_config(_write(tmp_path, "\n"))
    with pytest.raises(ConfigError, match="missing required key 'grid'"):
        parse_config("model: tube3\n")
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_fingerprint_tracks_what_changes_the_numbers(tmp_path):
    a = load_config(_write(tmp_path, GOOD))
    b = load_config(_write(tmp_path, GOOD.replace("name: demo", "name: other")))
    c = load_config(_write(tmp_path, GOOD.replace("num: 10}", "num: 11}")))
    assert a.fingerprint() == b.fingerprint() != c.fingerprint()
