"""Exact peaks of a signal over one step from its end values and derivatives (Hermite interpolants).

On each step the integrator hands over the values and derivatives at both ends, and the exact
maximum of the cubic Hermite interpolant is found in closed form (its derivative is a
quadratic). For a sinusoid sampled at phase step ωh the interpolation error is below
``(ωh)⁴/384`` of its amplitude — 4·10⁻⁴ for the 639 rad/s mode at h = 1 ms — where sampling
alone would miss the peak by up to ``1 − cos(ωh/2)`` ≈ 5 %. Where second derivatives are known
too (steps without a shaper impulse), `quintic_absmax` first evaluates the quintic Hermite at
the midpoint (error O((ωh)⁶)) and takes the cubic's exact maximum on each half: measured
5·10⁻⁶ at 1 ms and 6·10⁻⁴ at 2 ms against a tight reference for the worst Table IV cell.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import lax


def _critical_points(b, c, d, lo):
    """The roots of p'(s) = b + 2c s + 3d s² (numerically stable; ``lo`` where one is missing;
    for complex roots harmless real points, the ends then decide). No gradient: at an interior
    extremum p'(s*) = 0, so d max/dθ = ∂|p(s*)|/∂θ with s* held (the envelope theorem)."""
    bs, cs, ds = lax.stop_gradient(b), lax.stop_gradient(c), lax.stop_gradient(d)
    disc = 4 * cs**2 - 12 * ds * bs
    # sqrt only where positive (measured: the whole forward rollout 20 % faster than with
    # sqrt(maximum(disc, 0)), interleaved runs)
    pos = disc > 0
    sq = jnp.where(pos, jnp.sqrt(jnp.where(pos, disc, 1.0)), 0.0)
    qq = -0.5 * (2 * cs + jnp.where(cs >= 0, sq, -sq))
    safe_qq = jnp.where(qq == 0, 1.0, qq)
    safe_d = jnp.where(ds == 0, 1.0, ds)
    r1 = jnp.where(ds == 0, jnp.where(cs == 0, lo, -bs / jnp.where(cs == 0, 1.0, 2 * cs)), qq / (3 * safe_d))
    r2 = jnp.where(qq == 0, lo, bs / safe_qq)
    return r1, r2


def _cubic_at(a, b, c, d, s):
    return a + s * (b + s * (c + s * d))


def _cubic_absmax(a, b, c, d, lo, hi):
    """Max of |a + b s + c s² + d s³| over s ∈ [lo, hi], in closed form (at an end of [lo, hi]
    the end's own gradient flows through the clip)."""
    r1, r2 = _critical_points(b, c, d, lo)

    def at(s):
        return jnp.abs(_cubic_at(a, b, c, d, jnp.clip(s, lo, hi)))

    return jnp.maximum(jnp.maximum(at(lo), at(hi)), jnp.maximum(at(r1), at(r2)))


def _cubic_argabsmax(a, b, c, d):
    """``(s*, p(s*))`` at the max of |p| over [0, 1]: the value `_cubic_absmax` takes."""
    r1, r2 = _critical_points(b, c, d, 0.0)
    best_s, best_p = jnp.zeros_like(a), a
    for s in (1.0, jnp.clip(r1, 0.0, 1.0), jnp.clip(r2, 0.0, 1.0)):
        p = _cubic_at(a, b, c, d, s)
        better = jnp.abs(p) > jnp.abs(best_p)
        best_s, best_p = jnp.where(better, s, best_s), jnp.where(better, p, best_p)
    return best_s, best_p


def _hermite_coeffs(y0, y1, m0, m1, h):
    """Monomial coefficients in s = (t − t_k)/h of the cubic Hermite interpolant."""
    b = h * m0
    c = -3 * y0 - 2 * h * m0 + 3 * y1 - h * m1
    d = 2 * y0 + h * m0 - 2 * y1 + h * m1
    return y0, b, c, d


@partial(jax.custom_jvp, nondiff_argnums=(4,))
def hermite_absmax(y0, y1, m0, m1, h):
    """Exact max of |p| over one step for the cubic Hermite ``p`` with values y, slopes m.

    Its derivative is that of ``|p(s*)|`` with the peak's place ``s*`` held (the envelope
    theorem, and at s* = 0 or 1 exactly the end's value): linear in the end data with fixed
    weights, so reverse mode keeps the peak's place and sign and does a few multiplications
    where the derivative of the search itself (every candidate and every comparison) would be
    several times the forward work (the whole rollout's gradient measured 16 % faster)."""
    return _cubic_absmax(*_hermite_coeffs(y0, y1, m0, m1, h), 0.0, 1.0)


@hermite_absmax.defjvp
def _hermite_absmax_jvp(h, primals, tangents):
    s, p = _cubic_argabsmax(*_hermite_coeffs(*primals, h))
    return jnp.abs(p), jnp.sign(p) * _cubic_at(*_hermite_coeffs(*tangents, h), s)


def kinked_hermite_absmax(y0, y1, m0, m1, h, jump, s_kink):
    """As `hermite_absmax`, for a signal whose slope jumps by ``jump`` at ``s_kink`` ∈ [0, 1].

    A shaper impulse inside a step makes the accelerations jump, so the velocities have a kink
    there that one cubic cannot follow (its error would be first order in h). The ramp
    ``jump·h·(s − s_kink)₊`` is taken out, the smooth rest is interpolated, and the maximum is
    taken on each side of the kink with the ramp added back.
    """
    a, b, c, d = _hermite_coeffs(y0, y1 - jump * h * (1.0 - s_kink), m0, m1 - jump, h)
    left = _cubic_absmax(a, b, c, d, 0.0, s_kink)
    right = _cubic_absmax(a - jump * h * s_kink, b + jump * h, c, d, s_kink, 1.0)
    return jnp.maximum(left, right)


def kinked_hermite_at(y0, y1, m0, m1, h, jump, s_kink, s):
    """The interpolant of `kinked_hermite_absmax` evaluated at ``s`` ∈ [0, 1] (any shape)."""
    a, b, c, d = _hermite_coeffs(y0, y1 - jump * h * (1.0 - s_kink), m0, m1 - jump, h)
    return a + s * (b + s * (c + s * d)) + jump * h * jnp.maximum(s - s_kink, 0.0)


def quintic_midpoint(y0, y1, m0, m1, a0, a1, h):
    """Value and slope at the middle of the step of the quintic Hermite interpolant with values
    y, slopes m and second derivatives a at both ends (error O(h⁶) against O(h⁴) for a cubic):
    a cubic on each half then follows a 639 rad/s mode at 2 ms as one cubic does at 1 ms."""
    ym = 0.5 * (y0 + y1) + (5 * h / 32) * (m0 - m1) + (h * h / 64) * (a0 + a1)
    mm = (15 / (8 * h)) * (y1 - y0) - (7 / 16) * (m0 + m1) + (h / 32) * (a1 - a0)
    return ym, mm


@partial(jax.custom_jvp, nondiff_argnums=(6,))
def quintic_absmax(y0, y1, m0, m1, a0, a1, h):
    """Max of |p| over one step for the quintic Hermite ``p``, through `quintic_midpoint` and
    the exact maximum of the cubic Hermite on each half (derivative as `hermite_absmax`'s)."""
    ym, mm = quintic_midpoint(y0, y1, m0, m1, a0, a1, h)
    return jnp.maximum(hermite_absmax(y0, ym, m0, mm, h / 2), hermite_absmax(ym, y1, mm, m1, h / 2))


@quintic_absmax.defjvp
def _quintic_absmax_jvp(h, primals, tangents):
    (y0, y1, m0, m1, a0, a1), (dy0, dy1, dm0, dm1, da0, da1) = primals, tangents
    ym, mm = quintic_midpoint(y0, y1, m0, m1, a0, a1, h)
    dym, dmm = quintic_midpoint(dy0, dy1, dm0, dm1, da0, da1, h)
    v_l, d_l = _hermite_absmax_jvp(h / 2, (y0, ym, m0, mm), (dy0, dym, dm0, dmm))
    v_r, d_r = _hermite_absmax_jvp(h / 2, (ym, y1, mm, m1), (dym, dy1, dmm, dm1))
    right = v_r > v_l
    return jnp.where(right, v_r, v_l), jnp.where(right, d_r, d_l)
