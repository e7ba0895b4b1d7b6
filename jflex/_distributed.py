"""A sweep over several processes with ``jax.distributed``: on one machine by a launcher that
starts the workers and watches them, or on several machines by starting each worker by hand.

Every worker computes every chunk together (each chunk's batch sharded over the devices of all
processes, CPU collectives by Gloo); process 0 alone prints, writes the checkpoint and the
results. A worker that dies takes the run down: the launcher stops the others and says so in
one line, and ``--resume`` continues from the chunks already saved.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from ._devices import HOST_DEVICE_FLAGS

# the JAX processes of a worker give up on a silent peer after this long (s)
HEARTBEAT_S = 10
# the exit status of a worker whose peer went away (its collective failed): the launcher names
# the worker that ended first instead
PEER_LOST = 3
# set in the workers' environment by `launch`
LAUNCHED = "JFLEX_LAUNCHED_WORKER"


def initialize(coordinator: str, processes: int, process_id: int) -> None:
    """``jax.distributed.initialize`` on CPU with Gloo collectives; before any JAX computation."""
    import jax

    if not 0 <= process_id < processes:
        raise ValueError(f"--process-id {process_id} is invalid: expected 0 … {processes - 1}")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=processes,
                               process_id=process_id, heartbeat_timeout_seconds=HEARTBEAT_S)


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
    all end well, else 1 after one line naming the worker that failed."""
    argv = _without(argv, "--processes")
    coord = f"localhost:{free_port()}"
    cores = max(1, (os.cpu_count() or 1) // processes)
    env = dict(os.environ, **{LAUNCHED: "1"})
    env.setdefault("XLA_FLAGS", HOST_DEVICE_FLAGS.format(n=cores))
    procs = []
    for i in range(processes):
        cmd = [sys.executable, "-m", "jflex.cli", *argv, "--coordinator", coord,
               "--num-processes", str(processes), "--process-id", str(i)]
        quiet = {} if i == 0 else {"stdout": subprocess.DEVNULL, "stderr": subprocess.PIPE}
        procs.append(subprocess.Popen(cmd, env=env, **quiet))
    try:
        return _watch(procs, checkpoint)
    except KeyboardInterrupt:
        _stop(procs, checkpoint)
        raise KeyboardInterrupt("(every worker stopped" + (f"; --resume continues from '{checkpoint}')"
                                                            if checkpoint else ")")) from None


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
    saved chunk is whole, by its atomic rename) and remove a half-written chunk's temporary file."""
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()
    if checkpoint is not None:
        for tmp in Path(checkpoint).glob(".chunk_*.tmp"):
            tmp.unlink(missing_ok=True)
