"""`hosejax pack`: rewrite a complete sweep result chunked and compressed (gzip + shuffle)."""

from __future__ import annotations

from hosejax.cli.common import input_file

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "rewrite a complete sweep result chunked and compressed"


def add_parser(sub) -> None:
    pack = sub.add_parser(
        "pack",
        help=HELP,
        description="Rewrite a complete sweep result with HDF5 chunks aligned to the grid's leading "
        "axes and gzip + shuffle compression (what a sweep does itself with storage: {compress: "
        "true}). Values, dtypes, dimensions, coordinates and attributes are unchanged; the new file "
        "is written beside the result and renamed over it only when complete. An incomplete result "
        "is refused; a packed one is left as it is.",
    )
    pack.add_argument("result", metavar="RESULT.h5")
    pack.set_defaults(run=run)


def run(args) -> int:
    from hosejax.limits import human_bytes
    from hosejax.sweep.pack import pack_result

    path = input_file(args.result, "a result file", "give the .h5 a sweep wrote")
    report = pack_result(path)
    if not report.packed:
        print(f"{path} is packed already ({human_bytes(report.before)}); nothing to do")
        return 0
    ratio = report.before / max(1, report.after)
    print(
        f"packed {path}: {human_bytes(report.before)} -> {human_bytes(report.after)} "
        f"({ratio:.1f}x smaller)"
    )
    return 0
