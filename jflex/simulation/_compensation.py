"""Friction compensation: the force the controller adds for the friction it believes in.

``u_c = g·(ĉ_v·v + F̂_c·tanh(v / v̂_s))``: ``g`` the compensation gain, ``ĉ_v``, ``F̂_c``, ``v̂_s``
the controller's own belief of the cart's viscous friction, Coulomb force and smoothing velocity
(in a sweep the plant varies and the belief stays). ``v`` is, by the mode,

- ``"estimate"``: the estimate of the cart's velocity that the feedback uses (the observer's, or
  the state's under full-state feedback);
- ``"nominal"``: the cart's velocity in the design model's nominal response to the shaped
  reference (full-state feedback ``A − BK`` from rest, which the observer-based loop equals in
  the linear model; without the integral, whose slow return is not the move's), tabled once on
  the integration grid and replayed, so it cannot chatter on sensor noise. For a smooth
  reference it is the reference's own velocity ``ṙ``, which the feedforward makes the design
  model follow.

The observer's model of the plant includes the believed Coulomb force ``F̂_c·tanh(v / v̂_s)``
(the viscous friction is in its linear model already): it is fed the force that accelerates the
cart in that model, ``u − F̂_c·tanh(v / v̂_s)``, so compensating a friction it believes in does
not bias its estimate.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import lax

from ..synthesis._design import closed_loop_matrix
from ._impulses import shaped_step_impulses
from ..numerics._linalg import matvec
from ..plant._linear import linearize
from ..numerics._loop_algebra import held_exponential
from ._reference import STEP, Reference, command

MODES = ("none", "estimate", "nominal")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Compensation:
    """The friction compensation of a controller (a pytree: ``gain``, ``viscous`` (N·s/m),
    ``coulomb`` (N) and ``velocity`` (m/s) are arrays; ``mode`` is static, "estimate" or
    "nominal"). ``v_nominal`` (steps + 1,) is the nominal velocity at each grid point of step ``h``
    (s, static), filled by `with_nominal_velocity` inside a rollout (None before, and in "estimate")."""

    gain: jnp.ndarray
    viscous: jnp.ndarray
    coulomb: jnp.ndarray
    velocity: jnp.ndarray
    v_nominal: jnp.ndarray | None = None
    mode: str = dataclasses.field(default="estimate", metadata=dict(static=True))
    h: float = dataclasses.field(default=0.0, metadata=dict(static=True))

    def velocity_at(self, t, v_hat):
        """The velocity (m/s) the law reads at the grid time ``t`` (s), given the estimate ``v_hat``."""
        if self.mode == "nominal":
            k = jnp.round(t / self.h).astype(jnp.int32)
            return self.v_nominal[jnp.clip(k, 0, self.v_nominal.shape[0] - 1)]
        return v_hat

    def force(self, v):
        """``u_c`` (N) at the velocity ``v`` the law reads."""
        return self.gain * (self.viscous * v + self.coulomb * jnp.tanh(v / self.velocity))

    def believed_coulomb(self, v):
        """The Coulomb force (N) the observer's model of the plant subtracts from the force."""
        return self.coulomb * jnp.tanh(v / self.velocity)


def compensation(mode: str, viscous, coulomb, velocity, gain=1.0) -> Compensation | None:
    """A `Compensation` of plain numbers (None for mode "none"): ``viscous`` (N·s/m), ``coulomb``
    (N) and ``gain`` finite and ≥ 0, ``velocity`` (m/s) finite and > 0; ``ValueError`` otherwise."""
    from ..schema import number

    if mode not in MODES:
        raise ValueError(f"friction compensation mode {mode!r} is unknown (one of {', '.join(MODES)})")
    values = [number(v, name, what, lo=0, lo_open=name == "velocity") for v, name, what in (
        (gain, "gain", "a number ≥ 0"), (viscous, "viscous", "a number ≥ 0 (N·s/m)"),
        (coulomb, "coulomb", "a number ≥ 0 (N)"), (velocity, "velocity", "a number > 0 (m/s)"))]
    if mode == "none":
        return None
    return Compensation(*(jnp.asarray(v) for v in values), mode=mode)


def nominal_velocity(design, reference: Reference, h: float, n_steps: int):
    """The cart's velocity (m/s) at ``t_k = k h``, k = 0 … n_steps, in the design model's
    full-state closed loop ``ż = (A − BK) z + B u_s(t)`` from rest (integral action left out),
    ``u_s`` the shaped step through the gain; integrated exactly (each impulse inside its step as
    `jflex.simulation._impulses` places it). For a smooth reference, ``ṙ(t_k)``."""
    ts = jnp.arange(n_steps + 1) * h
    if reference.kind != STEP:
        return jax.vmap(lambda t: command(reference, t)[1])(ts)
    model = linearize(design.plant)
    n = design.plant.n_dof
    A_cl = closed_loop_matrix(design._replace(Ki=None), model)      # the move, without the integral's return
    b = model.B[:, 0]
    imp = shaped_step_impulses(reference, design.K[0], A_cl, b, h, lax.stop_gradient(reference.shaper.times))
    E, Phi1, _ = held_exponential(A_cl, b[:, None], h, order=2)
    inside = imp.k < n_steps
    at = jnp.clip(imp.k, 0, n_steps - 1).astype(jnp.int32)
    kicks = jnp.zeros((n_steps, A_cl.shape[0])).at[at].add(jnp.where(inside[:, None], imp.kick, 0.0))
    dus = jnp.zeros(n_steps).at[at].add(jnp.where(inside, imp.dU, 0.0))
    held = jnp.concatenate([jnp.zeros(1), jnp.cumsum(dus)[:-1]])     # u_s over step k
    Et, g = E.T, Phi1[:, 0]

    def one(z, inputs):
        us, kick = inputs
        z1 = matvec(Et, z) + g * us + kick
        return z1, z1[n]

    _, v = lax.scan(one, jnp.zeros(A_cl.shape[0]), (held, kicks))
    return jnp.concatenate([jnp.zeros(1), v])


def with_nominal_velocity(comp: Compensation | None, design, reference: Reference, h: float, n_steps: int):
    """``comp`` with its table of nominal velocities (unchanged unless its mode is "nominal")."""
    if comp is None or comp.mode != "nominal":
        return comp
    return dataclasses.replace(comp, v_nominal=nominal_velocity(design, reference, h, n_steps), h=float(h))
