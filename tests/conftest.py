"""Test set-up: float64 (imported with hosejax) and no implicit rank promotion in JAX."""

import os
import sys
from pathlib import Path

# The tests compile with the CPU backend's LLVM optimisation off: the same XLA programs (every HLO
# pass still runs) and the same IEEE float64 arithmetic, compiled in about half the time, and
# compiling is most of the suite's time (measured: 90% of three model test files). The commands
# the tests start inherit it. hosejax itself compiles at XLA's default level. Set XLA_FLAGS with
# another --xla_backend_optimization_level to test at that level.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0"
    ).strip()

import jax  # noqa: E402  (after XLA_FLAGS: the backend reads it when it starts)
import numpy as np  # noqa: E402
import pytest  # noqa: E402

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
