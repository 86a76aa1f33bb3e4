"""`hosejax flutter`: every stability crossing of a pipe's straight state along the flow velocity
(`Model.critical_flows`, for the registered models that offer it)."""

from __future__ import annotations

import json

from hosejax.cli import flags
from hosejax.cli.common import count, number

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "critical flow velocities of a cantilevered pipe conveying fluid (the garden-hose flutter)"

#: the flow velocity: what the command searches along, over (0, --u-max], so not a flag of its own
SEARCHED = "u"


def add_parser(sub) -> None:
    models = flags.offering("critical_flows")
    fl = sub.add_parser(
        "flutter",
        help=HELP,
        description="Stability of the straight pipe against the dimensionless flow velocity u "
        "(Paidoussis's variables): every crossing (flutter or divergence) in (0, U_MAX], refined by "
        "bisection, for the chosen model (--model).",
    )
    flags.add_model_flags(fl, models, exclude=(SEARCHED,))
    fl.add_argument(
        "--u-max",
        type=number(0, exclusive=True),
        default=20.0,
        metavar="U_MAX",
        help="end of the u range (default 20)",
    )
    fl.add_argument(
        "--num", type=count(2), default=400, metavar="N", help="samples along u (default 400)"
    )
    fl.add_argument("--json", action="store_true", help="print one JSON object")
    fl.set_defaults(run=run)


def run(args) -> int:
    model = flags.chosen_model(args)
    values = flags.parameter_values(args, model)
    options = {**flags.option_values(args, model), "u_max": args.u_max, "num": args.num}
    check_size(options)
    record = model.critical_flows(values, options)
    print(json.dumps(record) if args.json else _formatter(model)(record))
    return 0


def check_size(options: dict) -> None:
    """Refuse (one line, exit 2) a structure the search cannot hold: more modes than the Galerkin
    basis resolves (the option's maximum, checked with the flags), or matrices larger than memory (per sample along u: the (2n x 2n) complex
    eigenproblem, its real companion matrix and the polynomial ones, n the joints or modes)."""
    from hosejax import limits

    modes = options.get("modes")  # its most (the basis's limit) is the option's declared maximum
    flag = "--modes" if modes is not None else "--joints"
    n = int(options.get("modes") or options.get("joints") or 0)
    nbytes = (
        16 * (2 * n) ** 2 * 3 + 8 * (2 * n) ** 2 * 2 + 8 * n * n * 6
    )  # eig, companion, polynomial
    if modes is not None:
        nbytes += 8 * 3 * n * 600  # the modes and their derivatives on the quadrature points
    nbytes += 16 * 2 * n * int(options.get("num") or 0)  # the eigenvalues of every sample along u
    limits.check_memory(
        f"{flag} {n:,} with --num {int(options.get('num') or 0):,}",
        nbytes,
        f"lower {flag} (its matrices grow as its square) or --num",
    )


def _formatter(model):
    """The model's `format_critical_flows` (its lines for a terminal)."""
    return model.format_critical_flows
