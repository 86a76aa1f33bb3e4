"""The `hosejax` command line: one module per command, each with `add_parser(sub)` and `run(args)`
(parsing and printing only; the computations are the library's).

Every user error raises a `hosejax.errors.UserError`, caught once here: its message is printed as one
line on stderr (``hosejax: error: ...`` for the exit-code-2 errors, ``hosejax: ...`` for the others)
and the command ends with the error's `exit_code`, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from hosejax.cli import (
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
)
from hosejax.errors import UserError

__all__ = ["main", "build_parser", "COMMANDS", "UsageError", "exit_code", "one_line"]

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
)


def build_parser() -> argparse.ArgumentParser:
    from hosejax import __version__

    parser = Parser(
        prog="hosejax",
        description="JAX-accelerated analysis of flexible tubes conveying fluid "
        "(the garden-hose instability). All physics runs in float64.",
    )
    parser.add_argument("--version", action="version", version=f"hosejax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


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


def main(argv: list[str] | None = None) -> int:
    enable_compilation_cache()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        return args.run(args)
    except UserError as err:
        return exit_code(err)
    except KeyboardInterrupt:
        print("hosejax: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        print(f"hosejax: error: {one_line(err)}", file=sys.stderr)
        return EXIT_FAILURE
