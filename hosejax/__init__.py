"""hosejax: JAX-accelerated parameter sweeps for flexible tubes conveying fluid.

Importing hosejax turns on float64 in JAX (`jax_enable_x64`): all physics runs in double precision.
It also asks for one CPU device per core, so that batches can be sharded over all cores (see
`hosejax.devices`); that only takes effect if hosejax is imported before JAX runs anything.

Both happen the moment JAX is imported (at once if it is imported already): ``import hosejax`` itself
loads nothing heavy, so that ``hosejax --help`` answers without starting JAX. The names below load
when they are first used.

From Python: `hosejax.open(path)` reads any hosejax file (sweep result, snapshots, Koopman) as an
`xarray.Dataset`, `hosejax.run(config)` runs a sweep and returns its result (`hosejax.api`; xarray and
the sweep engine load only when they are called).
"""

import importlib
import sys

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

#: public name -> the module that defines it (imported on first use, PEP 562)
_LAZY = {
    "open": "hosejax.api",
    "run": "hosejax.api",
    "ParameterError": "hosejax.errors",
    "UserError": "hosejax.errors",
    "MODELS": "hosejax.models",
    "THESIS_DEFAULTS": "hosejax.models.tube3.params",
    "Tube3Params": "hosejax.models.tube3.params",
}


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hosejax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


def _configure_jax(jax) -> None:
    """float64 everywhere, and one CPU device per core (before JAX starts its backends)."""
    jax.config.update("jax_enable_x64", True)
    from hosejax.devices import configure_cpu_devices

    configure_cpu_devices()


class _ConfigureJaxOnImport:
    """A `sys.meta_path` finder that lets the normal machinery import ``jax`` and then runs
    `_configure_jax` on it, before the importing module sees it (once; it then removes itself)."""

    def find_spec(self, name, path=None, target=None):
        if name != "jax":
            return None
        sys.meta_path.remove(self)
        import importlib.util

        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_and_configure(module):
            exec_module(module)
            _configure_jax(module)

        loader.exec_module = exec_and_configure
        return spec


if "jax" in sys.modules:
    _configure_jax(sys.modules["jax"])
elif not any(isinstance(f, _ConfigureJaxOnImport) for f in sys.meta_path):
    sys.meta_path.insert(0, _ConfigureJaxOnImport())
