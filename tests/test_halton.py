"""The Halton starts of the equilibrium search (`hosejax.numerics.roots.halton_starts`, made with
`scipy.stats.qmc.Halton`): the same bits as the radical-inverse recurrence hosejax has always used, the
exact radical inverse to a few ulp, and any number of dimensions (no cap on the m-point segments)."""

from __future__ import annotations

import hashlib
import math
from fractions import Fraction

import numpy as np
import pytest

from hosejax.numerics.roots import Search, halton_starts


def _primes(k: int) -> list[int]:
    out: list[int] = []
    c = 2
    while len(out) < k:
        if all(c % p for p in out):
            out.append(c)
        c += 1
    return out


def _recurrence(i: int, base: int) -> float:
    """The radical inverse of i in `base` in float64, digit by digit from the least significant one,
    each digit times 1/base, 1/base/base, ... (the float operations of the starts' definition)."""
    out, f = 0.0, 1.0 / base
    while i > 0:
        out += f * (i % base)
        i //= base
        f /= base
    return out


def _exact(i: int, base: int) -> Fraction:
    """The radical inverse of i in `base` as an exact rational."""
    out, f = Fraction(0), Fraction(1, base)
    while i > 0:
        out += f * (i % base)
        i //= base
        f /= base
    return out


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest()


@pytest.mark.parametrize(
    "d, n, box", [(1, 40, 12.0), (3, 256, 12.0), (15, 97, 2.5), (60, 130, 1.0)]
)
def test_starts_are_the_radical_inverse_recurrence_bit_for_bit(d, n, box):
    starts = halton_starts(d, n, box)
    bases = _primes(d)
    unit = np.array([[_recurrence(i, b) for b in bases] for i in range(1, n + 1)])
    assert starts.shape == (n, d) and starts.dtype == np.float64
    np.testing.assert_array_equal(starts, box * (2.0 * unit - 1.0))


def test_starts_are_the_exact_radical_inverse_to_a_few_ulp():
    d, n, box = 50, 200, 12.0
    starts = halton_starts(d, n, box)
    worst = Fraction(0)
    for i in range(1, n + 1):
        for k, base in enumerate(_primes(d)):
            exact = box * (2 * _exact(i, base) - 1)
            worst = max(worst, abs(Fraction(float(starts[i - 1, k])) - exact))
    # in units of the spacing of floats near the box's edge (the starts lie in [-box, box))
    assert worst / Fraction(math.ulp(box)) <= 4


# sha256 of the little-endian float64 starts as hosejax made them before they came from scipy (the
# hand-written radical inverse with the first 44 primes): m-point results keep the same starts
PINNED = {
    (1, 16, 12.0): "b03f5636666916d821d3fd4775e83ca15f7df2af1acc62ba315180892f965478",
    (3, 256, 12.0): "e01969a6c24769e4c3601c0b8d06428203d3c861d4b055ed44eb9ccb1b40bbbf",
    (15, 256, 12.0): "0c87420ee316f3023049f7cbe9682f0265a926cd4ff131c4e20e0e56ebc13d05",
    (44, 1000, 12.0): "b30e59fbf49f6fbb0c6aa4af948c3d81c5cbc875310299ebe140c2f76eac1a26",
    (44, 4096, 3.5): "861ca579f2434be39c6e4c75e92a648b6589af238aa7e61046f617cff11c590f",
}


@pytest.mark.parametrize("key", sorted(PINNED))
def test_starts_are_the_ones_hosejax_always_made(key):
    assert _digest(halton_starts(*key)) == PINNED[key]


def test_search_start_points_take_any_dimension():
    starts = Search(starts=8).start_points(99)  # an m-point tube of 100 segments
    assert starts.shape == (8, 99) and np.all(np.abs(starts) < 12.0)
    assert starts[0, 0] == 0.0 and starts[0, 1] == 12.0 * (2.0 / 3.0 - 1.0)


def test_mpoint_takes_more_than_45_segments():
    from hosejax.models.mpoint.report import from_options
    from hosejax.sweep.config import parse_config

    structure, search = from_options({"n_segments": 60})  # hosejax point / scan
    assert structure.n_segments == 60 and search.method == "halton"
    assert search.start_points(59).shape == (search.starts, 59)
    cfg = parse_config(  # a sweep config
        "model: mpoint\nn_segments: 50\ngrid:\n  u0: {start: 0.1, stop: 1.0, num: 4}\n"
        "compute: [equilibria]\n"
    )
    assert cfg.settings["n_segments"] == 50 and cfg.settings["search"].method == "halton"
