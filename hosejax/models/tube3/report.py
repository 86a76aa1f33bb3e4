"""Reports of the 3-point tube at one parameter point: its equilibria and their stability (what
`hosejax point` prints), and every real equilibrium for the fits' branch assignment."""

from __future__ import annotations

import math

import numpy as np

from hosejax.models.tube3 import equations as tube3

__all__ = ["point", "format_point", "equilibria", "json_number", "fmt", "fmt_root"]

_ANALYZE: dict = {}  # the compiled analysis (one per process)


def json_number(v):
    """A float for JSON: None where it is not finite."""
    v = float(v)
    return v if math.isfinite(v) else None


def fmt(v, width=14) -> str:
    v = float(v)
    text = f"{v:.10g}" if math.isfinite(v) else "nan"
    return text.rjust(width)


def fmt_root(re, im) -> str:
    if not (math.isfinite(re) and math.isfinite(im)):
        return "inf (singular)".rjust(30)
    if im == 0:
        return f"{re:.8g}".rjust(30)
    sign = "+" if im >= 0 else "-"
    return f"{re:.8g} {sign} {abs(im):.8g}i".rjust(30)


def _analyze(p):
    import jax

    if "analyze" not in _ANALYZE:
        _ANALYZE["analyze"] = jax.jit(tube3.analyze)
    return jax.tree.map(np.asarray, _ANALYZE["analyze"](p))


def point(p) -> dict:
    """The real equilibria at `p` (ascending x) with their stability, type and roots of (3.50)."""
    from hosejax.numerics.stability import classify

    an = _analyze(p)
    rows = []
    for b in range(tube3.N_BRANCHES):
        if an.stable[b] < 0:
            continue
        roots = an.eig_re[b] + 1j * an.eig_im[b]
        rows.append(
            {
                "x": float(an.x[b]),
                "branch": b,
                "stable": bool(an.stable[b] == 1),
                "type": classify(roots),
                "eigenvalues": [
                    [json_number(an.eig_re[b, m]), json_number(an.eig_im[b, m])]
                    for m in range(tube3.N_MODES)
                ],
            }
        )
    rows.sort(key=lambda r: (r["x"], r["branch"]))
    return {"model": "tube3", "params": p.to_dict(), "equilibria": rows}


def params_line(params: dict, skip: str | None = None) -> str:
    return " ".join(f"{k}={v:g}" for k, v in params.items() if k != skip)


def format_point(result: dict) -> str:
    lines = [
        "3-point stretching tube, eq. (3.38): equilibria and linear stability (3.50)",
        f"parameters: {params_line(result['params'])}",
        f"{'x_eq':>14}  {'branch':>6}  {'stable':>6}  {'type':<15}{'r1':>30}{'r2':>30}",
    ]
    for row in result["equilibria"]:
        (r1, i1), (r2, i2) = (
            (float("nan") if v is None else v for v in pair) for pair in row["eigenvalues"]
        )
        lines.append(
            f"{fmt(row['x'])}  {row['branch']:>6}  {'yes' if row['stable'] else 'no':>6}  "
            f"{row['type']:<15}{fmt_root(r1, i1)}{fmt_root(r2, i2)}"
        )
    return "\n".join(lines)


def equilibria(p) -> np.ndarray:
    """Every real equilibrium at `p`: (4, 1), NaN rows where a branch does not exist."""
    import jax

    if "x" not in _ANALYZE:
        _ANALYZE["x"] = jax.jit(lambda q: tube3.analyze(q).x)
    return np.asarray(_ANALYZE["x"](p), np.float64).reshape(-1, 1)
