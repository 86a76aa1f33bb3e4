"""`hosejax merge`: assemble the result of a multi-process sweep, or of the shares of one (`--share
I/N`, `hosejax.sweep.share`), from its parts."""

from __future__ import annotations

from hosejax.cli.common import input_file

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "assemble the result of a multi-process sweep (or of its --share runs) from its parts"


def add_parser(sub) -> None:
    merge = sub.add_parser(
        "merge",
        help=HELP,
        description="Assemble RESULT.h5 from the part files a multi-process sweep left in "
        "RESULT.h5.parts/ (process 0 does this itself at the end of a run). The result is complete, "
        "and the parts are removed, only when every chunk is present. The shares of a sweep "
        "(hosejax sweep CONFIG --share I/N) are merged only when all N are there and complete: "
        "otherwise nothing is written, and the line says which shares to run.",
    )
    merge.add_argument("result", metavar="RESULT.h5")
    merge.set_defaults(run=run)


def run(args) -> int:
    from hosejax.sweep.assemble import merge_parts
    from hosejax.sweep.lifecycle import SweepIncomplete
    from hosejax.sweep.share import merge_shares, share_files

    path = input_file(args.result, "a result file", "give the RESULT.h5 of a multi-process sweep")
    if share_files(path):
        merged = merge_shares(path)
        print(
            f"wrote {merged.path}: complete ({merged.chunks} chunks taken from {merged.shares} "
            f"shares, whose parts were removed); plot it with: hosejax plot {merged.path}"
        )
        return 0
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
