"""Test set-up: float64 (imported with hosejax) and no implicit rank promotion in JAX."""

import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import hosejax  # noqa: F401  (turns on jax_enable_x64)
from hosejax.cli.common import enable_compilation_cache

sys.path.insert(0, str(Path(__file__).parent))  # the independent references in tests/reference.py

jax.config.update("jax_numpy_rank_promotion", "raise")

# the compiled programs of the tests in the same persistent cache as the `hosejax` command's (the
# user's cache folder, or $HOSEJAX_CACHE_DIR): a program that takes long to compile is compiled once
# for the pytest workers and the commands the tests start, and a second `make test` reads it back
enable_compilation_cache()

#: relative tolerance for float64 results that should agree to rounding
RTOL_EXACT = 1e-12


@pytest.fixture
def rng():
    return np.random.default_rng(20171)


def pytest_configure(config):
    assert jax.config.jax_enable_x64, "hosejax must enable float64"
