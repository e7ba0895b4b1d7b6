"""The rollout of a digital controller: the continuous plant between samples, the force held.

Every ``m = period / dt`` steps the controller samples the cart position (with the noise of that
step, quantised to the encoder), forms the estimate from its discrete observer (`zoh_observer`)
and computes the force, which acts ``d = delay / dt`` steps later and is held until the next
one. Each shaper impulse is split between the two sample instants around it
(`on_samples`). Between samples the plant runs
under the same exponential AB2-PEC scheme as the continuous loop, its linear part the open-loop
plant's, integrated exactly; the force changes only on the grid, where the state keeps both
limits: the accelerations, jerks and remainder just before (closing the step, read by the
peaks) and just after the new force (opening the next). The jump is exact, since the
accelerations are affine in the force (one forward-mode derivative of the dynamics gives it).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ._accumulators import held_peaks, shared_metrics
from ._closed_loop import SCALAR_DYNAMICS_MAX_LINKS
from ._compensation import with_nominal_velocity
from ._controller import Controller, controller
from ._integrator import Dense
from ..numerics._linalg import matvec
from ..plant._linear import linearize
from ..numerics._loop_algebra import held_exponential, zoh_observer
from ..plant._plant import dynamics_constants, forward_dynamics, forward_dynamics_scalar
from ._reference import STEP, Reference, command
from ..synthesis._discrete_design import discrete_law
from ..synthesis._sampling import Sampling, quantise
from ._scan_parts import Trajectory, batch_zero, noise, spread
from ._skeleton import first_carry, metrics_of, run_loop


class SampledState(NamedTuple):
    """The loop at ``t_k = k h`` just after its controller acted: ``z`` (2n,) the plant's state,
    ``ddq``, ``dddq`` (n,) accelerations and jerks, ``u`` the force held over the next step,
    ``rem`` the remainder (`jflex.simulation._closed_loop`) and ``rem_prev`` the previous one as the next
    step's slope needs it, ``w`` the controller's state for the next sample (the observer's, then
    ξ with integral action), ``pending`` the force
    waiting out its delay, ``diverged``, ``k`` the step count."""

    z: jnp.ndarray
    ddq: jnp.ndarray
    dddq: jnp.ndarray
    u: jnp.ndarray
    rem: jnp.ndarray
    rem_prev: jnp.ndarray
    w: jnp.ndarray
    pending: jnp.ndarray
    diverged: jnp.ndarray
    k: jnp.ndarray


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SampledLoop:
    """The plant between samples and the controller at them. ``Et``, ``P12t``, ``P2t`` the
    exponential integrator's constants of the open-loop plant (transposed), ``g`` its response
    to a unit held force over a step; ``A_acc_t``, ``B_acc`` the acceleration rows of the linear
    plant; ``ctrl`` the control law; ``Phi``, ``Gy``, ``Gu`` the discrete observer; ``m``, ``d``
    the period and the delay in steps; ``impulse_at`` the sample index of each shaper impulse and
    ``dU`` its jump of the held reference input."""

    Et: jnp.ndarray
    P12t: jnp.ndarray
    P2t: jnp.ndarray
    g: jnp.ndarray
    A_acc_t: jnp.ndarray
    B_acc: jnp.ndarray
    ctrl: Controller
    Phi: jnp.ndarray
    Gy: jnp.ndarray
    Gu: jnp.ndarray
    m: jnp.ndarray
    d: jnp.ndarray
    resolution: jnp.ndarray
    impulse_at: jnp.ndarray
    dU: jnp.ndarray
    bound: jnp.ndarray
    dynamics: object
    Ku: jnp.ndarray | None      # a controller designed for the rate: the gain on the force still
    H1: jnp.ndarray | None      # applied and its input to the observer (None: emulation)
    h: float = dataclasses.field(metadata=dict(static=True))
    n: int = dataclasses.field(metadata=dict(static=True))
    scalar: bool = dataclasses.field(metadata=dict(static=True))

    def accelerations(self, x, u):
        """``(q̈, ∂q̈/∂u)``: the dynamics are affine in the force, so the second is exact."""
        n = self.n
        f = forward_dynamics_scalar if self.scalar else forward_dynamics
        return jax.jvp(lambda v: f(self.dynamics, x[:n], x[n:], v), (u,), (jnp.ones_like(u),))

    def remainder(self, x, ddq, u):
        return ddq - matvec(self.A_acc_t, x) - self.B_acc * u

    def act(self, x, w, pending, u, k, nu):
        """At step ``k``: ``(w, pending, u)`` after sampling (every m-th step) and applying the
        force whose delay ends now. ``w`` is the controller's state: the observer's, then ξ with
        integral action, summed at the samples (``ξ⁺ = ξ + T (y − r)``, gated as the continuous one)."""
        ctrl, comp = self.ctrl, self.ctrl.compensation
        nw = ctrl.K.shape[0] - 1
        sample = (k % self.m) == 0
        ends = (k >= self.d) & (((k - self.d) % self.m) == 0)
        y = quantise(x[0] + nu, self.resolution)
        _, x_hat = ctrl.estimate(jnp.concatenate([x, w]), y - x[0])
        j = (k // self.m).astype(self.impulse_at.dtype)
        us = jnp.sum(jnp.where(self.impulse_at <= j, self.dU, 0.0))
        u_fb = ctrl.feedback(x_hat, w[-1])
        # the design model sees the force net of the believed Coulomb force (jflex.simulation._compensation);
        # the one still pending is taken net of it at this sample's velocity
        held = pending if comp is None else pending - comp.believed_coulomb(
            comp.velocity_at(k * self.h, x_hat[ctrl.design_plant.n_dof]))
        if self.Ku is not None:            # pending is the force computed at the last sample
            u_fb = u_fb - self.Ku * held
        out = ctrl.applied(ctrl.reference_input(k * self.h, us) + u_fb, k * self.h, x_hat)
        w_new = matvec(self.Phi.T, w[:nw]) + self.Gy * y + self.Gu * out.u_obs
        if self.H1 is not None:
            w_new = w_new + self.H1 * held
        if ctrl.ki is not None:
            xi = w[-1] + self.m * self.h * ctrl.integrand(y - us / ctrl.K[0], out.saturated)
            w_new = jnp.concatenate([w_new, xi[None]])
        w_next = jnp.where(sample, w_new, w)
        u_next = jnp.where(ends, jnp.where(self.d == 0, out.u, pending), u)
        return w_next, jnp.where(sample, out.u, pending), u_next


def m_period(sampling: Sampling, h: float):
    """The period on the integration grid (s, at least one step): the one the rollout applies."""
    return jnp.maximum(jnp.round(sampling.period / h), 1.0) * h


def m_delay(sampling: Sampling, h: float):
    """The delay on the integration grid (s): the one the rollout applies."""
    return jnp.round(sampling.delay / h) * h


def on_samples(reference: Reference, period) -> Reference:
    """The reference as the controller reads it: each shaper impulse at ``t = (k + f)·period``
    split between the samples around it, ``(1 − f)`` of it at ``k`` and ``f`` at ``k + 1``. The
    split keeps the impulse's first moment, so the shaping error it adds is second order in the
    period (rounding to the nearest sample adds a first-order one, erratic in the period), and
    it is differentiable in the impulse's time."""
    A, t = reference.shaper.amplitudes, reference.shaper.times
    k = jnp.floor(lax.stop_gradient(t) / period + 1e-9)
    f = t / period - k
    shaper = reference.shaper._replace(amplitudes=jnp.concatenate([(1.0 - f) * A, f * A]),
                                       times=jnp.concatenate([k, k + 1.0]) * period)
    return dataclasses.replace(reference, shaper=shaper)


def sampled_loop(plant, design, reference: Reference, options, sampling: Sampling, observer, h: float,
                 compensation=None) -> SampledLoop:
    """The `SampledLoop` of ``design`` on the true ``plant`` with steps of ``h`` (s) and the friction
    ``compensation`` (None: none; its nominal table, if any, filled)."""
    n, nx = plant.n_dof, 2 * plant.n_dof
    lin = linearize(plant)
    V = jnp.concatenate([jnp.eye(nx)[:, n:], lin.B], axis=1)
    E, Phi1, Phi2 = held_exponential(lin.A, V, h, order=2)
    m = jnp.maximum(jnp.round(sampling.period / h), 1.0).astype(jnp.int32)
    d = jnp.round(sampling.delay / h).astype(jnp.int32)
    period = m * h
    ref = on_samples(reference, period)
    at = jnp.round(ref.shaper.times / period)
    nw = design.K.shape[0] - 1
    Ku = H1 = None
    if sampling.design == "discrete":      # designed for the rate, on the design's own plant
        law = discrete_law(design, period, m_delay(sampling, h), *linearize(design.plant)[3:5])
        design = design._replace(K=law.K, observer=law.observer, Ki=law.Ki)
        Phi, Gy, Gu = law.observer.F, law.observer.G, law.observer.H
        Ku, H1 = law.Ku, law.H1
    else:
        Phi, Gy, Gu = zoh_observer(design.observer, period)
    ctrl = controller(plant, design, ref, options, observer, jnp.zeros(nx), jnp.zeros(nw + (design.Ki is not None)),
                      compensation)
    dU = design.K[0] * ref.move * ref.shaper.amplitudes if ref.kind == STEP else jnp.zeros_like(at)
    scalar = plant.n_links <= SCALAR_DYNAMICS_MAX_LINKS
    return SampledLoop(E.T, (Phi1[:, :n] + Phi2[:, :n]).T, Phi2[:, :n].T, Phi1[:, n], lin.A[n:].T, lin.B[n:, 0],
                       ctrl, Phi, Gy, Gu, m, d, sampling.resolution, at, dU, options.bound,
                       dynamics_constants(plant) if scalar else plant, Ku, H1, h, n, scalar)


def _after_action(loop: SampledLoop, y: SampledState, dq_du, k, nu) -> SampledState:
    """``y`` (its force the one held before step ``k``) once the controller has acted at ``k``:
    the new force's jump, through ``dq_du = ∂q̈/∂u``, added to the accelerations, jerks and
    remainder."""
    n = loop.n
    w, pending, u = loop.act(y.z, y.w, y.pending, y.u, k, nu)
    du = jnp.where(y.diverged, 0.0, u - y.u)
    jump = dq_du * du
    rem_jump = jump - loop.B_acc * du
    return y._replace(ddq=y.ddq + jump, dddq=y.dddq + matvec(loop.A_acc_t[n:], jump), u=jnp.where(y.diverged, y.u, u),
                      rem=y.rem + rem_jump, rem_prev=y.rem_prev + rem_jump, w=w, pending=pending)


def initial_state(loop: SampledLoop, x0, nu0, zero, nw: int) -> SampledState:
    """The loop at t = 0 from the plant state ``x0`` (the observer at w = 0, no force yet), once
    the controller has taken its first sample."""
    n = loop.n
    u0 = zero
    ddq, dq_du = loop.accelerations(x0, u0)
    rem = loop.remainder(x0, ddq, u0)
    dddq = matvec(loop.A_acc_t, jnp.concatenate([x0[n:], ddq]))
    y = SampledState(x0, ddq, dddq, u0, rem, rem, jnp.zeros(nw) + zero, u0, zero != 0, jnp.asarray(0))
    return _after_action(loop, y, dq_du, y.k, nu0)


def step(loop: SampledLoop, y: SampledState, nus) -> tuple[SampledState, Dense]:
    """One step of ``h`` under the held force, then the controller at its end."""
    n, h = loop.n, loop.h
    nu, nu_next = nus
    z = matvec(loop.Et, y.z) + loop.g * y.u + matvec(loop.P12t, y.rem) - matvec(loop.P2t, y.rem_prev)
    bad = ~jnp.all(jnp.isfinite(z)) | jnp.any(jnp.abs(z) > loop.bound)
    diverged = y.diverged | bad
    z = jnp.where(diverged, y.z, z)
    ddq, dq_du = loop.accelerations(z, y.u)
    rem = loop.remainder(z, ddq, y.u)
    dddq = matvec(loop.A_acc_t, jnp.concatenate([z[n:], ddq])) + (rem - y.rem) / h
    z = jnp.where(diverged, y.z, z + matvec(loop.P2t, rem - 2.0 * y.rem + y.rem_prev))
    k = y.k + 1
    before = y._replace(z=z, ddq=ddq, dddq=dddq, rem=rem, rem_prev=y.rem, diverged=diverged, k=k)
    return _after_action(loop, before, dq_du, k, nu_next), Dense(y, before, nu)


def sampled_rollout(plant, design, reference: Reference, options, sampling: Sampling, *, t_final: float,
                    dt: float, observer=True, save_every: int = 0, compensation=None):
    """`jflex.rollout` with a digital controller: ``(Metrics, Trajectory | None)``."""
    n_steps, h = int(round(t_final / dt)), float(dt)
    nus = noise(options, n_steps)
    comp = with_nominal_velocity(compensation, design, reference, h, n_steps)
    zero = batch_zero((plant, design, reference, options, sampling, comp), nus[0])
    design, reference, options, sampling, comp = spread((design, reference, options, sampling, comp), 1.0 + zero)
    loop = sampled_loop(plant, design, reference, options, sampling, observer, h, comp)
    accs = {"peaks": held_peaks(plant.n_dof, h), **shared_metrics(plant.n_dof, reference, options, h, n_steps * h)}
    x0 = jnp.zeros(2 * plant.n_dof).at[1:plant.n_dof].set(options.initial_angles) + zero
    y0 = initial_state(loop, x0, nus[0], zero, design.K.shape[0] - 1 + (design.Ki is not None))
    sample = (lambda y: (y.k * h, y.z, y.u, y.w)) if save_every else None
    carry, saved = run_loop(functools.partial(step, loop), accs, first_carry(accs, y0, zero), nus, n_steps,
                            sample=sample)
    metrics = metrics_of(accs, carry)
    if not save_every:
        return metrics, None
    return metrics, _trajectory(loop, y0, saved, save_every)


def _trajectory(loop: SampledLoop, y0: SampledState, saved, every: int) -> Trajectory:
    """The start and every ``every``-th step; ``x_hat`` is the estimate the controller would form
    there from the exact cart position, ``r`` the reference as the controller reads it."""
    ts, zs, us, ws = (a.reshape((-1,) + a.shape[2:])[every - 1::every] for a in saved)
    ts, zs = jnp.concatenate([jnp.zeros(1), ts]), jnp.concatenate([y0.z[None], zs])
    us, ws = jnp.concatenate([y0.u[None], us]), jnp.concatenate([y0.w[None], ws])
    n, ctrl = loop.n, loop.ctrl
    x_hat = jax.vmap(lambda z, w: ctrl.estimate(jnp.concatenate([z, w]), 0.0)[1])(zs, ws)
    rs = jax.vmap(lambda t: command(ctrl.reference, t)[0])(ts)
    return Trajectory(ts, zs[:, :n], zs[:, n:], us, x_hat, rs)
