"""One single-threaded XLA device per CPU core, for batched work sharded over devices.

XLA-CPU runs each kernel of a vmapped rollout step across all cores, and for kernels this small
the threads spend their time synchronising. Splitting the batch instead — one host device per
core, each single-threaded, the batch sharded over them (`jflex.runs._sweep`) — measured 1.4× faster
on 2 cores (`benchmarks/throughput.py`). The flags only concern the CPU platform: on a GPU
machine the GPU stays the default device and they change nothing.
"""

from __future__ import annotations

import os

HOST_DEVICE_FLAGS = ("--xla_force_host_platform_device_count={n} --xla_cpu_multi_thread_eigen=false "
                     "intra_op_parallelism_threads=1")


def use_host_devices(n: int | None = None) -> bool:
    """Ask for ``n`` (default: one per core) single-threaded CPU devices through ``XLA_FLAGS``.

    Must run before JAX starts its backends (importing jax and jflex does not). Leaves a user's
    own ``XLA_FLAGS`` alone; returns whether it set them.
    """
    if "XLA_FLAGS" in os.environ:
        return False
    os.environ["XLA_FLAGS"] = HOST_DEVICE_FLAGS.format(n=n or os.cpu_count() or 1)
    return True
