"""Two swept axes: equilibrium surfaces (Figs 3.6, 3.7), stability surfaces with the plane Re r = 0
(Figs 3.8, 3.9), and a map of the number of real equilibria with the saddle-node curves. Each function
returns its `Figure`; `ax`, if given, is the panel to draw on (a 3-D one for the surfaces).

What each figure marks, from the result alone (no model is evaluated here):

- equilibrium surfaces: a branch that exists on one side of a saddle-node only is closed up to the
  fold (its mesh ends on the fold curve, at the fold's double root), and the fold curve is drawn in
  3-D where the two branches meet, from the result's fold variables (`fold_<axis>`, `fold_<axis>_x`);
- stability surfaces: the two characteristic roots apart (the larger one, r1, solid; the smaller one,
  r2, lighter and meshed), the curve where r1 crosses the plane Re r = 0 (each branch's stability
  boundary; on the plane and projected on the floor) and, for two branches, the line where their
  surfaces meet because their equilibria meet (Fig 3.9: inside the plane Re r = 0);
- the folds map: a discrete colour bar with exactly the counts that occur.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hosejax import drawing as common
from hosejax.spec import PlotSpec

#: the colour of the line where two stability surfaces meet (Fig 3.9)
MEET_COLOR = common.OKABE_ITO["reddish_purple"]
#: the legend entry of the lines where an equilibrium surface changes stability
EXCHANGE = "stability changes: Re $r_1 = 0$"
#: the line styles of the stability boundaries (Re r1 = 0), by the branch's place in the figure
BOUNDARY_STYLES = ("-", (0, (1, 1.2)), "-.")
#: the legend entry of the stability boundaries projected on the floor
FLOOR = "thin grey: the boundaries projected on the floor"
#: the fill of the folds map, by the number of real roots of the cubic
COUNT_FILLS = ("#f2f2f2", "#cfe2f3", "#fde9c9", "#d9ead3", "#ead1dc", "#fff2cc")


def _grid(result):
    a0, a1 = result.axes
    v0, v1 = result.axis(a0), result.axis(a1)
    X, Y = np.meshgrid(v0, v1, indexing="ij")
    return a0, a1, X, Y


def _tint(color, amount: float) -> tuple:
    """`color` mixed with white (`amount` 0: the colour, 1: white)."""
    rgb = np.asarray(to_rgb(color))
    return tuple(rgb + (1.0 - rgb) * amount)


def value_text(result, name: str, value: float, digits: int = 3) -> str:
    r"""`name = value unit` in mathtext, rounded to `digits` significant digits ("$\rho = 11.8$
    kg/m$^{3}$")."""
    return common.value_text(name, value, common.unit_of(result, name), f".{digits}g")


def _title(result, spec, default: str) -> str:
    text = common.title(result, spec, default)
    return text


def _finish_3d(ax, result, a0, a1, zlabel, azim: float = -128):
    ax.set_xlabel(common.axis_label(a0, result))
    ax.set_ylabel(common.axis_label(a1, result))
    ax.set_zlabel(zlabel)
    ax.view_init(elev=24, azim=azim)


def _view(result, a0, fold) -> float:
    """The azimuth of an equilibrium surface: from the low corner of both axes (Fig 3.6), or from
    the high end of the first axis when the fold curve runs across the second one within less than
    half of the first axis's range (Fig 3.7: the fold and the branches it joins would otherwise be
    hidden behind the upper branch)."""
    if fold is None or fold[0] != a0:
        return -128.0
    v = result.axis(a0)
    f = fold[1][np.isfinite(fold[1])]
    span = (f.max() - f.min()) / (v.max() - v.min()) if f.size and v.max() > v.min() else 1.0
    return -50.0 if span < 0.5 else -128.0


def _strides(X, n: int = 60) -> dict:
    return {"rstride": max(1, X.shape[0] // n), "cstride": max(1, X.shape[1] // n)}


# ---- the fold: closing the surfaces -------------------------------------------------------------


def fold_lines(result):
    """`(fold_axis, values (n_other, n_fold), double roots (n_other, n_fold))` of a two-axis result
    with folds, or None."""
    axis = str(result.attrs.get("fold_axis", "") or "")
    if not axis or f"fold_{axis}" not in result.file or len(result.axes) != 2:
        return None
    folds = np.asarray(result.file[f"fold_{axis}"][...], float)
    name_x = f"fold_{axis}_x"
    fx = np.asarray(result.file[name_x][...], float) if name_x in result.file else None
    if fx is None or folds.ndim != 2:
        return None
    return axis, folds, fx


def close_at_folds(values, Z, folds, fx):
    """A branch's mesh along the fold axis, closed at the folds.

    `values` (n,): the fold axis (ascending); `Z` (n, m): the branch along it (NaN where it does not
    exist), one column per value of the other axis; `folds`, `fx` (m, n_fold): the saddle-node
    values and double roots per column. In a column where the branch exists on one run of grid
    points that ends next to a saddle-node (the fold value lies between the run's end and the next
    grid point), the column is re-sampled from the fold: its first point is the fold (coordinate =
    the fold value, Z = its double root), and the others are spaced evenly in t = sqrt(|u - fold|),
    in which a branch born at a saddle-node is smooth (Z is interpolated linearly in t between the
    fold and the branch's grid values, so every value drawn lies between two computed ones). The
    mesh then ends on the fold curve, without the saw-tooth of grid cells that straddle it, and is
    finest where the branch bends fastest. Returns `(U (n, m), Z (n, m), closed)`, U the mesh's
    coordinates along the fold axis and `closed` the number of columns closed."""
    values = np.asarray(values, float)
    n, m = Z.shape
    U = np.repeat(values[:, None], m, axis=1)
    Z = np.array(Z, float)
    if n < 2 or np.any(np.diff(values) <= 0):
        return U, Z, 0
    closed = 0
    for j in range(m):
        runs = common.true_runs(np.isfinite(Z[:, j]))
        if len(runs) != 1:
            continue
        i0, i1 = runs[0]
        sides = []
        for lo, hi, side in ((i0 - 1, i0, -1), (i1, i1 + 1, 1)):
            if lo < 0 or hi >= n:
                continue
            hits = [
                k
                for k in range(folds.shape[1])
                if values[lo] <= folds[j, k] <= values[hi] and np.isfinite(fx[j, k])
            ]
            if hits:
                sides.append((side, folds[j, hits[0]], fx[j, hits[0]]))
        if len(sides) != 1:  # no fold next to the run, or one on each side: left as computed
            continue
        side, f, zf = sides[0]
        run_u, run_z = values[i0 : i1 + 1], Z[i0 : i1 + 1, j]
        if side > 0:  # the fold above the run: measure t from the fold downwards
            run_u, run_z = run_u[::-1], run_z[::-1]
        t_known = np.concatenate([[0.0], np.sqrt(np.abs(run_u - f))])
        z_known = np.concatenate([[zf], run_z])
        t = np.linspace(0.0, t_known[-1], n)
        u_new, z_new = f - side * t**2, np.interp(t, t_known, z_known)
        u_new[-1], z_new[-1] = run_u[-1], run_z[-1]  # the run's far end, exactly
        if side > 0:
            u_new, z_new = u_new[::-1], z_new[::-1]
        U[:, j], Z[:, j] = u_new, z_new
        closed += 1
    return U, Z, closed


def _double_root_text(fx, sep: str = ", ") -> str:
    """The double root at the folds: "x0 = v" (one value to 2 decimals) or "x0 from a to b"."""
    finite = fx[np.isfinite(fx)]
    if not finite.size:
        return ""
    lo, hi = f"{finite.min():.2f}", f"{finite.max():.2f}"
    return f"{sep}$x_0 = {lo}$" if lo == hi else f"{sep}$x_0$ from {lo} to {hi}"


def _stability_note(result, b: int) -> str:
    """ ", stable" / ", unstable" / ", stable in part" after a branch's name (from `stable`), or ""."""
    if "stable" not in result.file:
        return ""
    flags = np.asarray(result.file["stable"][..., b])
    flags = flags[flags >= 0]
    if not flags.size:
        return ""
    return ", stable" if flags.all() else ", unstable" if not flags.any() else ", stable in part"


def equilibrium_surface(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    x, xlabel = common.equilibria(result)
    branches = common.selected_branches(spec, x.shape[-1])
    fig, ax = common.new_figure_3d(ax, figsize=(8.4, 6.8))
    ax.computed_zorder = False  # drawn in order: the plane, the surfaces, the fold on top
    fold = fold_lines(result) if "dof" not in result.dims("x_eq") else None
    handles, met = [], []
    for z, b in enumerate(sorted(branches, key=lambda b: (b != 0, -b))):
        Zb = x[..., b]
        if not np.isfinite(Zb).any():
            continue
        U, V = X, Y
        if fold is not None and b != 0:
            axis, folds, fx = fold
            if axis == a0:
                U, Zb, closed = close_at_folds(result.axis(a0), Zb, folds, fx)
            else:
                V, Zt, closed = close_at_folds(result.axis(a1), Zb.T, folds, fx)
                V, Zb = V.T, Zt.T
            if closed:
                met.append(b)
        label = common.branch_label(b) + _stability_note(result, b)
        if b == 0:  # x0 = 0: a light plane with a black mesh (the branch's colour)
            style = {"color": _tint(common.color(0), 0.85), "alpha": 0.35, "edgecolor": "0.25"}
            style.update(linewidth=0.3, **_strides(X, 10))
            handles.append((b, Patch(facecolor=style["color"], edgecolor="0.25", label=label)))
        else:
            style = {"color": common.color(b), "alpha": 0.92, "linewidth": 0, **_strides(X)}
            handles.append((b, Patch(facecolor=common.color(b), label=label)))
        ax.plot_surface(U, V, Zb, label=label, shade=b != 0, zorder=1 + z, **style)
    handles = [h for _, h in sorted(handles, key=lambda bh: bh[0])]
    # where a branch changes stability (its larger root crosses Re r = 0), on its surface; a line
    # that another branch's line already draws (an exchange of stability: branch 1 crossing x0 = 0
    # hands it to x0 = 0) is drawn once, at the first branch's values
    if "eig_re" in result.file and "dof" not in result.dims("x_eq"):
        eig = common.read(result, "eig_re")
        v0, v1 = result.axis(a0), result.axis(a1)
        cell = np.array([np.ptp(v0) / max(len(v0) - 1, 1), np.ptp(v1) / max(len(v1) - 1, 1)])
        drawn, owners, lines_of, boxes = [], [], {}, []
        for b in sorted(branches):
            for c in contour_lines(X, Y, eig[..., b, 0]):
                lo, hi = c.min(axis=0) - 1.5 * cell, c.max(axis=0) + 1.5 * cell
                # only another branch's line can be the same exchange; lines far apart are not near
                if any(
                    ob != b and np.all(olo <= hi) and np.all(lo <= ohi) and _near(c, d, cell)
                    for d, (ob, olo, ohi) in zip(drawn, boxes, strict=True)
                ):
                    owners.append(b)
                    continue
                drawn.append(c)
                boxes.append((b, lo, hi))
                owners.append(b)
                lines_of.setdefault(b, []).append(c)
        if drawn:
            names = sorted(set(owners))
            if len(names) == 2 and len(owners) == 2 * len(drawn):
                label = f"branches {names[0]} and {names[1]} exchange stability (Re $r_1 = 0$)"
            else:
                label = f"{EXCHANGE}, branches " + ", ".join(str(b) for b in names)
            k = 0
            for b, lines in lines_of.items():
                for c in lines:
                    (line,) = ax.plot(
                        c[:, 0],
                        c[:, 1],
                        _bilinear(v0, v1, x[..., b], c) if b else np.zeros(len(c)),
                        color="k",
                        lw=2.0,
                        ls=(0, (3, 1.5)),
                        zorder=19,
                        label=label if k == 0 else "_exchange",
                    )
                    line.set_gid(f"exchange_{b}_{k}")
                    k += 1
            handles.append(Line2D([], [], color="k", lw=2.0, ls=(0, (3, 1.5)), label=label))
    if fold is not None and met:
        met.sort()
        axis, folds, fx = fold
        ov = result.axis(a1 if axis == a0 else a0)
        pair = " and ".join(str(b) for b in met)
        label = f"saddle-node curve: branches {pair} meet" + _double_root_text(fx, ",\n")
        for k in range(folds.shape[1]):
            f, fz = folds[:, k], fx[:, k]
            if not np.isfinite(f).any():
                continue
            xs, ys = (f, ov) if axis == a0 else (ov, f)
            (line,) = ax.plot(
                xs,
                ys,
                fz,
                color=common.FOLD_COLOR,
                lw=2.6,
                zorder=20,
                label=label if k == 0 else "_fold",
            )
            line.set_gid(f"fold_{axis}_{k}")
        handles.append(Line2D([], [], color=common.FOLD_COLOR, lw=2.6, label=label))
    _finish_3d(ax, result, a0, a1, xlabel, _view(result, a0, fold))
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(-0.02, 1.0))
    ax.set_title(
        f"{_title(result, spec, 'equilibrium surfaces')}\n{common.params_text(result, fmt='.3g')}",
        fontsize=9,
    )
    return common.finish(fig, own)


# ---- stability surfaces ---------------------------------------------------------------------------


def contour_lines(X, Y, Z, level: float = 0.0) -> list[np.ndarray]:
    """The curves where `Z` (on the mesh X, Y) crosses `level`: a list of (n, 2) arrays of (x, y),
    by linear interpolation on the grid cells (NaN cells left out)."""
    import contourpy

    Zm = np.ma.masked_invalid(np.asarray(Z, float))
    if Zm.ndim != 2 or min(Zm.shape) < 2 or Zm.count() < 4:  # no cell to cross
        return []
    gen = contourpy.contour_generator(
        np.asarray(X, float), np.asarray(Y, float), Zm, line_type=contourpy.LineType.Separate
    )
    return [np.asarray(c, float) for c in gen.lines(level) if len(c) >= 2]


def _near(a: np.ndarray, b: np.ndarray, cell: np.ndarray) -> bool:
    """Do the curves `a` and `b` ((n, 2) points) run within a grid cell of each other (most points
    of `a` within one cell of a point of `b`)?"""
    d = np.abs(a[:, None, :] - b[None, :: max(1, len(b) // 400), :]) / cell
    return bool(np.mean(d.max(axis=-1).min(axis=1) <= 1.5) > 0.9)


def _bilinear(v0, v1, Z, pts: np.ndarray) -> np.ndarray:
    """Z (on the ascending grid v0 x v1) at the points (n, 2), linearly in each direction (NaN
    outside the grid or next to a NaN value)."""
    v0, v1, Z = np.asarray(v0, float), np.asarray(v1, float), np.asarray(Z, float)
    px, py = np.asarray(pts, float)[:, 0], np.asarray(pts, float)[:, 1]
    i = np.clip(np.searchsorted(v0, px) - 1, 0, len(v0) - 2)
    j = np.clip(np.searchsorted(v1, py) - 1, 0, len(v1) - 2)
    tx = (px - v0[i]) / (v0[i + 1] - v0[i])
    ty = (py - v1[j]) / (v1[j + 1] - v1[j])
    out = (
        Z[i, j] * (1 - tx) * (1 - ty)
        + Z[i + 1, j] * tx * (1 - ty)
        + Z[i, j + 1] * (1 - tx) * ty
        + Z[i + 1, j + 1] * tx * ty
    )
    outside = (tx < -1e-9) | (tx > 1 + 1e-9) | (ty < -1e-9) | (ty > 1 + 1e-9)
    return np.where(outside, np.nan, out)


def _root_label(b: int, m: int, n_modes: int = 2) -> str:
    """The legend entry of a branch's m-th characteristic root (by descending real part)."""
    if n_modes == 2:
        which = "larger root $r_1$" if m == 0 else "smaller root $r_2$"
    else:
        which = "larger root $r_1$" if m == 0 else f"smaller root $r_{{{m + 1}}}$"
    return f"{common.branch_label(b)}: Re of the {which}"


def stability_surface(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    v0, v1 = result.axis(a0), result.axis(a1)
    eig = common.read(result, "eig_re")
    branches = common.selected_branches(spec, eig.shape[-2])
    fig, ax = common.new_figure_3d(ax, figsize=(8.4, 8.0))
    ax.computed_zorder = False
    values = [eig[..., b, :][np.isfinite(eig[..., b, :])] for b in branches]
    allv = np.concatenate(values) if values else np.zeros(1)
    allv = allv if allv.size else np.zeros(1)
    lo, hi = np.percentile(allv, [1, 99])
    zlo, zhi = min(lo, -0.1 * abs(hi)), max(hi, 0.1 * abs(lo))
    handles = []
    # the smaller roots first (under), the plane, then the larger roots and the marked curves
    for m in range(eig.shape[-1] - 1, -1, -1):
        for b in branches:
            Zb = np.where((eig[..., b, m] >= zlo) & (eig[..., b, m] <= zhi), eig[..., b, m], np.nan)
            if not np.isfinite(Zb).any():
                continue
            label = _root_label(b, m, eig.shape[-1])
            if m == 0:
                face = common.color(b) if b else "0.3"
                style = {"color": face, "alpha": 0.8, "linewidth": 0, **_strides(X)}
                handles.append(Patch(facecolor=face, alpha=0.8, label=label))
            else:  # the smaller root: lighter, with a mesh of the branch's colour
                face = _tint(common.color(b), 0.8)
                style = {"color": face, "alpha": 0.6, "edgecolor": common.color(b)}
                style.update(linewidth=0.35, **_strides(X, 25))
                handles.append(
                    Patch(facecolor=face, edgecolor=common.color(b), hatch="++", label=label)
                )
            ax.plot_surface(X, Y, Zb, label=label, zorder=2 + 4 * (1 - m) + b, **style)
        if m == 1 or eig.shape[-1] == 1:
            plane = r"the plane Re $r = 0$"
            ax.plot_surface(
                X,
                Y,
                np.zeros_like(X),
                color="0.75",
                alpha=0.3,
                edgecolor="0.5",
                linewidth=0.3,
                label=plane,
                zorder=1,
                **_strides(X, 12),
            )
            handles.insert(0, Patch(facecolor="0.75", edgecolor="0.5", alpha=0.5, label=plane))
    # where each branch's larger root crosses Re r = 0: its stability boundary, on the plane (black,
    # one line style per branch) and projected on the floor (thin, the same style)
    floor = False
    for n, b in enumerate(branches):
        lines = contour_lines(X, Y, eig[..., b, 0])
        label = f"Re $r_1 = 0$: stability boundary of {common.branch_label(b)}"
        ls = BOUNDARY_STYLES[n % len(BOUNDARY_STYLES)]
        for k, c in enumerate(lines):
            (line,) = ax.plot(
                c[:, 0],
                c[:, 1],
                np.zeros(len(c)),
                color="k",
                lw=2.4,
                ls=ls,
                zorder=30,
                label=label if k == 0 else "_boundary",
            )
            line.set_gid(f"crossing_{b}")
            ax.plot(
                c[:, 0],
                c[:, 1],
                np.full(len(c), zlo),
                color="0.35",
                lw=1.1,
                ls=ls,
                zorder=0,
                label=FLOOR if (k == 0 and not floor) else "_floor",
            )
        if lines:
            handles.append(Line2D([], [], color="k", lw=2.4, ls=ls, label=label))
            floor = True
    if floor:
        handles.append(Line2D([], [], color="0.35", lw=1.1, label=FLOOR))
    # where two branches meet, their surfaces meet (Fig 3.9: inside the plane Re r = 0, where
    # branch 1 crosses x0 = 0): the line where their equilibria are equal, at the Re r1 the grid
    # interpolates there, or on the plane when that is within 2% of the z range of 0
    if "x_eq" in result.file and "dof" not in result.dims("x_eq") and len(branches) >= 2:
        x = common.read(result, "x_eq")
        for i, b in enumerate(branches):
            for c in branches[i + 1 :]:
                lines = contour_lines(X, Y, x[..., b] - x[..., c])
                if not lines:
                    continue
                zs = [_bilinear(v0, v1, eig[..., c, 0], seg) for seg in lines]
                finite = np.concatenate(zs)
                finite = finite[np.isfinite(finite)]
                on_plane = finite.size and np.median(np.abs(finite)) < 0.02 * (zhi - zlo)
                where = "inside the plane Re $r = 0$" if on_plane else "(at their Re $r_1$)"
                label = f"the surfaces meet {where}:\nbranches {b} and {c} meet" + (
                    f" (branch {c} crosses $x_0 = 0$)" if b == 0 else ""
                )
                for k, (seg, z) in enumerate(zip(lines, zs, strict=True)):
                    (line,) = ax.plot(
                        seg[:, 0],
                        seg[:, 1],
                        np.zeros(len(seg)) if on_plane else z,
                        color=MEET_COLOR,
                        lw=3.0,
                        ls=(0, (4, 2)),
                        zorder=40,
                        label=label if k == 0 else "_meet",
                    )
                    line.set_gid(f"meet_{b}_{c}")
                handles.append(
                    Line2D([], [], color=MEET_COLOR, lw=3.0, ls=(0, (4, 2)), label=label)
                )
    ax.set_zlim(zlo, zhi)
    _finish_3d(ax, result, a0, a1, "Re $r$")

    def rank(handle) -> int:  # the plane, the larger roots, the smaller ones, the marked curves
        text = handle.get_label()
        return (
            0
            if text.startswith("the plane")
            else 1
            if "larger" in text
            else 2 + ("smaller" not in text)
        )

    handles.sort(key=rank)
    ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=2)
    ax.set_title(
        f"{_title(result, spec, 'stability surfaces')}\n"
        "a branch is stable where both its roots lie below the plane Re $r = 0$",
        fontsize=9,
    )
    return common.finish(fig, own)


# ---- the folds map ----------------------------------------------------------------------------------


def fold_map(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    x, _ = common.equilibria(result)
    n_real = np.isfinite(x[..., 1:]).sum(axis=-1)
    fold_axis = str(result.attrs["fold_axis"])
    other = a1 if fold_axis == a0 else a0
    folds = common.read(result, f"fold_{fold_axis}")  # (other, fold)
    ov = result.axis(other)
    fig, ax = common.new_figure(ax, figsize=(7, 5.4))
    # a discrete colour bar with the counts that occur, and only those
    cmap, norm, present = common.count_scale(n_real, COUNT_FILLS)
    mesh = ax.pcolormesh(X, Y, n_real, shading="nearest", cmap=cmap, norm=norm)
    cbar = fig.colorbar(mesh, ax=ax, ticks=present)
    cbar.ax.set_yticklabels([str(int(k)) for k in present])
    cbar.ax.minorticks_off()
    cbar.set_label("number of real roots of the cubic (3.45)\n(besides $x_0 = 0$)")
    line = None
    name_x = f"fold_{fold_axis}_x"
    fx = common.read(result, name_x) if name_x in result.file else np.full_like(folds, np.nan)
    fold_label = (
        "saddle-node curve"
        + _double_root_text(fx, " (at ")
        + (")" if np.isfinite(fx).any() else "")
    )
    for k in range(folds.shape[-1]):
        f = folds[:, k]
        xs, ys = (f, ov) if fold_axis == a0 else (ov, f)
        (line,) = ax.plot(xs, ys, "-", color="k", lw=1.8, label=fold_label if k == 0 else "_fold")
        line.set_gid(f"fold_{fold_axis}_{k}")
        if k == 0:
            first = line
    line = first if line is not None else None
    ax.set_xlabel(common.axis_label(a0, result))
    ax.set_ylabel(common.axis_label(a1, result))
    if line is None:
        xs = ys = np.zeros(0)
    else:
        xs, ys = (np.asarray(a, float) for a in (line.get_xdata(), line.get_ydata()))
    ok = np.isfinite(xs) & np.isfinite(ys)
    if ok.any():  # the map fills the panel: the curve is named beside it, not in a legend
        mid = np.flatnonzero(ok)[ok.sum() // 2]
        frac = (xs[mid] - X.min()) / (np.ptp(X) or 1.0)  # the text on the other side, at the top
        ax.annotate(
            fold_label.replace(" (at", "\n(at"),
            (xs[mid], ys[mid]),
            xytext=(0.28 if frac >= 0.5 else 0.72, 0.86),
            textcoords="axes fraction",
            ha="center",
            fontsize=8,
            arrowprops={"arrowstyle": "->", "color": "k", "lw": 0.8},
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.6", "alpha": 0.9},
        )
    symbol = common.SYMBOLS.get(fold_axis, fold_axis)
    ax.set_title(
        f"{_title(result, spec, 'folds')}\nsaddle-node curves along {symbol}",
        fontsize=9,
        loc="left",
    )
    return common.finish(fig, own)
