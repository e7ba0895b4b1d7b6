"""The hybrid controller of eq. (18): reference input, estimate, feedback.

``u = u_ref + u_fb`` with ``u_fb = −K x̂``: ``x̂`` is the reduced-order observer's estimate from
the measured cart position (`jflex.synthesis._observer`), or the true state with full-state feedback;
``u_ref`` is the shaped step through the gain, ``K₀ r``, or for a smooth reference the
inverse-dynamics feedforward of the design model plus ``K₀ r + K_n ṙ``. The loop state is
``z = (x, w)``: the plant's state and the controller's, the observer's and, with integral action,
``ξ = ∫ (y − r) dt`` after it (``u_fb = −K x̂ − K_i ξ``; the integration stops while the force is
saturated, and with ``lqr.integral_band`` fades out for errors beyond the band).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..numerics._linalg import dot
from ..plant._linear import linearize
from ..numerics._loop_algebra import observer_feedback
from ..synthesis._observer import Observer, estimate
from ..plant._plant import Plant, inverse_dynamics
from ._reference import STEP, Reference, command


class ControllerState(NamedTuple):
    """The controller's own state ``w`` (the observer's, then ξ with integral action):
    ``ẇ = F w + G y + H u + R r`` (``R`` is zero but for ξ's −1)."""

    F: jnp.ndarray
    G: jnp.ndarray
    H: jnp.ndarray
    R: jnp.ndarray


def controller_state(design) -> ControllerState:
    """The `ControllerState` of a design: its observer, augmented by ``ξ̇ = y − r`` with integral action."""
    obs = design.observer
    if design.Ki is None:
        return ControllerState(obs.F, obs.G, obs.H, jnp.zeros_like(obs.G))
    m = obs.F.shape[0]
    F = jnp.zeros((m + 1, m + 1)).at[:m, :m].set(obs.F)
    one = jnp.ones(1)
    return ControllerState(F, jnp.concatenate([obs.G, one]), jnp.concatenate([obs.H, 0 * one]),
                           jnp.concatenate([jnp.zeros(m), -one]))


def closed_loop_linear(plant: Plant, design, observer, model=None):
    """``(L, b, u_x, u_w)``: the linearised closed loop and the linear control law
    ``u = u_x·x + u_w·w + u_ref`` (full-state feedback when ``observer`` is False), ``b`` the
    input vector of the shaped step through the gain ``u_s = K₀ r`` (with integral action it
    also enters ξ̇ as ``−r = −u_s / K₀``); ``model`` is ``linearize(plant)`` when the caller has
    it already."""
    model = linearize(plant) if model is None else model
    A, B = model.A, model.B[:, 0]
    nx = A.shape[0]
    K, obs, cs = design.K, design.observer, controller_state(design)
    e1 = jnp.zeros(nx).at[0].set(1.0)
    observer = jnp.asarray(observer)
    u_x_obs, u_w_obs = observer_feedback(K, obs.L, e1)
    if K.shape[0] != nx:   # a controller designed on another model: it sees the plant through y only
        u_x, u_w = u_x_obs, u_w_obs
    else:
        u_x = jnp.where(observer, u_x_obs, -K)
        u_w = jnp.where(observer, u_w_obs, jnp.zeros(nx - 1))
    if design.Ki is not None:
        u_w = jnp.concatenate([u_w, -design.Ki[None]])
    top = jnp.concatenate([A + jnp.outer(B, u_x), jnp.outer(B, u_w)], axis=1)
    bot = jnp.concatenate([jnp.outer(cs.G, e1) + jnp.outer(cs.H, u_x), cs.F + jnp.outer(cs.H, u_w)], axis=1)
    b_w = cs.H if design.Ki is None else cs.H + cs.R / K[0]
    return jnp.concatenate([top, bot], axis=0), jnp.concatenate([B, b_w]), u_x, u_w


class Applied(NamedTuple):
    """The force a law's command becomes: ``u`` applied (compensated, saturated), ``u_obs`` the
    force the observer's model is fed, ``saturated`` whether the limit cut it."""

    u: jnp.ndarray
    u_obs: jnp.ndarray
    saturated: jnp.ndarray


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Controller:
    """The controller acting on the loop state ``z = (x, w)`` of a plant with ``nx`` states.

    ``u_x``, ``u_w``: the linear law of `closed_loop_linear`; ``w_rate``: ``(Fᵀu_w, u_w·G,
    u_w·H, u_w·R)`` of the `ControllerState`, the controller state's part of the feedback's rate;
    ``ki`` the gain on ξ (None without integral action); ``observer``: the estimate is the
    observer's (True) or the true state's (False), a bool or a traced boolean; ``mismatched``
    (static): the design's model is not the plant's, so only the observer applies;
    ``compensation``: the friction compensation (`jflex.simulation._compensation`), None for none.
    """

    K: jnp.ndarray
    obs: Observer
    u_x: jnp.ndarray
    u_w: jnp.ndarray
    w_rate: tuple
    observer: jnp.ndarray
    saturation: jnp.ndarray
    feedforward: jnp.ndarray
    reference: Reference
    design_plant: Plant
    nx: int = dataclasses.field(metadata=dict(static=True))
    mismatched: bool = dataclasses.field(metadata=dict(static=True))
    compensation: object = None
    ki: jnp.ndarray | None = None
    integral_band: jnp.ndarray | None = None

    def estimate(self, z, nu):
        """``(y, x̂)``: the measurement ``y = x₀ + ν`` and the state estimate."""
        x, w = z[:self.nx], z[self.nx:self.nx + self.K.shape[0] - 1]
        y = x[0] + nu
        from_observer = estimate(self.obs, y, w)
        x_hat = from_observer if self.mismatched else jnp.where(self.observer, from_observer, x.at[0].set(y))
        return y, x_hat

    def feedback(self, x_hat, xi=None):
        """``−K x̂ − K_i ξ`` (``xi`` the integral, unused without integral action)."""
        if self.ki is None:
            return -dot(self.K, x_hat)
        return -dot(self.K, x_hat) - self.ki * xi

    def saturate(self, u):
        sat = self.saturation
        return jnp.where(sat > 0, jnp.clip(u, -sat, sat), u)

    def applied(self, u_cmd, t, x_hat) -> Applied:
        """The force applied for the law's command ``u_cmd`` at time ``t`` (the friction
        compensation added, then saturated) and the force the observer's model of the plant is
        fed (``u`` less the believed Coulomb force; ``u`` itself without compensation)."""
        comp = self.compensation
        if comp is not None:
            v = comp.velocity_at(t, x_hat[self.design_plant.n_dof])
            u_cmd = u_cmd + comp.force(v)
        u = self.saturate(u_cmd)
        saturated = (self.saturation > 0) & (jnp.abs(u_cmd) > self.saturation)
        return Applied(u, u if comp is None else u - comp.believed_coulomb(v), saturated)

    def reference_input(self, t, us):
        """``u_ref`` at time ``t``; ``us`` is the shaped step through the gain held then."""
        if self.reference.kind == STEP:
            return us
        r, dr, ddr = command(self.reference, t)
        nd = self.design_plant.n_dof      # the feedforward inverts the design model
        q_n = jnp.zeros(nd).at[0].set(r)
        dq_n = jnp.zeros(nd).at[0].set(dr)
        ddq_n = jnp.zeros(nd).at[0].set(ddr)
        u_ff = inverse_dynamics(self.design_plant, q_n, dq_n, ddq_n)[0]
        return self.feedforward * u_ff + self.K[0] * r + self.K[nd] * dr

    def feedback_rate(self, z, ddq, y, u, r=0.0):
        """The feedback's rate: it is linear in the state, ``u_x·ẋ + u_w·ẇ`` with
        ``ẇ = F w + G y + H u + R r`` (`ControllerState`; ``r`` the reference, read only with
        integral action)."""
        n = self.nx // 2
        x, w = z[:self.nx], z[self.nx:]
        r_w, r_y, r_u, r_r = self.w_rate
        rate = dot(self.u_x[:n], x[n:]) + dot(self.u_x[n:], ddq) + dot(r_w, w) + r_y * y + r_u * u
        return rate if self.ki is None else rate + r_r * r

    def integrand(self, e, saturated):
        """ξ̇ for the error ``e = y − r``: ``e``, gated by ``exp(−(e/band)²)`` with a band, 0
        while the force is saturated."""
        if self.integral_band is not None:
            e = e * jnp.exp(-jnp.square(e / self.integral_band))
        return jnp.where(saturated, 0.0, e)


def controller(plant: Plant, design, reference: Reference, options, observer, u_x, u_w,
               compensation=None) -> Controller:
    """The `Controller` of a design on ``plant`` (``u_x``, ``u_w`` from `closed_loop_linear`)."""
    nx = 2 * plant.n_dof
    cs = controller_state(design)
    w_rate = (cs.F.T @ u_w, u_w @ cs.G, u_w @ cs.H, u_w @ cs.R)
    return Controller(design.K, design.observer, u_x, u_w, w_rate, observer, options.saturation,
                      options.feedforward, reference, design.plant, nx, design.K.shape[0] != nx, compensation,
                      design.Ki, design.integral_band)
