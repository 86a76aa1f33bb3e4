"""Devices and sharding for batched kernels.

On the CPU a plain `vmap` runs on one core. hosejax therefore asks JAX, when it is imported, for as many
CPU devices as the process may use cores (its CPU affinity, which `srun`, `taskset` and containers
set; `jax_num_cpu_devices`), and shards every batch over all local devices. Set ``HOSEJAX_CPU_DEVICES=N`` to choose another number (``1`` turns sharding off on the CPU);
an explicit ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` is respected as well.
"""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["configure_cpu_devices", "batch_mesh", "batch_sharding", "replicated", "describe"]


def _requested_cpu_devices() -> int | None:
    text = os.environ.get("HOSEJAX_CPU_DEVICES")
    if text is not None:
        try:
            n = int(text)
        except ValueError:
            raise ValueError(f"HOSEJAX_CPU_DEVICES must be a whole number, got {text!r}") from None
        if n < 1:
            raise ValueError(f"HOSEJAX_CPU_DEVICES must be at least 1, got {n}")
        return n
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return None  # the user chose already
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def configure_cpu_devices() -> None:
    """Ask for one CPU device per core; a no-op once JAX has started its backends."""
    n = _requested_cpu_devices()
    if n is None:
        return
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except (RuntimeError, AttributeError):  # backends already initialized, or an older JAX
        pass


def batch_mesh(devices=None) -> Mesh:
    """A 1-D mesh named ``batch`` over the given (default: all local) devices."""
    devices = jax.local_devices() if devices is None else list(devices)
    return Mesh(np.array(devices), ("batch",))


def batch_sharding(mesh: Mesh) -> NamedSharding:
    """Leading axis split over the mesh."""
    return NamedSharding(mesh, PartitionSpec("batch"))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, PartitionSpec())


def describe(devices=None) -> str:
    devices = jax.local_devices() if devices is None else list(devices)
    return ", ".join(f"{d.platform}:{d.id}" for d in devices)
