"""Packed results (issue 16): the `surface4d` sweep (configs/surface4d.yaml, 32^4 points: equilibria,
stability and folds over (u0, xi, rho, F1)) as the sweep writes it (contiguous) and packed (`hosejax
pack`: chunks of ~1 MiB covering whole trailing axes and a slab of the leading ones, gzip + shuffle).

Compared in one run, on the same file before and after packing:
- the file size, and the time `pack_result` takes;
- the time to open the file with xarray (h5netcdf) and read one 2-D slice of `x_eq` (branch 0), and
  to read it from the open file: the two trailing grid axes (rho, F1) at fixed (u0, xi) (one chunk
  of the packed file) and the two leading ones (u0, xi) at fixed (rho, F1) (a slab of every chunk:
  the worst case), without dask and, where dask is installed, with dask (`chunks={}`: the file's
  own chunks).
The reads are from the operating system's page cache (the files were just written), the best of a few
repeats; `ratio` = the contiguous file's time / this row's time (above 1: the packed file is faster).
`--quick` sweeps 16^4 points instead.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

from hosejax.sweep import runner
from hosejax.sweep.config import parse_config
from hosejax.sweep.pack import pack_result

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "surface4d.yaml"


def _best(fn, reps: int) -> tuple[float, np.ndarray]:
    best, value = float("inf"), None
    for _ in range(reps):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def _open(path: Path, dask: bool) -> xr.Dataset:
    kwargs = {"chunks": {}} if dask else {}
    return xr.open_dataset(path, engine="h5netcdf", cache=False, **kwargs)


def _read(path: Path, select: dict, dask: bool) -> np.ndarray:
    """Open the file and read the slice (what a script that plots one slice does)."""
    with _open(path, dask) as ds:
        return ds["x_eq"].isel(select).values


def _timings(path: Path, select: dict, dask: bool) -> tuple[float, float, np.ndarray]:
    """(open + read, read from an open file) seconds, best of 5, and the slice."""
    with_open, value = _best(lambda: _read(path, select, dask), 5)
    with _open(path, dask) as ds:
        read_only, _ = _best(lambda: ds["x_eq"].isel(select).values, 5)
    return with_open, read_only, value


def run(quick: bool = False) -> dict:
    text = CONFIG.read_text()
    if quick:
        text = text.replace("num: 32", "num: 16")
    with tempfile.TemporaryDirectory() as tmp:
        plain = Path(tmp) / "surface4d.h5"
        cfg = parse_config(text + f"output: {plain}\n", source=str(CONFIG))
        t0 = time.perf_counter()
        runner.run_sweep(cfg, log=lambda msg: None)
        sweep_s = time.perf_counter() - t0
        packed = Path(tmp) / "surface4d_packed.h5"
        shutil.copyfile(plain, packed)
        t0 = time.perf_counter()
        pack_result(packed)
        pack_s = time.perf_counter() - t0
        size_plain, size_packed = plain.stat().st_size, packed.stat().st_size

        n = cfg.shape
        slices = {
            "(rho, F1) slice": {"u0": n[0] // 2, "xi": n[1] // 2, "branch": 0},
            "(u0, xi) slice": {"rho": n[2] // 2, "F1": n[3] // 2, "branch": 0},
        }
        modes = [False] + ([True] if importlib.util.find_spec("dask") else [])
        rows, summary = [], []
        for label, select in slices.items():
            for dask in modes:
                how = "xarray + dask" if dask else "xarray"
                base = _timings(plain, select, dask)
                mine = _timings(packed, select, dask)
                assert np.array_equal(base[2], mine[2], equal_nan=True)
                for k, what in enumerate(("open + read", "read")):
                    for name, seconds in (("contiguous", base[k]), ("packed", mine[k])):
                        rows.append(
                            {
                                "method": f"{label}, {how}, {what}, {name}",
                                "rate": 1.0 / seconds,
                                "seconds": seconds,
                                "ratio": base[k] / seconds,
                            }
                        )
                    summary.append(
                        f"{label}, {how}, {what}: contiguous {base[k] * 1e3:.2f} ms, packed "
                        f"{mine[k] * 1e3:.2f} ms (packed time / contiguous time "
                        f"{mine[k] / base[k]:.2f})"
                    )
        if not importlib.util.find_spec("dask"):
            summary.append("dask is not installed: the dask reads were skipped")
    summary.insert(
        0,
        f"file size: contiguous {size_plain / 1e6:.1f} MB, packed {size_packed / 1e6:.1f} MB "
        f"(x{size_plain / size_packed:.1f} smaller); pack took {pack_s:.1f} s, the sweep {sweep_s:.1f} s",
    )
    return {
        "description": f"surface4d ({cfg.size:,} points) result, contiguous vs packed (gzip + shuffle)",
        "unit": "slice reads/s",
        "points": cfg.size,
        "size_contiguous": size_plain,
        "size_packed": size_packed,
        "size_ratio": size_plain / size_packed,
        "pack_s": pack_s,
        "sweep_s": sweep_s,
        "rows": rows,
        "summary": summary,
    }
