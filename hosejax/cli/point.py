"""`hosejax point`: the equilibria and their stability at one parameter point (`Model.point`)."""

from __future__ import annotations

import json

from hosejax.cli import flags

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "equilibria and their stability at one parameter point"


def add_parser(sub) -> None:
    models = flags.offering("point")
    p = sub.add_parser(
        "point",
        help=HELP,
        description="Every equilibrium of the chosen model at one parameter point, with the roots "
        "of its characteristic equation (the eigenvalues of its linearization) and its stability, "
        "sorted by x.",
    )
    flags.add_model_flags(p, models)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(run=run)


def run(args) -> int:
    model = flags.chosen_model(args)
    p = model.params(flags.parameter_values(args, model))
    options = flags.option_values(args, model)
    flags.check_search(options)  # a search larger than memory: refused before it is allocated
    record = model.point(p, options)
    print(json.dumps(record) if args.json else model.format_point(record))
    return 0
