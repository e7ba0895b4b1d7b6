"""Reference signals: a step or a minimum-jerk move of the cart, convolved with a shaper.

The desired state is ``x_d = (r, 0, …, 0, ṙ, 0, …, 0)`` (the pole upright) with
``r(t) = Σ A_i c(t − t_i)``, ``c`` the command. The feedforward is the cart row of the inverse
dynamics of that nominal trajectory (eq. (7)); for a step it vanishes between the steps.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ..shaping import Shaper

STEP, MIN_JERK = "step", "min_jerk"


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Reference:
    """A shaped command. ``kind`` is ``"step"`` or ``"min_jerk"`` (static).

    **Fields:** ``shaper`` (impulses; one impulse ``(1, 0)`` = unshaped), ``move`` (m, the
    distance), ``duration`` (s, of the minimum-jerk command; unused for a step).
    """

    shaper: Shaper
    move: jnp.ndarray
    duration: jnp.ndarray
    kind: str = dataclasses.field(default=STEP, metadata=dict(static=True))


def unshaped() -> Shaper:
    return Shaper(jnp.ones(1), jnp.zeros(1))


def step_reference(shaper: Shaper | None = None, move=1.0) -> Reference:
    return Reference(unshaped() if shaper is None else shaper, jnp.asarray(float(move)),
                     jnp.asarray(0.0), STEP)


def min_jerk_reference(duration, shaper: Shaper | None = None, move=1.0) -> Reference:
    if not float(duration) > 0:
        raise ValueError(f"duration = {duration} is invalid: a minimum-jerk move needs a positive duration (s)")
    return Reference(unshaped() if shaper is None else shaper, jnp.asarray(float(move)),
                     jnp.asarray(float(duration)), MIN_JERK)


def _min_jerk(s):
    """Position, velocity, acceleration of the unit minimum-jerk profile at normalised time s."""
    inside = (s > 0) & (s < 1)
    sc = jnp.clip(s, 0.0, 1.0)
    pos = sc**3 * (10 - 15 * sc + 6 * sc**2)
    vel = jnp.where(inside, 30 * sc**2 * (1 - sc) ** 2, 0.0)
    acc = jnp.where(inside, 60 * sc * (1 - sc) * (1 - 2 * sc), 0.0)
    return pos, vel, acc


def command(ref: Reference, t):
    """Shaped cart reference ``(r, ṙ, r̈)`` at time ``t`` (scalar)."""
    A, ti = ref.shaper.amplitudes, ref.shaper.times
    tau = t - ti
    if ref.kind == STEP:
        r = ref.move * jnp.sum(A * (tau >= 0))
        return r, jnp.zeros_like(r), jnp.zeros_like(r)
    T = ref.duration
    pos, vel, acc = _min_jerk(tau / T)
    return (ref.move * jnp.sum(A * pos), ref.move * jnp.sum(A * vel) / T,
            ref.move * jnp.sum(A * acc) / T**2)

