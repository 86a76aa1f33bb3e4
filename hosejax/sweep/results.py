"""Reading a sweep result: `open_result` opens the HDF5 file a sweep wrote (`hosejax.sweep.store`) and
refuses, with what to do instead, a missing file, a file that is not a result, or one process's part of a
multi-process run (`hosejax.sweep.parts`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np

from hosejax.sweep.parts import parts_dir
from hosejax.sweep.store import _BOOK, ResultError, check_bookkeeping

__all__ = ["Result", "open_result"]


@dataclasses.dataclass
class Result:
    """A result file opened for reading (use as a context manager)."""

    path: Path
    file: h5py.File

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.file.close()

    @property
    def attrs(self) -> dict:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in self.file.attrs.items()}

    @property
    def axes(self) -> list[str]:
        text = self.attrs.get("axes", "")
        return [a for a in str(text).split(",") if a]

    def axis(self, name: str) -> np.ndarray:
        return np.asarray(self.file[name][...])

    def spacing(self, name: str) -> str:
        return str(self.file[name].attrs.get("spacing", "linear"))

    @property
    def variables(self) -> dict[str, h5py.Dataset]:
        return {
            k: v for k, v in self.file.items() if isinstance(v, h5py.Dataset) and not v.is_scale
        }

    def dims(self, name: str) -> list[str]:
        d = self.file[name]
        return [dim[0].name.lstrip("/") if len(dim) else "?" for dim in d.dims]

    @property
    def tasks(self) -> tuple[int, int]:
        done = np.asarray(self.file[_BOOK]["task_done"][...])
        return int(done.sum()), int(done.size)

    @property
    def complete(self) -> bool:
        done, total = self.tasks
        return self.attrs.get("status") == "complete" and done == total

    def require_complete(self) -> None:
        """Refuse (`ResultError`) a result that is not complete, saying how to finish it: what
        `hosejax plot` and `hosejax.open` say."""
        if not self.complete:
            done, total = self.tasks
            raise ResultError(
                f"{self.path} is incomplete ({done} of {total} chunks); finish it first with "
                "hosejax sweep CONFIG --resume"
            )

    @property
    def compute(self) -> list[str]:
        return [c for c in str(self.attrs.get("compute", "")).split(",") if c]

    def params(self) -> dict[str, float]:
        return {
            k[len("param_") :]: float(v) for k, v in self.attrs.items() if k.startswith("param_")
        }

    def parameter_unit(self, name: str) -> str:
        """The declared unit of parameter `name` of the result's model ("" if none)."""
        from hosejax.models import parameter_unit

        return parameter_unit(str(self.attrs.get("model", "")), name)


def open_result(path: str | Path) -> Result:
    path = Path(path)
    if not path.exists():
        hint = ""
        if parts_dir(path).is_dir():
            hint = (
                f" (a multi-process run left its parts in {parts_dir(path)}: hosejax merge {path})"
            )
        raise ResultError(
            f"{path}: no such file; give the .h5 a sweep wrote (hosejax sweep CONFIG){hint}"
        )
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ResultError(f"{path}: not a readable HDF5 file ({err})") from None
    if _BOOK not in f:
        f.close()
        raise ResultError(f"{path}: not a hosejax sweep result (no /{_BOOK} group)")
    if f.attrs.get("hosejax_kind") == "sweep-part":
        f.close()
        result = path.parent.name.removesuffix(".parts")
        raise ResultError(
            f"{path}: one process's part of a multi-process run, not a result; assemble the result "
            f"with: hosejax merge {path.parent.parent / result}"
        )
    try:
        check_bookkeeping(f, path)
    except ResultError:
        f.close()
        raise
    status = f.attrs.get("status")
    if status is None:
        f.close()
        raise ResultError(
            f"{path}: not a complete hosejax sweep result: no 'status' attribute (the file was "
            "damaged or written by another program); run the sweep again: hosejax sweep CONFIG "
            f"--force --out {path}"
        )
    return Result(path, f)
