"""A sweep over several processes with ``jax.distributed``: on one machine by a launcher that
starts the workers and watches them, or on several machines by starting each worker by hand.

Every worker computes every chunk together (each chunk's batch sharded over the devices of all
processes, CPU collectives by Gloo); process 0 alone prints, writes the checkpoint and the
results. A worker that dies takes the run down: the launcher stops the others and says so in
one line, and ``--resume`` continues from the chunks already saved.

No worker outlives its launcher: the workers run in a session of their own (a Ctrl-C at the
terminal reaches the launcher alone, which stops them and says so once), and on Linux each asks
the kernel to kill it when the launcher dies, however it dies (``PR_SET_PDEATHSIG``; a worker
whose launcher died before it asked sees that it has been reparented and ends at once).

A hand-started worker's ``--coordinator HOST:PORT`` is checked before ``jax.distributed`` sees
it (a malformed address there is a traceback or a crash): the form, the port, that the host
resolves (within `RESOLVE_S`), and, for process 0, which serves the coordinator on that port on
every interface of its machine, that the port is free.
"""

from __future__ import annotations

import errno
import ipaddress
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from ._devices import HOST_DEVICE_FLAGS
from ..io._signals import SIGNALS, Interrupted, deferred, join_responsively

# the JAX processes of a worker give up on a silent peer after this long (s): a loaded machine
# can hold a process off its core for seconds, and 10 s once lost a live peer under load
HEARTBEAT_S = 60
# the exit status of a worker whose peer went away (its collective failed): the launcher names
# the worker that ended first instead
PEER_LOST = 3
# set in the workers' environment by `launch`
LAUNCHED = "JFLEX_LAUNCHED_WORKER"
# the launcher's process id, in its workers' environment: a worker whose parent is another has
# lost its launcher (`die_with_launcher`)
LAUNCHER_PID = "JFLEX_LAUNCHER_PID"
# the host of --coordinator must resolve within this long (s)
RESOLVE_S = 5.0
# every process of a run must have joined within this long (s)
JOIN_S = 300
PORTS = (1, 65535)
# JAX's own override of the address that process 0 serves the coordinator on
BIND_VARIABLE = "JAX_COORDINATOR_BIND_ADDRESS"
_PR_SET_PDEATHSIG = 1


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the system tells it, else the
    machine's count."""
    n = os.cpu_count() or 1
    if hasattr(os, "sched_getaffinity"):
        n = min(n, len(os.sched_getaffinity(0)) or n)
    return max(1, n)


def check_processes(processes: int, force: bool = False) -> None:
    """``--processes N``: at least 1, and at most one worker per usable core unless ``force``."""
    if processes < 1:
        raise ValueError(f"--processes {processes} is invalid: expected an integer ≥ 1")
    cores = usable_cores()
    if processes > cores and not force:
        raise ValueError(f"--processes {processes} is more than the {cores} core(s) this machine gives "
                         f"the sweep (each worker is a process computing on a core of its own): give at "
                         f"most {cores}, or --force to start {processes} workers anyway")


def parse_address(address: str, flag: str = "--coordinator") -> tuple[str, int]:
    """``HOST:PORT`` (an IPv6 address in brackets, ``[::1]:1234``) as ``(host, port)``, the port
    in 1 … 65535; a malformed one is a one-line ``ValueError`` naming ``flag``."""
    form = (f"{flag} '{address}' is invalid: expected HOST:PORT, e.g. node0:12355 "
            f"(an IPv6 address in brackets: [::1]:12355)")
    m = re.fullmatch(r"\[([^\[\]]*)\]:([^:]*)|([^:\[\]]*):([^:]*)", address)
    if m is None:
        raise ValueError(form)
    host, port = (m.group(1), m.group(2)) if m.group(1) is not None else (m.group(3), m.group(4))
    if not host or not port or any(c.isspace() for c in host):
        raise ValueError(form)
    if m.group(1) is not None:
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise ValueError(f"{flag} '{address}': '[{host}]' is not an IPv6 address") from None
    if not re.fullmatch(r"[0-9]{1,5}", port) or not PORTS[0] <= int(port) <= PORTS[1]:
        raise ValueError(f"{flag} '{address}': the port '{port}' is invalid: expected an integer "
                         f"{PORTS[0]} … {PORTS[1]}")
    return host, int(port)


def resolve(host: str, port: int, address: str, timeout: float | None = None, flag: str = "--coordinator"):
    """``socket.getaddrinfo`` of ``host`` in a thread, given up after ``timeout`` s (default
    `RESOLVE_S`): a host that does not resolve is a one-line ``ValueError``, not a hang."""
    timeout = RESOLVE_S if timeout is None else timeout
    box: dict = {}

    def work():
        try:
            box["found"] = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as e:
            box["error"] = e

    t = threading.Thread(target=work, name="jflex-resolve", daemon=True)
    t.start()
    join_responsively(t, timeout)
    if t.is_alive():
        raise ValueError(f"{flag} '{address}': the host '{host}' did not resolve within {timeout:g} s "
                         f"(check its name and this machine's name service)")
    if "error" in box:
        e = box["error"]
        why = getattr(e, "strerror", None) or str(e) or type(e).__name__
        raise ValueError(f"{flag} '{address}': the host '{host}' cannot be resolved ({why})")
    return box["found"]


def check_port_free(port: int, address: str, flag: str = "--coordinator") -> None:
    """Process 0 serves the coordinator on ``port`` of every interface (JAX binds ``[::]:PORT``):
    refuse a port that another program holds, in one line, before JAX fails on it."""
    for family, host in ((socket.AF_INET6, "::"), (socket.AF_INET, "")):
        try:
            s = socket.socket(family, socket.SOCK_STREAM)
        except OSError:             # no IPv6 on this machine: the IPv4 test
            continue
        with s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)     # as the server does
            if family == socket.AF_INET6 and hasattr(socket, "IPV6_V6ONLY"):
                s.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)  # IPv4 too, as [::] does
            try:
                s.bind((host, port))
            except OSError as e:
                if e.errno == errno.EADDRINUSE:
                    raise ValueError(f"{flag} '{address}': port {port} is already in use on this machine, "
                                     f"where process 0 serves the coordinator: choose a free port") from None
                if e.errno == errno.EACCES:
                    raise ValueError(f"{flag} '{address}': port {port} may not be opened by this user "
                                     f"(ports below 1024 need privileges): choose a port from 1024") from None
                if family == socket.AF_INET6:
                    continue        # IPv6 present but not usable here: the IPv4 test
                raise ValueError(f"{flag} '{address}': port {port} cannot be opened "
                                 f"({e.strerror or e})") from None
            return


def check_worker(coordinator: str, processes: int, process_id: int) -> tuple[str, int]:
    """A hand-started worker's ``--coordinator``, ``--num-processes`` and ``--process-id``, all
    checked before anything starts: ``(host, port)``."""
    if processes < 1:
        raise ValueError(f"--num-processes {processes} is invalid: expected an integer ≥ 1")
    if not 0 <= process_id < processes:
        raise ValueError(f"--process-id {process_id} is invalid: expected 0 … {processes - 1} "
                         f"(--num-processes {processes})")
    host, port = parse_address(coordinator)
    resolve(host, port, coordinator)
    if process_id == 0:             # JAX serves on [::]:PORT, or where its variable says
        bind = os.environ.get(BIND_VARIABLE)
        if bind:
            check_port_free(parse_address(bind, BIND_VARIABLE)[1], bind, BIND_VARIABLE)
        else:
            check_port_free(port, coordinator)
    return host, port


def initialize(coordinator: str, processes: int, process_id: int) -> None:
    """``jax.distributed.initialize`` on CPU with Gloo collectives, after `check_worker`; before
    any JAX computation. The wait for the other processes is in a thread, so that a signal ends
    it at once (a C call would hold the main thread), and is given up after `JOIN_S` in one line
    (instead of JAX's abort, with its stack trace)."""
    check_worker(coordinator, processes, process_id)
    quiet_native_stdout()
    import jax

    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    # JAX's preemption service would take SIGTERM for itself (and the sweep would run on)
    jax.config.update("jax_enable_preemption_service", False)
    box: dict = {}

    def join():
        try:
            jax.distributed.initialize(coordinator_address=coordinator, num_processes=processes,
                                       process_id=process_id, heartbeat_timeout_seconds=HEARTBEAT_S,
                                       initialization_timeout=JOIN_S + 60)
        except BaseException as e:      # raised on in the main thread
            box["error"] = e

    t = threading.Thread(target=join, name="jflex-join", daemon=True)
    t.start()
    join_responsively(t, JOIN_S)
    if t.is_alive():
        raise TimeoutError(f"the {processes} processes of the run did not all join process 0 at "
                           f"--coordinator '{coordinator}' within {JOIN_S} s: start every --process-id "
                           f"0 … {processes - 1}, each with this --coordinator and --num-processes {processes}")
    e = box.get("error")
    if isinstance(e, jax.errors.JaxRuntimeError):   # the service or its connection failed: one line
        first = next((line for line in str(e).splitlines() if line.strip()), type(e).__name__)
        raise ConnectionError(f"process {process_id} of {processes} could not join the run at --coordinator "
                              f"'{coordinator}': {first.strip()}") from e
    if e is not None:
        raise e
    for s in SIGNALS:                   # SIGINT, SIGTERM, SIGHUP are the CLI's again (`jflex.io._signals`)
        handler = signal.getsignal(s)
        if callable(handler):
            signal.signal(s, handler)


def quiet_native_stdout() -> None:
    """Gloo writes '[Gloo] Rank 0 is connected to 1 peer ranks …' to the C++ standard output at
    a run's first collective: in a worker, file descriptor 1 goes to the null device and
    Python's ``sys.stdout`` (the table, the report) keeps the real output, as it was set up."""
    out = sys.stdout
    if out is None:
        return
    out.flush()
    try:
        real = os.dup(1)
    except OSError:                 # no descriptor 1 (a closed stdout is refused before this)
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    sys.stdout = open(real, "w", encoding=out.encoding, errors=out.errors,
                      buffering=1 if getattr(out, "line_buffering", False) else -1)


def die_with_launcher() -> None:
    """In a worker started by `launch` (``JFLEX_LAUNCHER_PID`` set): ask the kernel for a SIGKILL
    when the launcher dies (Linux), then end at once if it is already gone (this process has been
    reparented), which closes the race between the start and the request. Elsewhere nothing."""
    launcher = os.environ.get(LAUNCHER_PID)
    if not launcher:
        return
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):      # pragma: no cover - no prctl: the check below only
            pass
    if str(os.getppid()) != launcher:
        os._exit(PEER_LOST)


def is_main_process() -> bool:
    """Process 0 of a run over processes (the only process otherwise): it alone prints, holds
    the checkpoint folder and writes."""
    import jax

    return jax.process_index() == 0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _without(argv: list[str], flag: str) -> list[str]:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == flag:
            skip = True
        elif not a.startswith(flag + "="):
            out.append(a)
    return out


def launch(argv: list[str], processes: int, checkpoint: str | None) -> int:
    """Run ``jflex`` ``argv`` (a sweep, ``--processes`` left out) as ``processes`` workers on
    this machine; process 0's output is the command's. Returns the exit status: process 0's when
    all end well, else 1 after one line naming the worker that failed. Interrupted (SIGINT,
    SIGTERM, SIGHUP), it kills every worker, waits for them, removes a half-written chunk and
    raises the interruption on."""
    argv = _without(argv, "--processes")
    coord = f"localhost:{free_port()}"
    cores = max(1, usable_cores() // processes)
    env = dict(os.environ, **{LAUNCHED: "1", LAUNCHER_PID: str(os.getpid())})
    env.setdefault("XLA_FLAGS", HOST_DEVICE_FLAGS.format(n=cores))
    procs: list[subprocess.Popen] = []
    try:
        for i in range(processes):
            cmd = [sys.executable, "-m", "jflex.cli", *argv, "--coordinator", coord,
                   "--num-processes", str(processes), "--process-id", str(i)]
            # process 0 speaks for the run; the others' output would only repeat it (and an
            # unread pipe could fill and stop a worker)
            quiet = {} if i == 0 else {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
            procs.append(subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, start_new_session=True,
                                          **quiet))
        return _watch(procs, checkpoint)
    except KeyboardInterrupt as e:
        with deferred():
            _stop(procs, checkpoint)
        kept = "(every worker stopped" + (f"; --resume continues from '{checkpoint}')" if checkpoint else ")")
        raise (e.kept(kept) if isinstance(e, Interrupted) else KeyboardInterrupt(kept)) from None
    except BaseException:           # a worker that could not start (too many processes …)
        with deferred():
            _stop(procs, checkpoint)
        raise


def _watch(procs, checkpoint) -> int:
    while True:
        codes = [p.poll() for p in procs]
        failed = next((i for i, c in enumerate(codes) if c not in (None, 0)), None)
        if failed is not None:
            if codes[failed] == PEER_LOST:          # a consequence: give the cause a moment to show
                time.sleep(0.5)
                codes = [p.poll() for p in procs]
                failed = next((i for i, c in enumerate(codes) if c not in (None, 0, PEER_LOST)), failed)
            _stop(procs, checkpoint)
            code = codes[failed]
            if failed == 0 and code in (1, 2):
                return code             # process 0 said why itself (bad input, divergence)
            how = f"signal {-code}" if code < 0 else f"status {code}"
            where = f"; the finished chunks are in '{checkpoint}': --resume continues" if checkpoint else ""
            sys.stderr.write(f"jflex: error: sweep worker {failed} of {len(procs)} ended ({how}), so the "
                             f"sweep stopped{where}\n")
            return 1
        if all(c == 0 for c in codes):
            return 0
        time.sleep(0.05)


def _stop(procs, checkpoint=None) -> None:
    """Kill the workers still running (a peer is gone: their collectives cannot finish; every
    saved chunk is whole, by its atomic rename), wait for each, and remove a half-written
    chunk's temporary file."""
    for p in procs:
        if p.poll() is None:
            p.kill()
    for p in procs:
        p.wait()
    if checkpoint is not None:
        for tmp in Path(checkpoint).glob(".chunk_*.tmp"):
            tmp.unlink(missing_ok=True)
