"""Figures of a `hosejax fit` output: the loss history, and for data fits the data against the model.
`figures(record, source)` returns them as `{name: Figure}`."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common

__all__ = ["figures", "loss", "data"]


def loss(record: dict, ax=None):
    """The loss against the iteration."""
    own = ax is None
    history = np.asarray(record["loss_history"], float)
    fig, ax = common.new_figure(ax, figsize=(6, 4))
    steps = np.arange(len(history))
    positive = history > 0
    ax.semilogy(steps[positive], history[positive], "-", lw=1.5)
    ax.set_xlabel("iteration (optimizer steps, then Levenberg-Marquardt steps)")
    ax.set_ylabel(r"loss $\frac{1}{2}\|r\|^2$")
    values = ", ".join(f"{k} = {v:.6g}" for k, v in record["fitted"].items())
    ax.set_title(f"{record['name']}: {record['status']} ({values})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    return common.finish(fig, own)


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


def data(record: dict, source: Path):
    """The data against the fitted model, and measured against fitted (a data fit; `source` is the
    record's file, whose folder a relative data path is read from)."""
    header, values = _measured(record, source)
    block = record["data"]
    fitted = np.asarray(block["fitted_positions"], float)
    positions = [h for h in header if h == "x" or (h.startswith("x") and h[1:].isdigit())]
    measured = values[:, [header.index(c) for c in positions]]
    sigma = values[:, header.index("sigma")] if "sigma" in header else None
    columns = block["columns"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    if len(columns) >= 1:
        col = columns[0]
        c = values[:, header.index(col)]
        order = np.argsort(c)
        if len(columns) == 1 and _one_dof(record):
            grid, curves = _model_curves(record, col, c.min(), c.max())
            for b in range(curves.shape[1]):
                ax.plot(
                    grid,
                    curves[:, b],
                    "-",
                    color="0.6",
                    lw=1,
                    label="model (every branch)" if b == 0 else None,
                )
        for k, name in enumerate(positions):
            ax.plot(c[order], fitted[order, k], "-", lw=1.5, label=f"fitted {name}")
            if sigma is not None:
                ax.errorbar(c, measured[:, k], yerr=sigma, fmt="o", ms=4, label=f"measured {name}")
            else:
                ax.plot(c, measured[:, k], "o", ms=4, label=f"measured {name}")
        ax.set_xlabel(col)
        ax.set_ylabel("equilibrium x")
        ax.legend(fontsize=8)
    ax.set_title("data and the fitted model", fontsize=9)
    ax = axes[1]
    ax.plot(measured.ravel(), fitted.ravel(), "o", ms=4)
    lim = [min(measured.min(), fitted.min()), max(measured.max(), fitted.max())]
    ax.plot(lim, lim, "k--", lw=1)
    ax.set_xlabel("measured")
    ax.set_ylabel("fitted model")
    unc = record.get("uncertainty") or {}
    text = ", ".join(
        f"{k} = {v:.6g} ± {unc[k]:.2g}" if k in unc else f"{k} = {v:.6g}"
        for k, v in record["fitted"].items()
    )
    ax.set_title(f"{text}; rms residual {block['rms_residual']:.2e}", fontsize=9)
    return common.finish(fig)


def figures(record: dict, source: Path) -> dict:
    """The figures of the fit record read from `source`, `{name: Figure}`: STEM_loss and, for a data
    fit, STEM_data."""
    stem = Path(source).stem
    out = {f"{stem}_loss": loss(record)}
    if record.get("data"):
        try:
            out[f"{stem}_data"] = data(record, Path(source))
        except BaseException:
            plt.close(out[f"{stem}_loss"])
            raise
    return out
