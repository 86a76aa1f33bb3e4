"""hosejax: JAX-accelerated parameter sweeps for flexible tubes conveying fluid.

Importing hosejax turns on float64 in JAX (`jax_enable_x64`): all physics runs in double precision.
It also asks for one CPU device per core, so that batches can be sharded over all cores (see
`hosejax.devices`); that only takes effect if hosejax is imported before JAX runs anything.

From Python: `hosejax.open(path)` reads any hosejax file (sweep result, snapshots, Koopman) as an
`xarray.Dataset`, `hosejax.run(config)` runs a sweep and returns its result (`hosejax.api`; xarray and
the sweep engine load only when they are called).
"""

import jax

jax.config.update("jax_enable_x64", True)

from hosejax.devices import configure_cpu_devices  # noqa: E402

configure_cpu_devices()

from hosejax.api import open, run  # noqa: E402, A004 (hosejax.open reads a file, as xarray.open_dataset)
from hosejax.errors import ParameterError, UserError  # noqa: E402
from hosejax.models import MODELS  # noqa: E402
from hosejax.models.tube3.params import THESIS_DEFAULTS, Tube3Params  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "MODELS",
    "THESIS_DEFAULTS",
    "ParameterError",
    "Tube3Params",
    "UserError",
    "__version__",
    "open",
    "run",
]
