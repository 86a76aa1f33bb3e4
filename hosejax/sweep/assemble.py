"""The multi-process side of a sweep (see `hosejax.sweep.distributed`): every process computes its share
of the missing chunks into its own part file, and process 0 (or `hosejax merge`, `merge_parts`)
assembles the result from the parts.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import time
from pathlib import Path

import jax
import numpy as np

from hosejax import devices as hdev
from hosejax import locking
from hosejax.sweep.lifecycle import (
    SweepError,
    SweepIncomplete,
    SweepSummary,
    _check_start,
    _describe_work,
    _finish_result,
    _open_result,
    _resume_command,
    working_file,
)
from hosejax.sweep.parts import absorb_parts, part_files, part_path, parts_dir, read_part
from hosejax.sweep.store import (
    PartInfo,
    ResultError,
    ResultWriter,
    check_resumable,
    stored_plan,
)
from hosejax.sweep.tasks import layout

__all__ = ["merge_parts"]


def _run_distributed(
    cfg, out, lay, devices, group, resume, force, progress, log, compute
) -> SweepSummary:
    """One process's side of a multi-process run (see `hosejax.sweep.distributed`).

    `compute` is the single-process loop (`hosejax.sweep.runner._compute`) that fills this process's
    part; the runner passes it in, so that this module does not import the runner."""
    t_start = time.perf_counter()
    # 1. every process checks that it can start (process 0 takes the output's lock, held to the end);
    # all stop if one cannot
    problem = None
    with contextlib.ExitStack() as held:
        try:
            if group.is_main:
                held.enter_context(locking.hold(out, "hosejax sweep"))
            _check_start(cfg, out, resume, force)
        except (SweepError, locking.LockedError) as err:
            problem = err
        run = (cfg, out, lay, devices, group, resume, force, progress, log, compute)
        return _run_checked(*run, problem, t_start)


def _run_checked(
    cfg, out, lay, devices, group, resume, force, progress, log, compute, problem, t_start
) -> SweepSummary:
    """`_run_distributed` once each process has checked whether it can start (`problem`)."""
    from hosejax.sweep import distributed as dist

    me, n = group.process_id, group.num_processes
    fingerprint = int.from_bytes(hashlib.sha256(cfg.fingerprint().encode()).digest()[:7], "little")
    out_id = int.from_bytes(hashlib.sha256(str(out.resolve()).encode()).digest()[:7], "little")
    table = dist.gather([problem is None, fingerprint, out_id, len(devices)])
    if problem is not None:
        raise problem
    refused = [i for i in range(n) if not table[i, 0]]
    if refused:
        raise SweepError(
            f"process(es) {_ids(refused)} cannot start (see their messages); nothing was written"
        )
    differ = [i for i in range(n) if tuple(table[i, 1:3]) != tuple(table[0, 1:3])]
    if differ:
        raise SweepError(
            f"process(es) {_ids(differ)} were given another config or output than process 0; "
            "start every process with the same CONFIG (and --out)"
        )
    described = f"{n} processes, {int(table[:, 3].sum())} devices ({devices[0].platform})"

    # 2. process 0's chunk sizes for every process (automatic sizes follow each machine's memory);
    # process 0 opens the result (taking in old parts) and tells everyone the missing chunks
    plan = dist.broadcast([g.per_task for g in lay.groups], is_source=group.is_main)
    if not group.is_main:
        lay = layout(cfg, per_task={g.name: int(k) for g, k in zip(lay.groups, plan, strict=True)})
    n_tasks = lay.n_tasks
    message = np.zeros(n_tasks + 2, np.int64)  # [ok, token, missing chunk flags ...]
    if group.is_main:
        try:
            writer = _open_result(cfg, out, lay, resume, force, described, log)
            complete = not writer.missing.size
            if complete and writer.status != "complete":
                _finish_result(writer, cfg.compress)
            missing = ~writer.done
            writer.close()
            token = int.from_bytes(os.urandom(6), "little")
            folder = parts_dir(out)
            if not complete:
                folder.mkdir(exist_ok=True)
                (folder / f".run-{token}").write_text(f"{n} processes\n")
            message[:2] = 1, token
            message[2:] = missing
        except (SweepError, ResultError, OSError) as err:
            problem = err
    message = dist.broadcast(message, is_source=group.is_main)
    if problem is not None:
        raise problem if isinstance(problem, SweepError) else SweepError(str(problem))
    if not message[0]:
        raise SweepError(f"process 0 could not open {out} (see its message); nothing was written")
    missing = message[2:].astype(bool)
    if not missing.any():
        return SweepSummary(
            out,
            "complete",
            cfg.size,
            0,
            n_tasks,
            0.0,
            0.0,
            0.0,
            described,
            _describe_work(lay),
            None,
            n,
        )
    token_file = parts_dir(out) / f".run-{int(message[1])}"
    sees = dist.gather([token_file.exists()])
    blind = [i for i in range(n) if not sees[i, 0]]
    if blind:
        raise SweepError(
            f"process(es) {_ids(blind)} cannot see {parts_dir(out)}, which process 0 created: the "
            "output folder must be on a filesystem every process shares (see the docs: tutorials, multi-process sweeps)"
        )

    # 3. this process's share: every n-th missing chunk, into its own part file
    share = np.zeros(n_tasks, bool)
    share[np.flatnonzero(missing)[me::n]] = True
    part = part_path(out, me, n)
    writer = ResultWriter.create(
        part, cfg, lay, hdev.describe(devices), jax.__version__, PartInfo(me, n, share)
    )
    if share.any():
        mine = compute(
            cfg, writer, lay, devices, described, progress, out, True, label=f"[{me}/{n}] "
        )
    else:
        writer.finish()
        writer.close()
        mine = SweepSummary(part, "complete", cfg.size, 0, 0, 0.0, 0.0, 0.0, described)

    # 4. the live processes meet; process 0 assembles the result from every part
    alive = dist.live_processes("hosejax-sweep-assemble")
    if not group.is_main:
        return dataclasses.replace(mine, path=out, status="part", part=part, processes=n)
    dead = [i for i in range(n) if i not in alive]
    return _assemble(cfg, out, lay, t_start, dead, n, described)


def _ids(ids) -> str:
    return ", ".join(str(i) for i in ids)


def _assemble(cfg, out, lay, t_start, dead, n, described) -> SweepSummary:
    parts = part_files(out)
    writer = ResultWriter.reopen(working_file(out), cfg, lay)
    writer.target = out
    try:
        t_merge = time.perf_counter()
        absorb_parts(writer, parts, cfg.fingerprint())
        writer.file.attrs["merge_s"] = time.perf_counter() - t_merge
        writer.file.attrs["processes"] = n
        infos = [read_part(p) for p in parts]
        grid_points = sum(i["grid_points"] for i in infos)
        grid_s = max((i["grid_s"] for i in infos), default=0.0)
        compile_s = max((i["compile_s"] for i in infos), default=0.0)
        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        missing = writer.missing
        if missing.size:
            who = f"process(es) {_ids(dead)} stopped before finishing; " if dead else ""
            raise SweepIncomplete(
                f"{out} is incomplete: {missing.size} of {writer.done.size} chunks are missing "
                f"({who}their finished chunks are kept in {parts_dir(out)}); to finish it, "
                f"{_resume_command(cfg, out, distributed=True)}"
            )
        _finish_result(writer, cfg.compress)
    finally:
        writer.close()
    computed = sum(i["chunks"] for i in infos)
    return SweepSummary(
        out,
        "complete",
        cfg.size,
        computed,
        int(writer.done.size) - computed,
        elapsed,
        grid_points / grid_s if grid_s > 0 else 0.0,
        compile_s,
        described,
        _describe_work(lay),
        None,
        n,
    )


def merge_parts(out: Path, log=None) -> tuple[ResultWriter, int]:
    """`hosejax merge`: assemble `out` from the parts a multi-process run left beside it.

    Returns (the closed writer, chunks taken). The config comes from the parts themselves."""
    from hosejax.sweep.config import parse_config

    out = Path(out)
    parts = part_files(out)
    if not parts:
        where = parts_dir(out)
        raise SweepError(
            f"{where}: no part files to merge (a multi-process run of {out} writes its parts there)"
        )
    info = read_part(parts[0])
    cfg = parse_config(info["config"], source=f"{parts[0]} (its stored config)")
    cfg = dataclasses.replace(cfg, name=info["name"], description=info["description"])
    if cfg.fingerprint() != info["fingerprint"]:
        raise SweepError(
            f"{parts[0]}: its stored config no longer gives the same sweep with this version of "
            "hosejax; finish the run with hosejax sweep CONFIG --resume instead"
        )
    lay = layout(cfg, per_task=stored_plan(parts[0]))
    for part in parts[1:]:
        try:
            check_resumable(part, cfg)
        except ResultError as err:
            raise SweepError(str(err)) from None
    n = info["num_processes"]
    described = f"{n} processes ({info['devices']} on process {info['process_id']})"
    with locking.hold(out, "hosejax run"):
        return _merge_locked(out, cfg, lay, parts, described)


def _merge_locked(out, cfg, lay, parts, described) -> tuple[ResultWriter, int]:
    working = working_file(out)
    if working.exists():
        try:
            writer = ResultWriter.reopen(working, cfg, lay)
        except ResultError as err:
            raise SweepError(str(err)) from None
    else:
        writer = ResultWriter.create(out, cfg, lay, described, jax.__version__)
    writer.target = out
    try:
        taken = absorb_parts(writer, parts, cfg.fingerprint())
        if not writer.missing.size:
            _finish_result(writer)
    finally:
        writer.close()
    return writer, taken
