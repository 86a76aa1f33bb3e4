"""`hosejax batch FILE`: run a list of hosejax commands, one per line, in one process.

Each `hosejax` process pays for its start (importing JAX, matplotlib and h5py: about 2 s on 2 cores)
and compiles its own programs; a batch pays the start once, and the programs that its steps share
(the same kernel at the same batch shape) are compiled once. The steps run in order and the batch stops
at the first that fails, with that step's exit status (as ``make`` does; ``--keep-going`` runs the
rest and exits with the first failure's status). Before each step a header line ``[3/50] sweep
configs/fig1_3.yaml`` goes to stderr, and at the end a table of each step's wall time and the part of
it spent compiling (XLA's backend compile, as JAX reports it; a program read back from the persistent
cache counts as no compile).

The file: one command per line as it would follow the word ``hosejax`` (shell quoting, ``#`` starts a
comment, blank lines are skipped); ``-`` reads the lines from stdin.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

from hosejax.cli.common import UsageError

__all__ = ["add_parser", "run", "read_steps", "Step", "CompileClock"]

#: the one line `hosejax --help` shows for this command
HELP = "run a list of hosejax commands (one per line) in one process"


def add_parser(sub) -> None:
    batch = sub.add_parser(
        "batch",
        help=HELP,
        description="Run the hosejax commands listed in FILE, one per line as it would follow the "
        "word hosejax (shell quoting; # comments), in this one process: JAX starts once and the "
        "programs the steps share are compiled once. Stops at the first step that fails, with its "
        "exit status (--keep-going: run the rest, then exit with the first failure's status). A "
        "header line per step and, at the end, each step's time and compile time go to stderr; "
        "the steps' results go to stdout as they would alone. FILE - reads the list from stdin.",
    )
    batch.add_argument("file", metavar="FILE", help="the list of commands, or - for stdin")
    batch.add_argument(
        "--keep-going", action="store_true", help="run every step even after one fails"
    )
    batch.add_argument(
        "--dry-run", action="store_true", help="check and list the steps without running them"
    )
    batch.set_defaults(run=run)


class Step:
    """One line of the list: its arguments and where it was read (for error messages)."""

    def __init__(self, argv: list[str], where: str):
        self.argv = argv
        self.where = where

    def __str__(self) -> str:
        return shlex.join(self.argv)


def read_steps(text: str, source: str) -> list[Step]:
    """The steps of a list's text, each checked to name a hosejax command (not `batch` itself)."""
    from hosejax.cli import COMMANDS, _name

    names = [_name(c) for c in COMMANDS if _name(c) != "batch"]
    steps = []
    for number, line in enumerate(text.splitlines(), start=1):
        where = f"{source}, line {number}"
        try:
            argv = shlex.split(line, comments=True)
        except ValueError as err:  # an unclosed quote
            raise UsageError(f"{where}: {err} in {line.strip()!r}") from None
        if not argv:
            continue
        if argv[0] == "hosejax":
            argv = argv[1:]
        word = argv[0] if argv else ""
        if word == "batch":
            raise UsageError(f"{where}: a batch cannot run another batch ({line.strip()!r})")
        if word not in names:
            raise UsageError(
                f"{where}: {word!r} is not a hosejax command (one of {', '.join(names)}); each "
                "line is a command as it would follow the word hosejax"
            )
        steps.append(Step(argv, where))
    if not steps:
        raise UsageError(f"{source} lists no commands (one per line, as after the word hosejax)")
    return steps


class CompileClock:
    """Seconds of XLA backend compilation since the last `lap()` (JAX's monitoring events)."""

    _instance: CompileClock | None = None

    def __init__(self):
        self.seconds = 0.0

    @classmethod
    def get(cls) -> CompileClock:
        """The one clock of this process (JAX's listeners cannot be removed in every release)."""
        if cls._instance is None:
            import jax.monitoring

            cls._instance = cls()
            jax.monitoring.register_event_duration_secs_listener(cls._instance._record)
        return cls._instance

    def _record(self, event: str, duration: float, **_metadata) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            self.seconds += duration

    def lap(self) -> float:
        seconds, self.seconds = self.seconds, 0.0
        return seconds


def _read(path: str) -> tuple[str, str]:
    if path == "-":
        if sys.stdin is None or sys.stdin.isatty():
            raise UsageError("batch -: give the list of commands on stdin (hosejax batch - < FILE)")
        return sys.stdin.read(), "stdin"
    try:
        return Path(path).read_text(), path
    except FileNotFoundError:
        raise UsageError(f"batch: no such file: {path}") from None
    except IsADirectoryError:
        raise UsageError(f"batch: {path} is a folder; give a file of commands") from None
    except UnicodeDecodeError:
        raise UsageError(f"batch: {path} is not a text file of commands") from None


def run(args) -> int:
    from hosejax.cli import main
    from hosejax.cli import plot as plot_command

    text, source = _read(args.file)
    steps = read_steps(text, source)
    if args.dry_run:
        for i, step in enumerate(steps, start=1):
            print(f"[{i}/{len(steps)}] {step}")
        return 0
    clock = CompileClock.get()
    clock.lap()
    timings = []
    first_failure = 0
    start = time.perf_counter()
    drawn_before = len(plot_command.WRITTEN)
    for i, step in enumerate(steps, start=1):
        sys.stdout.flush()  # the steps' results and the headers in the order they happened
        if not args.quiet:
            print(f"[{i}/{len(steps)}] {step}", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        code = main([step.argv[0], *_output_flags(args), *step.argv[1:]])
        timings.append((step, time.perf_counter() - t0, clock.lap(), code))
        if code:
            print(
                f"hosejax: batch: step {i} ({step.where}) failed with exit status {code}",
                file=sys.stderr,
            )
            first_failure = first_failure or code
            if not args.keep_going:
                break
    if not args.quiet:
        _report(timings, len(steps), time.perf_counter() - start)
    _list_figures(plot_command.WRITTEN[drawn_before:])
    return first_failure


def _list_figures(paths) -> None:
    """The figures the batch's plot steps drew, on stdout, after the steps' own output."""
    if not paths:
        return
    print(f"figures drawn ({len(paths)}):")
    for path in paths:
        print(f"  {path}")


def _output_flags(args) -> list[str]:
    """The batch's own output flags (-q, -v, --log-level, --progress-interval), for every step; a
    step's own flags, which come after them, win."""
    flags = ["-q"] if args.quiet else []
    flags += ["-v"] * args.verbose
    if args.log_level is not None:
        flags += ["--log-level", args.log_level]
    if args.progress_interval is not None:
        flags += ["--progress-interval", repr(args.progress_interval)]
    return flags


def _report(timings, n_steps: int, elapsed: float) -> None:
    """The table of step times on stderr."""
    width = min(60, max(len(str(step)) for step, *_ in timings))
    lines = [f"{'step':<{width}}  {'seconds':>8}  {'compile':>8}"]
    for step, seconds, compile_s, code in timings:
        text = str(step)
        text = text if len(text) <= width else text[: width - 1] + "…"
        flag = "" if code == 0 else f"  (exit {code})"
        lines.append(f"{text:<{width}}  {seconds:8.1f}  {compile_s:8.1f}{flag}")
    total_compile = sum(t[2] for t in timings)
    lines.append(
        f"{'all ' + str(len(timings)) + ' of ' + str(n_steps) + ' steps':<{width}}  "
        f"{elapsed:8.1f}  {total_compile:8.1f}"
    )
    print("\n".join(lines), file=sys.stderr)
