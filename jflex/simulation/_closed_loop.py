"""The closed loop as the integrator's term: ``ż = L z + b u_s(t) + b_ν ν + N(z, t)``.

``L`` is the closed loop linearised at the upright rest point (plant, feedback and observer),
``u_s`` the piecewise-constant part of the reference input (the shaped step through the gain),
``ν`` the measurement noise, and ``N`` the rest — the plant's nonlinearity, saturation, any
smooth reference and any friction compensation. ``N`` is nonzero only in the accelerations and,
through ``δu = u_obs − u_lin`` (``u_obs`` the force the observer is fed), along the observer's
input vector, so it is carried as the ``n + 1`` numbers of the *remainder*
(`ClosedLoop.evaluate`), and the integrator treats it as the only non-linear part.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._controller import Controller, closed_loop_linear, controller, controller_state
from ..numerics._linalg import matvec
from ..plant._linear import linearize
from ..plant._plant import Plant, dynamics_constants, forward_dynamics, forward_dynamics_scalar

# the unrolled scalar form of the dynamics is fastest for short poles, but its program grows as
# N² (and its gradient faster): beyond this many links the matrix form keeps compiles short
SCALAR_DYNAMICS_MAX_LINKS = 5


class Evaluation(NamedTuple):
    """The closed loop at one instant: accelerations ``ddq`` (n,), input ``u`` (N), the
    remainder ``rem`` (n + 1,) ``= (q̈ − A x − B u_lin, δu)`` of the loop over its linear part
    (with integral action one more: ξ̇ beyond ``y − r``, its gate and its stop while the force is
    saturated), and ``fb_rate`` the rate of the feedback (N/s)."""

    ddq: jnp.ndarray
    u: jnp.ndarray
    rem: jnp.ndarray
    fb_rate: jnp.ndarray


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    """The plant under the hybrid controller, split into its linear part and the remainder.

    ``L`` (nz, nz), ``b`` the input vector of ``u_s``, ``b_nu`` the noise's, ``h_ext`` the
    observer's input vector (where ``δu`` enters), ``xi_dir`` ξ's (with integral action, else
    None); ``A_acc_t``, ``B_acc`` the acceleration rows
    of the linear plant (``A_acc`` transposed for `matvec`); ``dynamics`` the plant's constants
    (`dynamics_constants`) or the plant itself beyond `SCALAR_DYNAMICS_MAX_LINKS`.
    """

    L: jnp.ndarray
    b: jnp.ndarray
    b_nu: jnp.ndarray
    h_ext: jnp.ndarray
    xi_dir: jnp.ndarray | None
    A_acc_t: jnp.ndarray
    B_acc: jnp.ndarray
    controller: Controller
    dynamics: object
    n: int = dataclasses.field(metadata=dict(static=True))
    scalar_dynamics: bool = dataclasses.field(metadata=dict(static=True))

    def accelerations(self, x, u):
        n = self.n
        if self.scalar_dynamics:
            return forward_dynamics_scalar(self.dynamics, x[:n], x[n:], u)
        return forward_dynamics(self.dynamics, x[:n], x[n:], u)

    def evaluate(self, z, t, us, nu) -> Evaluation:
        """At time ``t``, with ``us`` the piecewise-constant input then and ``nu`` the noise."""
        ctrl = self.controller
        x = z[:2 * self.n]
        y, x_hat = ctrl.estimate(z, nu)
        fb = ctrl.feedback(x_hat, z[-1])
        u_lin = us + fb
        out = ctrl.applied(ctrl.reference_input(t, us) + fb, t, x_hat)
        ddq = self.accelerations(x, out.u)
        rem = [ddq - matvec(self.A_acc_t, x) - self.B_acc * u_lin, (out.u_obs - u_lin)[None]]
        if ctrl.ki is None:
            return Evaluation(ddq, out.u, jnp.concatenate(rem), ctrl.feedback_rate(z, ddq, y, out.u))
        r = us / ctrl.K[0]      # the shaped step (a smooth reference is refused with integral action)
        rem.append((ctrl.integrand(y - r, out.saturated) - (y - r))[None])      # ξ̇ beyond its linear part
        return Evaluation(ddq, out.u, jnp.concatenate(rem), ctrl.feedback_rate(z, ddq, y, out.u, r))

    def jerk(self, x, ev: Evaluation, rem_before, h: float):
        """d³q/dt³ from the linear part and the remainder's backward difference over ``h``."""
        n = self.n
        return (matvec(self.A_acc_t, jnp.concatenate([x[n:], ev.ddq])) + self.B_acc * ev.fb_rate
                + (ev.rem[:n] - rem_before[:n]) / h)


def closed_loop(plant: Plant, design, reference, options, observer, compensation=None) -> ClosedLoop:
    """The `ClosedLoop` of ``design`` on the true ``plant`` with ``reference``, ``options`` and
    the friction ``compensation`` (None: none)."""
    n = plant.n_dof
    nx = 2 * n
    lin = linearize(plant)
    Lcl, b, u_x, u_w = closed_loop_linear(plant, design, observer, lin)
    cs = controller_state(design)
    # the measurement noise ν enters linearly: y = x₀ + ν, so u moves by u_x[0]·ν (and ξ̇ by ν)
    h_ext = jnp.concatenate([jnp.zeros(nx), cs.H])
    b_nu = jnp.concatenate([lin.B[:, 0], cs.H]) * u_x[0] + jnp.concatenate([jnp.zeros(nx), cs.G])
    xi_dir = None if design.Ki is None else jnp.zeros(Lcl.shape[0]).at[-1].set(1.0)
    scalar = plant.n_links <= SCALAR_DYNAMICS_MAX_LINKS
    return ClosedLoop(Lcl, b, b_nu, h_ext, xi_dir, lin.A[n:].T, lin.B[n:, 0],
                      controller(plant, design, reference, options, observer, u_x, u_w, compensation),
                      dynamics_constants(plant) if scalar else plant, n, scalar)
