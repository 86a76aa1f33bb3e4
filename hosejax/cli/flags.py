"""Flags generated from the model registry: `--model` (the registered models that offer a capability),
one flag per model parameter (`Model.parameters`: `--h`, `--u0`, ...) and one per model option
(`Model.point_options`, a `hosejax.settings.Setting` each: key `n_segments` -> `--n-segments`).

Every generated flag defaults to None, so that a flag the chosen model does not have is a usage error
and the options the user left out take the chosen model's own defaults.

Their ranges come from the models' declarations, never from here. A parameter flag takes the range of
its `hosejax.model.Parameter` (lower, strict, upper): the loosest of the models offering the command
that have the parameter while parsing, then the chosen model's own in `parameter_values`. An option
flag takes the kind and range of its `hosejax.settings.Setting`: finite and whole numbers while
parsing, a whole setting's `maximum` (a hard limit) in `option_values`, and the lower bounds by the
model, which checks its options (with its own messages) before it computes anything."""

from __future__ import annotations

import argparse

from hosejax.cli.common import Bounded, Range, UsageError

__all__ = [
    "offering",
    "add_model_flags",
    "chosen_model",
    "parameter_values",
    "option_values",
    "parameter_range",
    "parameter_type",
    "setting_range",
]

_PARAM, _OPTION = "param_", "opt_"


def offering(capability: str) -> list:
    """The registered models that offer `capability` (a method of `hosejax.model.Model`), in order."""
    from hosejax.models import MODELS

    return [m for m in MODELS.values() if m.offers(capability)]


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def _owners(models, has) -> str:
    names = [m.name for m in models if has(m)]
    return "" if len(names) == len(models) else f" ({', '.join(names)})"


def parameter_range(p) -> Range:
    """The `Range` of a `hosejax.model.Parameter` (its lower, strict and upper)."""
    return Range(p.lower, p.upper, lo_open=bool(p.strict and p.lower is not None))


def _subject(p) -> str:
    return f"{p.name} ({p.description}, {p.unit})"


def parameter_type(p, others=()) -> Bounded:
    """The argparse type of the flag of parameter `p`: its declared range (the loosest of `p` and
    `others`, the same parameter of other models), the parameter named in its errors."""
    r = parameter_range(p)
    for q in others:
        r = r.union(parameter_range(q))
    return Bounded(r, subject=_subject(p))


def setting_range(setting) -> Range:
    """The `Range` of a numeric `hosejax.settings.Setting` (whole: minimum to maximum; positive:
    > 0; number: minimum, exclusive or not, to maximum)."""
    if setting.kind in ("whole", "whole_list"):
        return Range(setting.minimum, setting.maximum, whole=True)
    if setting.kind == "positive":
        return Range(0.0, lo_open=True)
    return Range(setting.minimum, setting.maximum, lo_open=bool(setting.exclusive))


def _parameter_type(models, name: str) -> Bounded:
    declared = [m.parameters[name] for m in models if name in m.parameters]
    return parameter_type(declared[0], declared[1:])


def _parameter_help(models, name: str) -> str:
    first = next(m for m in models if name in m.parameters)
    p = first.parameters[name]
    defaults = {m.parameters[name].default for m in models if name in m.parameters}
    default = (
        f"default {p.default:g}"
        if len(defaults) == 1
        else f"default {p.default:g} for {first.name}"
    )
    owners = _owners(models, lambda m: name in m.parameters)
    return f"{p.description} [{p.unit}], {_parameter_type(models, name).help()} ({default}){owners}"


def _option_argument(setting) -> dict:
    kw: dict = {"default": None, "dest": _OPTION + setting.key, "help": setting.doc}
    owner = setting.doc.split(":", 1)[0] if ":" in setting.doc else "the model"
    typed = Bounded(setting_range(setting), checked_by=owner)
    if setting.kind == "whole":
        kw.update(type=typed, metavar="N")
    elif setting.kind in ("number", "positive"):
        kw.update(type=typed, metavar="V")
    elif setting.kind == "choice":
        kw.update(choices=tuple(setting.choices))
    elif setting.kind == "whole_list":
        kw.update(type=typed, nargs="+", metavar="N")
    elif setting.kind == "choice_list":
        kw.update(choices=tuple(setting.choices), nargs="+")
    else:
        raise TypeError(f"a {setting.kind} setting ({setting.key}) cannot be a command-line flag")
    return kw


def add_model_flags(
    parser: argparse.ArgumentParser, models: list, exclude: tuple[str, ...] = ()
) -> None:
    """`--model` (choices `models`, default the first), the parameter flags of every model in
    `models` (the union of their names, less `exclude`) and their option flags."""
    if not models:  # no registered model offers the command: it says so when run
        parser.set_defaults(model=None, _parameters=(), _options=())
        return
    chooser = parser.add_argument_group("model")
    listing = "; ".join(f"{m.name}: {m.description}" for m in models)
    chooser.add_argument(
        "--model",
        choices=[m.name for m in models],
        default=models[0].name,
        help=f"default {models[0].name} ({listing})",
    )
    names: list[str] = []
    for m in models:
        names += [n for n in m.parameters if n not in names and n not in exclude]
    group = parser.add_argument_group(
        "model parameters", "Each left out takes the chosen model's default."
    )
    for name in names:
        group.add_argument(
            f"--{name}",
            dest=_PARAM + name,
            type=_parameter_type(models, name),
            default=None,
            metavar="V",
            help=_parameter_help(models, name),
        )
    options: dict[str, object] = {}
    for m in models:
        for s in m.point_options:
            options.setdefault(s.key, s)
    if options:
        opts = parser.add_argument_group(
            "model options",
            "Each for the models its help names; a left-out one takes the model's default.",
        )
        for key, setting in options.items():
            opts.add_argument(_flag(key), **_option_argument(setting))
    parser.set_defaults(_parameters=tuple(names), _options=tuple(options))


def chosen_model(args):
    """The model `--model` names."""
    from hosejax.models import MODELS

    if args.model is None:
        raise UsageError(f"no registered model offers 'hosejax {args.command}'")
    return MODELS[args.model]


def parameter_values(args, model) -> dict[str, float]:
    """The parameter values given as flags; a flag the model does not have, or a value outside the
    model's own range of the parameter, is a `UsageError`."""
    values = {}
    for name in args._parameters:
        value = getattr(args, _PARAM + name)
        if value is None:
            continue
        if name not in model.parameters:
            raise UsageError(
                f"--{name} is not a parameter of --model {model.name}; its parameters are: "
                f"{', '.join(model.parameters)}"
            )
        p = model.parameters[name]
        typed = parameter_type(p)
        if not typed.range.inside(value):
            raise UsageError(
                f"--{name} must be {typed.range.rule()} for --model {model.name}, got {value!r} "
                f"for {_subject(p)}"
            )
        values[name] = value
    return values


def option_values(args, model) -> dict:
    """The model's options: the flags given, the model's defaults for the rest (None where a default
    is required); a flag of another model's option is a `UsageError`, a whole number above its
    setting's `maximum` (a hard limit) a `hosejax.limits.SizeError`."""
    from hosejax import limits
    from hosejax.settings import REQUIRED

    mine = {s.key: s for s in model.point_options}
    out = {}
    for key in args._options:
        value = getattr(args, _OPTION + key)
        if value is not None and key not in mine:
            theirs = ", ".join(_flag(k) for k in mine) or "none"
            raise UsageError(
                f"{_flag(key)} is not an option of --model {model.name} (its options: {theirs})"
            )
    for key, s in mine.items():
        value = getattr(args, _OPTION + key, None)
        if value is None:
            value = None if s.default is REQUIRED else s.default
        elif s.kind in ("whole", "whole_list") and s.maximum is not None:
            for v in value if isinstance(value, list) else [value]:
                limits.check_count(
                    _flag(key), v, int(s.maximum), getattr(s, "hint", "") or f"lower {_flag(key)}"
                )
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def search_bytes(options: dict) -> int:
    """Bytes of one equilibrium search the options describe, for the models whose options size one
    (`starts`, `max_roots`, `n_segments`: mpoint's multi-start Newton search; 0 for the others): every
    start's state, Jacobian, LU and line-search trials, the starts' pairwise distances and the
    eigenproblems of the roots found (as the sweep's estimate of the same search)."""
    starts = options.get("starts")
    if starts is None:
        return 0
    d = max(1, int(options.get("n_segments") or 2) - 1)
    s, r = int(starts) + 1, int(options.get("max_roots") or 1)
    return s * (3 * d * d + 24 * d) * 8 + s * s * (16 * d + 3) + r * (128 * d * d + 128 * d)


def check_search(options: dict, samples: int = 1, what: str = "") -> None:
    """Refuse (`hosejax.limits.SizeError`, one line) a search (`search_bytes`) times `samples` that
    does not fit in memory, before anything is allocated."""
    from hosejax import limits

    per = search_bytes(options)
    if per:
        limits.check_memory(
            what or f"--starts {int(options['starts']):,}",
            per * samples,
            "lower --starts (the Newton starts; their pairwise distances grow as its square)"
            + (" or --num" if samples > 1 else ""),
        )
