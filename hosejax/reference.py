"""The reference pages of the docs, generated from the models' declarations and the CLI's parser, so
that they cannot go stale: `config_reference()`, `format_reference()`, `cli_reference()` and
`model_reference(name)` return Markdown (the docs' MkDocs hook puts them into the pages)."""

from __future__ import annotations

import argparse

from hosejax.models import MODELS
from hosejax.settings import REQUIRED
from hosejax.sweep.config import GENERIC_KEYS, GENERIC_PLOT_KINDS

__all__ = ["config_reference", "format_reference", "cli_reference", "model_reference"]

GENERIC = {
    "name": "the run's name (letters, digits, `_-.`): default output `sweeps/<name>.h5`",
    "description": "free text, shown in figure titles and `hosejax info`",
    "model": "the model: " + ", ".join(f"`{m}`" for m in MODELS),
    "params": "fixed parameter values (mapping name → number); the model's defaults for the rest",
    "grid": "the swept axes, outermost first: `{start, stop, num[, spacing: linear|log]}` or "
    "`{values: [...]}` (strictly increasing); any parameter may be an axis",
    "compute": "what to compute: a list of the model's compute kinds",
    "fold_axis": "where `folds` looks for saddle-nodes (default: the only axis of a 1-D grid)",
    "fold_samples": "samples along the fold axis that bracket the folds, then bisection (default 1024)",
    "max_folds": "size of the `fold` dimension (default 4; the `_count` variable says if more)",
    "chunk": "grid points per kernel call (default 262144; memory is bounded by it)",
    "output": "the result file, relative to the current folder (`--out` overrides)",
    "plot": "`{kind, branches, title}`: how `hosejax plot` draws it",
    "trajectories": "`{t1, t0, saveat: {num}, x0, xdot0, rtol, atol, solver, dt0, max_steps, "
    "diverge, diverge_xdot, singular_tol, settle_tol, chunk}`: an ensemble of time integrations",
    "storage": "`{compress: true}`: when the sweep is complete, rewrite the result chunked and "
    "compressed (gzip + shuffle; the same values, dims and attributes; `hosejax pack` does it for "
    "an existing result); default false, not part of the fingerprint",
}


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: tuple[str, ...], rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _number(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _default(setting) -> str:
    d = setting.default
    if d is REQUIRED:
        return "required"
    if d is None:
        return "—"
    if isinstance(d, tuple):
        return "[" + ", ".join(map(str, d)) + "]"
    return f"{d:g}" if isinstance(d, float) else str(d)


def _settings_rows(settings, prefix=""):
    for s in settings:
        when = f" (with `{s.when}` in compute)" if s.when else ""
        yield (f"`{prefix}{s.key}`", s.describe_type(), _default(s), s.doc + when)
        if s.kind == "block":
            yield from _settings_rows(s.fields, prefix=f"{prefix}{s.key}.")


def _variables_rows(model):
    for kind, variables in model.variables.items():
        for v in variables:
            flags = ", ".join(
                f"{k} `{m}`" for k, m in zip(v.flag_values, v.flag_meanings.split(), strict=True)
            )
            meaning = f"*{v.long_name}*" + (f": {v.comment}" if v.comment else "")
            yield (
                f"`{v.name}`",
                kind,
                "(" + ", ".join(v.dims) + ")",
                str(v.dtype),
                v.units or "1",
                meaning + (f" (flags: {flags})" if flags else ""),
            )


def model_reference(name: str) -> str:
    """One model's parameters, settings, compute kinds, output variables, dimensions and example."""
    m = MODELS[name]
    out = [f"**`model: {name}`**: {m.description}.\n\n"]
    out.append(
        _table(
            ("parameter", "meaning", "unit", "valid", "default"),
            (
                (f"`{p.name}`", p.description, p.unit, p.valid, f"{p.default:g}")
                for p in m.parameters.values()
            ),
        )
    )
    compute = ", ".join(f"`{c}`" for c in m.compute)
    default = ", ".join(f"`{c}`" for c in m.default_compute)
    out.append(f"\nCompute kinds: {compute} (default {default}).\n")
    if m.settings:
        out.append("\nSettings (top-level config keys of this model):\n\n")
        out.append(_table(("key", "type", "default", "meaning"), _settings_rows(m.settings)))
    if m.variables:
        out.append(
            "\nOutput variables, after the grid's dimensions (`{axis}` is the fold axis):\n\n"
        )
        out.append(
            _table(("variable", "compute", "dims", "dtype", "units", "meaning"), _variables_rows(m))
        )
    if m.dims:
        out.append("\nDimensions:\n\n")
        out.append(_table(("dimension", "meaning"), ((f"`{d}`", t) for d, t in m.dims.items())))
    if m.point_options:
        out.append("\nOptions of `hosejax point`/`scan`:\n\n")
        out.append(
            _table(
                ("flag", "type", "default", "meaning"),
                (
                    (f"`--{s.key.replace('_', '-')}`", s.describe_type(), _default(s), s.doc)
                    for s in m.point_options
                ),
            )
        )
    if m.example:
        out.append(f"\nA small config:\n\n```yaml\n{m.example}```\n")
    return "".join(out)


def config_reference() -> str:
    """The config format: the generic keys, then each model's parameters and settings."""
    out = ["Every config has these keys (a model adds its own settings, below):\n\n"]
    out.append(_table(("key", "meaning"), ((f"`{k}`", GENERIC[k]) for k in GENERIC_KEYS)))
    kinds = ", ".join(f"`{k}`" for k in GENERIC_PLOT_KINDS)
    out.append(f"\nGeneric plot kinds: {kinds}; a model may add its own.\n")
    for name in MODELS:
        out.append(f"\n## {name}\n\n{model_reference(name)}")
    return "".join(out)


def format_reference() -> str:
    """The result file: generic layout, then each model's variables (from the declarations)."""
    out = [
        "A sweep result is a netCDF-4 compatible HDF5 file (`xarray.open_dataset(path, "
        'engine="h5netcdf")`): one coordinate per swept axis (named after the parameter, with '
        "`long_name`, `units`, `spacing`), the model's own dimensions as coordinates, the data "
        "variables with dims (*grid axes, *model dims) (folds: the other axes, then `fold`; "
        "trajectories: the axes, `ic`, then `time`), global attributes (`hosejax_version`, `model`, "
        "`name`, `config` (the YAML text), `param_<name>` for each fixed parameter, `created`, "
        "`jax_version`, `devices`, `git_commit` (from a hosejax checkout only), timings, and `status`: `complete` only once every "
        "chunk is written) and a group `/_hosejax` (invisible to xarray) with the per-chunk "
        "bookkeeping and the config's fingerprint for `--resume`. While a sweep runs every dataset "
        "is contiguous and allocated up front (crash safety); a complete result may be *packed* "
        "(`storage: {compress: true}` in the config, or `hosejax pack RESULT.h5`): rewritten, "
        "through a temporary file and a rename, with chunks of about 256 KiB balanced over the "
        "grid's axes, gzip + shuffle (readable by h5py, netCDF-C and xarray "
        "without plugins), everything else unchanged.\n\n"
        "Every file hosejax writes (results, parts, snapshots, Koopman files) follows CF-1.8 "
        '(`Conventions = "CF-1.8"`): every variable has `units` (`1` when dimensionless; pixels '
        "are `1` with a `comment` saying so), a short `long_name` with the explanation in `comment`, "
        "status and type codes have `flag_values` (of the variable's dtype) and `flag_meanings`, "
        "floating-point variables have `_FillValue` NaN (NaN marks what is missing), string labels "
        "(`scheme`, `scaling`, `coord`) are UTF-8 strings that xarray reads as `str`, and data "
        "variables name the auxiliary coordinates they use (`x0`, `xdot0`, `time`, `lc_t`) in "
        "`coordinates`. In the tables below, *meaning* is the *`long_name`*, then the `comment`.\n"
    ]
    for name, m in MODELS.items():
        if m.variables:
            out.append(f"\n## {name}\n\n")
            out.append(
                _table(
                    ("variable", "compute", "dims", "dtype", "units", "meaning"), _variables_rows(m)
                )
            )
    return "".join(out)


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
    if (
        action.option_strings
        and action.nargs != 0
        and action.default not in (None, argparse.SUPPRESS)
    ):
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
        out.append(
            f"**{title[0].upper() + title[1:]}**"
            + (f": {group.description}" if group.description else "")
            + "\n"
        )
        out.append(
            _table(("argument", "value", "default", "meaning"), [_option_row(a) for a in actions])
        )
    return "\n".join(out)


def cli_reference() -> str:
    """Every `hosejax` command: its usage line and its options, from the argparse parser."""
    from hosejax.cli import build_parser

    parser = build_parser()
    rows = [
        (f"[`{name}`](#hosejax-{name})", summary) for name, _sub, summary in _subcommands(parser)
    ]
    out = [
        "```text\n" + _usage(parser) + "\n```\n",
        (parser.description or "") + "\n",
        _table(("command", "what it does"), rows),
    ]
    for name, sub, summary in _subcommands(parser):
        out.append(_command_section(name, sub, summary))
    return "\n".join(out)
