"""`SimOptions`: the real-world options of a rollout, a pytree of arrays (made from the config's
``[simulation]`` section by `jflex.configuration._simulation_section`)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp


class SimOptions(NamedTuple):
    """Real-world options of a rollout (a pytree of arrays).

    ``saturation`` (N, 0 = none), ``noise_std`` (m, per-step white noise on the measured cart
    position), ``noise_key`` (a ``jax.random`` key), ``initial_angles`` (N,) rad,
    ``bound`` (a state beyond it counts as diverged), ``settle_x_tol`` (m),
    ``settle_theta_tol`` (rad), ``residual_start`` (s), ``feedforward`` (1 = the inverse-
    dynamics feedforward of eq. (18) on, 0 = off), ``soft_rate`` (1/s) and ``soft_width``
    (relative to the tolerances) of the smooth settling time `Metrics.t_settle_soft`.
    """

    saturation: jnp.ndarray
    noise_std: jnp.ndarray
    noise_key: jnp.ndarray
    initial_angles: jnp.ndarray
    bound: jnp.ndarray
    settle_x_tol: jnp.ndarray
    settle_theta_tol: jnp.ndarray
    residual_start: jnp.ndarray
    feedforward: jnp.ndarray
    soft_rate: jnp.ndarray
    soft_width: jnp.ndarray
