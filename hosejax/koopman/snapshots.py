r"""The method of snapshots of `hosejax.koopman.dmd.dmd_batch` on concrete arrays, on the host.

svd-DMD of (trials, m, n) snapshot rows through the Gram matrices $G = S^TS$ (module docstring of
`hosejax.koopman.dmd`, "Numerics"): the Gram matrices and the modes $X(PW)$ as numpy matrix products in
chunks of `CHUNK` trials split over the cores (numpy releases the GIL; one BLAS thread each), the
symmetric eigensolves, the reduced problems and the sorting as jitted, vmapped XLA programs, and the
trials the Gram test rejects again through the QR path of `dmd`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.koopman.dmd import (
    _PER_MODE,
    DMDResult,
    DMDSettings,
    _finish,
    _gram_svd,
    _vmapped,
    one_blas_thread,
)

__all__ = ["gram_batch", "CHUNK"]


def _workers() -> int:
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: trials per chunk of the host stages of `dmd_batch` (their temporaries stay in the caches)
CHUNK = 64


def _in_chunks(fn, count: int, size: int = CHUNK, offset: int = 0) -> None:
    """fn(slice) over the trials offset..offset+count in chunks of at most `size` (their
    temporaries stay small), on one thread per core (numpy's matrix products release the GIL)."""
    edges = list(range(offset, offset + count, size)) + [offset + count]
    chunks = [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]
    workers = min(_workers(), len(chunks))
    if workers <= 1:
        for c in chunks:
            fn(c)
        return
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        for done in [pool.submit(fn, c) for c in chunks]:
            done.result()


@functools.partial(jax.jit, static_argnames=("n", "settings"))
def _gram_kernel(G, n: int, settings: DMDSettings):
    """The method of snapshots on a batch of Gram matrices; the kept columns first."""

    def one(g):
        out = _gram_svd(g, n, settings)
        first = jnp.argsort(~out["valid"], stable=True)
        for k in ("eigenvalues", "b", "valid"):
            out[k] = out[k][first]
        out["C"] = out["C"][:, first]
        return out

    return jax.vmap(one)(G)


@functools.partial(jax.jit, static_argnames=("q", "width"))
def _finish_kernel(raw, norms, dt, q: int, width: int):
    return jax.vmap(lambda r, nm, d: _finish(r, nm, q, width, d))(raw, norms, dt)


class _Clock:
    """Seconds since the last call, stored under a name (no-op without a dict)."""

    def __init__(self, store: dict | None):
        self.store, self.last = store, time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        if self.store is not None:
            self.store[name] = self.store.get(name, 0.0) + now - self.last
        self.last = now


def gram_batch(
    frames, settings: DMDSettings, dt, mode_columns: str, timings: dict | None = None
) -> DMDResult:
    """`dmd_batch` for svd on concrete (trials, m, n) snapshot rows (see its docstring);
    `timings`, if given, gets the seconds of each stage."""
    trials, m, n = frames.shape
    q = m - 1
    clock = _Clock(timings)
    with one_blas_thread():
        G = np.empty((trials, m, m))

        def gram(c):
            np.matmul(frames[c], np.swapaxes(frames[c], 1, 2), out=G[c])

        _in_chunks(gram, trials)
        clock("Gram matrices S^T S (numpy, threads)")
        g = jax.tree.map(np.asarray, _gram_kernel(G, n, settings))
        clock("eigensolves and reduced problems (XLA)")
        ok = g["ok"]
        bad = np.flatnonzero(~ok)
        qr = None
        if bad.size:
            size = 1 << int(bad.size - 1).bit_length()  # a power of two: few compiles
            pick = np.concatenate([bad, np.repeat(bad[:1], size - bad.size)])
            qr = _vmapped(frames[pick], settings, dt[pick], rows=True, path="qr")
            qr = jax.tree.map(lambda a: np.asarray(a)[: bad.size], qr)
        clock(f"QR fallback ({bad.size} trials, XLA)")
        r0 = g["C"].shape[-1]
        if mode_columns == "all":
            width = q
        else:
            ranks = np.concatenate([g["rank"][ok], qr.rank if qr is not None else []])
            width = max(int(np.max(ranks, initial=0)), 1)
        w = min(width, r0)
        C = g["C"][:, :, :w]  # modes = X C: (trials, q, w), the kept columns first
        raw = {k: g[k][:, :w] for k in ("eigenvalues", "b", "valid")}
        raw.update({k: g[k] for k in ("rank", "s", "numerical_rank")})
        modes = np.empty((trials, n, width), np.complex128)
        parts = modes.view(np.float64).reshape(trials, n, width, 2)
        size = min(CHUNK, trials)
        pieces = []  # (slice, the chunk's sorted fields)

        def finish(c):
            """X C for the trials c (a small temporary), the norms of its columns, the sorting of
            each trial (XLA, chunks padded to one size: one compile) and the sorted unit modes."""
            both = np.concatenate([C[c].real, C[c].imag], axis=2)
            phi = np.matmul(np.swapaxes(frames[c, :q], 1, 2), both)  # (chunk, n, 2w)
            sq = np.square(phi).sum(axis=1)
            norms = np.sqrt(sq[:, :w] + sq[:, w:])
            count = c.stop - c.start
            pad = [(0, size - count)]

            def padded(a):
                return np.pad(a, pad + [(0, 0)] * (a.ndim - 1), mode="edge")

            args = jax.tree.map(padded, ({k: v[c] for k, v in raw.items()}, norms, dt[c]))
            result, order, scale = _finish_kernel(*args, q, width)
            result = jax.tree.map(lambda a: np.asarray(a)[:count], result)
            order, scale = np.asarray(order)[:count], np.asarray(scale)[:count]
            idx = np.minimum(order, w - 1)[:, None, :]  # padded columns: NaN scale
            for part in (0, 1):
                picked = np.take_along_axis(phi[:, :, part * w : (part + 1) * w], idx, axis=2)
                parts[c, :, :, part] = picked * scale[:, None, :]
            pieces.append((c.start, result))

        finish(slice(0, size))  # compiles the sorting once, before the threads start
        if trials > size:
            _in_chunks(finish, trials - size, size, offset=size)
        pieces.sort(key=lambda p: p[0])
        result = jax.tree.map(lambda *a: np.concatenate(a), *[p[1] for p in pieces])
        clock("modes X C, their norms, sorting (numpy threads, XLA)")
    result = dataclasses.replace(result, modes=modes)
    if qr is not None:
        for f in dataclasses.fields(result):
            value = getattr(qr, f.name)
            if f.name in _PER_MODE:
                value = value[..., :width]
            getattr(result, f.name)[bad] = value
    return result
