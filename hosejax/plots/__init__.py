"""Figures from sweep results, fits and Koopman analyses, as matplotlib `Figure` objects. No physics
here: only reading and drawing, and nothing here writes a file but `save_figures` (which `hosejax plot`
calls) nor picks a matplotlib backend (the CLI chooses Agg for itself; a notebook keeps its own).

In a notebook:

    import hosejax.plots
    figs = hosejax.plots.figures("sweeps/fig3_3.h5")   # {name: Figure}, the names `hosejax plot` writes
    figs["fig3_3"]                                      # shown inline
    hosejax.plots.save_figures(figs, "out", format="svg", dpi=300)

or one figure on axes of your own: `hosejax.plots.lines.equilibria(result, ax=ax)` (with `open_result`).

`result_figures` picks the figures that fit a result: by the number of swept axes, what was computed and the
config's optional `plot:` block.

| axes | computed                | figures (thesis)                                                     |
|------|-------------------------|----------------------------------------------------------------------|
| 1    | equilibria              | equilibria vs the axis (Fig 3.2)                                     |
| 1    | + stability             | equilibria and Re r side by side, shared branch colours (3.3-3.5)    |
| 2    | equilibria              | equilibrium surfaces (3.6, 3.7)                                      |
| 2    | + stability             | stability surfaces Re r with the plane Re r = 0 (3.8, 3.9)           |
| 2    | + folds                 | map of the number of real equilibria with the fold curves            |
| >= 3 | any                     | 2-D slices: number of stable equilibria, largest stable equilibrium |
| any  | trajectories            | x(tau) of every initial condition by settled branch (Fig 3.1)        |

A model may draw its own figures (`Model.plot`, `{name: Figure}`: the §1 schemes, the m-point refinement study, the pipes'
flutter maps); the generic figures above read only the declared variables and dimensions.
"""

from __future__ import annotations

from pathlib import Path

from hosejax.drawing import DPI, FORMATS, PlotError
from hosejax.models import MODELS
from hosejax.sweep.config import GENERIC_PLOT_KINDS, parse_config
from hosejax.sweep.results import Result

__all__ = [
    "figures",
    "result_figures",
    "save_figures",
    "plot_result",
    "PlotError",
    "DPI",
    "FORMATS",
]


def _plot_spec(result: Result):
    try:
        return parse_config(str(result.attrs.get("config", "")), source=str(result.path)).plot
    except Exception:  # an old or hand-made file: fall back to the defaults
        from hosejax.sweep.config import PlotSpec

        return PlotSpec()


def figures(source, spec=None) -> dict:
    """Every figure of `source`, `{name: Figure}` in drawing order; the names are the file stems that
    `hosejax plot` writes. `source` is an open sweep `Result`, or a path: a sweep result (.h5), a
    Koopman analysis (.h5) or a fit's record (.yaml)."""
    if isinstance(source, Result):
        return result_figures(source, spec)
    from hosejax.inverse.records import read_fit
    from hosejax.plots import koopman

    path = Path(source)
    record = read_fit(path)
    if record is not None:
        from hosejax.plots import fit

        return fit.figures(record, path)
    if koopman.is_koopman(path):
        return koopman.figures(path)
    from hosejax.sweep.results import open_result

    with open_result(path) as result:
        return result_figures(result, spec)


def save_figures(figs: dict, outdir, format: str = "png", dpi: int = DPI) -> list[Path]:
    """Write `{name: Figure}` as `outdir/NAME.FORMAT` (atomically, `drawing.save`, which also closes
    each figure); returns the paths in order."""
    from hosejax.drawing import save

    if format not in FORMATS:
        raise PlotError(f"format {format!r}: use one of {', '.join(FORMATS)}")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    figs = dict(figs)
    written = []
    try:  # the figures are laid out when drawn: save them as they are
        while figs:
            name = next(iter(figs))
            written.append(save(figs.pop(name), outdir / f"{name}.{format}", dpi=dpi, tight=False))
    finally:  # a failed write leaves no figure open
        import matplotlib.pyplot as plt

        for fig in figs.values():
            plt.close(fig)
    return written


def plot_result(result: Result, outdir: Path, format: str = "png", dpi: int = DPI) -> list[Path]:
    """Draw the figures that fit `result` into `outdir`; returns the paths written."""
    return save_figures(result_figures(result), outdir, format=format, dpi=dpi)


def result_figures(result: Result, spec=None) -> dict:
    """The figures that fit a sweep `result`, `{name: Figure}` (the config's `plot:` block, unless
    `spec`, a `PlotSpec`, is given)."""
    import matplotlib.pyplot as plt

    from hosejax.plots import lines, slices, surfaces, trajectories

    result.require_complete()
    spec = spec or _plot_spec(result)
    naxes = len(result.axes)
    kind = spec.kind
    name = str(result.attrs.get("name", result.path.stem))
    drawn: dict = {}
    open_before = set(plt.get_fignums())
    model = MODELS.get(str(result.attrs.get("model", "")))
    own = model.plot(result, spec, None) if model is not None else None
    if own is not None:
        return own
    try:
        has_grid = any(c in result.compute for c in ("equilibria", "stability"))
        if "trajectories" in result.compute:
            main = kind == "trajectories" or not has_grid or naxes == 0
            drawn[name if main else f"{name}_trajectories"] = trajectories.trajectories(
                result, spec
            )
            if main:
                return drawn
        if kind is None:
            if naxes == 1:
                kind = "equilibria_stability" if "stability" in result.compute else "equilibria"
            elif naxes == 2:
                kind = (
                    "stability_surface" if "stability" in result.compute else "equilibrium_surface"
                )
            else:
                kind = "slices"
        assert kind in GENERIC_PLOT_KINDS
        if kind in ("equilibria", "equilibria_stability"):
            drawn[name] = lines.equilibria(result, spec, kind == "equilibria_stability")
        elif kind == "equilibrium_surface":
            drawn[name] = surfaces.equilibrium_surface(result, spec)
        elif kind == "stability_surface":
            drawn[name] = surfaces.stability_surface(result, spec)
        else:
            for tag, fig in slices.slices(result, spec, name).items():
                drawn[f"{name}_{tag}"] = fig
        if naxes == 2 and "folds" in result.compute:
            drawn[f"{name}_folds"] = surfaces.fold_map(result, spec)
    except BaseException:  # no half-drawn figures left open (the one being drawn included)
        for fig in drawn.values():
            plt.close(fig)
        for number in set(plt.get_fignums()) - open_before:
            plt.close(number)
        raise
    return drawn
