"""Reference pages of the documentation, generated from the code's own declarations.

The MkDocs hook `docs/hooks.py` replaces placeholder lines of the pages under `docs/reference/` (and
the physics pages) with what these functions return, so the config keys, the result-file variables
and the command-line options in the docs are always those of the code:

- `config_reference()`: the keys of sweep and fit configs, the models, their parameters (meaning,
  unit, valid range, default) and what each can compute (from `hosejax.models.registry.MODELS` and the
  key tables of `hosejax.sweep.config` and `hosejax.inverse.config`);
- `format_reference()`: the coordinates and variables of a result file, per model and compute kind
  (from the `Variable` declarations of the kernels, through `hosejax.sweep.runner.layout`);
- `cli_reference()`: every `hosejax` command with its usage line and options (from `build_parser()`);
- `model_reference(name)`: one model's parameters, compute kinds and output variables.

Nothing here runs a kernel; building a layout only parses small example configs.
"""

from __future__ import annotations

import argparse
import dataclasses

__all__ = ["config_reference", "format_reference", "cli_reference", "model_reference"]

# What each top-level key of a sweep config means (the keys themselves come from the config reader;
# a key without an entry here is listed with an empty description, so nothing is left out).
_SWEEP_KEYS = {
    "name": "the run's name (letters, digits, `_-.`): default output `sweeps/<name>.h5` and the "
    "figure names; default: the config file's name",
    "description": "free text, shown in figure titles and by `hosejax info`",
    "model": "the model (required): one of the models below",
    "params": "fixed parameter values, name → number; the model's defaults for the ones left out. "
    "A parameter is either fixed or swept",
    "grid": "the swept axes, name → axis, outermost first (see *Axes*); any model parameter may be an "
    "axis. Required for `tube3` unless it computes only trajectories",
    "compute": "what to compute: a list of the model's compute kinds (default: the model's default). "
    "`stability` implies `equilibria`",
    "fold_axis": "the grid axis along which `folds` looks for saddle-nodes (default: the only axis "
    "of a 1-D grid)",
    "fold_samples": "samples along the fold axis that bracket the folds before bisection",
    "max_folds": "size of the `fold` dimension (the `_count` variable says if more were found)",
    "chunk": "grid points per kernel call; memory is bounded by it",
    "output": "the result file, relative to the current folder (`--out` overrides)",
    "plot": "`{kind, branches, title}`: how `hosejax plot` draws the result",
    "trajectories": "the trajectory ensemble of `compute: [..., trajectories]` (see below)",
    "integrate": "the fixed-step schemes of the §1 models (see below)",
    "n_segments": "`mpoint`: the number of segments n ≥ 2 (a list of them for `study: refinement`)",
    "mu_closure": "`mpoint`: the pressure multipliers, `uniform` (default) or `momentum`",
    "search": "`mpoint`: the multi-start Newton search for equilibria (see below)",
    "study": "`mpoint`: `refinement`, the study over `n_segments` and `scalings`",
    "scalings": "`study: refinement`: a list from `fixed_h`, `fixed_length` (default both)",
    "n_joints": "`articulated`: the number of joints N",
    "e": "`articulated`: the last tube's length in units of l, in (0, 1]",
    "critical_flow": "`articulated`: where the critical flow velocity is looked for (see below)",
    "limit_cycle": "`articulated`: the nonlinear runs of `compute: [limit_cycle]` (see below)",
}

_SWEEP_DEFAULTS = {
    "fold_samples": "DEFAULT_FOLD_SAMPLES",
    "max_folds": "DEFAULT_MAX_FOLDS",
    "chunk": "DEFAULT_CHUNK",
}

_TRAJECTORY_KEYS = {
    "t0": ("0", "start time, in τ = t/T"),
    "t1": ("required", "end time"),
    "saveat": ("`{num: 201}`", "saved times: `num` equally spaced values in [t0, t1]"),
    "x0": ("`{values: [0.0]}`", "initial displacements, an axis like the grid's (any order)"),
    "xdot0": ("`{values: [0.0]}`", "initial velocities dx/dτ, an axis; x0 outer, xdot0 inner"),
    "rtol": ("1e-8", "relative tolerance of the adaptive step control"),
    "atol": ("1e-8", "absolute tolerance"),
    "solver": ("`Tsit5`", "a diffrax solver (see *Solvers*)"),
    "dt0": ("adaptive", "fixed step, required for the solvers without an error estimate"),
    "max_steps": ("16384", "steps per trajectory; beyond them: status 3"),
    "diverge": ("1e3", "|x| beyond this: status 1 (diverged)"),
    "diverge_xdot": ("1e4", "|x'| beyond this: status 2 when heading into the singular point, else 1"),
    "singular_tol": ("1e-3", "(A + 1 + βZx)/(A + 1) below this: status 2 (singular)"),
    "settle_tol": ("1e-3", "|x − x_eq| and |x'| below this at t1 (relative to max(1, |x_eq|)): settled"),
    "chunk": ("1024", "trajectories per kernel call"),
}

_INTEGRATE_KEYS = {
    "h": ("required", "step size"),
    "steps": ("required", "number of steps"),
    "save_every": ("1", "keep every n-th step (must divide `steps`)"),
    "schemes": ("per model", "the schemes to run (see *Schemes*)"),
    "x0": ("0", "oscillator: initial position"),
    "v0": ("1", "oscillator: initial velocity"),
    "theta0": ("0", "circle: the start (x, y) = (cos θ0, sin θ0)"),
    "omega0": ("1", "circle: initial angular velocity"),
    "tol": ("1e-12", "Newton tolerance of the general DEL stepper"),
    "max_iterations": ("20", "Newton iteration cap of the general DEL stepper"),
    "rolling_window": ("100", "steps of the rolling mean in the energy plots (Fig 1.6b)"),
}

_SEARCH_KEYS = {
    "box": "search box |x_i| ≤ box",
    "starts": "Newton starts per point",
    "method": "`halton` (quasi-random, up to 45 segments) or `grid` (a tensor grid of about `starts` points)",
    "max_iterations": "damped-Newton iterations per start",
    "ftol": "convergence: max |R| ≤ ftol",
    "xtol": "de-duplication: relative distance ≤ xtol is the same root",
    "max_roots": "equilibria kept per point (`n_equilibria` says how many were found)",
}

_FLOW_KEYS = {
    "u_max": "end of the range u ∈ (0, u_max]",
    "samples": "samples of the growth rate along u before bisection",
    "max_crossings": "size of the `crossing` dimension",
}

_CYCLE_KEYS = {
    "t1": "length of each nonlinear run (time τ)",
    "samples": "saved times of the free end's motion",
    "amplitude0": "initial angle of every joint (at rest)",
    "rtol": "relative tolerance of the adaptive solve (Tsit5)",
    "settle_tol": "relative change of the amplitude below which the motion counts as settled",
}

_FIT_KEYS = {
    "name": "the fit's name; default output `sweeps/<name>.yaml`",
    "description": "free text",
    "model": "`tube3` (default) or `mpoint`",
    "n_segments": "`mpoint`: number of segments (default 3)",
    "mu_closure": "`mpoint`: `uniform` (default) or `momentum`",
    "params": "fixed parameter values; the model's defaults for the rest",
    "free": "the parameters to fit: name → `{init, min, max}` (bounds optional; `init` strictly "
    "inside them)",
    "target_fold": "`{axis, value, range, tol}` or a list of them: put a saddle-node of `axis` at "
    "`value` (looked for in `range`, default [value/4, 4·value])",
    "target_stability": "`{axis, value, range, tol, equilibrium}`: put a stability change there; "
    "`equilibrium` is `zero` (the straight tube x = 0, default) or `other`",
    "data": "a CSV of measured equilibria (header row; the parameters that differ between rows, the "
    "position `x` or `x1 … x(n−1)`, optional `sigma`; `#` comments), relative to the config",
    "optimizer": "`{name, learning_rate, steps, tol}`; `name` one of the optimizers below "
    "(default adam, 0.05, 500 steps)",
    "polish": "finish with Levenberg–Marquardt steps (default true)",
    "search": "`mpoint`: the equilibrium search, as in sweep configs",
    "output": "the output YAML (must end in `.yaml`; `--out` overrides)",
}

_PLOT_KINDS = {
    "vi": "§1 models: path (circle) or trajectory, and energy (Fig 1.6)",
    "vi_trajectory": "§1 models: trajectories or paths only (Figs 1.1, 1.3, 1.4)",
    "vi_energy": "§1 models: energies only (Figs 1.2, 1.5)",
    "trajectories": "trajectory ensembles x(τ) (Fig 3.1)",
    "equilibria": "equilibria against one axis (Fig 3.2)",
    "equilibria_stability": "equilibria and the real parts of their roots (Figs 3.3–3.5)",
    "equilibrium_surface": "equilibrium surfaces over two axes (Figs 3.6, 3.7)",
    "stability_surface": "stability surfaces with the plane Re r = 0 (Figs 3.8, 3.9)",
    "slices": "2-D slices of a grid of three or more axes",
}


# ---- Markdown helpers ------------------------------------------------------------------------------


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: tuple[str, ...], rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _code(name) -> str:
    return f"`{name}`"


def _number(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# ---- models ----------------------------------------------------------------------------------------


def _models():
    from hosejax.models.registry import MODELS

    return MODELS


def _parameter_table(info) -> str:
    rows = []
    for name, (meaning, unit, valid, *_rest) in info.parameters.items():
        default = info.defaults.get(name, "")
        rows.append((_code(name), meaning, unit, valid, _number(default)))
    return _table(("parameter", "meaning", "unit", "valid", "default"), rows)


def _compute_line(info) -> str:
    kinds = ", ".join(_code(k) for k in info.compute)
    default = ", ".join(_code(k) for k in info.default_compute)
    return f"`compute`: {kinds} (default {default}).\n"


# Small configs that switch on every output of each model, parsed (not run) to read its layout.
_EXAMPLES = {
    "tube3": (
        "all compute kinds (grid axes u0, xi; folds along u0)",
        """
model: tube3
grid: {u0: {start: 0.1, stop: 1.0, num: 3}, xi: {start: 0.5, stop: 2.0, num: 2}}
compute: [equilibria, stability, folds, trajectories]
fold_axis: u0
trajectories: {t1: 1.0, saveat: {num: 3}, xdot0: {values: [0.0, 1.0]}}
""",
    ),
    "mpoint": (
        "equilibria, stability and trajectories (n_segments: 3, grid axis u0)",
        """
model: mpoint
n_segments: 3
grid: {u0: {start: 0.1, stop: 1.0, num: 3}}
compute: [equilibria, stability, trajectories]
trajectories: {t1: 1.0, saveat: {num: 3}}
""",
    ),
    "mpoint-refinement": (
        "`study: refinement` (n_segments: [2, 3], grid axis u0)",
        """
model: mpoint
study: refinement
n_segments: [2, 3]
grid: {u0: {start: 0.1, stop: 1.0, num: 3}}
""",
    ),
    "oscillator": (
        "`integrate` (grid axis k)",
        """
model: oscillator
grid: {k: {values: [1.0, 2.0]}}
integrate: {h: 0.5, steps: 4}
""",
    ),
    "circle": (
        "`integrate` (grid axis L)",
        """
model: circle
grid: {L: {values: [0.0, 1.0]}}
integrate: {h: 0.5, steps: 4}
""",
    ),
    "articulated": (
        "all compute kinds (grid axis u)",
        """
model: articulated
n_joints: 2
grid: {u: {values: [1.0, 2.0]}}
compute: [stability, critical_flow, limit_cycle]
limit_cycle: {t1: 1.0, samples: 16}
""",
    ),
}


def _examples_of(name: str) -> list[str]:
    return [key for key in _EXAMPLES if key == name or key.startswith(name + "-")]


def _layout_tables(example: str) -> str:
    import numpy as np

    from hosejax.sweep.config import parse_config
    from hosejax.sweep.runner import layout

    what, text = _EXAMPLES[example]
    cfg = parse_config(text.strip() + "\n", source=f"<{example} example>")
    lay = layout(cfg)
    axes = set(cfg.axis_names)

    def dims(names) -> str:
        out, starred = [], False
        for d in names:
            if d in axes:
                if not starred:
                    out.append("*axes")
                    starred = True
            else:
                out.append(d)
        return "(" + ", ".join(out) + ")"

    rows = []
    for c in lay.coords:
        if c.name in axes:
            continue
        rows.append(
            (_code(c.name), np.asarray(c.values).dtype.name if len(c.values) and not isinstance(c.values[0], str) else "string", str(len(c.values)), c.attrs.get("long_name", ""))
        )
    coords = _table(("coordinate", "dtype", "size here", "meaning"), rows) if rows else ""

    rows = []
    for g in lay.groups:
        for v in g.variables:
            full = dims([*g.base_dims, *v.dims])
            if g.name == "folds":
                full = full.replace("*axes", "*other axes")
            rows.append(
                (_code(v.name), full, np.dtype(v.dtype).name, v.long_name, v.units or "")
            )
    for name, vdims, values, attrs in lay.statics:
        dtype = np.asarray(values).dtype.name
        rows.append((_code(name), dims(vdims), dtype, attrs.get("long_name", ""), attrs.get("units", "")))
    variables = _table(("variable", "dimensions", "dtype", "meaning", "units"), rows)
    head = f"Example: {what}. `*axes` are the grid axes, outermost first, one coordinate each.\n\n"
    return head + (coords + "\n" if coords else "") + variables


def model_reference(name: str) -> str:
    """One model's parameters, compute kinds and result-file variables, as Markdown."""
    models = _models()
    if name not in models:
        raise KeyError(f"unknown model {name!r}; the models are: {', '.join(models)}")
    info = models[name]
    parts = [
        f"**`model: {name}`**: {info.description}.\n",
        _parameter_table(info),
        _compute_line(info),
    ]
    for example in _examples_of(name):
        parts.append(_layout_tables(example))
    return "\n".join(parts)


# ---- configs ---------------------------------------------------------------------------------------


def _dataclass_defaults(cls) -> dict:
    return {
        f.name: f.default
        for f in dataclasses.fields(cls)
        if f.default is not dataclasses.MISSING
    }


def config_reference() -> str:
    """The keys of sweep configs and fit configs, and the models' parameters, as Markdown."""
    from hosejax.inverse import config as fit_config
    from hosejax.numerics.roots import Search
    from hosejax.sweep import config as sweep_config

    models = _models()
    out = ["## Sweep configs\n"]
    rows = []
    for key in sweep_config.TOP_KEYS:
        default = ""
        if key in _SWEEP_DEFAULTS:
            default = _number(getattr(sweep_config, _SWEEP_DEFAULTS[key]))
        rows.append((_code(key), _SWEEP_KEYS.get(key, ""), default))
    out.append(_table(("key", "meaning", "default"), rows))
    out.append(
        "\n### Axes\n\nAn axis of `grid` (and `x0`, `xdot0` of a `trajectories` block) is "
        "`{start, stop, num}` with `spacing: linear` (default) or `log`, or `{values: [...]}` "
        "(strictly increasing for grid axes). Every value must lie in the parameter's valid range.\n"
    )
    out.append("\n### Models\n")
    rows = [
        (
            _code(name),
            info.description,
            ", ".join(_code(p) for p in info.names),
            ", ".join(_code(k) for k in info.compute),
        )
        for name, info in models.items()
    ]
    out.append(_table(("model", "what", "parameters", "compute"), rows))
    for name, info in models.items():
        out.append(f"\n#### `{name}`\n\n{info.description}.\n")
        out.append(_parameter_table(info))
        out.append("\n" + _compute_line(info))
    out.append("\n### `trajectories:` block (`tube3`, `mpoint`)\n")
    rows = [
        (_code(k), *_TRAJECTORY_KEYS.get(k, ("", ""))) for k in sweep_config.TRAJECTORY_KEYS
    ]
    out.append(_table(("key", "default", "meaning"), rows))
    adaptive = [s for s in sweep_config.SOLVERS if s in sweep_config.ADAPTIVE_SOLVERS]
    fixed = [s for s in sweep_config.SOLVERS if s not in sweep_config.ADAPTIVE_SOLVERS]
    out.append(
        "\n**Solvers**: adaptive "
        + ", ".join(_code(s) for s in adaptive)
        + "; with a fixed step `dt0` "
        + ", ".join(_code(s) for s in fixed)
        + ".\n"
    )
    out.append("\n### `integrate:` block (`oscillator`, `circle`)\n")
    rows = [(_code(k), *_INTEGRATE_KEYS.get(k, ("", ""))) for k in sweep_config.INTEGRATE_KEYS]
    out.append(_table(("key", "default", "meaning"), rows))
    out.append("\n**Schemes**:\n")
    rows = [
        (
            _code(model),
            ", ".join(_code(s) for s in schemes),
            ", ".join(_code(s) for s in sweep_config.DEFAULT_SCHEMES[model]),
        )
        for model, schemes in sweep_config.SCHEMES.items()
    ]
    out.append(_table(("model", "schemes", "default"), rows))
    out.append("\n### `search:` block (`mpoint`)\n")
    defaults = _dataclass_defaults(Search)
    rows = [
        (_code(k), _number(defaults.get(k, "")), _SEARCH_KEYS.get(k, ""))
        for k in sweep_config.SEARCH_KEYS
    ]
    out.append(_table(("key", "default", "meaning"), rows))
    out.append("\n### `critical_flow:` block (`articulated`)\n")
    defaults = _dataclass_defaults(sweep_config.FlowSpec)
    rows = [
        (_code(k), _number(defaults.get(k, "")), _FLOW_KEYS.get(k, ""))
        for k in sweep_config.FLOW_KEYS
    ]
    out.append(_table(("key", "default", "meaning"), rows))
    out.append("\n### `limit_cycle:` block (`articulated`)\n")
    defaults = _dataclass_defaults(sweep_config.CycleSpec)
    rows = [
        (_code(k), _number(defaults.get(k, "")), _CYCLE_KEYS.get(k, ""))
        for k in sweep_config.CYCLE_KEYS
    ]
    out.append(_table(("key", "default", "meaning"), rows))
    out.append("\n### `plot:` block\n")
    out.append(
        "`kind` (default: chosen from the axes and what was computed), `branches` (a list of branch "
        "numbers), `title`. The kinds:\n\n"
    )
    rows = [(_code(k), _PLOT_KINDS.get(k, "")) for k in sweep_config.PLOT_KINDS]
    out.append(_table(("kind", "figure"), rows))
    out.append("\n## Fit configs (`hosejax fit`)\n")
    rows = [(_code(k), _FIT_KEYS.get(k, "")) for k in fit_config.TOP_KEYS]
    out.append(_table(("key", "meaning"), rows))
    out.append(
        "\n**Optimizers**: " + ", ".join(_code(o) for o in fit_config.OPTIMIZERS) + " (optax).\n"
    )
    return "\n".join(out)


# ---- result files ------------------------------------------------------------------------------------


def format_reference() -> str:
    """The coordinates and variables of sweep result files, per model, as Markdown."""
    models = _models()
    out = []
    for name in models:
        for example in _examples_of(name):
            out.append(f"### `{name}`" + (" (refinement study)" if "-" in example else "") + "\n")
            out.append(_layout_tables(example))
    return "\n".join(out)


# ---- command line ----------------------------------------------------------------------------------------


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, sub, helps.get(name, "")


def _usage(parser: argparse.ArgumentParser) -> str:
    formatter = parser.formatter_class(prog=parser.prog, width=96)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def _option_row(action: argparse.Action):
    if action.option_strings:
        flags = ", ".join(action.option_strings)
    else:
        flags = action.metavar or action.dest
    if action.nargs == 0:
        value = ""
    elif action.choices is not None:
        value = "{" + ", ".join(str(c) for c in action.choices) + "}"
    elif action.option_strings:
        value = action.metavar or action.dest.upper()
    else:
        value = ""
    default = ""
    if action.option_strings and action.nargs != 0 and action.default not in (None, argparse.SUPPRESS):
        default = _number(action.default)
    notes = action.help or ""
    if action.required and action.option_strings:
        notes = (notes + " (required)").strip()
    if isinstance(action, argparse._AppendAction):
        notes = (notes + "; repeatable").strip("; ")
    return (f"`{flags}`", f"`{value}`" if value else "", default, notes)


def _command_section(name: str, parser: argparse.ArgumentParser, summary: str) -> str:
    out = [f"### `hosejax {name}`\n"]
    if summary:
        out.append(summary[0].upper() + summary[1:] + ".\n")
    out.append("```text\n" + _usage(parser) + "\n```\n")
    if parser.description:
        out.append(parser.description + "\n")
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if not isinstance(a, argparse._HelpAction)]
        if not actions:
            continue
        title = group.title or "options"
        out.append(f"**{title[0].upper() + title[1:]}**" + (f": {group.description}" if group.description else "") + "\n")
        out.append(_table(("argument", "value", "default", "meaning"), [_option_row(a) for a in actions]))
    return "\n".join(out)


def cli_reference() -> str:
    """Every `hosejax` command: its usage line and its options, from the argparse parser."""
    from hosejax.cli import build_parser

    parser = build_parser()
    rows = [(f"[`{name}`](#hosejax-{name})", summary) for name, _sub, summary in _subcommands(parser)]
    out = [
        "```text\n" + _usage(parser) + "\n```\n",
        (parser.description or "") + "\n",
        _table(("command", "what it does"), rows),
    ]
    for name, sub, summary in _subcommands(parser):
        out.append(_command_section(name, sub, summary))
    return "\n".join(out)
