"""Shared plotting helpers: the colour-blind-safe palette, axis labels, reading arrays from a result,
and `save` (the one place a figure becomes a file).

Colours are the Okabe-Ito palette (Okabe & Ito 2008), distinguishable with every common colour-vision
deficiency; stability is told by the line style as well (stable solid and thick, unstable dashed and
thin), never by colour alone. The two branches that meet at the tube's saddle-node fold (1 and 2 of
the tube3 cubic) are blue and orange."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hosejax.errors import UserError

#: the Okabe-Ito palette
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}
#: one colour per branch, shared by every figure (branch 0 is x = 0)
BRANCH_COLORS = (
    OKABE_ITO["black"],
    OKABE_ITO["bluish_green"],
    OKABE_ITO["blue"],
    OKABE_ITO["orange"],
    OKABE_ITO["reddish_purple"],
    OKABE_ITO["sky_blue"],
    OKABE_ITO["vermillion"],
)
#: equilibria drawn as dots (the m-point tube): stable blue, unstable orange
STABLE_COLOR = OKABE_ITO["blue"]
UNSTABLE_COLOR = OKABE_ITO["orange"]
#: line styles of a branch where it is stable / unstable (its colour is the branch's)
STABLE_STYLE = {"ls": "-", "lw": 2.2}
UNSTABLE_STYLE = {"ls": "--", "lw": 1.2}
#: saddle-node (fold) markers
FOLD_COLOR = OKABE_ITO["vermillion"]
#: the resolution of saved figures (`hosejax plot --dpi`)
DPI = 200
#: the formats `hosejax plot --format` writes
FORMATS = ("png", "pdf", "svg")
SYMBOLS = {
    "u0": "$u_0$",
    "xi": r"$\xi$",
    "rho": r"$\rho$",
    "F1": "$F_1$",
    "alpha": r"$\alpha$",
    "beta": r"$\beta$",
    "h": "$h$",
    "T": "$T$",
    "mu0": r"$\mu_0$",
    "gamma": r"$\gamma$",
    "omega": r"$\omega$",
    "Omega": r"$\Omega$",
    "tau": r"$\tau$",
    "lambda": r"$\lambda$",
    "sigma": r"$\sigma$",
    "kappa": r"$\kappa$",
    "u": "$u$",
    "u_cf": r"$u_{\mathrm{cf}}$",
}

#: panel labels, in order: (a), (b), ...
PANEL_LETTERS = "abcdefghijklmnopqrstuvwxyz"


class PlotError(UserError, ValueError):
    """A result that cannot be drawn as asked."""


def color(branch: int) -> str:
    return BRANCH_COLORS[branch % len(BRANCH_COLORS)]


def unit_text(unit: str) -> str:
    """A unit as matplotlib draws it: powers in mathtext ("kg/m^3" -> "kg/m$^{3}$", "1/s^2" ->
    "1/s$^{2}$"); "" and "1" (dimensionless) stay as they are."""
    import re

    return re.sub(r"\^(-?\d+)", r"$^{\1}$", unit)


def with_unit(text: str, unit: str) -> str:
    """`text [unit]` with the unit in mathtext (`unit_text`), or `text` alone for a dimensionless
    quantity (unit "" or "1")."""
    return f"{text} [{unit_text(unit)}]" if unit and unit != "1" else text


def axis_label(name: str, result=None) -> str:
    """The label of an axis: its symbol and the unit its coordinate in `result` declares."""
    unit = ""
    if result is not None and name in result.file:
        unit = result.file[name].attrs.get("units", "")
        unit = unit.decode() if isinstance(unit, bytes) else str(unit)
    return with_unit(SYMBOLS.get(name, name), unit)


def label_panels(axes, x: float = -0.02, y: float = 1.02, fontsize: int = 11) -> None:
    """Write (a), (b), ... at the top left of each axes of `axes` (in order), outside the data area,
    as a text artist whose text is exactly "(a)", "(b)", ... (the figure tests look for it)."""
    for letter, ax in zip(PANEL_LETTERS, list(axes), strict=False):
        text = ax.text2D if getattr(ax, "name", "") == "3d" else ax.text
        text(
            x,
            y,
            f"({letter})",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=fontsize,
            fontweight="bold",
        )


def branch_label(branch: int) -> str:
    return "branch 0 ($x_0 = 0$)" if branch == 0 else f"branch {branch}"


def read(result, name: str) -> np.ndarray:
    if name not in result.file:
        raise PlotError(
            f"{result.path} has no variable {name!r} (computed: {', '.join(result.compute)})"
        )
    return np.asarray(result.file[name][...])


def _mean_over_dof(result, name: str) -> np.ndarray:
    x = read(result, name)
    if "dof" in result.dims(name):  # the m-point tube: draw the mean stretch of x_1..x_{n-1}
        return x.mean(axis=result.dims(name).index("dof"))
    return x


def equilibria(result) -> tuple[np.ndarray, str]:
    """The equilibria (*axes, branch) to draw and their axis label: x_0 (tube3) or the mean of the
    dofs x_1..x_{n-1} (mpoint)."""
    x = _mean_over_dof(result, "x_eq")
    multi = "dof" in result.dims("x_eq")
    return x, ("mean equilibrium stretch $\\bar{x}$" if multi else "equilibrium $x_0$")


def trajectories(result) -> tuple[np.ndarray, str]:
    """x(tau) of every trajectory (*axes, ic, time), as `equilibria` does for the dofs."""
    multi = "dof" in result.dims("traj_x")
    return _mean_over_dof(result, "traj_x"), (
        "mean stretch $\\bar{x}(\\tau)$" if multi else "$x(\\tau)$"
    )


def title(result, spec, default: str) -> str:
    if spec.title:
        return spec.title
    desc = str(result.attrs.get("description", "") or "")
    return desc or default


def fixed_text(result, skip=()) -> str:
    params = result.params()
    return ", ".join(f"{k}={v:g}" for k, v in params.items() if k not in skip)


def selected_branches(spec, n_branches: int) -> list[int]:
    if spec.branches is None:
        return list(range(n_branches))
    bad = [b for b in spec.branches if b >= n_branches]
    if bad:
        raise PlotError(
            f"plot.branches has {bad[0]}, but the result has branches 0-{n_branches - 1}"
        )
    return list(spec.branches)


def new_figure(ax=None, **subplots):
    """`(fig, ax)`: the figure of a given axes, or a new single-panel figure (`plt.subplots(**subplots)`)."""
    if ax is not None:
        return ax.figure, ax
    import matplotlib.pyplot as plt

    return plt.subplots(**subplots)


def new_figure_3d(ax=None, figsize=(8, 6.4)):
    """`(fig, ax)` as `new_figure`, for a 3-D panel (a given `ax` must have projection="3d")."""
    if ax is not None:
        if getattr(ax, "name", "") != "3d":
            raise PlotError("this figure is three-dimensional: pass an ax with projection='3d'")
        return ax.figure, ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize)
    return fig, fig.add_subplot(projection="3d")


def finish(fig, tight: bool = True):
    """Lay out a finished figure (tight, unless its layout is its own) and return it."""
    if tight:
        fig.tight_layout()
    return fig


def save(fig, path, dpi: int = DPI, tight: bool = True):
    """Lay out, write and close a figure; returns the path.

    The image is written under a temporary name beside `path` and renamed into place, so that a
    failure (a full disk) leaves no empty or truncated image and an earlier one unchanged
    (`hosejax.limits.DiskSpaceError` says so)."""
    import matplotlib.pyplot as plt

    from hosejax import limits

    path = Path(path)
    tmp = path.with_name(f".{path.stem}.writing-{os.getpid()}{path.suffix}")
    try:
        with limits.disk_full_is_one_line(
            path, "the figure was not written: free space and plot again"
        ):
            if tight:
                fig.tight_layout()
            fig.savefig(tmp, dpi=dpi)
            os.replace(tmp, path)
    finally:
        plt.close(fig)
        if tmp.exists():
            tmp.unlink()
    return path


def style_axis(ax, result, axis: str, ylabel: str, title: str) -> None:
    """Labels, grid, legend and log scale (for log-spaced axes) of a line panel."""
    ax.set_xlabel(axis_label(axis, result))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    if result.spacing(axis) == "log":
        ax.set_xscale("log")
