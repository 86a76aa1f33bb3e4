"""Figures of a `hosejax fit` output: the loss history, and for data fits the data against the model.
`figures(record, source)` returns them as `{name: Figure}`.

The loss figure marks the step where the fit switches from the optax optimizer to the
Levenberg–Marquardt polish (`lm_start`: read from the record's history, the optimizer's step budget
and tolerance, as `hosejax.inverse.fit.run_fit` writes it). The data figure draws the data with the
fitted model's branches, and the residuals in units of σ (the fit's r_i = (x*_i − x_i)/σ_i)."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from hosejax import drawing as common

__all__ = ["figures", "loss", "data", "lm_start"]

OPTIMIZER_COLOR = common.OKABE_ITO["blue"]
LM_COLOR = common.OKABE_ITO["vermillion"]


def _unit(record: dict, name: str) -> str:
    """The declared unit of parameter `name` of the fit's model ("" if none)."""
    from hosejax.models import parameter_unit

    return parameter_unit(record.get("model", ""), name)


def lm_start(record: dict) -> int | None:
    """The index in `loss_history` of the first Levenberg–Marquardt step (== the number of optimizer
    entries; == len(history) when the polish lowered nothing), or None when the record cannot tell.

    The record says so itself (`optimizer_entries`). A record written before it was stored: `run_fit`
    appends one entry per optimizer iterate, steps 0..`optimizer.steps`, stopping after the first
    entry at or below `optimizer.tol`, then one per accepted LM step (when `polish`), so the split
    follows from those rules unless the optimizer stopped early on a failed solve (then None)."""
    if not record.get("polish", True):
        return None
    if record.get("optimizer_entries") is not None:
        return int(record["optimizer_entries"])
    history = np.asarray(record.get("loss_history", []), float)
    opt = record.get("optimizer") or {}
    if "steps" not in opt:
        return None
    budget = int(opt["steps"]) + 1
    tol = float(opt.get("tol", 0.0) or 0.0)
    reached = np.nonzero(history <= tol)[0]
    n_opt = min(budget, int(reached[0]) + 1) if reached.size else budget
    if n_opt > len(history):  # stopped early on a failed solve: the split is not in the record
        return None
    return n_opt


def loss(record: dict, ax=None):
    """The loss against the iteration, the optimizer's steps and the Levenberg–Marquardt polish told
    apart and the switch marked."""
    own = ax is None
    history = np.asarray(record["loss_history"], float)
    fig, ax = common.new_figure(ax, figsize=(7.2, 4.4))
    steps = np.arange(len(history))
    n_opt = lm_start(record)
    polished = bool(record.get("polish", True))  # without the polish every step is the optimizer's
    split = len(history) if n_opt is None else n_opt
    opt_name = (record.get("optimizer") or {}).get("name", "optimizer")
    good = np.isfinite(history) & (history > 0)
    first = good & (steps < split)
    ax.semilogy(
        steps[first],
        history[first],
        "-",
        lw=1.6,
        color=OPTIMIZER_COLOR,
        label=f"{opt_name} (optax) steps"
        if n_opt is not None or not polished
        else "optimizer and polish steps",
    )
    if n_opt is not None and n_opt < len(history):
        # the polish, joined to the optimizer's last point
        lm = good & (steps >= max(n_opt - 1, 0))
        ax.semilogy(
            steps[lm], history[lm], "o-", ms=4, lw=1.4, color=LM_COLOR, label="Levenberg–Marquardt"
        )
    tol = float((record.get("optimizer") or {}).get("tol", 0.0) or 0.0)
    if tol > 0 and good.any() and history[good].min() <= tol:  # why the optimizer stopped
        ax.axhline(tol, color="0.45", ls="--", lw=0.9, label=f"optimizer tolerance {tol:.0e}")
    if n_opt is not None:
        ax.axvline(n_opt, color="0.3", ls=":", lw=1.2, gid="lm_switch")
        text = (
            f"Levenberg–Marquardt from step {n_opt}"
            if n_opt < len(history)
            else f"no Levenberg–Marquardt step\nlowered the loss after step {n_opt - 1}"
        )
        ax.annotate(
            text,
            xy=(n_opt, 0.97),
            xycoords=("data", "axes fraction"),
            xytext=(-6, 0),
            textcoords="offset points",
            ha="right",
            va="top",
            fontsize=8,
            color="0.2",
        )
    elif polished:
        ax.text(
            0.98,
            0.97,
            "switch to Levenberg–Marquardt not recorded",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
        )
    if good.any():
        last = int(steps[good][-1])
        ax.annotate(
            f"final loss {history[last]:.3g}",
            xy=(last, history[last]),
            xytext=(-8, 10),
            textcoords="offset points",
            ha="right",
            fontsize=8,
        )
    ax.set_xlabel("iteration")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if record.get("data"):
        sigma = "σ" if _has_sigma(record) else "1"
        ax.set_ylabel(
            r"loss $\frac{1}{2}\|r\|^2$,  $r_i = (x^*_i - x_i)/\sigma_i$"
            if sigma == "σ"
            else r"loss $\frac{1}{2}\|r\|^2$,  $r_i = x^*_i - x_i$"
        )
    else:
        ax.set_ylabel(r"loss $\frac{1}{2}\|r\|^2$,  $r_k = a_k - a_k^{\mathrm{target}}$")
    values = ", ".join(
        common.value_text(k, v, unit=_unit(record, k)) for k, v in record["fitted"].items()
    )
    ax.set_title(f"{record['name']}: {record['status']} ({values})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
    return common.finish(fig, own)


def _has_sigma(record: dict) -> bool:
    """Whether a data fit's residuals are in units of a measurement error (the record says so; an
    older record: whether its data file has a `sigma` column, read from its header)."""
    if isinstance(record.get("data"), dict) and "sigma" in record["data"]:
        return bool(record["data"]["sigma"])
    try:
        header, _ = _measured(record, Path(record.get("_source", ".")))
    except (OSError, KeyError, ValueError, IndexError):
        return False
    return "sigma" in header


def _measured(record: dict, source: Path):
    path = Path(record["data"]["file"])
    if not path.exists():
        path = source.parent / path
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    header = [h.strip() for h in rows[0]]
    values = np.asarray([[float(v) for v in r] for r in rows[1:]])
    return header, values


def _model_curves(record: dict, column: str, lo: float, hi: float):
    """Every equilibrium branch of the fitted model along `column` (a one-dof model)."""
    from hosejax.models import MODELS

    model = MODELS[record["model"]]
    grid = np.linspace(lo, hi, 400)
    base = {**record["fixed"], **record["fitted"]}
    rows = [model.equilibria(model.params({**base, column: float(v)}), record)[:, 0] for v in grid]
    return grid, np.asarray(rows)  # (n, branch)


def _one_dof(record: dict) -> bool:
    from hosejax.models import MODELS

    model = MODELS.get(record["model"])
    return model is not None and model.offers("equilibria") and model.residual(record).dof == 1


#: colours of the measured positions (x, or x1, x2, ... of the m-point tube)
POSITION_COLORS = (
    common.OKABE_ITO["blue"],
    common.OKABE_ITO["orange"],
    common.OKABE_ITO["bluish_green"],
    common.OKABE_ITO["reddish_purple"],
    common.OKABE_ITO["sky_blue"],
    common.OKABE_ITO["vermillion"],
)


def data(record: dict, source: Path):
    """(a) The data against the fitted model, (b) the residuals (x* − x)/σ (a data fit; `source` is
    the record's file, whose folder a relative data path is read from)."""
    header, values = _measured(record, source)
    block = record["data"]
    fitted = np.asarray(block["fitted_positions"], float)
    positions = [h for h in header if h == "x" or (h.startswith("x") and h[1:].isdigit())]
    measured = values[:, [header.index(c) for c in positions]]
    sigma = values[:, header.index("sigma")] if "sigma" in header else None
    columns = block["columns"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    ax = axes[0]
    if columns:
        col = columns[0]
        c = values[:, header.index(col)]
        xlabel = common.with_unit(common.symbol(col), _unit(record, col))
    else:
        col, c, xlabel = None, np.arange(len(values), dtype=float), "data row"
    order = np.argsort(c)
    fitted_text = ", ".join(common.value_text(k, v, fmt=".4g") for k, v in record["fitted"].items())
    followed = None  # the model branch the fit followed (a one-dof model): drawn as its curve
    if col is not None and len(columns) == 1 and _one_dof(record):
        grid, curves = _model_curves(record, col, c.min(), c.max())
        gaps = [
            np.nanmax(np.abs(np.interp(c, grid, curves[:, b]) - fitted[:, 0]))
            if np.isfinite(curves[:, b]).all()
            else np.inf
            for b in range(curves.shape[1])
        ]
        if len(gaps) and np.min(gaps) <= 1e-3 * (1 + np.abs(fitted).max()):
            followed = int(np.argmin(gaps))
        others = [b for b in range(curves.shape[1]) if b != followed]
        for n, b in enumerate(others):
            ax.plot(grid, curves[:, b], "-", color="0.65", lw=1,
                    label=f"model at {fitted_text}, other branches" if n == 0 else None)  # fmt: skip
    for k, name in enumerate(positions):
        colour = POSITION_COLORS[k % len(POSITION_COLORS)]
        if followed is not None:
            ax.plot(grid, curves[:, followed], "-", lw=1.8, color=colour,
                    label=f"fitted model at {fitted_text} (followed branch)")  # fmt: skip
        else:
            ax.plot(c[order], fitted[order, k], "-", lw=1.8, color=colour,
                    label=f"fitted {common.symbol(name)} (followed branch)")  # fmt: skip
        if sigma is not None:
            ax.errorbar(
                c,
                measured[:, k],
                yerr=sigma,
                fmt="o",
                ms=4,
                color="black",
                mfc=colour,
                label=f"measured {common.symbol(name)} $\\pm\\sigma$",
            )
        else:
            ax.plot(c, measured[:, k], "o", ms=4, color=colour, mec="black",
                    label=f"measured {common.symbol(name)}")  # fmt: skip
    ax.set_xlabel(xlabel)
    ax.set_ylabel("equilibrium " + ", ".join(common.symbol(p) for p in positions))
    ax.set_title("data and the fitted model", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)

    ax = axes[1]
    scale = sigma[:, None] if sigma is not None else np.ones((len(values), 1))
    resid = (fitted - measured) / scale
    if sigma is not None:
        ax.axhspan(-1.0, 1.0, color=common.OKABE_ITO["sky_blue"], alpha=0.25, lw=0,
                   label=r"$\pm 1\sigma$")  # fmt: skip
    ax.axhline(0.0, color="black", lw=1)
    for k, name in enumerate(positions):
        ax.plot(
            c,
            resid[:, k],
            "o",
            ms=5,
            color=POSITION_COLORS[k % len(POSITION_COLORS)],
            mec="black",
            label=f"residual of {common.symbol(name)}, one per data row",
            gid="residuals",
        )
    ax.set_xlabel(xlabel)
    if sigma is not None:
        ax.set_ylabel(r"residual / $\sigma$:  $(x_{\mathrm{fit}} - x)/\sigma$")
    else:
        ax.set_ylabel(r"residual $x_{\mathrm{fit}} - x$ (no $\sigma$ given: $\sigma = 1$)")
    unc = record.get("uncertainty") or {}
    text = ", ".join(
        common.value_text(k, v, unit=_unit(record, k), error=unc.get(k))
        for k, v in record["fitted"].items()
    )
    rms = block["rms_residual"]
    ax.set_title(
        f"{text}; rms residual {rms:.3g}" + (r" $\sigma$" if sigma is not None else ""),
        fontsize=9,
    )
    if resid.size and np.isfinite(resid).any():
        lim = 1.15 * float(np.nanmax(np.abs(resid)))
        lim = max(lim, 1.5) if sigma is not None else (lim or 1.0)  # in σ units: ±1σ in view
        ax.set_ylim(-lim, lim)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=4)
    common.label_panels(axes)
    return common.finish(fig)


def figures(record: dict, source: Path) -> dict:
    """The figures of the fit record read from `source`, `{name: Figure}`: STEM_loss and, for a data
    fit, STEM_data."""
    stem = Path(source).stem
    out = {f"{stem}_loss": loss({**record, "_source": str(source)})}
    if record.get("data"):
        try:
            out[f"{stem}_data"] = data(record, Path(source))
        except BaseException:
            plt.close(out[f"{stem}_loss"])
            raise
    return out
