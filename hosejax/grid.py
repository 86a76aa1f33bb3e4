"""Grids: flat point indices, chunks of them, and the hyperslabs a flat range covers.

The grid of a sweep is the outer product of its axes, outermost first (C order). The engine cuts the
flattened grid into chunks of consecutive flat indices; `flat_range_slabs` turns such a range into the
few rectangular blocks of the N-D arrays it covers, so every chunk is written with plain slicing.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["flat_range_slabs", "points", "points_at", "n_chunks", "chunk_range"]


def flat_range_slabs(shape: tuple[int, ...], start: int, stop: int):
    """The blocks covered by flat C-order indices [start, stop) of an array of `shape`.

    Returns a list of `(index, offset, block_shape)`: `index` is a tuple of slices into the N-D array,
    `offset` the position of the block's first element in the range, `block_shape` the block's shape.
    At most 2·ndim - 1 blocks, in order; their sizes add up to stop - start.
    """
    if not 0 <= start <= stop <= math.prod(shape):
        raise ValueError(f"range [{start}, {stop}) outside an array of size {math.prod(shape)}")
    out: list[tuple[tuple[slice, ...], int, tuple[int, ...]]] = []

    def rec(dims, lo, hi, prefix, offset):
        if lo >= hi:
            return
        if not dims:
            out.append((prefix, offset, ()))
            return
        inner = math.prod(dims[1:])
        first, last = lo // inner, (hi - 1) // inner
        if first == last:  # within one row of the leading axis
            rec(
                dims[1:],
                lo - first * inner,
                hi - first * inner,
                (*prefix, slice(first, first + 1)),
                offset,
            )
            return
        pos = offset
        head_lo = lo - first * inner
        if head_lo:  # partial leading row
            rec(dims[1:], head_lo, inner, (*prefix, slice(first, first + 1)), pos)
            pos += inner - head_lo
            first += 1
        tail_hi = hi - last * inner
        full_end = last if tail_hi < inner else last + 1
        if full_end > first:  # whole rows
            block = (full_end - first, *dims[1:])
            out.append(
                ((*prefix, slice(first, full_end), *(slice(0, d) for d in dims[1:])), pos, block)
            )
            pos += math.prod(block)
        if tail_hi < inner:  # partial trailing row
            rec(dims[1:], 0, tail_hi, (*prefix, slice(last, last + 1)), pos)

    rec(tuple(shape), start, stop, (), 0)
    # blocks from the recursion carry leading length-1 slices: give every block its full shape
    fixed = []
    for index, offset, _ in out:
        full = tuple(index) + tuple(slice(0, d) for d in shape[len(index) :])
        fixed.append((full, offset, tuple(s.stop - s.start for s in full)))
    return fixed


def points(axes_values: list[np.ndarray], start: int, stop: int) -> np.ndarray:
    """The axis values of flat grid points [start, stop), as an array (stop - start, n_axes)."""
    return points_at(axes_values, np.arange(start, stop))


def points_at(axes_values: list[np.ndarray], flat: np.ndarray) -> np.ndarray:
    """The axis values of the grid points with C-order flat indices `flat`, (len(flat), n_axes)."""
    if not axes_values:
        return np.zeros((len(flat), 0))
    shape = tuple(len(v) for v in axes_values)
    idx = np.unravel_index(flat, shape)
    return np.stack([v[i] for v, i in zip(axes_values, idx, strict=True)], axis=1)


def n_chunks(size: int, chunk: int) -> int:
    return max(1, -(-size // chunk))


def chunk_range(k: int, size: int, chunk: int) -> tuple[int, int]:
    return k * chunk, min(size, (k + 1) * chunk)
