"""`hosejax info`: axes, variables, status and provenance of a result (or a snapshot/Koopman file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hosejax.cli.common import input_file

_HINT = "give the .h5 a sweep (hosejax sweep), hosejax track or hosejax koopman wrote"

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    info = sub.add_parser(
        "info",
        help="axes, variables, status and provenance of a sweep result",
        description="Describe a sweep result: its axes, variables, completeness and provenance.",
    )
    info.add_argument("result", metavar="RESULT.h5")
    info.set_defaults(run=run)


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _metadata(d) -> str:
    """A variable's CF metadata in one line: units, long_name, flags (value=meaning)."""
    attrs = d.attrs
    parts = []
    if "units" in attrs:
        parts.append(f"[{_text(attrs['units'])}]")
    if "long_name" in attrs:
        parts.append(_text(attrs["long_name"]))
    if "flag_values" in attrs and "flag_meanings" in attrs:
        values = np.atleast_1d(attrs["flag_values"])
        meanings = _text(attrs["flag_meanings"]).split()
        parts.append(
            "(" + ", ".join(f"{int(v)}={m}" for v, m in zip(values, meanings, strict=False)) + ")"
        )
    if "coordinates" in attrs:
        parts.append(f"coordinates: {_text(attrs['coordinates'])}")
    return " ".join(parts)


def _comments(f) -> list[str]:
    """The `comment` of every variable that has one (the long explanation of its long_name)."""
    return [
        f"    {name:<16} {_text(d.attrs['comment'])}"
        for name, d in f.items()
        if hasattr(d, "attrs") and "comment" in d.attrs
    ]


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
            print(f"    {name:<16} ({', '.join(dims)}) {d.dtype} {_metadata(d)}".rstrip())
        notes = _comments(f)
        if notes:
            print("  comments:")
            print("\n".join(notes))
    return True


def run(args) -> int:
    from hosejax.sweep.results import open_result

    path = input_file(args.result, "a result file", _HINT)
    if path.exists() and _info_other(path):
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
            line = f"    {name:<16} ({', '.join(r.dims(name))}) {d.dtype} {_metadata(d)}"
            print(line.rstrip())
        notes = [n for n in _comments(r.file) if n.split()[0] in r.variables]
        if notes:
            print("  comments:")
            print("\n".join(notes))
        if a.get("Conventions"):
            print(f"  conventions: {a['Conventions']}")
        print(
            f"  provenance: hosejax {a.get('hosejax_version')}, jax {a.get('jax_version')}, "
            f"devices {a.get('devices')}, git {a.get('git_commit', 'unknown')}, created {a.get('created')}"
        )
        print(
            f"  timing: {float(a.get('elapsed_s', 0)):.2f} s elapsed, compile {float(a.get('compile_s', 0)):.2f} s, "
            f"{float(a.get('points_per_s', 0)):,.0f} points/s"
        )
    return 0
