"""What every figure hosejax draws must satisfy, read from its `Figure` object (not from the image).

`problems(fig)` lists what is wrong (an empty list: nothing):

- every data panel (not a colour bar) has an x and a y label (and a z label in 3-D);
- no text of the figure (titles, axis and colour-bar labels, legend entries, annotations) writes a
  symbol as plain text: a Greek letter's name as a word (`beta`, `omega`, `tau`, ...) or a `^` / `_`
  outside mathtext (`kg/m^3`);
- every legend entry names something drawn in its panel: an artist with that label and at least one
  finite data point (a line, a scatter, a filled area, a surface or a patch);
- a legend inside a panel covers none of the panel's data points (lines and scatters, in display
  coordinates after drawing);
- a figure of two or more data panels labels them (a), (b), ... in order.

The tests of each figure kind call `assert_clean(fig)` and then check the figure's content (the
marked fold equals the result's fold, the highlighted modes are the rotation's, ...).
"""

from __future__ import annotations

import re

import numpy as np

GREEK = (
    "alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi omicron pi rho sigma "
    "tau upsilon phi chi psi omega Gamma Delta Theta Lambda Xi Pi Sigma Phi Psi Omega"
).split()
_GREEK_WORD = re.compile(r"(?<![\\A-Za-z])(" + "|".join(GREEK) + r")(?![A-Za-z])")


#: a symbol with a subscript written as text (u_cf, Y_L, x_0), not a file or config name (fig3_6_folds)
_SUBSCRIPT = re.compile(r"(?<![A-Za-z0-9_])[A-Za-z]{1,2}_[A-Za-z0-9]{1,3}(?![A-Za-z0-9_])")


def _outside_math(text: str) -> str:
    """The parts of `text` outside $...$ (mathtext)."""
    parts = text.split("$")
    return " ".join(parts[0::2])


def text_problem(text: str) -> str | None:
    """Why `text` writes a symbol as plain text, or None."""
    plain = _outside_math(text)
    word = _GREEK_WORD.search(plain)
    if word:
        return f"plain-text Greek {word.group(1)!r} in {text!r} (write it in mathtext)"
    if "^" in plain or _SUBSCRIPT.search(plain):
        return f"a power or subscript outside mathtext in {text!r}"
    return None


def data_axes(fig) -> list:
    """The figure's visible data panels: not colour bars, not hidden, in drawing order."""
    out = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison and getattr(ax, "name", "") != "3d":
            continue
        if ax.get_label() == "<colorbar>" or hasattr(ax, "_colorbar"):
            continue
        out.append(ax)
    return out


def _finite_points(artist) -> np.ndarray:
    """(n, 2) finite data points of a drawn artist (empty when it draws nothing)."""
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if isinstance(artist, Line2D):
        xy = np.column_stack(
            [np.asarray(artist.get_xdata(), float), np.asarray(artist.get_ydata(), float)]
        )
    elif isinstance(artist, Collection):
        xy = np.asarray(artist.get_offsets(), float).reshape(-1, 2)
        paths = artist.get_paths()
        if paths:
            verts = [np.asarray(p.vertices, float).reshape(-1, 2) for p in paths]
            xy = np.concatenate([xy, *verts]) if len(xy) else np.concatenate(verts)
    elif isinstance(artist, Patch):
        xy = np.asarray(artist.get_path().vertices, float)
    else:
        return np.zeros((1, 2))  # something else (an image, a text): counts as drawn
    xy = xy.reshape(-1, 2)
    return xy[np.all(np.isfinite(xy), axis=1)]


def _drawn_labels(ax) -> dict:
    """label -> artists of the panel that carry it and draw at least one finite point."""
    out: dict = {}
    artists = list(ax.lines) + list(ax.collections) + list(ax.patches)
    for artist in artists:
        label = artist.get_label()
        if not label or label.startswith("_"):
            continue
        three_d = getattr(ax, "name", "") == "3d"  # 3-D artists keep their data in their own form
        if artist.get_visible() and (three_d or len(_finite_points(artist))):
            out.setdefault(label, []).append(artist)
    for container in ax.containers:  # errorbar() and bar() label their container, not its lines
        label = container.get_label()
        parts = [a for a in container.get_children() if a is not None]
        if label and not label.startswith("_") and any(len(_finite_points(a)) for a in parts):
            out.setdefault(label, []).extend(parts)
    return out


def _legend_problems(fig, ax) -> list[str]:
    legend = ax.get_legend()
    if legend is None:
        return []
    drawn = _drawn_labels(ax)
    problems = []
    for text in legend.get_texts():
        label = text.get_text()
        if label not in drawn:
            problems.append(
                f"legend entry {label!r} of panel {ax.get_title()!r} is not drawn there"
            )
    if getattr(ax, "name", "") == "3d":
        return problems
    fig.canvas.draw()
    box = legend.get_window_extent()
    panel = ax.get_window_extent()
    inside = (
        box.x0 >= panel.x0 - 1
        and box.x1 <= panel.x1 + 1
        and box.y0 >= panel.y0 - 1
        and box.y1 <= panel.y1 + 1
    )
    if not inside:
        return problems
    covered = 0
    for artist in list(ax.lines) + list(ax.collections):
        if not artist.get_visible():
            continue
        xy = _finite_points(artist)
        if not len(xy):
            continue
        try:
            disp = artist.get_transform().transform(xy)
        except Exception:
            continue
        covered += int(
            np.sum(
                (disp[:, 0] > box.x0)
                & (disp[:, 0] < box.x1)
                & (disp[:, 1] > box.y0)
                & (disp[:, 1] < box.y1)
            )
        )
    if covered:
        problems.append(f"the legend of panel {ax.get_title()!r} covers {covered} data points")
    return problems


def _texts(fig) -> list[str]:
    texts = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    for ax in fig.axes:
        texts += [ax.get_title(loc) for loc in ("left", "center", "right")]
        texts += [ax.get_xlabel(), ax.get_ylabel()]
        if hasattr(ax, "get_zlabel"):
            texts.append(ax.get_zlabel())
        texts += [t.get_text() for t in ax.texts]
        legend = ax.get_legend()
        if legend is not None:
            texts += [t.get_text() for t in legend.get_texts()]
            texts.append(legend.get_title().get_text())
    texts += [t.get_text() for t in fig.texts]
    return [t for t in texts if t]


def problems(fig, panels: bool = True) -> list[str]:
    """Everything the module docstring asks that `fig` does not do."""
    out = []
    axes = data_axes(fig)
    for ax in axes:
        where = ax.get_title() or f"panel {axes.index(ax)}"
        if not ax.get_xlabel():
            out.append(f"{where}: no x label")
        if not ax.get_ylabel():
            out.append(f"{where}: no y label")
        if getattr(ax, "name", "") == "3d" and not ax.get_zlabel():
            out.append(f"{where}: no z label")
        out += _legend_problems(fig, ax)
    for text in _texts(fig):
        why = text_problem(text)
        if why:
            out.append(why)
    if panels and len(axes) >= 2:
        labels = [{t.get_text() for t in ax.texts} | {ax.get_title()} for ax in axes]
        for k, (ax, found) in enumerate(zip(axes, labels, strict=True)):
            tag = f"({chr(ord('a') + k)})"
            if not any(s.startswith(tag) for s in found):
                out.append(f"panel {k} ({ax.get_title()!r}) is not labelled {tag}")
    return out


def assert_clean(fig, panels: bool = True) -> None:
    found = problems(fig, panels)
    assert not found, "\n".join(found)
