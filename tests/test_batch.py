"""`hosejax batch FILE`: a list of hosejax commands run in one process, in order, stopping at the first
failure with its status; the compile clock counts XLA's backend compiles."""

from __future__ import annotations

import io
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

from hosejax.cli import main
from hosejax.cli.batch import CompileClock, read_steps
from hosejax.cli.common import UsageError


def _batch(tmp_path, text: str, *flags: str) -> int:
    path = tmp_path / "steps.txt"
    path.write_text(text)
    return main(["batch", str(path), *flags])


def test_the_list_takes_shell_quoting_comments_blank_lines_and_the_word_hosejax():
    steps = read_steps(
        "# the figures\n\nhosejax sweep 'my configs/a.yaml' --force  # quoted\n  plot r.h5\n",
        "steps.txt",
    )
    assert [s.argv for s in steps] == [["sweep", "my configs/a.yaml", "--force"], ["plot", "r.h5"]]
    assert [s.where for s in steps] == ["steps.txt, line 3", "steps.txt, line 4"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("schema\nsweeep a.yaml\n", "line 2: 'sweeep' is not a hosejax command"),
        ("batch other.txt\n", "line 1: a batch cannot run another batch"),
        ("# nothing\n\n", "lists no commands"),
        ("sweep 'a.yaml\n", "line 1: No closing quotation"),
    ],
)
def test_a_bad_list_is_refused_before_any_step_runs(tmp_path, capsys, text, message):
    assert _batch(tmp_path, text) == 2
    out, err = capsys.readouterr()
    assert out == ""  # not even the first, good step ran
    assert message in err and err.count("\n") == 1


def test_a_missing_file_is_named(tmp_path, capsys):
    assert main(["batch", str(tmp_path / "nope.txt")]) == 2
    assert f"no such file: {tmp_path / 'nope.txt'}" in capsys.readouterr().err


def test_the_steps_run_in_order_with_their_results_on_stdout_and_a_table_on_stderr(
    tmp_path, capsys
):
    assert _batch(tmp_path, "schema\npoint --json --u0 0.7\n") == 0
    out, err = capsys.readouterr()
    schema_text, point_line = out.rsplit("\n", 2)[0], out.rsplit("\n", 2)[1]
    assert json.loads(schema_text)["$schema"].startswith("https://json-schema.org/")
    assert json.loads(point_line)["params"]["u0"] == 0.7
    lines = err.splitlines()
    assert lines[0] == "[1/2] schema" and lines[1] == "[2/2] point --json --u0 0.7"
    assert lines[2].split() == ["step", "seconds", "compile"]
    assert lines[3].split()[0] == "schema" and lines[-1].startswith("all 2 of 2 steps")


def test_the_first_failure_stops_the_batch_with_its_status(tmp_path, capsys):
    assert _batch(tmp_path, "schema --bogus\nschema\n") == 2
    out, err = capsys.readouterr()
    assert out == ""  # schema did not run
    assert "unrecognized arguments: --bogus" in err
    assert "step 1 (" in err and "failed with exit status 2" in err
    assert "all 1 of 2 steps" in err


def test_keep_going_runs_the_rest_and_exits_with_the_first_failures_status(tmp_path, capsys):
    assert _batch(tmp_path, "schema --bogus\nschema\n", "--keep-going") == 2
    out, err = capsys.readouterr()
    assert json.loads(out)["$schema"]
    assert "all 2 of 2 steps" in err and "(exit 2)" in err


def test_dry_run_lists_the_steps_and_runs_none(tmp_path, capsys):
    assert _batch(tmp_path, "schema --out s.json\nplot 'a b.h5'\n", "--dry-run") == 0
    assert capsys.readouterr().out == "[1/2] schema --out s.json\n[2/2] plot 'a b.h5'\n"
    assert not (tmp_path / "s.json").exists()


def test_quiet_drops_the_headers_and_the_table_and_reaches_the_steps(tmp_path, capsys):
    assert _batch(tmp_path, "schema\n", "-q") == 0
    out, err = capsys.readouterr()
    assert json.loads(out) and err == ""


def test_the_list_can_come_from_stdin(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("schema\n"))
    assert main(["batch", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["$schema"]


def test_the_compile_clock_counts_a_fresh_compile_and_not_a_cached_one():
    clock = CompileClock.get()
    assert CompileClock.get() is clock  # one listener per process
    a, b = jax.device_put(jnp.arange(7.0)), jax.device_put(jnp.ones(7))
    fresh = jax.jit(lambda x: jnp.sin(x) * 3.25 + jnp.cos(x) ** 2)  # a program not compiled before
    clock.lap()
    fresh(a).block_until_ready()
    first = clock.lap()
    fresh(b).block_until_ready()  # the same shapes: jit's cache, no compile
    assert first > 0 and clock.lap() == 0.0


def test_usage_error_is_the_error_type_of_a_bad_line():
    with pytest.raises(UsageError, match="line 1"):
        read_steps("frobnicate\n", "x")


def test_the_figures_the_plot_steps_drew_are_listed_at_the_end(tmp_path, capsys):
    config = tmp_path / "line.yaml"
    config.write_text(
        "name: line\nmodel: tube3\ngrid:\n  u0: {start: 0.1, stop: 1.0, num: 5}\n"
        f"compute: [equilibria]\noutput: {tmp_path / 'line.h5'}\n"
    )
    text = f"sweep {config} --quiet\nplot {tmp_path / 'line.h5'} --out {tmp_path / 'figs'}\n"
    assert _batch(tmp_path, text) == 0
    out = capsys.readouterr().out.splitlines()
    drawn = [line for line in out if line.endswith(".png") and not line.startswith(" ")]
    assert drawn and out[-len(drawn) - 1] == f"figures drawn ({len(drawn)}):"
    assert [line.strip() for line in out[-len(drawn) :]] == drawn  # the plot step's own lines
    assert all(Path(p).exists() for p in drawn)
