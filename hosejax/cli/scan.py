"""`hosejax scan`: bifurcation events along one parameter axis (`Model.scan`)."""

from __future__ import annotations

import json
import math

from hosejax import limits
from hosejax.cli import flags
from hosejax.cli.common import UsageError, count, fmt, number, params_line

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "bifurcation events (folds, stability changes) along one parameter axis"


def add_parser(sub) -> None:
    models = flags.offering("scan")
    samples = ", ".join(f"{m.scan_samples} for {m.name}" for m in models)
    s = sub.add_parser(
        "scan",
        help=HELP,
        description="Saddle-node folds of the equilibria and every change of stability of any "
        "branch along one parameter axis, the other parameters fixed; each refined by bisection "
        "(to float64 precision where the model can follow the equilibrium).",
    )
    s.add_argument("--axis", required=True, metavar="NAME", help="the parameter to vary")
    s.add_argument(
        "--from", dest="start", type=number(), required=True, metavar="A", help="start of the range"
    )
    s.add_argument(
        "--to",
        dest="stop",
        type=number(),
        required=True,
        metavar="B",
        help="end of the range (> A; both inside the parameter's valid range)",
    )
    s.add_argument(
        "--num",
        type=count(2),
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
    check_range(model, args.axis, args.start, args.stop, num)
    p = model.params(values)
    options = flags.option_values(args, model)
    flags.check_search(options)
    limits.check_memory(
        f"--num {num:,} samples",
        num * _sample_bytes(options),
        "lower --num, or split the range into several scans (--from/--to of each part)",
    )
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


def check_range(model, axis: str, start: float, stop: float, num: int) -> None:
    """Refuse (one line, exit 2, before anything is computed and without numpy warnings) a range whose
    width overflows float64, whose samples are not distinct, or that leaves the axis's valid range."""
    width = stop - start  # Python floats: inf on overflow, no warning
    if not math.isfinite(width):
        raise UsageError(
            f"--from {start:g} --to {stop:g}: the range is wider than float64 can hold (its width "
            "overflows); narrow it, or split it into several scans"
        )
    if start + width / (num - 1) == start:
        raise UsageError(
            f"--from {start:g} --to {stop:g} with --num {num}: the samples are closer than float64 "
            "can tell apart; widen the range or lower --num"
        )
    p = model.parameters[axis]
    r = flags.parameter_range(p)
    bad = [v for v in (start, stop) if not r.inside(v)]
    if bad:
        raise UsageError(
            f"--from/--to: the scan range [{start:g}, {stop:g}] leaves the valid range of {axis}: "
            f"{axis} ({p.description}, {p.unit}) must be {r.rule()}, got {bad[0]:g}; choose "
            "--from and --to inside it"
        )


def _sample_bytes(options: dict) -> int:
    """Bytes the scan keeps per sample along the axis: every branch's equilibrium, residual and the
    eigenvalues of its linearization, with the temporaries of the vmapped evaluation (x 4)."""
    d = max(1, int(options.get("n_segments") or 2) - 1)
    branches = int(options.get("max_roots") or 4)
    return 4 * 8 * (branches * (d + 4 * d + 2) + 4)


def _row(e) -> str:
    branch = "-".join(map(str, e.branch)) if isinstance(e.branch, tuple) else str(e.branch)
    after = "" if e.stable_after is None else ("yes" if e.stable_after else "no")
    if isinstance(e.x, list | tuple):
        x = "(" + ", ".join(f"{v:.6g}" for v in e.x) + ")"
    else:
        x = fmt(e.x)
    value = f"{e.value:>16.10g}" if e.bracket is None else f"~{e.value:>15.6g}"
    return f"{value}  {e.type:<17} {e.kind:<12} {branch:>7} {x}  {after}"
