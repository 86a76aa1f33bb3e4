"""Flags generated from the model registry: `--model` (the registered models that offer a capability),
one flag per model parameter (`Model.parameters`: `--h`, `--u0`, ...) and one per model option
(`Model.point_options`, a `hosejax.settings.Setting` each: key `n_segments` -> `--n-segments`).

Every generated flag defaults to None, so that a flag the chosen model does not have is a usage error
and the options the user left out take the chosen model's own defaults."""

from __future__ import annotations

import argparse

from hosejax.cli.common import UsageError, count, number

__all__ = ["offering", "add_model_flags", "chosen_model", "parameter_values", "option_values"]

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
    return f"{p.description} [{p.unit}], {p.valid} ({default}){owners}"


def _option_argument(setting) -> dict:
    kw: dict = {"default": None, "dest": _OPTION + setting.key, "help": setting.doc}
    if setting.kind == "whole":
        kw.update(type=count, metavar="N")
    elif setting.kind in ("number", "positive"):
        kw.update(type=number, metavar="V")
    elif setting.kind == "choice":
        kw.update(choices=tuple(setting.choices))
    elif setting.kind == "whole_list":
        kw.update(type=count, nargs="+", metavar="N")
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
            type=number,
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
    """The parameter values given as flags; a flag the model does not have is a `UsageError`."""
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
        values[name] = value
    return values


def option_values(args, model) -> dict:
    """The model's options: the flags given, the model's defaults for the rest (None where a default
    is required); a flag of another model's option is a `UsageError`."""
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
        out[key] = tuple(value) if isinstance(value, list) else value
    return out
