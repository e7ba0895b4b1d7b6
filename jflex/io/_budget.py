"""What a run will cost, estimated before it starts: steps, wall time and memory, and a
one-line refusal when that is more than this machine has (``--force`` runs it anyway).

The rates are this project's measured ones (2 CPU cores, the paper's 6-state loop): a single
rollout about 1.4e5 steps per wall second; a batch 2.5e6 rollout-steps per second (the 10⁶-sample
sweep; the throughput benchmark's 1024-sample batch reaches 8e6), both scaling as the square of
the state count (the step is a few dense matrix-vector products). The estimate is for saying
how long a run will take and refusing what cannot reasonably finish, not for planning.
"""

from __future__ import annotations

import os
from typing import NamedTuple

SINGLE_STEPS_PER_S = 1.4e5
BATCH_STEPS_PER_S = 2.5e6
PAPER_STATES = 6
# refused without --force: an estimate beyond twelve hours, or beyond half the memory
MAX_WALL_S = 12 * 3600.0
# a run estimated longer than this says so before it starts
LONG_RUN_S = 60.0
MEMORY_SHARE = 0.5
# beyond these no machine runs it (float64 step counters, int32 loop indices)
MAX_STEPS = 2**31 - 1
MAX_STATES = 2000


class Budget(NamedTuple):
    steps: int
    states: int
    rollouts: int
    wall_s: float
    bytes: float

    def describe(self) -> str:
        return (f"{self.rollouts:,} rollout(s) of {self.steps:,} steps with {self.states} states: about "
                f"{_duration(self.wall_s)} and {self.bytes / 2**30:.3g} GiB")


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.3g} h"


def machine_memory() -> float:
    """Physical memory in bytes (POSIX), or 8 GiB where it cannot be read."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):   # pragma: no cover - not POSIX
        return 8.0 * 2**30


def steps_of(t_final: float, dt: float) -> int:
    """``t_final / dt`` (a horizon and a step, s, both positive), refused beyond `MAX_STEPS`."""
    steps = t_final / dt
    if not steps <= MAX_STEPS:
        raise ValueError(f"simulation.t_final / simulation.dt = {steps:.3g} steps is beyond what jflex "
                         f"can run ({MAX_STEPS:,}); lengthen dt or shorten t_final")
    return int(round(steps))


def estimate(t_final: float, dt: float, n_states: int, rollouts: int = 1, saved_every: int = 0,
             batched: bool = False, per_sample_floats: int = 0) -> Budget:
    """The `Budget` of ``rollouts`` rollouts over ``t_final`` at steps of ``dt`` (s; ``saved_every``
    > 0: trajectories kept every that many steps; ``per_sample_floats`` kept per rollout, as a
    sweep does)."""
    steps = steps_of(t_final, dt)
    scale = (max(n_states, PAPER_STATES) / PAPER_STATES) ** 2
    rate = BATCH_STEPS_PER_S if batched else SINGLE_STEPS_PER_S
    wall = rollouts * steps * scale / rate
    # the state and its observer, the input and outputs per saved point; the sweep's results
    traj = (steps // saved_every + 1) * (3 * n_states + 4) * 8.0 * (rollouts if not batched else 1) if saved_every else 0
    mem = traj + rollouts * per_sample_floats * 8.0 + 200 * n_states * n_states * 8.0
    return Budget(steps, n_states, rollouts, wall, mem)


def check_budget(b: Budget, force: bool, what: str) -> None:
    """Refuse (one-line ``ValueError``) what exceeds the machine, unless ``force``."""
    if b.states > MAX_STATES:
        raise ValueError(f"{what}: {b.states} states is beyond what jflex can design for "
                         f"({MAX_STATES}); use fewer links")
    if force:
        return
    have = machine_memory()
    if b.bytes > MEMORY_SHARE * have:
        raise ValueError(f"{what}: {b.describe()}, more than half of this machine's "
                         f"{have / 2**30:.3g} GiB; make it smaller, or pass --force")
    if b.wall_s > MAX_WALL_S:
        raise ValueError(f"{what}: {b.describe()}, beyond the {MAX_WALL_S / 3600:.0f} h jflex runs "
                         f"without asking; make it smaller, or pass --force")
