"""Array jobs: share I of N of a sweep, computed alone, and `hosejax merge` of the shares.

``hosejax sweep CONFIG --share I/N`` (0 <= I < N) computes chunk k of the sweep for every k with
k mod N = I, the chunks process I of a fresh N-process run computes (`hosejax.sweep.distributed`), with
no coordinator and no communication: N such runs can start in any order, at any time, on any machines
that share the output's folder (a SLURM job array, submitit, N shell jobs). Each writes its part
``<out>.parts/share-III-of-NNN.h5`` (the layout of a multi-process part, `hosejax.sweep.store`; named
apart from the ``process-*`` parts of a multi-process run, whose chunks depend on what its process 0
found missing), holding that part's lock while it writes. A share never writes the result.

Starting a share, where its part exists: a complete part is left as it is (nothing to do); an unfinished
one needs ``--resume`` (compute its missing chunks) or ``--force`` (start it over); a part of another
config is refused unless ``--force``. A complete result of the same config means nothing to do; a result
of another config is refused unless ``--force`` (`hosejax merge` then replaces it).

`merge_shares` (``hosejax merge RESULT.h5``) writes the result from the parts alone (in place of an
existing one, as ``--force`` does) once every share of one N is complete: it refuses parts of another
config or other chunk sizes and a share still at work (its part's lock), and where shares are missing
or unfinished names them and the commands that finish them, writing nothing.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import time
from collections import Counter
from pathlib import Path

import h5py
import jax
import numpy as np

from hosejax import locking
from hosejax.spec import SweepConfig
from hosejax.sweep.lifecycle import (
    SweepError,
    SweepIncomplete,
    SweepSummary,
    _describe_work,
    _finish_result,
    pending_path,
)
from hosejax.sweep.parts import absorb_parts, part_files, parts_dir, read_part
from hosejax.sweep.store import (
    _BOOK,
    PartInfo,
    ResultError,
    ResultWriter,
    check_resumable,
    stored_plan,
)
from hosejax.sweep.tasks import layout

__all__ = ["share_path", "share_files", "share_mask", "run_share", "merge_shares", "MergedShares"]

LOGGER = logging.getLogger(__name__)

_NAME = re.compile(r"^share-(\d+)-of-(\d+)\.h5$")


def share_path(out: str | Path, index: int, count: int) -> Path:
    """Where share `index` of `count` of the sweep into `out` writes its part."""
    return parts_dir(out) / f"share-{index:03d}-of-{count:03d}.h5"


def share_files(out: str | Path) -> dict[Path, tuple[int, int]]:
    """The share parts beside `out`: path -> (index, count), in share order."""
    folder = parts_dir(out)
    found = {}
    if folder.is_dir():
        for path in folder.iterdir():
            match = _NAME.match(path.name)
            if match:
                found[path] = (int(match.group(1)), int(match.group(2)))
    return dict(sorted(found.items(), key=lambda item: (item[1][1], item[1][0])))


def share_mask(n_tasks: int, index: int, count: int) -> np.ndarray:
    """The chunks of share `index` of `count`: every `count`-th, from chunk `index`."""
    mask = np.zeros(n_tasks, bool)
    mask[index::count] = True
    return mask


def _command(cfg_path, out: Path, default_out: Path | None, flags: str) -> str:
    same = default_out is not None and Path(out).resolve() == Path(default_out).resolve()
    where = "" if same else f" --out {out}"
    return f"hosejax sweep {cfg_path or 'CONFIG'}{where} {flags}"


# ---- one share ---------------------------------------------------------------------------------


def run_share(
    cfg: SweepConfig,
    out: Path | None,
    index: int,
    count: int,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = False,
    devices=None,
    log=None,
) -> SweepSummary:
    """Compute share `index` of `count` of the sweep into its part (see the module docstring).

    `log` (a callable taking a message; None: the logger, at INFO) gets the run's messages. Returns
    a `SweepSummary` whose `part` is the part file and `status` ``"share"`` where chunks were
    computed (or the share has none); ``"complete"`` where there was nothing to do, with `part` None
    where the result itself is complete. Ctrl-C / SIGTERM stop between chunks (`SweepInterrupted`,
    saying how to continue)."""
    log = log or LOGGER.info
    out = Path(out) if out is not None else cfg.output
    if not 0 <= index < count:
        raise SweepError(f"share {index} of {count}: a share I of N needs 0 <= I < N")
    part = share_path(out, index, count)
    devices = list(jax.local_devices() if devices is None else devices)
    if not force:
        state = _result_state(out, cfg)
        if state == "complete":  # merged already
            return _nothing_to_do(cfg, out, None, count, layout(cfg))
        if state is not None and state != "incomplete":
            raise SweepError(
                f"{out} exists and was written by another config (differs in: {state}); add "
                f"--force to compute share {index} of {count} anyway (hosejax merge then replaces "
                f"{out})"
            )
    with locking.hold(part, "hosejax sweep --share"):  # one writer per share
        return _run_share_locked(
            cfg, out, part, index, count, resume, force, progress, devices, log
        )


def _run_share_locked(cfg, out, part, index, count, resume, force, progress, devices, log):
    from hosejax.sweep.runner import _compute, _describe_devices

    me = f"share {index} of {count}"
    again = _command(cfg.path, out, cfg.output, f"--share {index}/{count}")
    writer = None
    if part.exists() and not force:
        try:
            check_resumable(part, cfg)
        except ResultError as err:
            raise SweepError(f"{me}: {err}") from None
        lay = layout(cfg, per_task=stored_plan(part))
        try:
            writer = ResultWriter.reopen(part, cfg, lay)
        except ResultError as err:
            raise SweepError(f"{me}: {err}") from None
        if not _is_share(writer, index, count):
            writer.close()
            raise SweepError(
                f"{part}: not {me} of this sweep (other chunks); start it over with: {again} --force"
            )
        if not writer.missing.size:
            if writer.status != "complete":  # stopped between its last chunk and the mark
                writer.finish()
            writer.close()
            return _nothing_to_do(cfg, out, part, count, lay)
        if not resume:
            done, total = int((writer.done & writer.share).sum()), int(writer.share.sum())
            writer.close()
            raise SweepError(
                f"{part} holds an unfinished {me} ({done} of {total} chunks); add --resume to "
                "continue it, or --force to start it over"
            )
    if writer is None:
        if resume and not part.exists():
            log(f"{part} does not exist yet: starting {me} from the beginning")
        lay = layout(cfg, per_task=_sibling_plan(out, cfg, part))
        mask = share_mask(lay.n_tasks, index, count)
        if not mask.any():
            log(f"{me} has no chunks (the sweep has {lay.n_tasks}): its part is empty")
        writer = ResultWriter.create(
            part,
            cfg,
            lay,
            _describe_devices(lay, devices),
            jax.__version__,
            PartInfo(index, count, mask),
        )
    described = _describe_devices(lay, devices)
    if not writer.missing.size:  # a share with no chunks
        writer.finish()
        writer.close()
        summary = SweepSummary(part, "share", cfg.size, 0, 0, 0.0, 0.0, 0.0, described)
    else:
        summary = _compute(
            cfg,
            writer,
            lay,
            devices,
            described,
            progress,
            out,
            distributed=False,
            label=f"[{index}/{count}] ",
            resume=f"run: {again} --resume",
        )
    return dataclasses.replace(
        summary, path=out, status="share", part=part, processes=count, work=_describe_work(lay)
    )


def _nothing_to_do(cfg, out, part, count, lay) -> SweepSummary:
    return SweepSummary(
        out, "complete", cfg.size, 0, 0, 0.0, 0.0, 0.0, "", _describe_work(lay), part, count
    )


def _is_share(writer: ResultWriter, index: int, count: int) -> bool:
    book = writer.file[_BOOK].attrs
    return (
        writer.is_part
        and int(book.get("process_id", -1)) == index
        and int(book.get("num_processes", -1)) == count
        and np.array_equal(writer.share, share_mask(writer.done.size, index, count))
    )


def _result_state(out: Path, cfg: SweepConfig) -> str | None:
    """What `out` is for a share of `cfg`: None (absent, or not readable now: `hosejax merge`
    decides), "complete" or "incomplete" (a result of this config), else the config keys it differs
    in (a result of another config). Reads without HDF5's file lock: a merge may be writing it."""
    if not out.exists():
        return None
    try:
        with h5py.File(out, "r", locking=False) as f:
            book = f[_BOOK].attrs
            if str(book["fingerprint"]) == cfg.fingerprint():
                return "complete" if f.attrs.get("status") == "complete" else "incomplete"
            stored = json.loads(book["semantic"])
    except (OSError, KeyError, ValueError):
        return None
    return _diff(stored, cfg)


def _sibling_plan(out: Path, cfg: SweepConfig, own: Path) -> dict[str, int] | None:
    """The chunk sizes of another share part of this config, where there is one: every share of a
    sweep must cut it into the same chunks (automatic sizes follow each machine's memory)."""
    fingerprint = cfg.fingerprint()
    for path in share_files(out):
        if path == own:
            continue
        try:
            with h5py.File(path, "r", locking=False) as f:
                if str(f[_BOOK].attrs["fingerprint"]) != fingerprint:
                    continue
        except (OSError, KeyError):
            continue
        plan = stored_plan(path)
        if plan is not None:
            return plan
    return None


# ---- merging the shares ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class MergedShares:
    """What `merge_shares` did: the result, of how many shares, how many chunks it took in."""

    path: Path
    shares: int
    chunks: int


def _ids(ids) -> str:
    ids = [str(i) for i in ids]
    return ids[0] if len(ids) == 1 else ", ".join(ids[:-1]) + " and " + ids[-1]


def _spans(ids: list[int]) -> str:
    """[2, 5] -> '2 and 5'; [1, 2] -> '1 and 2'; [0, 1, 2, 3, 7] -> '0-3 and 7'."""
    spans = []
    for i in ids:
        if spans and i == spans[-1][1] + 1:
            spans[-1][1] = i
        else:
            spans.append([i, i])
    words = []
    for a, b in spans:
        words += [str(a), str(b)][: b - a + 1] if b - a < 2 else [f"{a}-{b}"]
    return _ids(words)


def merge_shares(out: str | Path) -> MergedShares:
    """`hosejax merge` of the shares beside `out` (see the module docstring)."""
    out = Path(out)
    shares = share_files(out)
    if not shares:
        raise SweepError(f"{parts_dir(out)}: no share parts to merge")
    if part_files(out):
        raise SweepError(
            f"{parts_dir(out)} holds the parts of an unfinished multi-process run of {out} as well as "
            "--share parts; finish that run with hosejax sweep CONFIG --resume, or remove its "
            "process-* files and merge again"
        )
    counts = sorted({n for _, n in shares.values()})
    if len(counts) > 1:
        raise SweepError(
            f"{parts_dir(out)} holds the shares of more than one split (--share I/N with N = "
            f"{_ids(counts)}); remove the share-*-of-* files of all but one N and merge again"
        )
    n = counts[0]
    for index in range(n):  # a share still at work holds its part's lock
        with locking.hold(share_path(out, index, n), "hosejax sweep --share"):
            pass
    infos = {}
    for path, (index, _) in shares.items():
        try:
            infos[index] = (path, read_part(path))
        except ResultError:
            raise SweepError(
                f"{path}: not a readable part of a sweep (damaged, or written by another program); "
                f"compute share {index} of {n} again with: hosejax sweep CONFIG --out {out} "
                f"--share {index}/{n} --force"
            ) from None
    cfg, lay = _common_config(out, n, infos)
    _check_complete(out, cfg, n, infos)
    with locking.hold(out, "hosejax merge"):
        return _merge_locked(out, cfg, lay, n, infos)


def _common_config(out, n, infos):
    """The config and layout every share part was computed with; refuse a share of another."""
    from hosejax.sweep.config import parse_config

    votes = Counter(info["fingerprint"] for _, info in infos.values())
    first = {}
    for index in sorted(infos):
        first.setdefault(infos[index][1]["fingerprint"], index)
    fingerprint = max(votes, key=lambda fp: (votes[fp], -first[fp]))
    ours = sorted(i for i, (_, info) in infos.items() if info["fingerprint"] == fingerprint)
    path, info = infos[ours[0]]
    cfg = parse_config(info["config"], source=f"{path} (its stored config)")
    cfg = dataclasses.replace(cfg, name=info["name"], description=info["description"])
    if cfg.fingerprint() != fingerprint:
        raise SweepError(
            f"{path}: its stored config no longer gives the same sweep with this version of "
            "hosejax; compute the shares again with this version (--force)"
        )
    again = _command(None, out, cfg.output, "")
    others = sorted(set(infos) - set(ours))
    if others:
        index = others[0]
        other, _ = infos[index]
        differs = _differs_in(other, cfg)
        runs = " and ".join(f"{again}--share {i}/{n} --force" for i in others)
        raise SweepError(
            f"share{'s' * (len(others) > 1)} {_ids(others)} of {n} ({other}"
            f"{', ...' if len(others) > 1 else ''}) {'were' if len(others) > 1 else 'was'} "
            f"computed from another config than share{'s' * (len(ours) > 1)} {_ids(ours)} "
            f"(differs in: {differs}); compute {'them' if len(others) > 1 else 'it'} again with "
            f"the config of the others: {runs} (nothing was written)"
        )
    plan = stored_plan(path)
    odd = sorted(i for i, (p, _) in infos.items() if stored_plan(p) != plan)
    if odd:
        raise SweepError(
            f"share {_ids(odd)} of {n} cut the sweep into other chunks than share {ours[0]} "
            "(automatic chunk sizes follow each machine's memory); set the chunk sizes in the "
            f"config, or compute it again with --force (nothing was written)"
        )
    lay = layout(cfg, per_task=plan)
    for index, (p, info) in infos.items():
        with h5py.File(p, "r") as f:
            mask = np.asarray(f[_BOOK]["task_share"][...]).astype(bool)
        if info["process_id"] != index or not np.array_equal(
            mask, share_mask(lay.n_tasks, index, n)
        ):
            raise SweepError(
                f"{p}: not share {index} of {n} of this sweep (other chunks); compute it again "
                f"with: {again}--share {index}/{n} --force"
            )
    return cfg, lay


def _differs_in(path: Path, cfg: SweepConfig) -> str:
    """The config keys in which the part `path` differs from `cfg`."""
    try:
        with h5py.File(path, "r") as f:
            stored = json.loads(f[_BOOK].attrs["semantic"])
    except (OSError, KeyError, ValueError):
        return "its fingerprint"
    return _diff(stored, cfg)


def _diff(stored: dict, cfg: SweepConfig) -> str:
    ours = cfg.semantic()
    diff = [k for k in sorted(set(stored) | set(ours)) if stored.get(k) != ours.get(k)]
    return ", ".join(diff) or "its fingerprint"


def _check_complete(out, cfg, n, infos) -> None:
    """Refuse (`SweepIncomplete`, nothing written) unless every share is there and complete."""
    absent = [i for i in range(n) if i not in infos]
    unfinished = []
    for index, (path, info) in sorted(infos.items()):
        with h5py.File(path, "r") as f:
            total = int(np.asarray(f[_BOOK]["task_share"][...]).sum())
        if info["chunks"] < total:
            unfinished.append((index, info["chunks"], total))
    if not absent and not unfinished:
        return
    sweep = _command(None, out, cfg.output, "").rstrip()
    said = []
    if absent:
        verb = "is" if len(absent) == 1 else "are"
        runs = " and ".join(f"--share {i}/{n}" for i in absent)
        if len(absent) > 4:
            runs = f"--share I/{n} for I = {_spans(absent)}"
        said.append(
            f"share{'s' * (len(absent) > 1)} {_spans(absent)} of {n} {verb} missing: run {sweep} {runs}"
        )
    if unfinished:
        runs = " and ".join(f"--share {i}/{n} --resume" for i, _, _ in unfinished)
        if len(unfinished) == 1:
            i, d, t = unfinished[0]
            what = f"share {i} of {n} is unfinished ({d} of {t} chunks)"
        else:
            each = _ids([f"{i} ({d} of {t} chunks)" for i, d, t in unfinished])
            what = f"shares {each} of {n} are unfinished"
        said.append(f"{what}: run {sweep} {runs}")
    raise SweepIncomplete(
        f"{out} was not written: " + "; ".join(said) + f"; then hosejax merge {out} again"
    )


def _merge_locked(out, cfg, lay, n, infos) -> MergedShares:
    """A new result from the parts alone. Where `out` exists (an earlier result, of this config or
    another, or one a merge stopped in the middle), the new one is written beside it and put in its
    place once complete, as `--force` does: shares computed again (`--share I/N --force`, e.g. after an
    update of hosejax) replace the result, and a merge stopped part-way leaves the old one intact."""
    t0 = time.perf_counter()
    parts = [infos[i][0] for i in range(n)]
    pending = pending_path(out)
    if pending.exists():  # what an earlier, stopped merge (or --force run) left: started over
        pending.unlink()
    writer = ResultWriter.create(
        pending if out.exists() else out,
        cfg,
        lay,
        f"{n} shares ({infos[0][1]['devices']} for share 0)",
        jax.__version__,
    )
    writer.target = out
    try:
        taken = absorb_parts(writer, parts, cfg.fingerprint())
        if writer.missing.size:  # every share is complete: cannot happen
            raise SweepError(f"{out}: {writer.missing.size} chunks are missing after the merge")
        done = [info for _, info in infos.values()]
        writer.file.attrs["merge_s"] = time.perf_counter() - t0
        writer.file.attrs["shares"] = n
        writer.add_timing(
            max(i["elapsed_s"] for i in done),
            sum(i["grid_points"] for i in done),
            max(i["grid_s"] for i in done),
            max(i["compile_s"] for i in done),
        )
        _finish_result(writer, cfg.compress)  # in place of `out`; the parts removed
    finally:
        writer.close()
    return MergedShares(out, n, taken)
