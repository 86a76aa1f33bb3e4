"""`hosejax scan`: bifurcation events along one parameter axis (`Model.scan`)."""

from __future__ import annotations

import json

from hosejax.cli import flags
from hosejax.cli.common import UsageError, count, fmt, number, params_line

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    models = flags.offering("scan")
    samples = ", ".join(f"{m.scan_samples} for {m.name}" for m in models)
    s = sub.add_parser(
        "scan",
        help="bifurcation events (folds, stability changes) along one parameter axis",
        description="Saddle-node folds of the equilibria and every change of stability of any "
        "branch along one parameter axis, the other parameters fixed; each refined by bisection "
        "(to float64 precision where the model can follow the equilibrium).",
    )
    s.add_argument("--axis", required=True, metavar="NAME", help="the parameter to vary")
    s.add_argument(
        "--from", dest="start", type=number, required=True, metavar="A", help="start of the range"
    )
    s.add_argument(
        "--to", dest="stop", type=number, required=True, metavar="B", help="end of the range (> A)"
    )
    s.add_argument(
        "--num",
        type=count,
        default=None,
        metavar="N",
        help=f"samples along the axis (default: the model's, {samples})",
    )
    flags.add_model_flags(s, models)
    s.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    s.set_defaults(run=run)


def run(args) -> int:
    model = flags.chosen_model(args)
    if args.axis not in model.parameters:
        raise UsageError(
            f"--axis {args.axis!r} is not a parameter; choose one of {', '.join(model.parameters)}"
        )
    if not args.start < args.stop:
        raise UsageError(
            f"--from must be less than --to (got --from {args.start} --to {args.stop})"
        )
    num = model.scan_samples if args.num is None else args.num
    if num < 2:
        raise UsageError(f"--num must be at least 2 (got {num})")
    values = flags.parameter_values(args, model)
    if args.axis in values:
        raise UsageError(
            f"--{args.axis} is the scanned axis; give its range with --from/--to, not --{args.axis}"
        )
    p = model.params(values)
    options = flags.option_values(args, model)
    events = model.scan(p, args.axis, args.start, args.stop, num, options)
    params = {k: v for k, v in p.to_dict().items() if k != args.axis}
    if args.json:
        record = {
            "model": model.name,
            **model.describe_options(options),
            "axis": args.axis,
            "range": {"from": args.start, "to": args.stop, "num": num},
            "params": params,
            "events": [e.to_json() for e in events],
        }
        print(json.dumps(record))
        return 0
    print(
        f"{model.title(options)}: bifurcation events along {args.axis} "
        f"in [{args.start:g}, {args.stop:g}] ({num} samples, refined by bisection)"
    )
    print(f"other parameters: {params_line(params)}")
    if not events:
        print("no folds or stability changes in this range")
        return 0
    print(f"{args.axis:>16}  {'type':<17} {'kind':<12} {'branch':>7} {'x':>14}  stable after")
    for e in events:
        print(_row(e))
    if any(e.bracket is not None for e in events):
        print("~: not refined (following the equilibrium failed); --json gives its bracket")
    return 0


def _row(e) -> str:
    branch = "-".join(map(str, e.branch)) if isinstance(e.branch, tuple) else str(e.branch)
    after = "" if e.stable_after is None else ("yes" if e.stable_after else "no")
    if isinstance(e.x, list | tuple):
        x = "(" + ", ".join(f"{v:.6g}" for v in e.x) + ")"
    else:
        x = fmt(e.x)
    value = f"{e.value:>16.10g}" if e.bracket is None else f"~{e.value:>15.6g}"
    return f"{value}  {e.type:<17} {e.kind:<12} {branch:>7} {x}  {after}"
