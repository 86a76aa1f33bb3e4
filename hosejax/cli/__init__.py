"""The `hosejax` command line: one module per command, each with `add_parser(sub)` and `run(args)`
(parsing and printing only; the computations are the library's).

`hosejax --help` and `--version` answer without importing JAX: the parser is built in full only for
the command given (the others are listed by their `HELP` line). Every command takes the output flags
(``-q/--quiet``, ``-v/--verbose``, ``--log-level``, ``--progress-interval``, `add_output_flags`): log
lines and progress go to stderr through `logging` (`hosejax.progress`), results alone to stdout, and a
closed stdout (``hosejax info r.h5 | head -1``) ends the command quietly with exit 141, as coreutils.

Every user error raises a `hosejax.errors.UserError`, caught once here: its message is printed as one
line on stderr (``hosejax: error: ...`` for the exit-code-2 errors, ``hosejax: ...`` for the others)
and the command ends with the error's `exit_code`, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from hosejax.cli import (
    batch,
    examples,
    fit,
    flutter,
    info,
    koopman,
    merge,
    pack,
    plot,
    point,
    scan,
    schema,
    sweep,
    synth,
    track,
)
from hosejax.cli.common import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    Parser,
    UsageError,
    enable_compilation_cache,
    number,
)
from hosejax.errors import UserError
from hosejax.progress import configure as configure_logging

__all__ = [
    "main",
    "build_parser",
    "COMMANDS",
    "UsageError",
    "exit_code",
    "one_line",
    "add_output_flags",
    "EXIT_BROKEN_PIPE",
]

#: the exit status of a command whose stdout was closed early (128 + SIGPIPE, as coreutils)
EXIT_BROKEN_PIPE = 141

#: the commands, in the order `hosejax --help` lists them
COMMANDS = (
    point,
    scan,
    sweep,
    fit,
    flutter,
    merge,
    pack,
    plot,
    info,
    track,
    koopman,
    synth,
    schema,
    examples,
    batch,
)

LOG_LEVELS = ("debug", "info", "warning", "error")


def _name(command) -> str:
    return command.__name__.rpartition(".")[2]


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The `hosejax` parser; with `only`, the other commands are listed but not built (their flags
    need the models, and so JAX)."""
    from hosejax import __version__

    parser = Parser(
        prog="hosejax",
        description="JAX-accelerated analysis of flexible tubes conveying fluid "
        "(the garden-hose instability). All physics runs in float64.",
        epilog="Results go to stdout, progress and log lines to stderr. "
        "'hosejax COMMAND --help' for a command's flags.",
    )
    parser.add_argument("--version", action="version", version=f"hosejax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        if only is None or _name(command) == only:
            command.add_parser(sub)
            add_output_flags(sub.choices[_name(command)])
        else:
            sub.add_parser(_name(command), help=command.HELP)
    parser.commands = sub.choices  # command name -> its parser
    return parser


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """The flags every command takes: how much it says on stderr, and how often."""
    group = p.add_argument_group("output (stderr: progress and log lines; stdout: results alone)")
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress and no log lines (warnings and errors only)",
    )
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more log lines (-v: debug)",
    )
    group.add_argument(
        "--log-level",
        choices=LOG_LEVELS,
        metavar="LEVEL",
        help=f"log level: {', '.join(LOG_LEVELS)} (default info; --quiet: warning)",
    )
    group.add_argument(
        "--progress-interval",
        type=number(0, 86_400, exclusive="lo"),
        metavar="SECONDS",
        help="without a terminal (batch logs), seconds between progress lines "
        "(default 30, or $HOSEJAX_PROGRESS_INTERVAL)",
    )


def _log_level(args) -> int:
    if args.log_level is not None:
        return logging.getLevelNamesMapping()[args.log_level.upper()]
    if args.verbose:
        return logging.DEBUG
    return logging.WARNING if args.quiet else logging.INFO


def exit_code(err: UserError) -> int:
    """Print `err` as one line on stderr and return its exit code."""
    code = err.exit_code
    prefix = "hosejax: error: " if code == EXIT_USAGE else "hosejax: "
    print(f"{prefix}{one_line(err)}", file=sys.stderr)
    return code


def one_line(err: BaseException) -> str:
    """The message of `err` on one line (a message quoting a library's multi-line text, e.g.
    HDF5's, is joined with spaces)."""
    return " ".join(part.strip() for part in str(err).splitlines() if part.strip())


def _command_word(argv: list[str]) -> str | None:
    """The command named in `argv` (the first word that is not a flag), if it is one."""
    names = {_name(c) for c in COMMANDS}
    for word in argv:
        if not word.startswith("-"):
            return word if word in names else None
    return None


def _stdout_closed() -> int:
    """stdout's reader went away (``| head``): stop writing, quietly (Python's own advice: point
    stdout at /dev/null so that the flush at exit does not fail again)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a file (a test's capture): nothing to redirect
        pass
    return EXIT_BROKEN_PIPE


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    try:
        parser = build_parser(only=_command_word(argv) or "")  # "": list the commands only
        args, extra = parser.parse_known_args(argv)
        if extra and hasattr(args, "overrides") and not any(e.startswith("-") for e in extra):
            args.overrides = [*args.overrides, *extra]  # KEY=VALUE after a flag
        elif extra:
            command_parser = parser.commands.get(getattr(args, "command", None), parser)
            command_parser.error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        configure_logging(_log_level(args), interval_s=args.progress_interval)
        enable_compilation_cache()
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
        return code
    except BrokenPipeError:
        return _stdout_closed()
    except UserError as err:
        return exit_code(err)
    except KeyboardInterrupt:
        print("hosejax: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        print(f"hosejax: error: {one_line(err)}", file=sys.stderr)
        return EXIT_FAILURE
