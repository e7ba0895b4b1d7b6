"""Closed-form shapers: the ZV family (ZV, ZVD, ZVDD, … eqs. (39)–(41)) and the modified ZV."""

from __future__ import annotations

from math import comb

import jax.numpy as jnp
import numpy as np

from ._shaper import Shaper, validate_mode


def _zv_parts(omega_n, zeta):
    omega_n = jnp.asarray(omega_n, dtype=float)
    zeta = jnp.asarray(zeta, dtype=float)
    M = jnp.exp(-zeta * jnp.pi / jnp.sqrt(1.0 - zeta**2))      # eq. (40)
    half_period = jnp.pi / (omega_n * jnp.sqrt(1.0 - zeta**2))  # π / ω_d
    return M, half_period


def zvd_family(omega_n, zeta, order: int) -> Shaper:
    """ZV convolved with itself ``order`` times: order 1 = ZV, 2 = ZVD, 3 = ZVDD, ...

    Amplitudes are the binomial weights ``C(order, i) Mⁱ / (1 + M)^order`` at ``t_i = i π/ω_d``
    (eqs. (39)–(41)); each extra derivative of V set to zero widens the insensitivity band.
    """
    if order < 1:
        raise ValueError(f"order = {order} is invalid: the ZV family starts at order 1 (ZV)")
    M, half = _zv_parts(omega_n, zeta)
    i = jnp.arange(order + 1, dtype=float)
    binom = jnp.asarray([float(comb(order, k)) for k in range(order + 1)])
    amps = binom * M**i / (1.0 + M) ** order
    return Shaper(amps, i * half)


def zv(omega_n, zeta) -> Shaper:
    """Zero-vibration shaper (eq. (39)): two impulses half a damped period apart."""
    return zvd_family(omega_n, zeta, 1)


def zvd(omega_n, zeta) -> Shaper:
    """Zero-vibration-and-derivative shaper (eq. (41)): three impulses over one damped period."""
    return zvd_family(omega_n, zeta, 2)


def zvdd(omega_n, zeta) -> Shaper:
    """ZVDD: four impulses over 1.5 damped periods."""
    return zvd_family(omega_n, zeta, 3)


def mzv(omega_n, zeta) -> Shaper:
    """Modified ZV: three impulses 3/8 of a damped period apart (zero vibration at the mode)."""
    validate_mode(omega_n, zeta)
    df = np.sqrt(1 - zeta**2)
    K = np.exp(-0.75 * zeta * np.pi / df)
    a = np.array([1 - 1 / np.sqrt(2), (np.sqrt(2) - 1) * K, (1 - 1 / np.sqrt(2)) * K**2])
    Td = 2 * np.pi / (omega_n * df)
    return Shaper(jnp.asarray(a / a.sum()), jnp.asarray([0.0, 0.375 * Td, 0.75 * Td]))
