"""`hosejax flutter`: every stability crossing of a pipe's straight state along the flow velocity
(`Model.critical_flows`, for the registered models that offer it)."""

from __future__ import annotations

import json

from hosejax.cli import flags
from hosejax.cli.common import count, number

__all__ = ["add_parser", "run"]

#: the flow velocity: what the command searches along, over (0, --u-max], so not a flag of its own
SEARCHED = "u"


def add_parser(sub) -> None:
    models = flags.offering("critical_flows")
    fl = sub.add_parser(
        "flutter",
        help="critical flow velocities of a cantilevered pipe conveying fluid (the garden-hose flutter)",
        description="Stability of the straight pipe against the dimensionless flow velocity u "
        "(Paidoussis's variables): every crossing (flutter or divergence) in (0, U_MAX], refined by "
        "bisection, for the chosen model (--model).",
    )
    flags.add_model_flags(fl, models, exclude=(SEARCHED,))
    fl.add_argument("--u-max", type=number, default=20.0, help="end of the u range (default 20)")
    fl.add_argument("--num", type=count, default=400, help="samples along u (default 400)")
    fl.add_argument("--json", action="store_true", help="print one JSON object")
    fl.set_defaults(run=run)


def run(args) -> int:
    model = flags.chosen_model(args)
    values = flags.parameter_values(args, model)
    options = {**flags.option_values(args, model), "u_max": args.u_max, "num": args.num}
    record = model.critical_flows(values, options)
    print(json.dumps(record) if args.json else _formatter(model)(record))
    return 0


def _formatter(model):
    """The model's `format_critical_flows` (its lines for a terminal)."""
    return model.format_critical_flows
