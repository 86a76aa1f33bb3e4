"""Reports of the m-point tube at one parameter point (what `hosejax point --model mpoint` prints): every
equilibrium the multi-start Newton search finds in the box, with its residual and the eigenvalues of
its linearization; and the checks of the point options (segment count, closure, search) that turn them
into the tube's structure and search."""

from __future__ import annotations

import logging
import math

import numpy as np

from hosejax.errors import UserError

__all__ = ["OptionError", "from_options", "point", "format_point", "json_number"]

#: the point options' defaults (as `MPoint.point_options` declares them)
DEFAULTS = {
    "n_segments": None,
    "mu_closure": "uniform",
    "starts": 256,
    "box": 12.0,
    "max_roots": 64,
}
_ANALYZE: dict = {}  # compiled analyses, by structure and search
LOGGER = logging.getLogger(__name__)


class OptionError(UserError, ValueError):
    """Point options that do not describe an m-point tube and a search (exit code 2)."""


def json_number(v):
    """A float for JSON: None where it is not finite."""
    v = float(v)
    return v if math.isfinite(v) else None


def _options(options) -> dict:
    """`options` (a mapping of the point options; None values for the ones not given) with defaults."""
    given = {k: v for k, v in dict(options or {}).items() if v is not None}
    return {**DEFAULTS, **given}


def from_options(options):
    """The tube structure (`equations.MPoint`) and the `Search` the point options describe.

    Raises `OptionError` (a `UserError`) naming the flag to fix: a missing or too small segment count,
    fewer than one start or root, or a box that is not a positive number."""
    from hosejax.models.mpoint.equations import MPoint
    from hosejax.numerics.roots import Search

    o = _options(options)
    n = o["n_segments"]
    if n is None:
        raise OptionError("--model mpoint needs --n-segments N (a whole number >= 2)")
    if n < 2:
        raise OptionError(f"--n-segments must be at least 2 (got {n})")
    if o["starts"] < 1 or o["max_roots"] < 1:
        raise OptionError("--starts and --max-roots must be at least 1")
    box = float(o["box"])
    if not (math.isfinite(box) and box > 0):
        raise OptionError(f"--box must be a positive number (got {o['box']})")
    if o["mu_closure"] not in ("uniform", "momentum"):
        raise OptionError(f"--mu-closure must be uniform or momentum (got {o['mu_closure']!r})")
    search = Search(box=box, starts=int(o["starts"]), max_roots=int(o["max_roots"]))
    return MPoint(int(n), o["mu_closure"]), search


def _analyze(structure, search, p) -> dict:
    import jax
    import jax.numpy as jnp

    from hosejax.models.mpoint import equations as mpoint

    key = (structure, search)
    LOGGER.info(
        "m-point search: %s Newton starts in %d dofs%s",
        f"{search.starts:,}",
        structure.dof,
        "" if key in _ANALYZE else " (compiling it first)",
    )
    if key not in _ANALYZE:
        starts = jnp.asarray(search.start_points(structure.dof))
        _ANALYZE[key] = jax.jit(lambda q: mpoint.analyze(structure, q, starts, search))
    return jax.tree.map(np.asarray, _ANALYZE[key](p))


def point(p, options) -> dict:
    """Every equilibrium found at `p` (sorted by x) with its stability, residual |R| and eigenvalues,
    and what the search did: the JSON record of `hosejax point --model mpoint --json`.

    `options`: the point options (`n_segments`, `mu_closure`, `starts`, `box`, `max_roots`)."""
    structure, search = from_options(options)
    a = _analyze(structure, search, p)
    rows = []
    for b in range(len(a["x"])):
        if a["stable"][b] < 0:
            continue
        rows.append(
            {
                "x": [float(v) for v in a["x"][b]],
                "branch": b,
                "stable": bool(a["stable"][b] == 1),
                "residual": float(a["residual"][b]),
                "eigenvalues": [
                    [json_number(a["eig_re"][b, m]), json_number(a["eig_im"][b, m])]
                    for m in range(a["eig_re"].shape[1])
                ],
            }
        )
    rows.sort(key=lambda r: (r["x"], r["branch"]))
    return {
        "model": "mpoint",
        "n_segments": structure.n_segments,
        "mu_closure": structure.mu_closure,
        "params": p.to_dict(),
        "search": {
            "box": search.box,
            "starts": search.starts,
            "converged": int(a["converged"]),
            "found": int(a["count"]),
            "reported": len(rows),
        },
        "equilibria": rows,
    }


def params_line(params: dict, skip: str | None = None) -> str:
    return " ".join(f"{k}={v:g}" for k, v in params.items() if k != skip)


def format_point(result: dict) -> str:
    """The record of `point` as the table `hosejax point --model mpoint` prints."""
    found = result["search"]
    lines = [
        f"{result['n_segments']}-segment tube (4.9), mu closure {result['mu_closure']}: equilibria in "
        f"|x_i| <= {found['box']:g} and their stability ({found['found']} found, "
        f"{found['converged']} of {found['starts'] + 1} Newton starts converged)",
        f"parameters: {params_line(result['params'])}",
    ]
    for row in result["equilibria"]:
        lead = max(row["eigenvalues"], key=lambda e: -math.inf if e[0] is None else e[0])
        xs = ", ".join(f"{v:.6g}" for v in row["x"])
        lines.append(
            f"  branch {row['branch']:>3}  {'stable  ' if row['stable'] else 'unstable'}  "
            f"x = ({xs})  leading eigenvalue {lead[0]:.5g} {'+' if (lead[1] or 0) >= 0 else '-'} "
            f"{abs(lead[1] or 0):.5g}i  |R| = {row['residual']:.1e}"
        )
    return "\n".join(lines)
