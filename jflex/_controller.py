"""The hybrid controller of eq. (18): reference input, estimate, feedback.

``u = u_ref + u_fb`` with ``u_fb = −K x̂``: ``x̂`` is the reduced-order observer's estimate from
the measured cart position (`jflex._observer`), or the true state with full-state feedback;
``u_ref`` is the shaped step through the gain, ``K₀ r``, or for a smooth reference the
inverse-dynamics feedforward of the design model plus ``K₀ r + K_n ṙ``. The loop state is
``z = (x, w)``: the plant's state and the observer's.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ._linalg import dot
from ._linear import linearize
from ._observer import Observer, estimate
from ._plant import Plant, inverse_dynamics
from ._reference import STEP, Reference, command


def closed_loop_linear(plant: Plant, design, observer, model=None):
    """``(L, b, u_x, u_w)``: the linearised closed loop and the linear control law
    ``u = u_x·x + u_w·w + u_ref`` (full-state feedback when ``observer`` is False);
    ``model`` is ``linearize(plant)`` when the caller has it already."""
    model = linearize(plant) if model is None else model
    A, B = model.A, model.B[:, 0]
    nx = A.shape[0]
    K, obs = design.K, design.observer
    e1 = jnp.zeros(nx).at[0].set(1.0)
    observer = jnp.asarray(observer)
    u_x_obs = -(K[0] + K[1:] @ obs.L) * e1
    if K.shape[0] != nx:   # a controller designed on another model: it sees the plant through y only
        u_x, u_w = u_x_obs, -K[1:]
    else:
        u_x = jnp.where(observer, u_x_obs, -K)
        u_w = jnp.where(observer, -K[1:], jnp.zeros(nx - 1))
    top = jnp.concatenate([A + jnp.outer(B, u_x), jnp.outer(B, u_w)], axis=1)
    bot = jnp.concatenate([jnp.outer(obs.G, e1) + jnp.outer(obs.H, u_x), obs.F + jnp.outer(obs.H, u_w)], axis=1)
    return jnp.concatenate([top, bot], axis=0), jnp.concatenate([B, obs.H]), u_x, u_w


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Controller:
    """The controller acting on the loop state ``z = (x, w)`` of a plant with ``nx`` states.

    ``u_x``, ``u_w``: the linear law of `closed_loop_linear`; ``w_rate``: ``(Fᵀu_w, u_w·G,
    u_w·H)``, the observer's part of the feedback's rate; ``observer``: the estimate is the
    observer's (True) or the true state's (False), a bool or a traced boolean; ``mismatched``
    (static): the design's model is not the plant's, so only the observer applies.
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

    def estimate(self, z, nu):
        """``(y, x̂)``: the measurement ``y = x₀ + ν`` and the state estimate."""
        x, w = z[:self.nx], z[self.nx:]
        y = x[0] + nu
        from_observer = estimate(self.obs, y, w)
        x_hat = from_observer if self.mismatched else jnp.where(self.observer, from_observer, x.at[0].set(y))
        return y, x_hat

    def feedback(self, x_hat):
        return -dot(self.K, x_hat)

    def saturate(self, u):
        sat = self.saturation
        return jnp.where(sat > 0, jnp.clip(u, -sat, sat), u)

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

    def feedback_rate(self, z, ddq, y, u):
        """The feedback's rate: it is linear in the state, ``u_x·ẋ + u_w·ẇ`` with
        ``ẇ = F w + G y + H u``."""
        n = self.nx // 2
        x, w = z[:self.nx], z[self.nx:]
        r_w, r_y, r_u = self.w_rate
        return dot(self.u_x[:n], x[n:]) + dot(self.u_x[n:], ddq) + dot(r_w, w) + r_y * y + r_u * u


def controller(plant: Plant, design, reference: Reference, options, observer, u_x, u_w) -> Controller:
    """The `Controller` of a design on ``plant`` (``u_x``, ``u_w`` from `closed_loop_linear`)."""
    nx = 2 * plant.n_dof
    obs = design.observer
    w_rate = (obs.F.T @ u_w, u_w @ obs.G, u_w @ obs.H)
    return Controller(design.K, obs, u_x, u_w, w_rate, observer, options.saturation,
                      options.feedforward, reference, design.plant, nx, design.K.shape[0] != nx)
