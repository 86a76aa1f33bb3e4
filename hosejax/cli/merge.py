"""`hosejax merge`: assemble the result of a multi-process sweep from its parts."""

from __future__ import annotations

from hosejax.cli.common import input_file

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    merge = sub.add_parser(
        "merge",
        help="assemble the result of a multi-process sweep from its parts",
        description="Assemble RESULT.h5 from the part files a multi-process sweep left in "
        "RESULT.h5.parts/ (process 0 does this itself at the end of a run). The result is complete, "
        "and the parts are removed, only when every chunk is present.",
    )
    merge.add_argument("result", metavar="RESULT.h5")
    merge.set_defaults(run=run)


def run(args) -> int:
    from hosejax.sweep.assemble import merge_parts
    from hosejax.sweep.lifecycle import SweepIncomplete

    path = input_file(args.result, "a result file", "give the RESULT.h5 of a multi-process sweep")
    writer, taken = merge_parts(path)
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
