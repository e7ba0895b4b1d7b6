"""Input shapers: the `Shaper` pytree, padding, convolution and residual vibration (eq. (31)).

A shaper is a train of impulses ``Σ A_i δ(t − t_i)`` with ``Σ A_i = 1`` (the shaped command
reaches the same set point) and ``t_1 = 0``. Convolving a command with it delays the parts of
the command so that the vibration each excites cancels at the design mode.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class Shaper(NamedTuple):
    """Impulse amplitudes and times (s), each shape (n_impulses,)."""

    amplitudes: jnp.ndarray
    times: jnp.ndarray

    @property
    def duration(self):
        return jnp.max(self.times)


def validate_mode(omega_n, zeta) -> None:
    """Refuse a mode that no shaper formula accepts: ω_n ≤ 0 or ζ outside [0, 1)."""
    w, z = np.asarray(omega_n, dtype=float), np.asarray(zeta, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"omega_n = {w.tolist()} is invalid: it must be a positive frequency in rad/s")
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise ValueError(f"zeta = {z.tolist()} is invalid: a damping ratio in [0, 1) is accepted")


def checked_shaper(amplitudes, times, where: str) -> Shaper:
    """A `Shaper` from lists of amplitudes and times (s), refused unless they are equal-length,
    finite, amplitudes ≥ 0 summing to 1 and times ≥ 0 (``where`` names the source)."""
    A, t = np.asarray(amplitudes, dtype=float), np.asarray(times, dtype=float)
    if (A.ndim != 1 or A.shape != t.shape or A.size == 0 or not np.all(np.isfinite(A)) or not np.all(np.isfinite(t))
            or np.any(t < 0) or np.any(A < 0)):
        raise ValueError(f"{where}: amplitudes and times must be equal-length lists of finite numbers, "
                         f"amplitudes and times ≥ 0")
    if abs(A.sum() - 1.0) > 1e-6:
        raise ValueError(f"{where}: the amplitudes sum to {A.sum():.6g}, a shaper's sum to 1")
    return Shaper(jnp.asarray(A), jnp.asarray(t))


def pad_shaper(shaper: Shaper, size: int) -> Shaper:
    """The same shaper with zero-amplitude impulses at t = 0 appended up to ``size`` impulses
    (so that shapers of different lengths share one compilation)."""
    extra = size - shaper.amplitudes.shape[0]
    if extra < 0:
        raise ValueError(f"a shaper of {shaper.amplitudes.shape[0]} impulses cannot be padded to {size}")
    return Shaper(jnp.concatenate([shaper.amplitudes, jnp.zeros(extra)]),
                  jnp.concatenate([shaper.times, jnp.zeros(extra)]))


def convolve(*shapers: Shaper) -> Shaper:
    """Convolution of shapers (multi-mode shaping): all pairwise products and time sums.

    The result keeps every impulse (no merging or sorting), so its size is static under ``jit``.
    """
    amps, times = shapers[0].amplitudes, shapers[0].times
    for s in shapers[1:]:
        amps = (amps[:, None] * s.amplitudes[None, :]).ravel()
        times = (times[:, None] + s.times[None, :]).ravel()
    return Shaper(amps, times)


def vibration_components(shaper: Shaper, omega, zeta):
    """``(e^{−ζωt_N} V_C, e^{−ζωt_N} V_S)`` of eq. (31): the two parts of `residual_vibration`.

    Both vanish at a frequency where the shaper leaves no vibration. Broadcasts over ``omega``
    (rad/s) and ``zeta``; computed with ``e^{−ζω(t_N − t_i)}`` so that large ``ζωt`` cannot
    overflow.
    """
    omega, zeta = jnp.broadcast_arrays(jnp.asarray(omega, dtype=float), jnp.asarray(zeta, dtype=float))
    lead = (1,) * omega.ndim
    A = shaper.amplitudes.reshape(lead + (-1,))
    t = shaper.times.reshape(lead + (-1,))
    omega, zeta = omega[..., None], zeta[..., None]
    t_N = shaper.duration
    wd = omega * jnp.sqrt(1.0 - zeta**2)
    decay = jnp.exp(-zeta * omega * (t_N - t))
    vc = jnp.sum(A * decay * jnp.cos(wd * t), axis=-1)
    vs = jnp.sum(A * decay * jnp.sin(wd * t), axis=-1)
    return vc, vs


def residual_vibration(shaper: Shaper, omega, zeta):
    """Percentage residual vibration ``V(ω, ζ)`` of eq. (31), as a fraction (1 = unshaped).

    Broadcasts over ``omega`` (rad/s) and ``zeta``: pass arrays to get a sensitivity curve.
    """
    vc, vs = vibration_components(shaper, omega, zeta)
    return jnp.sqrt(vc**2 + vs**2)


def shaped_step(shaper: Shaper, t, amplitude=1.0):
    """The unit step convolved with the shaper, ``Σ A_i H(t − t_i)``, at times ``t``."""
    t = jnp.asarray(t, dtype=float)
    lead = (1,) * t.ndim
    on = t[..., None] >= shaper.times.reshape(lead + (-1,))
    return amplitude * jnp.sum(shaper.amplitudes.reshape(lead + (-1,)) * on, axis=-1)
