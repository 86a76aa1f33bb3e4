"""Multi-process sweeps on JAX's own multi-controller runtime (`jax.distributed`).

Each process computes on its own local devices; nothing is communicated while chunks run. The runtime
gives the processes their identity and four synchronisation points (see `runner.run_sweep`):

1. every process checks that it can start (same config, same output, the resume state), and all learn
   whether all can (`gather`, a CPU collective: gloo);
2. process 0 prepares the result file (absorbing the parts of an earlier, unfinished multi-process
   run) and sends every process the chunks still missing (`broadcast`); chunk i of that list goes to
   process i mod N, so the shares are disjoint, deterministic and cover every missing chunk;
3. each process writes its share into its own part file on the shared filesystem;
4. the processes that are still alive meet (`live_processes`, a barrier that a dead process cannot
   block: the runtime runs with `jax_enable_recoverability`, and a process that stops sending heartbeats
   for `heartbeat_timeout_s` is dropped), and process 0 assembles the result from all parts. Chunks of a
   process that died stay missing; `--resume` recomputes exactly those.

Stdout carries only hosejax's own lines: the runtime's libraries print on it from C++ (gloo's
"[Gloo] Rank 0 is connected to 1 peer ranks ..." when the first collective connects), so every call
into the runtime runs with the process's stdout pointed at its stderr (`_stdout_to_stderr`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import math
import os
import re
import socket
import sys
import time

import numpy as np

from hosejax.errors import UserError

__all__ = [
    "DistributedError",
    "ProcessGroup",
    "cluster_environment",
    "initialize",
    "gather",
    "broadcast",
    "live_processes",
    "leave",
]

#: how long a process that stopped sending heartbeats is waited for, and how long `initialize` waits
#: for all processes to connect (seconds; `hosejax sweep --startup-timeout`)
HEARTBEAT_TIMEOUT_S = 100
INIT_TIMEOUT_S = 120

_ADDRESS = re.compile(r"^(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


class DistributedError(UserError, ValueError):
    """The multi-process runtime cannot be joined as asked (flags, address, other processes)."""


@dataclasses.dataclass(frozen=True)
class ProcessGroup:
    """This process's place in a multi-process run."""

    process_id: int
    num_processes: int
    coordinator: str
    how: str = "flags"  # or the name of the cluster environment it came from, e.g. "SLURM"

    @property
    def is_main(self) -> bool:
        return self.process_id == 0

    def describe(self) -> str:
        return f"process {self.process_id} of {self.num_processes}"


def check_flags(coordinator: str | None, num_processes: int | None, process_id: int | None):
    """Validate --coordinator/--num-processes/--process-id: all three or none."""
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if not any(given):
        return None
    if not all(given):
        missing = [
            flag
            for flag, v in zip(
                ("--coordinator", "--num-processes", "--process-id"),
                (coordinator, num_processes, process_id),
                strict=True,
            )
            if v is None
        ]
        raise DistributedError(
            f"a multi-process run needs --coordinator HOST:PORT, --num-processes N and "
            f"--process-id I together; missing {', '.join(missing)}"
        )
    match = _ADDRESS.match(coordinator)
    if not match or not 0 < int(match.group(2)) < 65536:
        raise DistributedError(
            f"--coordinator {coordinator}: give HOST:PORT, e.g. 127.0.0.1:12345 or node01:12345 "
            "(the host of process 0 and a free port)"
        )
    if num_processes < 1:
        raise DistributedError(f"--num-processes must be at least 1, got {num_processes}")
    if not 0 <= process_id < num_processes:
        raise DistributedError(
            f"--process-id must be between 0 and {num_processes - 1} "
            f"(--num-processes {num_processes}), got {process_id}"
        )
    return coordinator, num_processes, process_id


def cluster_environment() -> tuple[str, int] | None:
    """(name, number of processes) of a cluster launcher that started several of us, or None.

    These are the environments `jax.distributed.initialize()` reads by itself: SLURM (`srun`) and
    Open MPI (`mpirun`).
    """
    env = os.environ
    slurm = ("SLURM_JOB_ID", "SLURM_STEP_NODELIST", "SLURM_NTASKS", "SLURM_PROCID", "SLURM_LOCALID")
    if all(k in env for k in slurm) and int(env["SLURM_NTASKS"]) > 1:
        return "SLURM", int(env["SLURM_NTASKS"])
    if "OMPI_MCA_orte_hnp_uri" in env and int(env.get("OMPI_COMM_WORLD_SIZE", "1")) > 1:
        return "Open MPI", int(env["OMPI_COMM_WORLD_SIZE"])
    return None


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    heartbeat_timeout_s: int = HEARTBEAT_TIMEOUT_S,
    init_timeout_s: float = INIT_TIMEOUT_S,
    log=None,
) -> ProcessGroup | None:
    """Join the multi-process runtime: from the flags, else from a cluster environment, else None
    (a single-process run). Call before anything touches a JAX device."""
    import jax

    flags = check_flags(coordinator, num_processes, process_id)
    how = "flags"
    if flags is None:
        found = cluster_environment()
        if found is None:
            return None
        how = found[0]
    if flags is not None and flags[1] == 1:
        return None  # one process: nothing to coordinate
    if jax.distributed.is_initialized():
        raise DistributedError("jax.distributed is already initialized in this process")
    # CPU collectives between processes (the start-up checks) go over gloo; a process that dies must
    # not take the others down with it (their finished chunks are merged, its own are reported missing)
    for option, value in (
        ("jax_cpu_collectives_implementation", "gloo"),
        ("jax_enable_recoverability", True),
    ):
        try:
            jax.config.update(option, value)
        except (AttributeError, ValueError):  # an older JAX without the option
            pass
    if log is not None:
        where = f"coordinator {flags[0]}" if flags is not None else f"from the {how} environment"
        count = flags[1] if flags is not None else found[1]
        ident = f"process {flags[2]}" if flags is not None else "a process"
        log(f"joining a {count}-process run as {ident} ({where}); waiting for the others ...")
    if (
        flags is not None
    ):  # the runtime aborts (a C++ stack trace) where these fail: check them first
        _rendezvous(flags[0], flags[1], flags[2], init_timeout_s)
    try:
        with _stdout_to_stderr():
            _join(jax, flags, heartbeat_timeout_s, init_timeout_s)
    except Exception as err:  # the runtime raises several types (XlaRuntimeError, ValueError, ...)
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        target = flags[0] if flags is not None else f"the {how} coordinator"
        raise DistributedError(
            f"could not join the multi-process run at {target} within {init_timeout_s} s: {first}. "
            "Start every process (0 to N-1) with the same --coordinator, and check that process 0's "
            "host and port are reachable from all of them"
        ) from None
    if flags is not None:
        coordinator = flags[0]
    else:  # found by the cluster launcher's environment: the runtime knows where it joined
        from jax._src import distributed as _runtime

        coordinator = str(_runtime.global_state.coordinator_address)
    return ProcessGroup(jax.process_index(), jax.process_count(), coordinator, how)


def _join(jax, flags, heartbeat_timeout_s: int, init_timeout_s: float) -> None:
    if flags is not None:
        jax.distributed.initialize(
            flags[0],
            flags[1],
            flags[2],
            initialization_timeout=max(1, math.ceil(init_timeout_s)),
            heartbeat_timeout_seconds=heartbeat_timeout_s,
        )
    else:
        jax.distributed.initialize(
            initialization_timeout=max(1, math.ceil(init_timeout_s)),
            heartbeat_timeout_seconds=heartbeat_timeout_s,
        )


@contextlib.contextmanager
def _stdout_to_stderr():
    """For the block, file descriptor 1 is a copy of 2: what the runtime's C and C++ code prints on
    stdout goes to stderr. The buffers (Python's and C's) are flushed on the way in and out, so that
    what was written before the block goes to stdout and what the block wrote to stderr."""
    try:
        sys.stdout.flush()
        _flush_c_stdio()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # no stdout to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass


def _split_address(address: str) -> tuple[str, int]:
    host, port = address.rsplit(":", 1)
    return host.strip("[]"), int(port)


def _family(host: str) -> int:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def _rendezvous(address: str, n: int, me: int, timeout_s: float) -> None:
    """Meet every process on the coordinator's port before the runtime starts, so that the failures
    it would abort on (a port in use, a process 0 that never comes, a process that never joins, two
    processes with one id) end with one line (`DistributedError`) instead.

    Process 0 listens on the port, waits (at most `timeout_s`) for a hello from each of 1 .. n-1, then
    answers them all ``go`` and closes the port, which the runtime's coordinator then takes; the others
    connect (retrying until process 0 listens) and wait for the answer."""
    host, port = _split_address(address)
    deadline = time.monotonic() + timeout_s
    wait_more = "(--startup-timeout to wait longer)"
    if me == 0:
        listener = socket.socket(_family(host), socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind(("", port))
        except OSError as err:
            listener.close()
            why = (
                "is in use"
                if err.errno == errno.EADDRINUSE
                else f"cannot be opened ({err.strerror})"
            )
            raise DistributedError(
                f"--coordinator {address}: port {port} {why} on this host (process 0 runs the "
                "coordinator there); choose another free port for every process"
            ) from None
        listener.listen(n)
        peers: dict[int, socket.socket] = {}
        try:
            while len(peers) < n - 1:
                left = deadline - time.monotonic()
                if left <= 0:
                    absent = [str(i) for i in range(1, n) if i not in peers]
                    for conn in peers.values():
                        _say(conn, "stop: process(es) " + ", ".join(absent) + " never joined")
                    raise DistributedError(
                        f"process(es) {', '.join(absent)} did not join the {n}-process run at "
                        f"{address} within {timeout_s:g} s {wait_more}; start every process 0 to "
                        f"{n - 1} with the same --coordinator and --num-processes"
                    )
                listener.settimeout(min(left, 1.0))
                try:
                    conn, _ = listener.accept()
                except TimeoutError:
                    continue
                conn.settimeout(max(1.0, min(10.0, left)))
                try:
                    hello = conn.recv(64).decode(errors="replace").split()
                except OSError:
                    conn.close()
                    continue
                if len(hello) != 3 or hello[0] != "hosejax" or not hello[1].isdigit():
                    conn.close()  # not one of ours (a port scanner, another program)
                    continue
                pid, count = int(hello[1]), hello[2]
                if count != str(n) or pid in peers or not 0 < pid < n:
                    why = (
                        f"--num-processes {count} where process 0 has {n}"
                        if count != str(n)
                        else f"process id {pid} is taken or not in 1 .. {n - 1}"
                    )
                    _say(conn, f"stop: {why}")
                    conn.close()
                    continue
                peers[pid] = conn
            for conn in peers.values():
                _say(conn, "go")
            for conn in peers.values():  # the others close first (their side keeps TIME_WAIT)
                try:
                    conn.recv(1)
                except OSError:
                    pass
        finally:
            for conn in peers.values():
                conn.close()
            listener.close()
        return
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise DistributedError(
                f"process 0 did not answer at {address} within {timeout_s:g} s {wait_more}; start "
                "process 0 with the same --coordinator, and check that its host and port are "
                "reachable from this one"
            )
        try:
            conn = socket.create_connection((host, port), timeout=min(left, 2.0))
        except OSError:
            time.sleep(min(0.2, max(0.0, left)))
            continue
        with conn:
            try:
                conn.sendall(f"hosejax {me} {n}\n".encode())
                conn.settimeout(max(1.0, deadline - time.monotonic()))
                answer = conn.recv(256).decode(errors="replace").strip()
            except OSError:
                answer = ""
        if answer == "go":
            return
        if answer.startswith("stop: "):
            raise DistributedError(f"process 0 at {address} refused this process: {answer[6:]}")
        if not answer:  # the listener went (process 0 stopped waiting, or another program): retry
            time.sleep(0.2)
            continue
        raise DistributedError(
            f"{address} is not a hosejax coordinator (it answered {answer[:40]!r})"
        )


def _say(conn: socket.socket, text: str) -> None:
    try:
        conn.sendall((text + "\n").encode())
    except OSError:
        pass


def gather(values) -> np.ndarray:
    """Every process's `values` (a 1-D integer vector), stacked in process order on every process."""
    from jax.experimental import multihost_utils

    row = np.atleast_1d(np.asarray(values, np.int64))
    with _stdout_to_stderr():  # the first collective connects gloo, which says so on stdout
        table = multihost_utils.process_allgather(row)
    return np.asarray(table).reshape(-1, row.size)


def broadcast(values, is_source: bool) -> np.ndarray:
    """Process 0's `values` (a 1-D integer vector) on every process; the others pass a same-shape one."""
    from jax.experimental import multihost_utils

    with _stdout_to_stderr():
        got = multihost_utils.broadcast_one_to_all(
            np.asarray(values, np.int64), is_source=is_source
        )
    return np.asarray(got)


def live_processes(name: str) -> list[int]:
    """A barrier of the processes still alive; returns their ids (the same list on all of them)."""
    import jax
    from jax.experimental import multihost_utils

    live_devices = getattr(multihost_utils, "live_devices", None)
    with _stdout_to_stderr():
        if live_devices is None:  # an older JAX: a plain barrier (a dead process stops the others)
            multihost_utils.sync_global_devices(name)
            return list(range(jax.process_count()))
        alive: set[int] = set()
        try:
            with live_devices(jax.devices()) as devices:  # a barrier on entry and on exit
                alive = {d.process_index for d in devices}
        except multihost_utils.ProcessFailureError as err:  # one died between the two
            alive -= {d.process_index for d in err.failed_devices}
    return sorted(alive)


def leave(group: ProcessGroup) -> None:
    """Leave the runtime so that no process is left talking to a coordinator that has gone.

    Process 0 hosts the coordinator: the others disconnect at once, and process 0 waits until every
    other process has disconnected (or has been found dead) before it shuts the coordinator down. A
    process still connected when the coordinator goes would be aborted by the runtime.
    """
    import jax

    if not jax.distributed.is_initialized():
        return
    if group.is_main:
        try:
            from jax._src import distributed as _runtime

            client = _runtime.global_state.client
            others = list(range(group.num_processes))
            while set(client.get_live_nodes(others)) - {0}:  # a barrier of the live ones
                time.sleep(0.05)
        except Exception:  # noqa: BLE001 - an older runtime without it: shut down as usual
            pass
    with _stdout_to_stderr():
        jax.distributed.shutdown()
