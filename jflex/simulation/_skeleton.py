"""The loop both rollouts run, as diffrax's solvers share one interface: a step
``step(state, inputs) -> (state, dense)`` is all that differs. The skeleton feeds each step's
dense information to the metric accumulators, runs the steps in checkpointed blocks of about
√(steps) (the gradient's memory policy), saves what ``sample`` keeps of every step, and reads the
`Metrics` off the accumulators at the end."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from ._metrics import Metrics
from ._scan_parts import Carry, checkpoint_block


def first_carry(accs: dict, state, zero) -> Carry:
    """The loop's first `Carry`: the integrator's ``state`` and each accumulator's start."""
    return Carry(state, {k: a.init(state, zero) for k, a in accs.items()})


def advance(step, accs: dict, carry: Carry, inputs) -> Carry:
    """One ``step`` of the loop and of every accumulator."""
    state, dense = step(carry.state, inputs)
    return Carry(state, {k: a.update(carry.metrics[k], dense) for k, a in accs.items()})


def run_loop(step, accs: dict, carry0: Carry, nus, n_steps: int, *, block_inputs=None, sample=None):
    """``n_steps`` of ``step`` from ``carry0``, driven by the noise ``nus`` (n_steps + 1,):
    ``(the last Carry, what sample(state) keeps of every step, or None)``.

    A step's inputs are the noise pair ``(ν_k, ν_k+1)``, or what ``block_inputs(state,
    nu_pairs)`` makes of a block's pairs at the block's first state (the continuous loop
    scatters the shaper's kicks there). Each block is checkpointed, and each step within it: the
    backward pass of a block keeps only the carries and recomputes a step's intermediates where it
    needs them (measured 15–25 % faster than storing them, and less memory)."""
    block = checkpoint_block(n_steps)

    def one(carry: Carry, inputs):
        c1 = advance(step, accs, carry, inputs)
        return c1, (None if sample is None else sample(c1.state))

    @jax.checkpoint
    def run_block(carry: Carry, nu_pairs):
        inputs = (nu_pairs[:, 0], nu_pairs[:, 1]) if block_inputs is None else block_inputs(carry.state, nu_pairs)
        return lax.scan(jax.checkpoint(one), carry, inputs)

    pairs = jnp.stack([nus[:-1], nus[1:]], axis=1).reshape(n_steps // block, block, 2)
    return lax.scan(run_block, carry0, pairs)


def metrics_of(accs: dict, carry: Carry) -> Metrics:
    """The `Metrics` every accumulator reads off its last carry."""
    fields = {}
    for k, a in accs.items():
        fields.update(a.finalize(carry.metrics[k], carry.state))
    return Metrics(**fields)
