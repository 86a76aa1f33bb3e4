"""`hosejax fit`: fit parameters by gradients through the solvers, written as YAML."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hosejax.cli.common import EXIT_FAILURE, UsageError

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "fit parameters: put a fold or stability threshold at a value, or match measured data"


def add_parser(sub) -> None:
    fit = sub.add_parser(
        "fit",
        help=HELP,
        description="Fit the free parameters of a YAML fit config (see configs/fit_*.yaml and the docs"
        ") by gradients through the solvers (implicit differentiation) and optax, and write "
        "the fitted values, loss history and status as YAML. Exit 1 if the fit did not converge "
        "(infeasible target, no convergence); the output says why.",
    )
    fit.add_argument(
        "config", metavar="CONFIG", help="the YAML fit config ('-': read it from stdin)"
    )
    fit.add_argument("--out", metavar="PATH", help="the output YAML (default: the config's output)")
    fit.add_argument("--force", action="store_true", help="replace an existing output")
    fit.add_argument(
        "--json", action="store_true", help="print the fit's outcome as one JSON object"
    )
    fit.set_defaults(run=run)


def run(args) -> int:
    from hosejax.inverse.config import load_fit
    from hosejax.inverse.fit import run_fit
    from hosejax.inverse.records import write_fit

    cfg = load_fit(args.config)
    out = Path(args.out) if args.out else cfg.output
    if out.suffix not in (".yaml", ".yml"):
        raise UsageError(f"--out {out}: give a file name ending in .yaml")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; use --force to replace it, or choose another --out")
    result = run_fit(cfg)  # FitError: a UserError
    write_fit(cfg, result, out)
    if args.json:
        print(json.dumps(fit_record(result, out)))
    if result.status != "converged":
        print(f"hosejax: fit {result.status}: {result.message}; wrote {out}", file=sys.stderr)
        return EXIT_FAILURE
    unc = ""
    if result.uncertainty:
        unc = " (± " + ", ".join(f"{k} {v:.3g}" for k, v in result.uncertainty.items()) + ", 1σ)"
    if args.json:
        return 0
    values = ", ".join(f"{k} = {v:.12g}" for k, v in result.fitted.items())
    print(
        f"fit converged in {result.steps} steps ({result.elapsed_s:.1f} s): {values}{unc}; wrote "
        f"{out} (plot it with: hosejax plot {out})"
    )
    return 0


def fit_record(result, out: Path) -> dict:
    """The fit's outcome as JSON values: status, message, fitted values with their 1-sigma
    uncertainties, the steps taken, the final loss and the record file."""
    from hosejax.cli.common import json_number

    return {
        "kind": "fit",
        "status": result.status,
        "message": result.message,
        "fitted": {k: json_number(v) for k, v in result.fitted.items()},
        "uncertainty": (
            None
            if result.uncertainty is None
            else {k: json_number(v) for k, v in result.uncertainty.items()}
        ),
        "steps": int(result.steps),
        "loss": json_number(result.loss_history[-1]) if result.loss_history else None,
        "elapsed_s": float(result.elapsed_s),
        "path": str(out),
    }
