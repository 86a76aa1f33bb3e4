"""Figures of an articulated-pipe sweep: the critical flow velocity u_cf against the first axis (β, say),
one line per value of the second (γ, say), with every stability crossing marked; the late limit cycles;
the u_cf map. Each function returns its `Figure` (`ax`, if given, is the panel to draw on)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common
from hosejax.drawing import PlotError


def is_articulated(result) -> bool:
    return result.attrs.get("model") == "articulated"


def figure(result, ax=None):
    own = ax is None
    if "critical_flow" not in result.compute:
        raise PlotError(
            f"{result.path}: no critical_flow in this sweep; add it to compute to plot u_cf"
        )
    axes = result.axes
    if not axes:
        raise PlotError(f"{result.path}: a single point; sweep an axis (e.g. beta) to plot u_cf")
    x = result.axis(axes[0])
    u_cf = np.asarray(result.file["u_cf"][...])
    cu = np.asarray(result.file["crossing_u"][...])
    cdest = np.asarray(result.file["crossing_destabilizing"][...])
    # keep the first axis and, if present, the second; the others at their first value
    index = tuple(slice(None) if i < 2 else 0 for i in range(len(axes)))
    u_cf, cu, cdest = u_cf[index], cu[index], cdest[index]
    if u_cf.ndim == 1:
        u_cf, cu, cdest = u_cf[:, None], cu[:, None], cdest[:, None]
        labels = [""]
    else:
        second = result.axis(axes[1])
        labels = [f"{axes[1]} = {v:g}" for v in second]
    fig, ax = common.new_figure(ax, figsize=(7, 4.8))
    for j, label in enumerate(labels[:8]):
        color = common.BRANCH_COLORS[j % len(common.BRANCH_COLORS)]
        (line,) = ax.plot(x, u_cf[:, j], "-", lw=1.6, color=color, label=label or "u_cf")
        for k in range(cu.shape[-1]):
            gain = cdest[:, j, k] == 1
            lose = cdest[:, j, k] == 0
            ax.plot(x[gain], cu[gain, j, k], "o", ms=3, color=line.get_color())
            ax.plot(x[lose], cu[lose, j, k], "x", ms=4, color=line.get_color())
    ax.set_xlabel(axes[0])
    ax.set_ylabel("u (o: loses stability, x: regains it); line: u_cf")
    name = result.attrs.get("name", "")
    ax.set_title(f"{name}: critical flow velocity of the articulated pipe", fontsize=10)
    ax.grid(True, alpha=0.3)
    if labels[0]:
        ax.legend(fontsize=8)
    return common.finish(fig, own)


def limit_cycles(result):
    """Amplitude and frequency of the late nonlinear motion against the first axis (u, say), and the
    free end's motion Y_L(τ) at a few points."""
    axes = result.axes
    if not axes:
        raise PlotError(f"{result.path}: a single point; sweep u to plot limit cycles against it")
    x = result.axis(axes[0])
    index = tuple(slice(None) if i == 0 else 0 for i in range(len(axes)))
    amp = np.asarray(result.file["lc_amplitude"][...])[index]
    omega = np.asarray(result.file["lc_omega"][...])[index]
    settled = np.asarray(result.file["lc_settled"][...])[index] == 1
    tip = np.asarray(result.file["lc_tip"][...])[index]
    t = np.asarray(result.file["lc_t"][...])
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 4.2))
    a1.plot(x, amp, "-", color="0.6")
    a1.plot(x[settled], amp[settled], "o", label="limit cycle")
    a1.plot(x[~settled], amp[~settled], "x", label="not settled (decaying or growing)")
    a1.set_xlabel(axes[0])
    a1.set_ylabel("amplitude max |Y_L| / L")
    a2.plot(x[settled], omega[settled], "o-", label="nonlinear frequency")
    a2.set_xlabel(axes[0])
    a2.set_ylabel("frequency omega")
    if "critical_flow" in result.compute:
        u_cf = float(np.asarray(result.file["u_cf"][...])[index][0])
        w_cf = float(np.asarray(result.file["u_cf_omega"][...])[index][0])
        if np.isfinite(u_cf):
            a1.axvline(u_cf, color="k", ls="--", lw=1, label=f"u_cf = {u_cf:.4f}")
            a2.plot([u_cf], [w_cf], "k*", ms=10, label=f"linear flutter omega = {w_cf:.4f}")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    last = t >= t[-1] * 0.9  # the last tenth of the run
    for k in np.linspace(0, len(x) - 1, min(3, len(x))).astype(int):
        a3.plot(t[last], tip[k][last], lw=0.9, label=f"{axes[0]} = {x[k]:.4g}")
    a3.set_xlabel("time tau")
    a3.set_ylabel("free end Y_L / L")
    a3.legend(fontsize=8)
    fig.suptitle(f"{result.attrs.get('name', '')}: the flapping pipe past its flutter boundary")
    return common.finish(fig)


def stability_map(result, ax=None):
    """u_cf over the first two axes (a (beta, gamma) map, say) as a colour map, types hatched."""
    axes = result.axes
    x, y = result.axis(axes[0]), result.axis(axes[1])
    index = tuple(slice(None) if i < 2 else 0 for i in range(len(axes)))
    u_cf = np.asarray(result.file["u_cf"][...])[index]
    kind = np.asarray(result.file["u_cf_type"][...])[index]
    own = ax is None
    fig, ax = common.new_figure(ax, figsize=(7, 5))
    mesh = ax.pcolormesh(x, y, u_cf.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="critical flow velocity u_cf")
    div = kind.T == 2
    if div.any():
        X, Y = np.meshgrid(x, y)
        ax.plot(X[div], Y[div], "w+", ms=5, label="divergence (else flutter)")
        ax.legend(fontsize=8)
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    ax.set_title(f"{result.attrs.get('name', '')}: u_cf over ({axes[0]}, {axes[1]})", fontsize=10)
    return common.finish(fig, own)


def figures(result) -> dict:
    """Every figure of a pipe sweep, `{name: Figure}`: limit cycles, u_cf against the first axis, the
    2-D map."""
    name = str(result.attrs.get("name", result.path.stem))
    if "limit_cycle" not in result.compute and "critical_flow" not in result.compute:
        raise PlotError(f"{result.path}: plots need critical_flow or limit_cycle in compute")
    out = {}
    try:
        if "limit_cycle" in result.compute:
            out[f"{name}_limit_cycle"] = limit_cycles(result)
        if "critical_flow" in result.compute and (result.axes[:1] != ["u"] or not out):
            out[name] = figure(result)
            if len(result.axes) >= 2 and min(len(result.axis(a)) for a in result.axes[:2]) >= 4:
                out[f"{name}_map"] = stability_map(result)
    except BaseException:
        for fig in out.values():
            plt.close(fig)
        raise
    return out
