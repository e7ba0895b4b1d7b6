"""The digital controller's settings, its discrete observer and its sampled closed loop.

A controller sampled every ``period`` s measures the cart position (quantised to the encoder's
``resolution``), updates the reduced-order observer discretised exactly by a zero-order hold,
and applies its force ``delay`` s later, held until the next one (`jflex.simulation._sampled_rollout`).
Both instants lie on the integration grid: the period and the delay are whole numbers of
``simulation.dt``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._discrete_design import DESIGNS, checked_discrete_law, discrete_law, law_closed_loop
from ..numerics._loop_algebra import (HeldObserver, HeldPlant, held_exponential_np, held_plant, sampled_loop, with_sampled_integral,
                            zoh_observer, zoh_observer_matrices)
from ..schema import choice, number

CONTROLLER_KEYS = ("sample_period", "delay", "encoder_resolution")

# a period or delay is a whole number of integration steps to this relative tolerance
GRID_TOL = 1e-9


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Sampling:
    """A digital controller: ``period`` (s), ``delay`` (s, 0 … period) from a sample to the
    force it computes, ``resolution`` (m, the encoder's quantum; 0 = none). Arrays, so a sweep
    can vary them; the rollout runs them on its grid of ``dt``. ``design`` (static):
    "emulation", the continuous design run at the rate, or "discrete", a design for the rate
    (`jflex.synthesis._discrete_design`), recomputed for each period and delay."""

    period: jnp.ndarray
    delay: jnp.ndarray
    resolution: jnp.ndarray
    design: str = dataclasses.field(default="emulation", metadata=dict(static=True))


def sampling(period: float, delay: float = 0.0, resolution: float = 0.0, design: str = "emulation") -> Sampling:
    """A `Sampling` of plain numbers (validated by `check_controller` when from a config)."""
    choice(design, "sampling design", DESIGNS)
    return Sampling(*(jnp.asarray(float(v)) for v in (period, delay, resolution)), design=design)


def _steps(value: float, dt: float, key: str) -> None:
    k = value / dt
    if not k < 2.0 ** 53:           # (an overflowing count is not a count: 1e308 / dt is inf)
        raise ValueError(f"controller.{key} = {value!r} is invalid: it is {k:.3g} steps of simulation.dt = "
                         f"{dt!r}, too many to count; a sample period is at most simulation.t_final")
    if abs(k - round(k)) > GRID_TOL * max(1.0, k):
        raise ValueError(f"controller.{key} = {value!r} is not a whole number of steps of simulation.dt = {dt!r}: "
                         f"the controller acts on the integration grid; choose a dt that divides it")


def check_controller(ctrl: dict, dt: float) -> None:
    """Refuse a negative or non-finite period, a delay outside [0, period] or off the grid of
    ``dt``, a negative resolution, and a delay or resolution without a sampled controller."""
    T = number(ctrl["sample_period"], "controller.sample_period", "a non-negative number (s; 0 = continuous)")
    tau = number(ctrl["delay"], "controller.delay", "a number of seconds from 0 to one sample period")
    res = number(ctrl["encoder_resolution"], "controller.encoder_resolution", "a non-negative number (m)")
    choice(ctrl.get("design", "emulation"), "controller.design", DESIGNS)
    if T < 0:
        raise ValueError(f"controller.sample_period = {T!r} is invalid: it must be ≥ 0 (s; 0 = continuous)")
    if res < 0:
        raise ValueError(f"controller.encoder_resolution = {res!r} is invalid: it must be ≥ 0 (m; 0 = none)")
    if T == 0:
        for key, v in (("delay", tau), ("encoder_resolution", res)):
            if v != 0:
                raise ValueError(f"controller.{key} = {v!r} needs a sampled controller: set "
                                 f"controller.sample_period > 0 (s)")
        return
    if T < dt * (1 - GRID_TOL):
        raise ValueError(f"controller.sample_period = {T!r} is shorter than simulation.dt = {dt!r}: "
                         f"the period needs at least one integration step")
    if not 0 <= tau <= T:
        raise ValueError(f"controller.delay = {tau!r} is invalid: a computation delay lies between 0 and one "
                         f"sample period (controller.sample_period = {T!r})")
    _steps(T, dt, "sample_period")
    _steps(tau, dt, "delay")


def check_sampling(s: Sampling, dt: float) -> None:
    """`check_controller` for a `Sampling` given to the rollout directly, every entry of a
    batched one; traced values (under ``jit`` or ``vmap``) are the caller's to check."""
    leaves = (s.period, s.delay, s.resolution)
    if any(isinstance(v, jax.core.Tracer) for v in leaves):
        return
    for T, tau, res in zip(*(np.ravel(np.asarray(v, dtype=float)) for v in np.broadcast_arrays(*leaves))):
        if T <= 0:
            raise ValueError(f"sampling.period = {float(T)!r} is invalid: a sampled controller needs a positive period "
                             f"(the continuous one is sampling=None)")
        check_controller({"sample_period": T, "delay": tau, "encoder_resolution": res, "design": s.design}, dt)


def quantise(y, resolution):
    """``y`` on the encoder's grid (nearest multiple of ``resolution``; none at 0). The gradient
    passes straight through (the staircase's own derivative is zero almost everywhere)."""
    safe = jnp.where(resolution > 0, resolution, 1.0)
    q = jnp.where(resolution > 0, safe * jnp.round(y / safe), y)
    return y + jax.lax.stop_gradient(q - y)


def sampled_closed_loop(A, B, design, period: float, delay: float = 0.0, observer: bool = True,
                        method: str = "emulation") -> np.ndarray:
    """The linearised sampled loop from one sample to the next (NumPy), on the state
    ``(x, w, u₋)``: the plant, the observer and the force still applied from the previous
    sample (the delay). Its spectral radius below 1 is the sampled loop's stability. ``method``
    "discrete": the controller designed for the rate (`jflex.synthesis._discrete_design`) on ``(A, B)``."""
    if choice(method, "method", DESIGNS) == "discrete":
        return law_closed_loop(checked_discrete_law(design, period, delay, A, B), observer, float(period))
    A, B = np.asarray(A, float), np.asarray(B, float).reshape(-1, 1)
    T, tau = float(period), float(delay)
    o = design.observer
    L, F, G, H = (np.asarray(v, float) for v in (o.L, o.F, o.G, o.H))
    Phi, _ = held_exponential_np(A, B, T)
    E_late, G_late = held_exponential_np(A, B, T - tau)       # the new force acts over the last T − τ
    E_early, G_early = held_exponential_np(A, B, tau)         # the previous one over the first τ
    hp = HeldPlant(Phi, G_late[:, 0], (E_late @ G_early)[:, 0])
    Po, Gy, Gu = zoh_observer_matrices(F, G, H, T)
    obs = HeldObserver(Po, Gy[:, 0], Gu[:, 0], np.zeros(F.shape[0]), L)
    M = sampled_loop(hp, obs, np.asarray(design.K, float).reshape(-1), 0.0, observer)
    Ki = None if design.Ki is None else float(design.Ki)
    return with_sampled_integral(M, np.concatenate([hp.G0, obs.Gu, [1.0]]), Ki, T)


def sampled_radius(A, B, design, period: float, delay: float = 0.0, observer: bool = True,
                   method: str = "emulation") -> dict:
    """The sampled loop's least stable eigenvalue (`sampled_closed_loop`): ``radius`` its
    modulus, ``stable`` whether it is below 1, ``frequency`` (rad/s) its angle over the period
    (the mode as the samples see it, aliased), ``e_fold_s`` the time in which it grows (> 0) or
    decays (< 0) by a factor e."""
    T = float(period)
    e = np.linalg.eigvals(sampled_closed_loop(A, B, design, period, delay, observer, method))
    lam = e[np.argmax(np.abs(e))]
    rho = float(np.abs(lam))
    return {"radius": rho, "frequency": float(abs(np.angle(lam)) / T),
            "e_fold_s": float(T / np.log(rho)) if rho not in (0.0, 1.0) else float("inf"), "stable": rho < 1}


def instability(r: dict, period: float, tail: str = "") -> str:
    """The words for an unstable `sampled_radius` result ``r``: "sampled loop is unstable at
    controller.sample_period = … (largest closed-loop eigenvalue modulus … grows e-fold every …
    s{tail})"."""
    return (f"sampled loop is unstable at controller.sample_period = {period:g} s (largest closed-loop "
            f"eigenvalue modulus {r['radius']:.6f} > 1: a mode at {r['frequency']:.1f} rad/s as sampled grows "
            f"e-fold every {r['e_fold_s']:.3g} s{tail})")


def sampled_loop_radius(A, B, design, period, delay, observer: bool = True, method: str = "emulation"):
    """The sampled loop's largest eigenvalue modulus, traceable (a sweep's per-sample metric):
    the true plant ``(A, B)`` held over the period with the delay, under the digital controller
    of ``design`` — emulated (its observer held by a zero-order hold, fed the computed force) or
    designed for the rate (`discrete_law`, on the design's own plant). The state is
    ``(x, w, u₋)``, as `jflex.sampled_closed_loop`."""
    hp = held_plant(A, B, period, delay)
    if method == "discrete":
        law = discrete_law(design, period, delay)
        K, Ku, o, Ki = law.K, law.Ku, law.observer, law.Ki
        obs = HeldObserver(o.F, o.G, o.H, law.H1, o.L)
    else:
        K, Ku, o, Ki = design.K, 0.0, design.observer, design.Ki
        Po, Gy, Gu = zoh_observer(o, period)
        obs = HeldObserver(Po, Gy, Gu, jnp.zeros_like(Gy), o.L)
    M = with_sampled_integral(sampled_loop(hp, obs, K, Ku, observer, jnp), jnp.concatenate([hp.G0, obs.Gu, jnp.ones(1)]),
                              Ki, period, jnp)
    return jnp.max(jnp.abs(jnp.linalg.eigvals(M)))
