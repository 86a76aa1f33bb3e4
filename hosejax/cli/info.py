"""`hosejax info`: axes, variables, status and provenance of results (or snapshot/Koopman files).

Several files (or quoted globs) are described one after the other; a file that cannot be read gets
its one-line error on stderr and the others are still described (exit status: the first error's).
``--json`` prints one JSON object per file, one per line (JSON Lines)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from hosejax.cli.common import input_files

_HINT = "give the .h5 a sweep (hosejax sweep), hosejax track or hosejax koopman wrote"

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "axes, variables, status and provenance of a sweep result"


def add_parser(sub) -> None:
    info = sub.add_parser(
        "info",
        help=HELP,
        description="Describe sweep results (or snapshot and Koopman files): their axes, variables, "
        "completeness and provenance.",
    )
    info.add_argument("results", nargs="+", metavar="RESULT.h5", help="files or quoted globs")
    info.add_argument("--json", action="store_true", help="one JSON object per file, one per line")
    info.set_defaults(run=run)


def _plain(value):
    """An attribute value as JSON: numbers, strings and lists of them."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _variable(d, dims) -> dict:
    """A variable's dims, dtype and CF metadata (units, long_name, flags, coordinates, comment)."""
    from hosejax.h5files import attr_text  # h5py only when a file is read

    record = {"dims": list(dims), "dtype": str(d.dtype)}
    for key in ("units", "long_name", "coordinates", "comment"):
        if key in d.attrs:
            record[key] = attr_text(d.attrs[key])
    if "flag_values" in d.attrs and "flag_meanings" in d.attrs:
        values = np.atleast_1d(d.attrs["flag_values"])
        meanings = attr_text(d.attrs["flag_meanings"]).split()
        record["flags"] = {m: int(v) for v, m in zip(values, meanings, strict=False)}
    return record


def _metadata(v: dict) -> str:
    """A variable's CF metadata in one line: units, long_name, flags (value=meaning)."""
    parts = []
    if "units" in v:
        parts.append(f"[{v['units']}]")
    if "long_name" in v:
        parts.append(v["long_name"])
    if "flags" in v:
        parts.append("(" + ", ".join(f"{n}={m}" for m, n in v["flags"].items()) + ")")
    if "coordinates" in v:
        parts.append(f"coordinates: {v['coordinates']}")
    return " ".join(parts)


def _other_record(path: Path) -> dict | None:
    """The record of a snapshot or Koopman file (not a sweep result); None if it is neither."""
    import h5py

    from hosejax.h5files import attr_text

    try:
        f = h5py.File(path, "r")
    except OSError:
        return None
    with f:
        kind = f.attrs.get("hosejax_kind")
        if kind not in ("snapshots", "koopman"):
            return None
        variables = {}
        for name, d in f.items():
            dims = [dim[0].name.lstrip("/") if len(dim) else "?" for dim in d.dims]
            variables[name] = _variable(d, dims)
        attrs = {key: _plain(f.attrs[key]) for key in sorted(f.attrs)}
        return {"path": str(path), "kind": attr_text(kind), "attrs": attrs, "variables": variables}


def _result_record(path: Path) -> dict:
    from hosejax.sweep.results import open_result

    with open_result(path) as r:
        a = r.attrs
        done, total = r.tasks
        axes = {}
        for name in r.axes:
            v = r.axis(name)
            axes[name] = {
                "num": len(v),
                "spacing": r.spacing(name),
                "start": float(v[0]),
                "stop": float(v[-1]),
            }
        return {
            "path": str(r.path),
            "kind": "sweep",
            "status": "complete" if r.complete else "incomplete",
            "chunks_done": int(done),
            "chunks": int(total),
            "name": _plain(a.get("name")),
            "model": _plain(a.get("model")),
            "compute": _plain(a.get("compute")),
            "description": _plain(a.get("description", "")),
            "axes": axes,
            "params": {k: float(v) for k, v in r.params().items()},
            "variables": {n: _variable(d, r.dims(n)) for n, d in r.variables.items()},
            "attrs": {key: _plain(a[key]) for key in sorted(a)},
        }


def describe(path: Path) -> dict:
    """What `info` knows of one file, as JSON values."""
    return (path.exists() and _other_record(path)) or _result_record(path)


def _print_other(rec: dict) -> None:
    print(f"{rec['path']}: hosejax {rec['kind']} file")
    for key, value in rec["attrs"].items():
        text = " | ".join(map(str, value)) if isinstance(value, list) else str(value)
        if text:
            print(f"  {key}: {text}")
    print("  variables:")
    for name, v in rec["variables"].items():
        print(f"    {name:<16} ({', '.join(v['dims'])}) {v['dtype']} {_metadata(v)}".rstrip())
    _print_comments(rec)


def _print_comments(rec: dict) -> None:
    notes = [
        f"    {name:<16} {v['comment']}" for name, v in rec["variables"].items() if "comment" in v
    ]
    if notes:
        print("  comments:")
        print("\n".join(notes))


def _print_result(rec: dict) -> None:
    a = rec["attrs"]
    state = (
        "complete"
        if rec["status"] == "complete"
        else f"INCOMPLETE ({rec['chunks_done']} of {rec['chunks']} chunks written; resume it)"
    )
    print(f"{rec['path']}: {state}")
    print(f"  name {rec['name']}, model {rec['model']}, computed: {rec['compute']}")
    if rec["description"]:
        print(f"  {rec['description']}")
    print("  axes:")
    for name, ax in rec["axes"].items():
        print(
            f"    {name:<6} {ax['num']:>7} values, {ax['spacing']} {ax['start']:g} ... {ax['stop']:g}"
        )
    print(f"  fixed parameters: {', '.join(f'{k}={v:g}' for k, v in rec['params'].items())}")
    print("  variables:")
    for name, v in rec["variables"].items():
        print(f"    {name:<16} ({', '.join(v['dims'])}) {v['dtype']} {_metadata(v)}".rstrip())
    _print_comments(rec)
    if a.get("Conventions"):
        print(f"  conventions: {a['Conventions']}")
    print(
        f"  provenance: hosejax {a.get('hosejax_version')}, jax {a.get('jax_version')}, "
        f"devices {a.get('devices')}, git {a.get('git_commit', 'unknown')}, created {a.get('created')}"
    )
    print(
        f"  timing: {float(a.get('elapsed_s') or 0):.2f} s elapsed, "
        f"compile {float(a.get('compile_s') or 0):.2f} s, "
        f"{float(a.get('points_per_s') or 0):,.0f} points/s"
    )


def run(args) -> int:
    from hosejax.cli import exit_code

    paths = input_files(args.results, "a result file", _HINT)
    status = 0
    for k, path in enumerate(paths):
        try:
            rec = describe(path)
        except Exception as err:  # noqa: BLE001 - one bad file does not hide the others
            from hosejax.errors import UserError

            if not isinstance(err, UserError | OSError) or len(paths) == 1:
                raise
            sys.stdout.flush()
            code = exit_code(err) if isinstance(err, UserError) else _os_error(err)
            status = status or code
            continue
        if args.json:
            print(json.dumps(rec))
            continue
        if k:
            print()
        (_print_result if rec["kind"] == "sweep" else _print_other)(rec)
    return status


def _os_error(err: OSError) -> int:
    from hosejax.cli import one_line
    from hosejax.errors import EXIT_FAILURE

    print(f"hosejax: error: {one_line(err)}", file=sys.stderr)
    return EXIT_FAILURE
