"""Progress and log lines (`hosejax.progress`): plain lines without a terminal, bars on one, the log
levels of the output flags, and what real commands put on stdout and stderr."""

import io
import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hosejax import progress
from hosejax.cli import EXIT_BROKEN_PIPE, main

#: a plain progress line: count/total (share), rate, elapsed, ETA
LINE = re.compile(
    r"^hosejax: (?P<desc>.+): (?P<done>[\d,]+)/(?P<total>[\d,]+) (?P<unit>\w+) \([\d.]+%\), "
    r"[\d.,e+-]+ (?P=unit)/s, elapsed \d+:\d\d, ETA (\d+:)?\d+:\d\d$"
)

SMALL = """\
model: tube3
grid:
  u0: {{start: 0.01, stop: 1.0, num: 40}}
  xi: {{start: 0.5, stop: 12.0, num: 30}}
compute: [equilibria, stability]
chunk: 200
output: {out}
"""


@pytest.fixture
def restore_logging():
    """Put the `hosejax` logger and the progress settings back as they were."""
    logger = progress.LOGGER
    saved = (list(logger.handlers), logger.level, logger.propagate, vars(progress._SETTINGS).copy())
    yield
    handlers, level, propagate, settings = saved
    logger.handlers[:] = handlers
    logger.setLevel(level)
    logger.propagate = propagate
    for key in ("interval_s", "bars", "stream"):
        setattr(progress._SETTINGS, key, settings.get(key, getattr(type(progress._SETTINGS), key)))


def _work(n=50, step=5, **kw):
    with progress.Progress(n, "points", desc="demo", **kw) as bar:
        for _ in range(0, n, step):
            bar.update(step)
    return bar


def test_plain_lines_come_at_the_interval_with_count_rate_and_eta(restore_logging):
    stream = io.StringIO()
    progress.configure(interval_s=1e-9, bars=False, stream=stream)
    _work(label="[1/4] ")
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 2
    for line in lines:
        m = LINE.match(line)
        assert m, line
        assert m["desc"] == "[1/4] demo" and m["total"] == "50" and m["unit"] == "points"
    assert LINE.match(lines[-1])["done"] == "50"  # the last line has the final count
    assert len(set(lines)) == len(lines)  # the final state is not logged twice


def test_the_interval_comes_from_the_environment(restore_logging, monkeypatch):
    stream = io.StringIO()
    monkeypatch.setenv("HOSEJAX_PROGRESS_INTERVAL", "1e-9")
    progress.configure(bars=False, stream=stream)
    _work()
    assert LINE.match(stream.getvalue().splitlines()[-1])["done"] == "50"
    quiet = io.StringIO()
    monkeypatch.setenv("HOSEJAX_PROGRESS_INTERVAL", "1e6")
    progress.configure(bars=False, stream=quiet)
    _work()
    assert quiet.getvalue() == ""  # a step shorter than the interval leaves nothing in a log


def test_a_bar_is_drawn_on_a_terminal_and_vanishes(restore_logging):
    stream = io.StringIO()
    progress.configure(bars=True, stream=stream)
    with progress.Progress(40, "frames", desc="render") as bar:
        assert progress.Progress.live_bars == 1
        bar.update(10)
        progress.LOGGER.info("a log line while the bar is up")
        bar.update(30)
    text = stream.getvalue()
    assert progress.Progress.live_bars == 0
    assert "render" in text and "0/40" in text and "frames" in text
    assert "hosejax: a log line while the bar is up\n" in text  # written around the bar
    assert text.endswith("\r") and text.rsplit("\r", 2)[-2].strip() == ""  # the bar is cleared


def test_nothing_shows_at_warning(restore_logging):
    stream = io.StringIO()
    progress.configure(level="warning", stream=stream, interval_s=1e-9, bars=False)
    assert not _work().enabled
    progress.configure(level=logging.WARNING, stream=stream, bars=True)
    assert not _work().enabled
    progress.LOGGER.info("not shown")
    progress.LOGGER.warning("shown")
    assert stream.getvalue() == "hosejax: shown\n"


def test_a_library_user_sees_nothing_until_logging_is_configured(restore_logging, capsys):
    logger = progress.LOGGER
    logger.handlers[:] = [h for h in logger.handlers if h.get_name() != "hosejax-cli"]
    logger.setLevel(logging.NOTSET)
    logger.propagate = True
    assert not _work().enabled
    assert capsys.readouterr().err == ""


def test_verbose_gives_debug_lines(tmp_path, capsys, restore_logging):
    cfg = tmp_path / "v.yaml"
    cfg.write_text(SMALL.format(out=tmp_path / "v.h5"))
    assert main(["sweep", str(cfg), "-v", "--progress-interval", "1e-6"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("wrote ") and out.count("\n") == 1
    assert "hosejax: grid: compiling the kernel" in err and "chunk 0 written" in err
    assert any(LINE.match(line) for line in err.splitlines())
    assert main(["sweep", str(cfg), "--force", "--log-level", "warning"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("wrote ") and err == ""


# ---- real commands, in a process of their own without a terminal -------------------------------


def _hosejax(*argv, interval="0.001", **kw):
    env = {k: v for k, v in os.environ.items() if k != "HOSEJAX_PROGRESS_INTERVAL"}
    if interval is not None:
        env["HOSEJAX_PROGRESS_INTERVAL"] = interval
    return subprocess.run(
        [sys.executable, "-m", "hosejax", *map(str, argv)],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        **kw,
    )


def _progress_lines(err: str, desc: str) -> list[re.Match]:
    found = [LINE.match(line) for line in err.splitlines()]
    return [m for m in found if m and m["desc"] == desc]


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    folder = tmp_path_factory.mktemp("progress") / "exp"
    done = _hosejax("synth", "--out", folder, "--frames", "4")
    assert done.returncode == 0, done.stderr
    assert _progress_lines(done.stderr, "render")[-1]["done"] == "4"
    assert _progress_lines(done.stderr, f"write {folder}")[-1]["done"] == "8"
    assert done.stdout.startswith("wrote 4 stereo frames")
    return folder


def _track_argv(exp: Path, out: Path):
    return [
        "track", "--left", exp / "left", "--right", exp / "right",
        "--rest-left", exp / "rest_left.png", "--rest-right", exp / "rest_right.png",
        "--dt", "1", "--out", out,
    ]  # fmt: skip


def test_track_shows_the_frames_it_reads_and_prints_only_its_result(experiment, tmp_path):
    done = _hosejax(*_track_argv(experiment, tmp_path / "s.h5"))
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("wrote ") and done.stdout.count("\n") == 1
    for side in ("left", "right"):
        assert _progress_lines(done.stderr, f"read {experiment / side}")[-1]["done"] == "4"
    assert "hosejax: track: centrelines" in done.stderr
    assert all(line.startswith("hosejax: ") for line in done.stderr.splitlines()), done.stderr
    quiet = _hosejax(*_track_argv(experiment, tmp_path / "q.h5"), "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == ""
    assert quiet.stdout.startswith("wrote ") and quiet.stdout.count("\n") == 1


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    cfg = folder / "small.yaml"
    cfg.write_text(SMALL.format(out=folder / "small.h5"))
    done = _hosejax("sweep", cfg)
    return cfg, folder / "small.h5", done


def test_sweep_shows_its_chunks_and_prints_only_its_result(swept):
    cfg, out, done = swept
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out}: 1,200 points") and done.stdout.count("\n") == 1
    lines = _progress_lines(done.stderr, "sweep grid")
    assert lines and lines[-1]["done"] == "1,200" and lines[-1]["total"] == "1,200"
    assert all(line.startswith("hosejax: ") for line in done.stderr.splitlines()), done.stderr
    quiet = _hosejax("sweep", cfg, "--force", "-q")
    assert quiet.returncode == 0 and quiet.stderr == ""
    assert quiet.stdout.startswith(f"wrote {out}") and quiet.stdout.count("\n") == 1
    batch = _hosejax("sweep", cfg, "--force", interval=None)  # the default: a line every 30 s
    assert batch.returncode == 0 and not _progress_lines(batch.stderr, "sweep grid")


def test_a_closed_stdout_ends_quietly_with_141(swept, tmp_path, capsys):
    _, out, _ = swept
    names = []
    for k in range(100):  # info on many results: far more output than a pipe holds (64 KiB)
        name = tmp_path / f"r{k:03d}.h5"
        try:
            os.link(out, name)
        except OSError:
            name.write_bytes(out.read_bytes())
        names.append(name)
    assert main(["info", *map(str, names)]) == 0
    assert len(capsys.readouterr().out.encode()) > 2 * 65536
    proc = subprocess.Popen(
        [sys.executable, "-m", "hosejax", "info", *map(str, names)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    first = proc.stdout.readline()
    proc.stdout.close()  # the reader goes away, as `| head -1` does
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=600) == EXIT_BROKEN_PIPE
    assert first.startswith(str(names[0]).encode())
    assert "Broken pipe" not in err and "Traceback" not in err and "BrokenPipeError" not in err
    assert err == ""


@pytest.mark.parametrize(
    ("unit", "desc", "counted"),
    [
        ("points", "sweep g", "points"),
        ("lines along u0", "sweep g (along u0)", "lines"),
        ("(n, scaling) cases", "sweep g (n, scaling)", "cases"),
        ("parameter points", "sweep g", "parameter points"),
    ],
)
def test_a_sweep_groups_progress_counts_its_items(unit, desc, counted):
    """The line reads 'sweep folds (along u0): 3/8 lines (37.5%), ... lines/s', not a split unit."""
    from types import SimpleNamespace

    from hosejax.sweep.runner import _progress_names

    assert _progress_names(SimpleNamespace(name="g", unit=unit)) == (desc, counted)
