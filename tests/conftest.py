"""Test set-up: float64 (imported with hosejax) and no implicit rank promotion in JAX."""

import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import hosejax  # noqa: F401  (turns on jax_enable_x64)

sys.path.insert(0, str(Path(__file__).parent))  # the independent references in tests/reference.py

jax.config.update("jax_numpy_rank_promotion", "raise")

#: relative tolerance for float64 results that should agree to rounding
RTOL_EXACT = 1e-12


@pytest.fixture
def rng():
    return np.random.default_rng(20171)


def pytest_configure(config):
    assert jax.config.jax_enable_x64, "hosejax must enable float64"
