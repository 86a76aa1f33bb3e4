"""Figures from sweep results (PNG, matplotlib's Agg backend). No physics here: only reading and drawing.

`plot_result` picks the figures that fit a result: by the number of swept axes, what was computed and the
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

A model may draw its own figures (`Model.plot`: the §1 schemes, the m-point refinement study, the pipes'
flutter maps); the generic figures above read only the declared variables and dimensions.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from hosejax.drawing import PlotError  # noqa: E402
from hosejax.models import MODELS  # noqa: E402
from hosejax.sweep.config import GENERIC_PLOT_KINDS, parse_config  # noqa: E402
from hosejax.sweep.results import Result  # noqa: E402

__all__ = ["plot_result", "PlotError"]


def _plot_spec(result: Result):
    try:
        return parse_config(str(result.attrs.get("config", "")), source=str(result.path)).plot
    except Exception:  # an old or hand-made file: fall back to the defaults
        from hosejax.sweep.config import PlotSpec

        return PlotSpec()


def plot_result(result: Result, outdir: Path) -> list[Path]:
    """Draw the figures that fit `result` into `outdir`; returns the PNG paths written."""
    from hosejax.plots import lines, slices, surfaces, trajectories

    if not result.complete:
        done, total = result.tasks
        raise PlotError(
            f"{result.path} is incomplete ({done} of {total} chunks); finish it first with "
            "hosejax sweep CONFIG --resume"
        )
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    spec = _plot_spec(result)
    naxes = len(result.axes)
    kind = spec.kind
    name = str(result.attrs.get("name", result.path.stem))
    written: list[Path] = []
    model = MODELS.get(str(result.attrs.get("model", "")))
    own = model.plot(result, spec, outdir) if model is not None else None
    if own is not None:
        return own
    has_grid = any(c in result.compute for c in ("equilibria", "stability"))
    if "trajectories" in result.compute:
        main = kind == "trajectories" or not has_grid or naxes == 0
        target = outdir / (f"{name}.png" if main else f"{name}_trajectories.png")
        written.append(trajectories.trajectories(result, target, spec))
        if main:
            return written
    if kind is None:
        if naxes == 1:
            kind = "equilibria_stability" if "stability" in result.compute else "equilibria"
        elif naxes == 2:
            kind = "stability_surface" if "stability" in result.compute else "equilibrium_surface"
        else:
            kind = "slices"
    assert kind in GENERIC_PLOT_KINDS
    if kind in ("equilibria", "equilibria_stability"):
        written.append(
            lines.equilibria(result, outdir / f"{name}.png", spec, kind == "equilibria_stability")
        )
    elif kind == "equilibrium_surface":
        written.append(surfaces.equilibrium_surface(result, outdir / f"{name}.png", spec))
    elif kind == "stability_surface":
        written.append(surfaces.stability_surface(result, outdir / f"{name}.png", spec))
    else:
        written.extend(slices.slices(result, outdir, name, spec))
    if naxes == 2 and "folds" in result.compute:
        written.append(surfaces.fold_map(result, outdir / f"{name}_folds.png", spec))
    return written
