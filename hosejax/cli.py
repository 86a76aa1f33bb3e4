"""The `hosejax` command line: argument parsing, output formatting and error messages only.

Every user error (unknown flag, a value that is not a number, an out-of-range parameter, a bad scan
range) ends with one line on stderr that says what to fix and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from hosejax.models.tube3.params import PARAMETER_INFO, PARAMETER_NAMES, THESIS_DEFAULTS, ParameterError
from hosejax.drawing import PlotError
from hosejax.sweep.config import ConfigError
from hosejax.sweep.distributed import DistributedError
from hosejax.sweep.runner import SweepError, SweepIncomplete, SweepInterrupted
from hosejax.sweep.store import ResultError

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A mistake in what the user asked for; reported as one line with exit code 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own print the whole usage block)."""

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _count(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _add_parameter_flags(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("model parameters (thesis defaults (3.49), u0 = 0.5)")
    for name in PARAMETER_NAMES:
        description, unit, valid, _, _ = PARAMETER_INFO[name]
        group.add_argument(
            f"--{name}",
            type=_number,
            default=None,
            metavar="V",
            help=f"{description} [{unit}], {valid} (default {THESIS_DEFAULTS[name]:g})",
        )


def _add_model_flags(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("model (default tube3; mpoint is the m-point tube of §4)")
    group.add_argument("--model", choices=("tube3", "mpoint"), default="tube3")
    group.add_argument(
        "--n-segments",
        type=_count,
        default=None,
        metavar="N",
        help="mpoint: number of segments (>= 2; N - 1 dofs)",
    )
    group.add_argument(
        "--mu-closure",
        choices=("uniform", "momentum"),
        default="uniform",
        help="mpoint: pressure multipliers (default uniform)",
    )
    group.add_argument(
        "--starts",
        type=_count,
        default=256,
        metavar="S",
        help="mpoint: Newton starts in the search box (default 256)",
    )
    group.add_argument(
        "--box",
        type=_number,
        default=12.0,
        metavar="B",
        help="mpoint: search equilibria with |x_i| <= B (default 12)",
    )
    group.add_argument(
        "--max-roots",
        type=_count,
        default=64,
        metavar="K",
        help="mpoint: report at most K equilibria (default 64)",
    )


def _mpoint_from_args(args):
    from hosejax.numerics.roots import Search
    from hosejax.models.mpoint.equations import MPoint

    if args.n_segments is None:
        raise UsageError("--model mpoint needs --n-segments N (a whole number >= 2)")
    if args.n_segments < 2:
        raise UsageError(f"--n-segments must be at least 2 (got {args.n_segments})")
    if args.starts < 1 or args.max_roots < 1:
        raise UsageError("--starts and --max-roots must be at least 1")
    if not (math.isfinite(args.box) and args.box > 0):
        raise UsageError(f"--box must be a positive number (got {args.box})")
    if args.n_segments - 1 > 44:
        raise UsageError("--n-segments above 45 needs more Halton bases than hosejax has")
    search = Search(box=args.box, starts=args.starts, max_roots=args.max_roots)
    return MPoint(args.n_segments, args.mu_closure), search


def _params_from_args(args, exclude: str | None = None):
    from hosejax.models.tube3.params import Tube3Params

    values = {n: getattr(args, n) for n in PARAMETER_NAMES if getattr(args, n) is not None}
    if exclude is not None and exclude in values:
        raise UsageError(
            f"--{exclude} is the scanned axis; give its range with --from/--to, not --{exclude}"
        )
    return Tube3Params(**values)


def _json_number(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt(v, width=14) -> str:
    v = float(v)
    text = f"{v:.10g}" if math.isfinite(v) else "nan"
    return text.rjust(width)


def _fmt_root(re, im) -> str:
    if not (math.isfinite(re) and math.isfinite(im)):
        return "inf (singular)".rjust(30)
    if im == 0:
        return f"{re:.8g}".rjust(30)
    sign = "+" if im >= 0 else "-"
    return f"{re:.8g} {sign} {abs(im):.8g}i".rjust(30)


# ---- point ------------------------------------------------------------------------------------


def _point_result(p) -> dict:
    import jax
    import numpy as np

    from hosejax.numerics.stability import classify
    from hosejax.models.tube3 import equations as tube3

    an = jax.tree.map(np.asarray, jax.jit(tube3.analyze)(p))
    rows = []
    for b in range(tube3.N_BRANCHES):
        if an.stable[b] < 0:
            continue
        roots = an.eig_re[b] + 1j * an.eig_im[b]
        rows.append(
            {
                "x": float(an.x[b]),
                "branch": b,
                "stable": bool(an.stable[b] == 1),
                "type": classify(roots),
                "eigenvalues": [
                    [_json_number(an.eig_re[b, m]), _json_number(an.eig_im[b, m])]
                    for m in range(tube3.N_MODES)
                ],
            }
        )
    rows.sort(key=lambda r: (r["x"], r["branch"]))
    return {"model": "tube3", "params": p.to_dict(), "equilibria": rows}


def _mpoint_point_result(model, search, p) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from hosejax.models.mpoint import equations as mpoint

    starts = jnp.asarray(search.start_points(model.dof))
    a = jax.tree.map(np.asarray, jax.jit(lambda q: mpoint.analyze(model, q, starts, search))(p))
    rows = []
    for b in range(len(a["x"])):
        if a["stable"][b] < 0:
            continue
        rows.append(
            {
                "x": [float(v) for v in a["x"][b]],
                "branch": b,
                "stable": bool(a["stable"][b] == 1),
                "residual": float(a["residual"][b]),
                "eigenvalues": [
                    [_json_number(a["eig_re"][b, m]), _json_number(a["eig_im"][b, m])]
                    for m in range(a["eig_re"].shape[1])
                ],
            }
        )
    rows.sort(key=lambda r: (r["x"], r["branch"]))
    return {
        "model": "mpoint",
        "n_segments": model.n_segments,
        "mu_closure": model.mu_closure,
        "params": p.to_dict(),
        "search": {
            "box": search.box,
            "starts": search.starts,
            "converged": int(a["converged"]),
            "found": int(a["count"]),
            "reported": len(rows),
        },
        "equilibria": rows,
    }


def _params_line(params: dict, skip: str | None = None) -> str:
    return " ".join(f"{k}={v:g}" for k, v in params.items() if k != skip)


def _cmd_point(args) -> int:
    p = _params_from_args(args)
    if args.model == "mpoint":
        model, search = _mpoint_from_args(args)
        result = _mpoint_point_result(model, search, p)
        if args.json:
            print(json.dumps(result))
            return 0
        found = result["search"]
        print(
            f"{model.n_segments}-segment tube (4.9), mu closure {model.mu_closure}: equilibria in "
            f"|x_i| <= {search.box:g} and their stability ({found['found']} found, "
            f"{found['converged']} of {search.starts + 1} Newton starts converged)"
        )
        print(f"parameters: {_params_line(result['params'])}")
        for row in result["equilibria"]:
            lead = max(row["eigenvalues"], key=lambda e: -math.inf if e[0] is None else e[0])
            xs = ", ".join(f"{v:.6g}" for v in row["x"])
            print(
                f"  branch {row['branch']:>3}  {'stable  ' if row['stable'] else 'unstable'}  "
                f"x = ({xs})  leading eigenvalue {lead[0]:.5g} {'+' if (lead[1] or 0) >= 0 else '-'} "
                f"{abs(lead[1] or 0):.5g}i  |R| = {row['residual']:.1e}"
            )
        return 0
    result = _point_result(p)
    if args.json:
        print(json.dumps(result))
        return 0
    print("3-point stretching tube, eq. (3.38): equilibria and linear stability (3.50)")
    print(f"parameters: {_params_line(result['params'])}")
    print(f"{'x_eq':>14}  {'branch':>6}  {'stable':>6}  {'type':<15}{'r1':>30}{'r2':>30}")
    for row in result["equilibria"]:
        (r1, i1), (r2, i2) = (
            (float("nan") if v is None else v for v in pair) for pair in row["eigenvalues"]
        )
        print(
            f"{_fmt(row['x'])}  {row['branch']:>6}  {'yes' if row['stable'] else 'no':>6}  "
            f"{row['type']:<15}{_fmt_root(r1, i1)}{_fmt_root(r2, i2)}"
        )
    return 0


# ---- scan -------------------------------------------------------------------------------------


def _cmd_scan(args) -> int:
    from hosejax.models.tube3.events import scan

    if args.axis not in PARAMETER_NAMES:
        raise UsageError(
            f"--axis {args.axis!r} is not a parameter; choose one of {', '.join(PARAMETER_NAMES)}"
        )
    if not args.start < args.stop:
        raise UsageError(
            f"--from must be less than --to (got --from {args.start} --to {args.stop})"
        )
    if args.num is None:
        args.num = 201 if args.model == "mpoint" else 2001
    if args.num < 2:
        raise UsageError(f"--num must be at least 2 (got {args.num})")
    p = _params_from_args(args, exclude=args.axis)
    if args.model == "mpoint":
        from hosejax.models.mpoint import events as mpoint_events

        model, search = _mpoint_from_args(args)
        events = mpoint_events.scan(model, p, args.axis, args.start, args.stop, args.num, search)
    else:
        events = scan(p, args.axis, args.start, args.stop, args.num)
    params = {k: v for k, v in p.to_dict().items() if k != args.axis}
    if args.json:
        result = {
            "model": args.model,
            **(
                {"n_segments": args.n_segments, "mu_closure": args.mu_closure}
                if args.model == "mpoint"
                else {}
            ),
            "axis": args.axis,
            "range": {"from": args.start, "to": args.stop, "num": args.num},
            "params": params,
            "events": [e.to_json() for e in events],
        }
        print(json.dumps(result))
        return 0
    what = (
        f"{args.n_segments}-segment tube (4.9), mu closure {args.mu_closure}"
        if args.model == "mpoint"
        else "3-point stretching tube, eq. (3.38)"
    )
    print(
        f"{what}: bifurcation events along {args.axis} "
        f"in [{args.start:g}, {args.stop:g}] ({args.num} samples, refined by bisection)"
    )
    print(f"other parameters: {_params_line(params)}")
    if not events:
        print("no folds or stability changes in this range")
        return 0
    print(f"{args.axis:>16}  {'type':<17} {'kind':<12} {'branch':>7} {'x':>14}  stable after")
    for e in events:
        branch = "-".join(map(str, e.branch)) if isinstance(e.branch, tuple) else str(e.branch)
        after = "" if e.stable_after is None else ("yes" if e.stable_after else "no")
        x = (
            _fmt(e.x)
            if not isinstance(e.x, list)
            else "(" + ", ".join(f"{v:.6g}" for v in e.x) + ")"
        )
        value = f"{e.value:>16.10g}" if e.bracket is None else f"~{e.value:>15.6g}"
        print(f"{value}  {e.type:<17} {e.kind:<12} {branch:>7} {x}  {after}")
    if any(e.bracket is not None for e in events):
        print("~: not refined (following the equilibrium failed); --json gives its bracket")
    return 0


# ---- sweep / plot / info -----------------------------------------------------------------------


def _cmd_sweep(args) -> int:
    from hosejax.sweep import distributed
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else cfg.output
    if args.out and out.suffix not in (".h5", ".nc", ".hdf5"):
        raise UsageError(f"--out {args.out}: give a file name ending in .h5")
    if args.single_process and args.coordinator is not None:
        raise UsageError("--single-process and --coordinator exclude each other")
    if args.heartbeat_timeout < 1:
        raise UsageError(f"--heartbeat-timeout must be at least 1 s, got {args.heartbeat_timeout}")
    group = None
    if not args.single_process:  # the flags, else a cluster launcher's environment (srun, mpirun)
        group = distributed.initialize(
            args.coordinator,
            args.num_processes,
            args.process_id,
            heartbeat_timeout_s=args.heartbeat_timeout,
            log=lambda msg: print(f"hosejax: {msg}", file=sys.stderr),
        )

    # Ctrl-C and SIGTERM stop the run cleanly between chunks (see run_sweep)
    try:
        summary = run_sweep(
            cfg,
            out,
            resume=args.resume,
            force=args.force,
            progress=not args.quiet and sys.stderr.isatty(),
            processes=group,
        )
    finally:
        if group is not None:
            distributed.leave(group)
    if summary.status == "part":
        print(
            f"process {group.process_id} of {group.num_processes}: wrote {summary.computed_tasks} "
            f"chunks to {summary.part} in {summary.elapsed_s:.1f} s; process 0 assembles {summary.path}"
        )
        return 0
    if summary.computed_tasks == 0 and summary.status == "complete":
        print(
            f"{summary.path} is already complete; nothing to do (plot it with: hosejax plot {summary.path})"
        )
        return 0
    big = summary.points >= 10_000 and summary.points_per_s > 0
    rate = f", {summary.points_per_s / 1e6:.2f} M points/s" if big else ""
    resumed = f", {summary.skipped_tasks} chunks kept from before" if summary.skipped_tasks else ""
    print(
        f"wrote {summary.path}: {summary.work} in {summary.elapsed_s:.1f} s "
        f"(on {summary.devices}{rate}; compile {summary.compile_s:.1f} s{resumed}); "
        f"plot it with: hosejax plot {summary.path}"
    )
    return 0


def _cmd_fit(args) -> int:
    from hosejax.inverse.config import load_fit
    from hosejax.inverse.fit import FitError, run_fit, write_fit

    cfg = load_fit(args.config)
    out = Path(args.out) if args.out else cfg.output
    if out.suffix not in (".yaml", ".yml"):
        raise UsageError(f"--out {out}: give a file name ending in .yaml")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; use --force to replace it, or choose another --out")
    try:
        result = run_fit(cfg, progress=not args.quiet and sys.stderr.isatty())
    except FitError as err:
        raise UsageError(str(err)) from None
    write_fit(cfg, result, out)
    if result.status != "converged":
        print(f"hosejax: fit {result.status}: {result.message}; wrote {out}", file=sys.stderr)
        return EXIT_FAILURE
    unc = ""
    if result.uncertainty:
        unc = " (± " + ", ".join(f"{k} {v:.3g}" for k, v in result.uncertainty.items()) + ", 1σ)"
    values = ", ".join(f"{k} = {v:.12g}" for k, v in result.fitted.items())
    print(
        f"fit converged in {result.steps} steps ({result.elapsed_s:.1f} s): {values}{unc}; wrote "
        f"{out} (plot it with: hosejax plot {out})"
    )
    return 0


def _cmd_flutter(args) -> int:
    from hosejax.models.pipes.flutter import crossings

    for name in ("beta",):
        if not 0.0 < getattr(args, name) <= 1.0:
            raise UsageError(f"--beta (the mass ratio M/(M+m)) must be in (0, 1], got {args.beta}")
    for name in ("alpha", "sigma"):
        if getattr(args, name) < 0:
            raise UsageError(f"--{name} must be >= 0, got {getattr(args, name)}")
    if args.u_max <= 0:
        raise UsageError(f"--u-max must be > 0, got {args.u_max}")
    if args.model == "continuum":
        from hosejax.models.pipes import cantilever

        if args.modes < 2:
            raise UsageError(f"--modes must be at least 2, got {args.modes}")

        def eig(u):
            return cantilever.eigenvalues(
                u, args.beta, args.gamma, args.alpha, args.sigma, args.modes
            )

        what = f"the continuous cantilever, Galerkin with {args.modes} beam modes"
    else:
        import jax

        from hosejax.models.pipes import articulated

        if args.joints < 1:
            raise UsageError(f"--joints must be at least 1, got {args.joints}")
        model = articulated.Articulated(args.joints, args.e)
        fn = jax.jit(
            lambda u: articulated.eigenvalues(
                model, articulated.PipeParams(u, args.beta, args.gamma, args.alpha, args.sigma)
            )
        )

        def eig(u):
            return np.asarray(fn(u))

        what = f"the articulated pipe, {args.joints} joints, e = {args.e:g}"
    found = crossings(eig, args.u_max, u_min=1e-9, num=args.num)
    if args.json:
        print(json.dumps({"model": args.model, "crossings": [c.to_json() for c in found]}))
        return 0
    print(
        f"pipe conveying fluid, {what}: beta={args.beta:g} gamma={args.gamma:g} "
        f"alpha={args.alpha:g} sigma={args.sigma:g}; stability crossings for u in (0, {args.u_max:g}]"
    )
    if not found:
        print("  none: stable (or unstable) over the whole range")
    for c in found:
        arrow = "loses stability" if c.destabilizing else "regains stability"
        omega = f", omega = {c.omega:.6g}" if c.type == "flutter" else ""
        print(f"  u = {c.u:.10g}: {c.type}{omega} ({arrow})")
    return 0


def _cmd_merge(args) -> int:
    from hosejax.sweep.runner import merge_parts

    writer, taken = merge_parts(Path(args.result))
    missing = writer.missing.size
    if missing:
        raise SweepIncomplete(
            f"{writer.path}: took {taken} chunks from the parts, but {missing} of {writer.done.size} "
            "are missing (a process did not finish); finish it with: hosejax sweep CONFIG --resume "
            f"--out {writer.path}"
        )
    print(
        f"wrote {writer.path}: complete ({taken} chunks taken from the parts, which were removed); "
        f"plot it with: hosejax plot {writer.path}"
    )
    return 0


def _cmd_plot(args) -> int:
    from hosejax.inverse.fit import read_fit
    from hosejax.plots import koopman as koopman_plots
    from hosejax.plots import plot_result
    from hosejax.sweep.store import open_result

    record = read_fit(Path(args.result))
    if record is not None:
        from hosejax.plots.fit import figures as fit_figures

        outdir = Path(args.out) if args.out else Path(args.result).parent
        for path in fit_figures(record, Path(args.result), outdir):
            print(path)
        return 0
    if koopman_plots.is_koopman(args.result):
        outdir = Path(args.out) if args.out else Path(args.result).parent
        for path in koopman_plots.figures(Path(args.result), outdir):
            print(path)
        return 0
    with open_result(args.result) as result:
        outdir = Path(args.out) if args.out else result.path.parent
        for path in plot_result(result, outdir):
            print(path)
    return 0


def _info_other(path: Path) -> bool:
    """`info` for the snapshot and Koopman files (not sweep results); False if it is neither."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError:
        return False
    with f:
        kind = f.attrs.get("hosejax_kind")
        if kind not in ("snapshots", "koopman"):
            return False
        print(f"{path}: hosejax {kind} file")
        for key in sorted(f.attrs):
            value = f.attrs[key]
            text = " | ".join(map(str, value)) if isinstance(value, np.ndarray) else str(value)
            if text:
                print(f"  {key}: {text}")
        print("  variables:")
        for name, d in f.items():
            dims = [dim[0].name.lstrip("/") if len(dim) else "?" for dim in d.dims]
            print(f"    {name:<16} ({', '.join(dims)}) {d.dtype}")
    return True


def _cmd_info(args) -> int:
    from hosejax.sweep.store import open_result

    if Path(args.result).exists() and _info_other(Path(args.result)):
        return 0
    with open_result(args.result) as r:
        a = r.attrs
        done, total = r.tasks
        state = (
            "complete"
            if r.complete
            else f"INCOMPLETE ({done} of {total} chunks written; resume it)"
        )
        print(f"{r.path}: {state}")
        print(f"  name {a.get('name')}, model {a.get('model')}, computed: {a.get('compute')}")
        if a.get("description"):
            print(f"  {a['description']}")
        print("  axes:")
        for name in r.axes:
            v = r.axis(name)
            print(f"    {name:<6} {len(v):>7} values, {r.spacing(name)} {v[0]:g} ... {v[-1]:g}")
        print(f"  fixed parameters: {', '.join(f'{k}={v:g}' for k, v in r.params().items())}")
        print("  variables:")
        for name, d in r.variables.items():
            print(f"    {name:<16} ({', '.join(r.dims(name))}) {d.dtype}")
        print(
            f"  provenance: hosejax {a.get('hosejax_version')}, jax {a.get('jax_version')}, "
            f"devices {a.get('devices')}, git {a.get('git_commit', 'unknown')}, created {a.get('created')}"
        )
        print(
            f"  timing: {float(a.get('elapsed_s', 0)):.2f} s elapsed, compile {float(a.get('compile_s', 0)):.2f} s, "
            f"{float(a.get('points_per_s', 0)):,.0f} points/s"
        )
    return 0


# ---- camera pipeline and Koopman analysis (§5) ---------------------------------------------------


def _cmd_track(args) -> int:
    from hosejax.camera.pipeline import Trial, track, write_snapshots
    from hosejax.h5files import check_output

    lists = [args.left, args.right, args.rest_left, args.rest_right]
    if len({len(v) for v in lists}) != 1:
        raise UsageError(
            "give --left, --right, --rest-left and --rest-right once per trial "
            f"(got {', '.join(str(len(v)) for v in lists)})"
        )
    out = check_output(Path(args.out), args.force, "snapshot")  # before the work, not after
    trials = [Trial(Path(a), Path(b), Path(c), Path(d)) for a, b, c, d in zip(*lists, strict=True)]
    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr))
    if args.refine < 0 or args.smooth < 0:
        raise UsageError("--refine and --smooth must be >= 0")
    snaps = track(
        trials,
        args.dt,
        args.angle,
        args.points,
        args.scale,
        args.threshold,
        args.min_rows,
        log,
        refine=args.refine,
        smooth=args.smooth,
    )
    write_snapshots(out, snaps, force=args.force)
    ntrial, nframe, npoint, _ = snaps.xyz.shape
    lost = int((~snaps.valid).sum())
    print(
        f"wrote {out}: {ntrial} trial(s) x {nframe} frames x {npoint} points, xyz in {snaps.units}"
        + (f" ({lost} point-frames past the tube's end are NaN)" if lost else "")
        + f"; analyse it with: hosejax koopman {out}"
    )
    return 0


def _dmd_settings(args):
    from hosejax.koopman.dmd import DMDSettings

    rank, auto = None, False
    if args.rank is not None:
        if args.rank == "auto":
            auto = True
        else:
            try:
                rank = int(args.rank)
            except ValueError:
                raise UsageError(
                    f"--rank expects a whole number or 'auto', got {args.rank!r}"
                ) from None
    if args.rank is not None and args.energy is not None:
        raise UsageError("give --rank or --energy, not both")
    try:
        return DMDSettings(method=args.method, rank=rank, energy=args.energy, auto=auto)
    except ValueError as err:
        raise UsageError(str(err)) from None


def _cmd_koopman(args) -> int:
    from hosejax.h5files import check_output
    from hosejax.koopman.files import analyse, write_koopman
    from hosejax.plots.koopman import leading_modes

    settings = _dmd_settings(args)
    out = Path(args.out) if args.out else Path(args.snapshots).with_name("koopman.h5")
    check_output(out, args.force, "Koopman")
    a = analyse(Path(args.snapshots), settings)
    write_koopman(out, a, settings, force=args.force)
    for ws in a["warnings"]:
        for w in ws:
            print(f"hosejax: warning: {w}", file=sys.stderr)
    print(
        f"{settings.method} DMD of {a['source']} (dt = {a['dt']:g} s, Nyquist {0.5 / a['dt']:g} Hz):"
    )
    for t in range(a["eigenvalues"].shape[0]):
        eig, norms = a["eigenvalues"][t], a["mode_norms"][t]
        mean = int(a["mean_mode"][t])
        print(
            f"  trial {t}: rank {int(a['rank'][t])}, condition number {float(a['cond'][t]):.3g}, "
            f"mean mode {mean} (lambda = {eig[mean].real:.6f}{eig[mean].imag:+.6f}i)"
        )
        for j in leading_modes(eig, norms, mean):
            print(
                f"    mode {j:>3}: |lambda| {abs(eig[j]):.6f}, omega {abs(a['omega'][t][j]):.6g} rad/s "
                f"= {abs(a['hz'][t][j]):.6g} Hz, growth {a['growth'][t][j]:+.3g} 1/s, norm {norms[j]:.4g}"
            )
    print(f"wrote {out}; plot it with: hosejax plot {out}")
    return 0


def _cmd_synth(args) -> int:
    from hosejax.camera import synth

    if args.pipe:
        return _synth_pipe(args)
    args.dt = 1.0 if args.dt is None else args.dt
    args.frames = 69 if args.frames is None else args.frames
    if args.frames < 3:
        raise UsageError(f"--frames must be at least 3, got {args.frames}")
    if args.nodes not in (1, 2, 3):
        raise UsageError(f"--nodes must be 1, 2 or 3 (Fig 5.7), got {args.nodes}")
    if not args.dt > 0:
        raise UsageError(f"--dt must be > 0 seconds, got {args.dt}")
    if args.noise < 0:
        raise UsageError(f"--noise must be >= 0, got {args.noise}")
    second = None
    if args.second_omega is not None:
        second = dict(
            omega=args.second_omega, nodes=args.second_nodes, amplitude=args.second_amplitude
        )
    truth = synth.rigid_rotation(
        n_frames=args.frames,
        dt=args.dt,
        omega=args.omega,
        nodes=args.nodes,
        amplitude=args.amplitude,
        second_mode=second,
    )
    paths = _film(synth, truth, args)
    out = Path(args.out)
    nyquist = 0.5 / args.dt
    print(
        f"wrote {args.frames} stereo frames of a tube rotating at {args.omega:g} rad/s "
        f"({args.omega / (2 * math.pi):.4g} Hz; Nyquist {nyquist:g} Hz), {args.nodes} node(s)"
        + (
            f", plus a {args.second_nodes}-node mode at {args.second_omega:g} rad/s"
            if second is not None
            else ""
        )
        + f", into {out}/"
    )
    print(f"  true centrelines: {paths.get('truth', out / 'truth.npz')}")
    print(
        f"  next: hosejax track --left {out}/left --right {out}/right --rest-left {out}/rest_left.png "
        f"--rest-right {out}/rest_right.png --dt {args.dt:g} --angle {args.angle:g} --out {out}/snapshots.h5"
    )
    return 0


def _film(synth, truth, args):
    """Render the true centrelines with the two cameras and write the experiment folder."""
    rendered = synth.render(
        truth["x"],
        truth["y"],
        angle_deg=args.angle,
        noise=args.noise,
        tilt_deg=args.tilt,
        seed=args.seed,
    )
    return synth.write_experiment(Path(args.out), rendered, truth, overwrite=args.force)


def _synth_pipe(args) -> int:
    """`hosejax synth --pipe`: film the simulated articulated pipe flapping past its flutter boundary."""
    import numpy as np

    from hosejax.models.pipes.flutter import critical_flow
    from hosejax.camera import synth
    from hosejax.models.pipes import articulated

    dt = 0.025 if args.dt is None else args.dt
    frames = 120 if args.frames is None else args.frames
    if frames < 3:
        raise UsageError(f"--frames must be at least 3, got {frames}")
    if not dt > 0:
        raise UsageError(f"--dt must be > 0, got {dt}")
    if not 0 < args.beta <= 1:
        raise UsageError(f"--beta (the mass ratio M/(M+m)) must be in (0, 1], got {args.beta}")
    if args.joints < 1:
        raise UsageError(f"--joints must be at least 1, got {args.joints}")
    if args.noise < 0:
        raise UsageError(f"--noise must be >= 0, got {args.noise}")
    model = articulated.Articulated(args.joints)
    par = articulated.PipeParams(args.u, args.beta, args.gamma)
    import jax

    eig = jax.jit(
        lambda u: articulated.eigenvalues(model, articulated.PipeParams(u, args.beta, args.gamma))
    )
    onset = critical_flow(lambda u: np.asarray(eig(u)), max(2 * args.u, 1.0), u_min=1e-9, num=200)
    if onset is None or args.u <= onset.u:
        where = f"u_cf = {onset.u:.6g}" if onset is not None else "no flutter below 2u"
        raise UsageError(
            f"--u {args.u:g} does not flap: the straight pipe is stable there ({where}); choose u a few "
            "percent above u_cf (hosejax flutter --model articulated --joints N)"
        )
    truth = synth.flapping_pipe(model, par, n_frames=frames, dt=dt, settle=args.settle)
    _film(synth, truth, args)
    out = Path(args.out)
    print(
        f"wrote {frames} stereo frames of the articulated pipe ({args.joints} joints, beta={args.beta:g}, "
        f"gamma={args.gamma:g}) flapping at u = {args.u:g} (u_cf = {onset.u:.6g}): its frequency is "
        f"{truth['omega']:.6g} rad per time unit (linear flutter: {onset.omega:.6g}), amplitude "
        f"{truth['amplitude']:.3g} px, into {out}/"
    )
    print(
        f"  next: hosejax track --left {out}/left --right {out}/right --rest-left {out}/rest_left.png "
        f"--rest-right {out}/rest_right.png --dt {dt:g} --angle {args.angle:g} --out {out}/snapshots.h5"
    )
    return 0


def _add_synth_parser(sub) -> None:
    sy = sub.add_parser(
        "synth",
        help="render a synthetic stereo experiment with known motion (for checking the pipeline)",
        description="Render the two cameras' frames and rest frames of a hanging tube rotating rigidly "
        "about the vertical with 1, 2 or 3 nodes (Fig 5.7), with camera noise and tilt, and write the "
        "true centrelines beside them.",
    )
    sy.add_argument("--out", required=True, metavar="DIR", help="folder to create")
    sy.add_argument(
        "--frames",
        type=_count,
        default=None,
        metavar="N",
        help="default 69 (as §5.5.2); 120 --pipe",
    )
    sy.add_argument(
        "--dt", type=_number, default=None, metavar="SECONDS", help="default 1; 0.025 with --pipe"
    )
    sy.add_argument(
        "--omega",
        type=_number,
        default=0.5,
        metavar="RAD_PER_S",
        help="rotation rate (default 0.5 rad/s)",
    )
    sy.add_argument("--nodes", type=_count, default=1, metavar="K", help="1, 2 or 3 (default 1)")
    sy.add_argument(
        "--amplitude",
        type=_number,
        default=20.0,
        metavar="PX",
        help="largest deflection (default 20 px)",
    )
    sy.add_argument(
        "--second-omega",
        type=_number,
        default=None,
        metavar="RAD_PER_S",
        help="add a second rotating mode at this rate",
    )
    sy.add_argument(
        "--second-nodes", type=_count, default=2, metavar="K", help="its nodes (default 2)"
    )
    sy.add_argument(
        "--second-amplitude",
        type=_number,
        default=8.0,
        metavar="PX",
        help="its size (default 8 px)",
    )
    sy.add_argument(
        "--noise",
        type=_number,
        default=0.0,
        metavar="SIGMA",
        help="camera noise, grey levels (default 0)",
    )
    sy.add_argument(
        "--angle", type=_number, default=30.0, metavar="DEG", help="angle between the cameras"
    )
    sy.add_argument(
        "--tilt", type=_number, default=0.0, metavar="DEG", help="camera tilt (default 0)"
    )
    sy.add_argument("--seed", type=_count, default=0, metavar="N", help="noise seed")
    sy.add_argument("--force", action="store_true", help="replace an existing folder")
    pipe = sy.add_argument_group(
        "the flapping pipe (--pipe): film the articulated pipe's nonlinear motion past u_cf instead"
    )
    pipe.add_argument("--pipe", action="store_true", help="render the simulated flapping pipe")
    pipe.add_argument("--u", type=_number, default=5.4, help="flow velocity (default 5.4)")
    pipe.add_argument("--beta", type=_number, default=0.2, help="mass ratio (default 0.2)")
    pipe.add_argument("--gamma", type=_number, default=0.0, help="gravity (default 0)")
    pipe.add_argument("--joints", type=_count, default=4, help="joints N (default 4)")
    pipe.add_argument(
        "--settle", type=_number, default=200.0, help="time run before filming (default 200)"
    )
    sy.set_defaults(func=_cmd_synth)


# ---- entry point ------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from hosejax import __version__

    parser = _Parser(
        prog="hosejax",
        description="JAX-accelerated analysis of flexible tubes conveying fluid "
        "(the garden-hose instability). All physics runs in float64.",
    )
    parser.add_argument("--version", action="version", version=f"hosejax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    point = sub.add_parser(
        "point",
        help="equilibria and their stability at one parameter point",
        description="Every real equilibrium of the 3-point tube (3.38) at one parameter point, with "
        "its two characteristic roots (3.50) and stability. Equilibria are sorted by x.",
    )
    _add_parameter_flags(point)
    _add_model_flags(point)
    point.add_argument(
        "--json", action="store_true", help="print one JSON object instead of a table"
    )
    point.set_defaults(func=_cmd_point)

    scan = sub.add_parser(
        "scan",
        help="bifurcation events (folds, stability changes) along one parameter axis",
        description="Saddle-node folds of the steady-state cubic (3.45) and every change of stability "
        "of any branch along one parameter axis, the other parameters fixed; each refined to "
        "float64 precision by bisection.",
    )
    scan.add_argument("--axis", required=True, metavar="NAME", help="the parameter to vary")
    scan.add_argument(
        "--from", dest="start", type=_number, required=True, metavar="A", help="start of the range"
    )
    scan.add_argument(
        "--to", dest="stop", type=_number, required=True, metavar="B", help="end of the range (> A)"
    )
    scan.add_argument(
        "--num",
        type=_count,
        default=None,
        metavar="N",
        help="samples along the axis (default 2001; 201 for mpoint, where each sample is a search)",
    )
    _add_parameter_flags(scan)
    _add_model_flags(scan)
    scan.add_argument(
        "--json", action="store_true", help="print one JSON object instead of a table"
    )
    scan.set_defaults(func=_cmd_scan)

    sweep = sub.add_parser(
        "sweep",
        help="run a YAML-configured sweep into an HDF5 file (the main job)",
        description="Run the sweep a YAML config describes (see configs/ and the README) and stream its "
        "results into a netCDF-4 compatible HDF5 file. Ctrl-C stops cleanly; --resume continues.",
    )
    sweep.add_argument("config", metavar="CONFIG", help="the YAML config")
    sweep.add_argument(
        "--out", metavar="PATH", help="the result file (default: the config's output)"
    )
    sweep.add_argument("--resume", action="store_true", help="continue an interrupted result file")
    sweep.add_argument("--force", action="store_true", help="overwrite an existing result file")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    multi = sweep.add_argument_group(
        "multi-process runs (jax.distributed; see the README)",
        "Start N processes with the same CONFIG and --coordinator, each with its own --process-id. "
        "Under srun or mpirun these come from the environment and the flags can be left out.",
    )
    multi.add_argument(
        "--coordinator", metavar="HOST:PORT", help="host of process 0 and a free port on it"
    )
    multi.add_argument("--num-processes", type=_count, metavar="N", help="how many processes")
    multi.add_argument("--process-id", type=_count, metavar="I", help="this process, 0 to N-1")
    multi.add_argument(
        "--heartbeat-timeout",
        type=_count,
        default=100,
        metavar="S",
        help="seconds without a heartbeat after which a process counts as dead and its chunks as "
        "missing (default 100)",
    )
    multi.add_argument(
        "--single-process",
        action="store_true",
        help="run alone even inside a cluster launcher's environment (srun, mpirun)",
    )
    sweep.set_defaults(func=_cmd_sweep)

    fit = sub.add_parser(
        "fit",
        help="fit parameters: put a fold or stability threshold at a value, or match measured data",
        description="Fit the free parameters of a YAML fit config (see configs/fit_*.yaml and the "
        "README) by gradients through the solvers (implicit differentiation) and optax, and write "
        "the fitted values, loss history and status as YAML. Exit 1 if the fit did not converge "
        "(infeasible target, no convergence); the output says why.",
    )
    fit.add_argument("config", metavar="CONFIG", help="the YAML fit config")
    fit.add_argument("--out", metavar="PATH", help="the output YAML (default: the config's output)")
    fit.add_argument("--force", action="store_true", help="replace an existing output")
    fit.add_argument("--quiet", action="store_true", help="no progress line")
    fit.set_defaults(func=_cmd_fit)

    fl = sub.add_parser(
        "flutter",
        help="critical flow velocities of a cantilevered pipe conveying fluid (the garden-hose flutter)",
        description="Stability of the straight pipe against the dimensionless flow velocity u "
        "(Paidoussis's variables): every crossing (flutter or divergence) in (0, U_MAX], refined by "
        "bisection, for the continuous cantilever (Galerkin) or the articulated pipe.",
    )
    fl.add_argument("--beta", type=_number, default=0.2, help="mass ratio M/(M+m) (default 0.2)")
    fl.add_argument("--gamma", type=_number, default=0.0, help="gravity (M+m)gL^3/EI, > 0 hanging")
    fl.add_argument("--alpha", type=_number, default=0.0, help="Kelvin-Voigt damping")
    fl.add_argument("--sigma", type=_number, default=0.0, help="external damping")
    fl.add_argument("--model", choices=("continuum", "articulated"), default="continuum")
    fl.add_argument("--modes", type=_count, default=14, help="Galerkin modes (continuum)")
    fl.add_argument("--joints", type=_count, default=16, help="joints N (articulated)")
    fl.add_argument("--e", type=_number, default=0.5, help="last tube's length / l (articulated)")
    fl.add_argument("--u-max", type=_number, default=20.0, help="end of the u range (default 20)")
    fl.add_argument("--num", type=_count, default=400, help="samples along u (default 400)")
    fl.add_argument("--json", action="store_true", help="print one JSON object")
    fl.set_defaults(func=_cmd_flutter)

    merge = sub.add_parser(
        "merge",
        help="assemble the result of a multi-process sweep from its parts",
        description="Assemble RESULT.h5 from the part files a multi-process sweep left in "
        "RESULT.h5.parts/ (process 0 does this itself at the end of a run). The result is complete, "
        "and the parts are removed, only when every chunk is present.",
    )
    merge.add_argument("result", metavar="RESULT.h5")
    merge.set_defaults(func=_cmd_merge)

    plot = sub.add_parser(
        "plot",
        help="draw the figures that fit a sweep result (PNG)",
        description="Draw the figures that fit a complete sweep result as PNG files and print their paths.",
    )
    plot.add_argument("result", metavar="RESULT.h5")
    plot.add_argument(
        "--out", metavar="DIR", help="folder for the PNGs (default: the result's folder)"
    )
    plot.set_defaults(func=_cmd_plot)

    info = sub.add_parser(
        "info",
        help="axes, variables, status and provenance of a sweep result",
        description="Describe a sweep result: its axes, variables, completeness and provenance.",
    )
    info.add_argument("result", metavar="RESULT.h5")
    info.set_defaults(func=_cmd_info)

    tr = sub.add_parser(
        "track",
        help="stereo image folders -> 3-D snapshot tensor (thesis §5.2-5.5)",
        description="Centrelines of the tube in every frame of both cameras (5.1), rest correction, "
        "stereo 3-D (5.3)-(5.5) and arc-length tracking (5.23)-(5.24), into an HDF5 snapshot file. "
        "Repeat the four folder/file options once per trial to put several trials in one file.",
    )
    tr.add_argument(
        "--left", action="append", required=True, metavar="DIR", help="left camera frames"
    )
    tr.add_argument(
        "--right", action="append", required=True, metavar="DIR", help="right camera frames"
    )
    tr.add_argument(
        "--rest-left", action="append", required=True, metavar="FILE", help="left camera rest frame"
    )
    tr.add_argument(
        "--rest-right",
        action="append",
        required=True,
        metavar="FILE",
        help="right camera rest frame",
    )
    tr.add_argument(
        "--dt", type=_number, required=True, metavar="SECONDS", help="time between frames"
    )
    tr.add_argument(
        "--angle",
        type=_number,
        default=30.0,
        metavar="DEG",
        help="angle between the cameras (default 30)",
    )
    tr.add_argument(
        "--points",
        type=_count,
        default=100,
        metavar="N",
        help="points along the tube (default 100)",
    )
    tr.add_argument(
        "--scale",
        type=_number,
        default=None,
        metavar="L",
        help="length per pixel (default: stay in pixels)",
    )
    tr.add_argument(
        "--threshold",
        type=_number,
        default=None,
        metavar="V",
        help="intensity between background and tube (default: automatic, Otsu)",
    )
    tr.add_argument(
        "--min-rows",
        type=_count,
        default=None,
        metavar="K",
        help="a frame with fewer tube rows is an error (default: a tenth of the rows)",
    )
    tr.add_argument(
        "--refine",
        type=_count,
        default=1,
        metavar="K",
        help="sub-pixel refinement passes of each row's centre (default 1; 0: the thesis's fit (5.1) alone)",
    )
    tr.add_argument(
        "--smooth",
        type=_number,
        default=2.0,
        metavar="ROWS",
        help="Gaussian smoothing (rows) used only to measure the arc length (default 2; 0: (5.23) on the raw centreline)",
    )
    tr.add_argument("--out", default="snapshots.h5", metavar="FILE", help="default snapshots.h5")
    tr.add_argument("--force", action="store_true", help="replace an existing output file")
    tr.add_argument("--quiet", action="store_true")
    tr.set_defaults(func=_cmd_track)

    ko = sub.add_parser(
        "koopman",
        help="Koopman modes and frequencies (DMD) of a snapshot file, batched over trials",
        description="Koopman/DMD analysis of every trial of a snapshot file in one vmapped kernel: "
        "the thesis's companion-matrix Arnoldi method (5.13)-(5.22), SVD-based DMD or exact DMD.",
    )
    ko.add_argument("snapshots", metavar="SNAPSHOTS.h5")
    ko.add_argument(
        "--method", choices=("companion", "svd", "exact"), default="svd", help="default svd"
    )
    ko.add_argument(
        "--rank",
        default=None,
        metavar="R|auto",
        help="truncation rank, or auto (Gavish-Donoho optimal hard threshold)",
    )
    ko.add_argument(
        "--energy",
        type=_number,
        default=None,
        metavar="F",
        help="keep the singular values holding this fraction of the energy",
    )
    ko.add_argument(
        "--out", default=None, metavar="FILE", help="default koopman.h5 beside the snapshots"
    )
    ko.add_argument("--force", action="store_true", help="replace an existing output file")
    ko.set_defaults(func=_cmd_koopman)
    _add_synth_parser(sub)
    return parser


def _enable_compilation_cache() -> None:
    """Keep compiled XLA programs between runs (~3x faster start of a repeated sweep).

    In $HOSEJAX_CACHE_DIR, else $XDG_CACHE_HOME/hosejax/xla or ~/.cache/hosejax/xla; set
    HOSEJAX_CACHE_DIR=off to turn it off.
    """
    import os

    import jax

    where = os.environ.get("HOSEJAX_CACHE_DIR")
    if where == "off":
        return
    if not where:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        where = os.path.join(base, "hosejax", "xla")
    try:
        os.makedirs(where, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", where)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except (OSError, AttributeError):  # an unwritable home, or an older JAX: just compile
        pass


def _input_errors() -> tuple[type[Exception], ...]:
    from hosejax.camera.images import CameraError
    from hosejax.h5files import OutputError
    from hosejax.koopman.files import KoopmanError

    return (CameraError, OutputError, KoopmanError)


def main(argv: list[str] | None = None) -> int:
    _enable_compilation_cache()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        return args.func(args)
    except (
        UsageError,
        ParameterError,
        ConfigError,
        SweepError,
        ResultError,
        DistributedError,
        PlotError,
        *_input_errors(),
    ) as err:
        print(f"hosejax: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except SweepInterrupted as err:
        print(f"hosejax: {err}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SweepIncomplete as err:
        print(f"hosejax: {err}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("hosejax: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        print(f"hosejax: error: {err}", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
