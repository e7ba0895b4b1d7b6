"""The closed-loop rollout: nonlinear plant + hybrid controller + observer under ``lax.scan``.

The recipe: the `ClosedLoop` term (`jflex.simulation._closed_loop`), the exponential AB2-PEC integrator
(`jflex.simulation._integrator`), the shaper's impulses between grid points (`jflex.simulation._impulses`), and the
metric accumulators fed by each step's dense information (`jflex.simulation._accumulators`), run by
the loop skeleton both rollouts share (`jflex.simulation._skeleton`). Every Table IV cell is within
2.8·10⁻⁴ of a tight DOP853 integration at 1 ms in every case (``benchmarks/accuracy.py``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from . import _integrator as integrator
from ._accumulators import default_metrics
from ._closed_loop import ClosedLoop, closed_loop
from ._compensation import with_nominal_velocity
from ..synthesis._design import Design
from ._impulses import Impulses, block_inputs, shaped_step_impulses
from ._integrator import StepInputs, StepState
from ._options import SimOptions
from ..plant._plant import Plant
from ._reference import STEP, Reference, command
from ._sampled_rollout import sampled_rollout
from ..synthesis._sampling import Sampling, check_sampling
from ._scan_parts import Carry, Trajectory, batch_zero, noise, spread
from ._skeleton import advance, first_carry, metrics_of, run_loop


def _check(plant: Plant, design: Design, reference: Reference, observer) -> None:
    if design.K.shape[0] != 2 * plant.n_dof and isinstance(observer, bool) and not observer:
        raise ValueError(f"full-state feedback needs a design of the plant's own size: the gain has "
                         f"{design.K.shape[0]} entries, the plant {2 * plant.n_dof} states (use the observer)")
    if design.Ki is not None and reference.kind != STEP:
        raise ValueError(f"integral action integrates the error to a shaped step; a {reference.kind} reference "
                         f"is not one (design without lqr.integral, or use a step)")


def rollout(plant: Plant, design: Design, reference: Reference, options: SimOptions, *,
            t_final: float, dt: float, observer=True, save_every: int = 0, sampling: Sampling | None = None,
            compensation=None):
    """Simulate the hybrid controller (eq. (18)) on the nonlinear plant from rest.

    **Arguments:** the true ``plant``; the ``design`` (gain, observer and the nominal plant of
    the feedforward); the ``reference``; ``options``; static ``t_final`` and ``dt`` (s);
    ``observer`` — reduced-order observer (True) or full-state feedback (False), a bool or a
    traced boolean, so both kinds of feedback share one compilation;
    ``save_every`` — keep every k-th step in a `Trajectory` (0: metrics only); ``sampling`` —
    a digital controller (`jflex.Sampling`; its period and delay whole numbers of ``dt``), None
    for the continuous one; ``compensation`` — the controller's friction compensation
    (`jflex.Compensation`), None for none.

    The design may come from a different model than ``plant`` (say a two-link design on a
    twenty-link pole): the hybrid controller sees the plant only through the measured cart
    position, so it then always runs with its observer, and ``x_hat`` in the `Trajectory` is
    the design model's estimate.

    **Returns:** ``(Metrics, Trajectory | None)``. Pure: ``jit``, ``vmap`` and ``grad`` apply.
    """
    _check(plant, design, reference, observer)
    if sampling is not None:
        check_sampling(sampling, dt)
        return sampled_rollout(plant, design, reference, options, sampling, t_final=t_final, dt=dt,
                               observer=observer, save_every=save_every, compensation=compensation)
    s = parts(plant, design, reference, options, t_final=t_final, dt=dt, observer=observer,
              compensation=compensation)
    carry, saved = run(s, save_every)
    metrics = metrics_of(s.accs, carry)
    if not save_every:
        return metrics, None
    return metrics, _trajectory(s.loop, reference, s.carry0.state, saved, save_every)


class Parts(NamedTuple):
    """What a continuous rollout is made of once its constants are computed: the `ClosedLoop`
    ``loop``, the integrator's constants ``solver``, the shaper's impulses ``imp``, the metric
    accumulators ``accs`` (by name), the first ``carry0``, the noise ``nus`` at every step, the
    step ``h`` (s) and the number of steps."""

    loop: ClosedLoop
    solver: integrator.ExponentialAB2
    imp: Impulses
    accs: dict
    carry0: Carry
    nus: jnp.ndarray
    h: float
    n_steps: int


def parts(plant: Plant, design: Design, reference: Reference, options: SimOptions, *,
          t_final: float, dt: float, observer=True, compensation=None) -> Parts:
    """The `Parts` of `rollout`'s continuous loop (`run` runs them; the benchmarks also run
    `step_of` alone, or the loop with fewer accumulators)."""
    n_steps, h = int(round(t_final / dt)), float(dt)
    nus = noise(options, n_steps)
    comp = with_nominal_velocity(compensation, design, reference, h, n_steps)
    zero = batch_zero((plant, design, reference, options, comp), nus[0])
    grid_times = lax.stop_gradient(reference.shaper.times)
    design, reference, options, comp = spread((design, reference, options, comp), 1.0 + zero)
    loop = closed_loop(plant, design, reference, options, observer, comp)
    solver = integrator.init(loop, h, options.bound)
    imp = shaped_step_impulses(reference, design.K[0], loop.L, loop.b, h, grid_times)
    accs = default_metrics(loop, imp, reference, options, h, n_steps * h)
    x0 = jnp.zeros(2 * plant.n_dof).at[1:plant.n_dof].set(options.initial_angles)
    controller_states = design.K.shape[0] - 1 + (design.Ki is not None)      # the observer's, and ξ
    y0 = integrator.initial_state(solver, loop, jnp.concatenate([x0, jnp.zeros(controller_states)]) + zero,
                                  nus[0], zero)
    return Parts(loop, solver, imp, accs, first_carry(accs, y0, zero), nus, h, n_steps)


def only_metrics(s: Parts, names) -> Parts:
    """``s`` with only the accumulators ``names`` (the benchmarks' floor: the loop with
    ``("divergence",)`` is the integration alone, no peak search or settling)."""
    return s._replace(accs={k: s.accs[k] for k in names},
                      carry0=s.carry0._replace(metrics={k: s.carry0.metrics[k] for k in names}))


def run(s: Parts, save_every: int = 0):
    """The loop of `Parts` ``s`` from its first carry (`jflex.simulation._skeleton.run_loop`):
    ``(the last Carry, the per-step samples (t, z, u) of every step if save_every else None)``."""
    h, imp = s.h, s.imp

    def inputs(state: StepState, nu_pairs) -> StepInputs:
        # The impulses' kicks are scattered into per-step inputs once a block, inside the
        # checkpoint: in reverse mode their cotangent is gathered once a block (a loop constant
        # read at every step would accumulate all the impulses' cotangents at every step), and
        # the backward pass recomputes them instead of keeping a kick per step of the rollout.
        kicks, dus = block_inputs(imp, state.k, nu_pairs.shape[0])
        return StepInputs(nu_pairs[:, 0], nu_pairs[:, 1], kicks, dus)

    sample = (lambda y: (y.k * h, y.z, y.u)) if save_every else None
    return run_loop(_step(s), s.accs, s.carry0, s.nus, s.n_steps, block_inputs=inputs, sample=sample)


def _step(s: Parts):
    """The integrator's step of `Parts` ``s``: ``(state, inputs) -> (state, dense)``."""
    return functools.partial(integrator.step, s.solver, s.loop)


def step_of(s: Parts, carry: Carry, inputs: StepInputs) -> Carry:
    """One step of the loop and of every accumulator."""
    return advance(_step(s), s.accs, carry, inputs)


def _trajectory(loop, reference: Reference, y0: StepState, saved, every: int) -> Trajectory:
    """The start and every ``every``-th step of the per-step samples ``(t, z, u)``."""
    ts, zs, us = (a.reshape((-1,) + a.shape[2:])[every - 1::every] for a in saved)
    n, nx = loop.n, 2 * loop.n
    estimate = loop.controller.estimate
    x_hat = jax.vmap(lambda z: estimate(z, 0.0)[1])(zs)
    rs = jax.vmap(lambda t: command(reference, t)[0])(ts)
    z0 = y0.z
    return Trajectory(jnp.concatenate([jnp.zeros(1), ts]), jnp.concatenate([z0[None, :n], zs[:, :n]]),
                      jnp.concatenate([z0[None, n:nx], zs[:, n:nx]]), jnp.concatenate([y0.u[None], us]),
                      jnp.concatenate([estimate(z0, 0.0)[1][None], x_hat]),
                      jnp.concatenate([command(reference, 0.0)[0][None], rs]))


rollout_jit = jax.jit(rollout, static_argnames=("t_final", "dt", "save_every"))
"""`rollout` under ``jit`` (``t_final``, ``dt`` and ``save_every`` static; ``observer`` and
``sampling`` traced)."""
