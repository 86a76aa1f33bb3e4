"""`hosejax plot`: the figures of a sweep result, a fit or a Koopman analysis (file paths printed).

The figures are drawn as matplotlib `Figure` objects by `hosejax.plots.figures` and written here, and
only here, by `hosejax.plots.save_figures`. The command draws off-screen: it selects matplotlib's Agg
backend for itself when it runs (importing hosejax never changes the backend)."""

from __future__ import annotations

from pathlib import Path

from hosejax.cli.common import count, input_files
from hosejax.drawing import DPI, FORMATS

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "draw the figures that fit a sweep result (PNG, PDF or SVG)"

#: the --dpi range (the default is `hosejax.drawing.DPI`)
DPI_RANGE = (20, 1200)


def add_parser(sub) -> None:
    plot = sub.add_parser(
        "plot",
        help=HELP,
        description="Draw the figures that fit a complete sweep result, a fit's record or a Koopman "
        "analysis as PNG (or PDF, SVG) files and print their paths.",
    )
    plot.add_argument(
        "results",
        nargs="+",
        metavar="RESULT.h5",
        help="results, fit records or Koopman files (several, or quoted globs)",
    )
    plot.add_argument(
        "--out", metavar="DIR", help="folder for the figures (default: the result's folder)"
    )
    plot.add_argument(
        "--format",
        choices=FORMATS,
        default="png",
        help="file format of the figures (default png)",
    )
    plot.add_argument(
        "--dpi",
        type=count(*DPI_RANGE),
        default=DPI,
        metavar="N",
        help=f"resolution in dots per inch (default {DPI})",
    )
    plot.set_defaults(run=run)


def _offscreen() -> None:
    """Draw with Agg: a command has no screen to show figures on (before pyplot makes a figure)."""
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        matplotlib.use("Agg")


#: every figure file this process's `hosejax plot` runs wrote, in order (`hosejax batch` lists them)
WRITTEN: list[Path] = []


def run(args) -> int:
    sources = input_files(
        args.results,
        "a result file",
        "give the .h5 a sweep or hosejax koopman wrote, or a fit's .yaml",
    )
    _offscreen()
    from hosejax.plots import figures, save_figures

    for source in sources:  # each file's figures are drawn and saved before the next is read
        outdir = Path(args.out) if args.out else source.parent
        for path in save_figures(figures(source), outdir, format=args.format, dpi=args.dpi):
            WRITTEN.append(path)
            print(path)
    return 0
