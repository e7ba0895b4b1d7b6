"""What both rollouts share: the saved `Trajectory`, the checkpoint blocks of the scan, the
measurement noise, and the batching helpers that keep a vmapped, differentiated loop's carry
per member from its first iteration."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._options import SimOptions


class Trajectory(NamedTuple):
    """Saved samples: ``t`` (T,), ``q`` (T, n), ``dq`` (T, n), ``u`` (T,), ``x_hat`` (T, 2n),
    ``r`` (T,) the shaped cart reference."""

    t: jnp.ndarray
    q: jnp.ndarray
    dq: jnp.ndarray
    u: jnp.ndarray
    x_hat: jnp.ndarray
    r: jnp.ndarray


class Carry(NamedTuple):
    """A rollout loop's carry: the integrator's state (a `StepState`, or the sampled loop's
    `SampledState`) and each accumulator's, by name."""

    state: NamedTuple
    metrics: dict


def checkpoint_block(n_steps: int) -> int:
    """The largest divisor of n_steps not above ~√n_steps (memory ∝ n/b + b for the gradient)."""
    target = max(1, int(n_steps**0.5))
    for b in range(target, 0, -1):
        if n_steps % b == 0:
            return b
    return 1


@jax.custom_jvp
def _per_member_tangent(x, one):
    """``x`` itself (no work in the forward program); its tangent is multiplied by ``one``, a 1
    for every member of a vmapped batch, so the tangent — and, in reverse mode, the cotangent
    inside a loop — is per member even where ``x`` is shared by the batch. Under vmap of a jvp
    the value comes out batched as well (a custom rule's primal and tangent share their
    batching), so nothing that must stay shared — a branch's predicate — may be derived from it."""
    return x


@_per_member_tangent.defjvp
def _per_member_tangent_jvp(primals, tangents):
    (x, one), (dx, _) = primals, tangents
    return x, dx * one


def is_float(a) -> bool:
    return jnp.issubdtype(jnp.result_type(a), jnp.floating)


def batch_zero(inputs, nu0):
    """A zero that depends on every input. Starting each carry entry from it makes the carry
    batched (under vmap) and differentiated (under jvp) from the first iteration, so the
    fixpoints of scan's and cond's vmap and jvp rules converge on the first pass instead of
    re-tracing the nested loops once per newly batched entry (halves the trace). The step
    counter stays unbatched: it keeps the impulse cond a branch."""
    floats = [a for a in jax.tree.leaves(inputs) if is_float(a) and jnp.size(a)]
    anchor = nu0 + sum(jnp.ravel(a)[0] for a in floats)
    return 0.0 * jnp.where(jnp.isfinite(anchor), anchor, 0.0)


def spread(shared, one):
    """The design, the reference and the options are shared by every member of a vmapped batch,
    so in the reverse pass the cotangents of the loop's constants derived from them would be
    summed over the batch at every step — a cross-device all-reduce a step when the batch is
    sharded. `_per_member_tangent` leaves the values as they are and makes their tangents per
    member: the loop then accumulates per member and the batch sum happens once, after it."""
    return jax.tree.map(lambda a: _per_member_tangent(a, one) if is_float(a) else a, shared)


def noise(options: SimOptions, n_steps: int):
    """The measurement noise at every step (none drawn when it is known to be zero)."""
    if isinstance(options.noise_std, jax.core.Tracer) or bool(np.any(np.asarray(options.noise_std) != 0)):
        return options.noise_std * jax.random.normal(options.noise_key, (n_steps + 1,))
    return jnp.zeros(n_steps + 1)
