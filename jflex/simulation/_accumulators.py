"""Metric accumulators: each an ``(init, update, finalize)`` triple of pure functions over its own
state, fed by the integrator's `Dense` information of every step (optax's
``GradientTransformation`` is the model: a factory closes over the constants and returns the
pair of functions). `default_metrics` composes the ones behind `jflex.Metrics`.

``init(y0, zero)`` takes the first `StepState` and a zero that depends on every input (so the
state is batched from the first step); ``update(state, dense)`` runs every step;
``finalize(state, last)`` returns the state's `Metrics` fields from the last `StepState`.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax.numpy as jnp
from jax import lax

from ._closed_loop import ClosedLoop
from ._impulses import Impulses
from ._integrator import Dense, StepState
from ..numerics._linalg import dot
from ._peaks import hermite_absmax, kinked_hermite_absmax, kinked_hermite_at, quintic_absmax
from ._reference import STEP


class Accumulator(NamedTuple):
    init: Callable[[StepState, Any], Any]
    update: Callable[[Any, Dense], Any]
    finalize: Callable[[Any, StepState], dict]


def peaks(loop: ClosedLoop, imp: Impulses, h: float, is_step: bool) -> Accumulator:
    """``q_max``, ``dq_max``, ``u_max``: continuous-time peaks on every step from Hermite
    interpolants (`jflex.simulation._peaks`); a step holding an impulse is searched with its kinks."""
    n, nx, ctrl = loop.n, 2 * loop.n, loop.controller

    def kinked(d: Dense, here):
        """Impulses inside the step kink the velocities: jump of q̈ ≈ ΔU M_L⁻¹e1 (one kink per
        step is resolved exactly; several in one step are lumped at their weighted time), and
        u peaks just after them (the feedback's cubic, kinked there too)."""
        y0, y1 = d.y0, d.y1
        in_step = here * imp.dU         # an impulse at t_k itself is a kink at s = 0
        jump_u = jnp.sum(in_step)
        s_kink = jnp.where(jump_u == 0, 0.5,
                           jnp.sum(in_step * imp.sigma) / jnp.where(jump_u == 0, 1.0, jump_u) / h)
        s_kink = jnp.clip(s_kink, 0.0, 1.0)
        qp = hermite_absmax(y0.z[:n], y1.z[:n], y0.z[n:nx], y1.z[n:nx], h)    # q̈ jumps: no quintic
        dqp = kinked_hermite_absmax(y0.z[n:nx], y1.z[n:nx], y0.ddq, y1.ddq, h, jump_u * loop.b[n:nx], s_kink)
        fb0 = ctrl.feedback(ctrl.estimate(y0.z, d.nu)[1], y0.z[-1])
        fb1 = ctrl.feedback(ctrl.estimate(y1.z, d.nu)[1], y1.z[-1])
        # the feedback's rate jumps with the input: by (u_x·b_x + u_w·b_w)·ΔU
        fb_jump = (dot(ctrl.u_x, loop.b[:nx]) + dot(ctrl.u_w, loop.b[nx:])) * jump_u
        u_imp = imp.u_after + kinked_hermite_at(fb0, fb1, y0.fb_rate, y1.fb_rate, h, fb_jump, s_kink,
                                                imp.sigma / h)
        return qp, dqp, jnp.max(jnp.where(here, jnp.abs(ctrl.saturate(u_imp)), 0.0))

    def smooth(d: Dense, here):
        """No impulse: the peaks of q and q̇ from quintic Hermites (up to the accelerations,
        resp. jerks, at both ends) through the midpoint and a cubic on each half, and u's
        from the cubic of the feedback."""
        y0, y1 = d.y0, d.y1
        qp = quintic_absmax(y0.z[:n], y1.z[:n], y0.z[n:nx], y1.z[n:nx], y0.ddq, y1.ddq, h)
        dqp = quintic_absmax(y0.z[n:nx], y1.z[n:nx], y0.ddq, y1.ddq, y0.dddq, y1.dddq, h)
        if not is_step:
            return qp, dqp, jnp.zeros(())
        up = hermite_absmax(y0.u, y1.u, y0.fb_rate, y1.fb_rate, h)
        sat = ctrl.saturation
        return qp, dqp, jnp.where(sat > 0, jnp.minimum(up, sat), up)

    def init(y0, zero):
        return jnp.abs(y0.z[:n]), jnp.zeros(n) + zero, jnp.abs(y0.u)

    def update(state, d: Dense):
        q_max, dq_max, u_max = state
        here = imp.k == d.y0.k
        qp, dqp, u_imp_max = lax.cond(jnp.any(here), kinked, smooth, d, here)
        u_peak = jnp.maximum(jnp.maximum(jnp.abs(d.y0.u), jnp.abs(d.y1.u)), u_imp_max)
        ok = ~d.y1.diverged
        return (jnp.where(ok, jnp.maximum(q_max, qp), q_max), jnp.where(ok, jnp.maximum(dq_max, dqp), dq_max),
                jnp.where(ok, jnp.maximum(u_max, u_peak), u_max))

    def finalize(state, last):
        return dict(zip(("q_max", "dq_max", "u_max"), state))

    return Accumulator(init, update, finalize)


def band_errors(target, x_tol, theta_tol):
    """``z ↦ (|x − target| − x_tol, |θ1| − θ_tol)``: positive outside the settling bands."""
    def errors(z):
        return jnp.abs(z[0] - target) - x_tol, jnp.abs(z[1]) - theta_tol
    return errors


def settling(errors, h: float) -> Accumulator:
    """``t_settle``: the last time either band is left (the exit interpolated linearly), and
    ``settled``: inside both at the end and not diverged."""
    def update(t_set, d: Dense):
        ex0, eth0 = errors(d.y0.z)
        ex1, eth1 = errors(d.y1.z)
        viol1 = (ex1 > 0) | (eth1 > 0)
        fx = jnp.where((ex0 > 0) & (ex1 <= 0), ex0 / jnp.where(ex0 - ex1 == 0, 1.0, ex0 - ex1), 0.0)
        fth = jnp.where((eth0 > 0) & (eth1 <= 0), eth0 / jnp.where(eth0 - eth1 == 0, 1.0, eth0 - eth1), 0.0)
        exit_t = d.y0.k * h + h * jnp.maximum(fx, fth)
        t_next = d.y1.k * h
        return jnp.where(viol1, t_next, jnp.where((ex0 > 0) | (eth0 > 0), jnp.maximum(t_set, exit_t), t_set))

    def finalize(t_set, last):
        ex, eth = errors(last.z)
        return {"t_settle": t_set, "settled": (ex <= 0) & (eth <= 0) & ~last.diverged}

    return Accumulator(lambda y0, zero: zero, update, finalize)


def soft_settling(target, x_tol, theta_tol, rate, width, h: float, t_end: float) -> Accumulator:
    """``t_settle_soft`` (see `jflex.Metrics`): ∫ β e^{β(t−T)} s(t) dt by the trapezoid; the
    weight e^{β(t_k−T)} is carried and grown by e^{βh} (no exponential per step)."""
    growth = jnp.exp(rate * h)

    def smoothstep(e, tol):
        """0 below (1 − w)·tol, 1 above (1 + w)·tol, C¹ cubic between (compact support, so
        the inside of the band contributes exactly nothing)."""
        s = jnp.clip((e / tol - (1.0 - width)) / (2.0 * width), 0.0, 1.0)
        return s * s * (3.0 - 2.0 * s)

    def outside(z):
        """Smooth indicator (0…1) of being outside the settling bands (probabilistic OR)."""
        sx = smoothstep(jnp.abs(z[0] - target), x_tol)
        sth = smoothstep(jnp.abs(z[1]), theta_tol)
        return sx + sth - sx * sth

    def update(state, d: Dense):
        weight, soft = state
        weight_n = weight * growth
        s0, s1 = outside(d.y0.z), jnp.where(d.y1.diverged, 1.0, outside(d.y1.z))
        return weight_n, soft + 0.5 * h * rate * (weight * s0 + weight_n * s1)

    def finalize(state, last):
        return {"t_settle_soft": t_end + jnp.log(state[1] + jnp.exp(-rate * t_end)) / rate}

    return Accumulator(lambda y0, zero: (jnp.exp(-rate * t_end) + zero, zero), update, finalize)


def band_excess(errors, x_tol, theta_tol, h: float, t_end: float) -> Accumulator:
    """``band_excess`` (see `jflex.Metrics`) by the trapezoid on the steps' ends."""
    def excess(z):
        ex, eth = errors(z)
        return jnp.maximum(ex, 0.0) / x_tol + jnp.maximum(eth, 0.0) / theta_tol

    def update(total, d: Dense):
        e0, e1 = excess(d.y0.z), jnp.where(d.y1.diverged, excess(d.y0.z), excess(d.y1.z))
        return total + 0.5 * h * (d.y0.k * h * e0 + d.y1.k * h * e1) / t_end

    return Accumulator(lambda y0, zero: zero, update, lambda total, last: {"band_excess": total})


def residual(n: int, start, h: float) -> Accumulator:
    """``residual`` (N,): peak |θ_i| over the steps ending at or after ``start`` (s)."""
    def update(res, d: Dense):
        late = ~d.y1.diverged & (d.y1.k * h >= start)
        return jnp.where(late, jnp.maximum(res, jnp.abs(d.y1.z[1:n])), res)

    return Accumulator(lambda y0, zero: jnp.zeros(n - 1) + zero, update,
                       lambda res, last: {"residual": res})


def divergence(h: float) -> Accumulator:
    """``diverged`` and ``t_diverged`` (s, ``inf`` if not): when the state was frozen."""
    def update(t_div, d: Dense):
        return jnp.where(d.y1.diverged & ~d.y0.diverged, d.y1.k * h, t_div)

    return Accumulator(lambda y0, zero: jnp.inf + zero, update,
                       lambda t_div, last: {"diverged": last.diverged, "t_diverged": t_div})


def held_peaks(n: int, h: float) -> Accumulator:
    """``q_max``, ``dq_max``, ``u_max`` of a loop whose force is held over each step (the
    sampled controller acts on the grid only): the quintic Hermite peaks of q and q̇ on every
    step, from the accelerations and jerks just after the step's start and just before its
    end, and the largest held force."""
    nx = 2 * n

    def update(state, d: Dense):
        q_max, dq_max, u_max = state
        y0, y1 = d.y0, d.y1
        qp = quintic_absmax(y0.z[:n], y1.z[:n], y0.z[n:nx], y1.z[n:nx], y0.ddq, y1.ddq, h)
        dqp = quintic_absmax(y0.z[n:nx], y1.z[n:nx], y0.ddq, y1.ddq, y0.dddq, y1.dddq, h)
        ok = ~y1.diverged
        return (jnp.where(ok, jnp.maximum(q_max, qp), q_max), jnp.where(ok, jnp.maximum(dq_max, dqp), dq_max),
                jnp.where(ok, jnp.maximum(u_max, jnp.abs(y0.u)), u_max))

    return Accumulator(lambda y0, zero: (jnp.abs(y0.z[:n]), jnp.zeros(n) + zero, jnp.zeros(()) + zero), update,
                       lambda state, last: dict(zip(("q_max", "dq_max", "u_max"), state)))


def shared_metrics(n: int, reference, options, h: float, t_end: float) -> dict:
    """The accumulators of every `jflex.Metrics` field but the peaks, by name (they read only
    the states, their step counts and divergence: any rollout feeds them)."""
    errors = band_errors(reference.move, options.settle_x_tol, options.settle_theta_tol)
    return {"settling": settling(errors, h),
            "soft_settling": soft_settling(reference.move, options.settle_x_tol, options.settle_theta_tol,
                                           options.soft_rate, options.soft_width, h, t_end),
            "band_excess": band_excess(errors, options.settle_x_tol, options.settle_theta_tol, h, t_end),
            "residual": residual(n, options.residual_start, h),
            "divergence": divergence(h)}


def default_metrics(loop: ClosedLoop, imp: Impulses, reference, options, h: float, t_end: float) -> dict:
    """The accumulators of every `jflex.Metrics` field of the continuous loop, by name."""
    return {"peaks": peaks(loop, imp, h, reference.kind == STEP),
            **shared_metrics(loop.n, reference, options, h, t_end)}
