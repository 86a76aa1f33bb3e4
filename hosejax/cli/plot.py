"""`hosejax plot`: the figures of a sweep result, a fit or a Koopman analysis (PNG paths printed)."""

from __future__ import annotations

from pathlib import Path

from hosejax.cli.common import input_file

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    plot = sub.add_parser(
        "plot",
        help="draw the figures that fit a sweep result (PNG)",
        description="Draw the figures that fit a complete sweep result as PNG files and print their paths.",
    )
    plot.add_argument("result", metavar="RESULT.h5")
    plot.add_argument(
        "--out", metavar="DIR", help="folder for the PNGs (default: the result's folder)"
    )
    plot.set_defaults(run=run)


def run(args) -> int:
    from hosejax.inverse.records import read_fit
    from hosejax.plots import koopman as koopman_plots
    from hosejax.plots import plot_result
    from hosejax.sweep.results import open_result

    source = input_file(
        args.result,
        "a result file",
        "give the .h5 a sweep or hosejax koopman wrote, or a fit's .yaml",
    )
    record = read_fit(source)
    if record is not None:
        from hosejax.plots.fit import figures as fit_figures

        paths = fit_figures(record, source, Path(args.out) if args.out else source.parent)
    elif koopman_plots.is_koopman(args.result):
        paths = koopman_plots.figures(source, Path(args.out) if args.out else source.parent)
    else:
        with open_result(args.result) as result:
            paths = plot_result(result, Path(args.out) if args.out else result.path.parent)
    for path in paths:
        print(path)
    return 0
