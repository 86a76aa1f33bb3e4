"""The config settings of `model: mpoint` (the tube's structure, the refinement study, the equilibrium
search) with their readers and limits, and the memory the multi-start search needs per point."""

from __future__ import annotations

import numpy as np

from hosejax.limits import SizeError
from hosejax.numerics.roots import Search
from hosejax.settings import Setting, got

SCALINGS = ("fixed_h", "fixed_length")
#: the most segments: the Jacobians and the linearization are dense (2(n-1))^2 per start and root, and
#: LAPACK indexes them with 32-bit integers
MAX_SEGMENTS = 20_001
#: the most roots kept per point (the branch dimension; eigenvalues are computed for every one)
MAX_ROOTS = 65_536
SEARCH_FIELDS = (
    Setting("box", "positive", "search equilibria with |x_i| <= box", 12.0),
    Setting("starts", "whole", "Newton starts in the box", 256, minimum=1, bytes_each=64),
    Setting(
        "method", "choice", "how the starts fill the box", "halton", choices=("halton", "grid")
    ),
    Setting("max_iterations", "whole", "Newton iterations per start", 40, minimum=1),
    Setting("ftol", "positive", "converged when max |R| falls below this", 1e-10),
    Setting("xtol", "positive", "two roots closer than this are the same", 1e-6),
    Setting(
        "max_roots",
        "whole",
        "size of the branch dimension (more found: n_equilibria says)",
        16,
        minimum=1,
        maximum=MAX_ROOTS,
        bytes_each=64,
    ),
)


#: the settings of the tube's structure and its equilibrium search (sweeps and fits alike)
STRUCTURE = (
    Setting(
        "mu_closure",
        "choice",
        "pressure multipliers: uniform (4.7) or momentum (2.50)",
        "uniform",
        choices=("uniform", "momentum"),
    ),
    Setting(
        "search",
        "block",
        "the multi-start Newton search for equilibria",
        None,
        fields=SEARCH_FIELDS,
        build=Search,
    ),
)


def _n_segments(reader, path, value, values):
    if values.get("study") == "refinement":
        if not isinstance(value, list) or not value:
            raise reader.error(
                path, f"the refinement study needs a list of segment counts, {got(value)}"
            )
        n_list = tuple(reader.whole((*path, i), v, 2) for i, v in enumerate(value))
        for i, n in enumerate(n_list):
            _check_segments(reader, (*path, i), n)
        if len(set(n_list)) != len(n_list) or list(n_list) != sorted(n_list):
            raise reader.error(path, "the segment counts must be increasing")
        return n_list
    n = reader.whole(path, value, 2)
    _check_segments(reader, path, n)
    return n


def _check_segments(reader, path, n):
    reader.check_count(
        path,
        ".".join(str(p) for p in path),
        n,
        MAX_SEGMENTS,
        "the Jacobians are dense (2(n-1))^2 per Newton start; use fewer segments",
    )


def n_starts(search: Search, dof: int) -> int:
    """How many start points `search.start_points(dof)` makes (the grid method: at least 2 per dof;
    above 2^64 the count is capped there), without making them."""
    if search.method != "grid":
        return search.starts
    per = max(2, int(round(search.starts ** (1.0 / dof))))
    if dof * np.log2(per) > 64:
        return 1 << 64
    return per**dof


def _check_starts(reader, settings) -> None:
    """The start points of the equilibrium search (made once, on the host: (starts, dof) floats)."""
    search = settings["search"]
    d = max((settings["n_segments"], *settings["n_segments_list"])) - 1
    count = n_starts(search, d)
    if search.method == "grid" and count > search.starts:
        if count >= 1 << 64:
            per = max(2, int(round(search.starts ** (1.0 / d))))
            raise reader.size_error(
                ("search", "method"),
                SizeError(
                    f"the grid method puts at least {per} starts on each of the {d:,} dofs, "
                    f"{per}^{d:,} starts in all, more than the 2^64 hosejax allows; use "
                    "search.method: halton (any number of dofs) or fewer segments"
                ),
            )
    reader.check_memory(
        ("search", "method" if count > search.starts else "starts"),
        f"{count:,} Newton starts of {d:,} dofs",
        count * d * 8 * 4,
        "lower search.starts (or n_segments)",
    )


def _study(reader, path, value, values):
    if value != "refinement":
        raise reader.error(path, f"the only study is 'refinement', {got(value)}")
    return value


def _scalings(reader, path, value, values):
    if values.get("study") != "refinement":
        raise reader.error(path, "scalings belong to study: refinement")
    if not isinstance(value, list) or not value or any(v not in SCALINGS for v in value):
        raise reader.error(path, f"expected a list from {', '.join(SCALINGS)}, {got(value)}")
    return tuple(value)


def _search_memory(d: int, search: Search) -> dict[str, int]:
    """Bytes of one point's equilibrium search and stability (`equations.analyze`), by the key that
    sets them: the Newton starts (each with its d x d Jacobian and LU, nine line-search trials) and
    their pairwise distances (starts^2 x d), the eigenvalues of the 2d x 2d linearization per root."""
    s = n_starts(search, d) + 1
    r = search.max_roots
    newton = s * (3 * d * d + 24 * d) * 8
    eigen = r * (4 * d * d * 8 * 4 + 2 * d * 16 * 4)
    terms = {"search.starts": s * s * (d * 16 + 3)}
    terms["search.starts" if s >= d else "n_segments"] += newton
    key = "search.max_roots" if r >= 2 * d else "n_segments"
    terms[key] = terms.get(key, 0) + eigen
    return terms
