"""The output file of `hosejax fit`: `write_fit` writes a fit's record (what was fitted, how well, with
what config and versions) as YAML; `read_fit` reads one back (`hosejax plot` of a fit)."""

from __future__ import annotations

import dataclasses
import datetime
from pathlib import Path

import jax
import numpy as np
import yaml

from hosejax.inverse.config import FitConfig
from hosejax.inverse.fit import FitResult
from hosejax.models import MODELS

__all__ = ["write_fit", "read_fit"]


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_fit(cfg: FitConfig, result: FitResult, out: Path) -> Path:
    """The fit's YAML file, written under a temporary name and renamed into place."""
    from hosejax import __version__
    from hosejax.h5files import atomic_write, git_commit

    out = Path(out)
    record = {
        "hosejax_kind": "fit",
        "name": cfg.name,
        "model": cfg.model,
        **MODELS[cfg.model].describe_options(cfg),
        "status": result.status,
        "message": result.message,
        "fitted": result.fitted,
        **(
            {"uncertainty": result.uncertainty, "correlation": result.correlation}
            if result.uncertainty
            else {}
        ),
        "free": {f.name: {"init": f.init, "min": f.lo, "max": f.hi} for f in cfg.free},
        "fixed": {
            k: v
            for k, v in cfg.params.items()
            if k not in result.fitted
            and k not in {t.axis for t in cfg.targets}
            and (cfg.data is None or k not in cfg.data.columns)
        },
        **({"targets": result.targets} if result.targets else {}),
        **({"data": result.data} if result.data else {}),
        "optimizer": dataclasses.asdict(cfg.optimizer),
        "polish": cfg.polish,
        "steps": result.steps,
        "optimizer_entries": result.optimizer_entries,  # the polish's entries of loss_history follow
        "loss_history": result.loss_history,
        "elapsed_s": round(result.elapsed_s, 3),
        "hosejax_version": __version__,
        "jax_version": jax.__version__,
        "git_commit": git_commit(),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "config": cfg.source,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump(_plain(record), sort_keys=False, width=100)
    return atomic_write(out, text.encode())


def read_fit(path: Path) -> dict | None:
    """The record of a fit output file, or None if `path` is not one."""
    path = Path(path)
    if path.suffix not in (".yaml", ".yml") or not path.exists():
        return None
    try:
        record = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, OSError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) and record.get("hosejax_kind") == "fit" else None
