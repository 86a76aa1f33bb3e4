"""`hosejax schema`: the JSON Schema of the sweep config format (for editors), from the registry."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "print the JSON Schema of the sweep config format (for editors)"


def add_parser(sub) -> None:
    sc = sub.add_parser(
        "schema",
        help=HELP,
        description="Print a JSON Schema (draft 2020-12) of the YAML sweep configs: the generic keys "
        "and, for each registered model, its parameters, compute kinds and settings. Point an "
        "editor's YAML support at it (e.g. '# yaml-language-server: $schema=sweep.schema.json').",
    )
    sc.add_argument("--out", metavar="FILE", help="write it to FILE instead of printing it")
    sc.set_defaults(run=run)


def run(args) -> int:
    from hosejax.sweep.schema import config_schema

    text = json.dumps(config_schema(), indent=2) + "\n"
    if args.out is None:
        print(text, end="")
        return 0
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0
