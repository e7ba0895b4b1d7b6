"""Continuous-time peak search: values against dense sampling, gradients against finite
differences (the roots carry no gradient: the envelope theorem gives the derivative of a max)."""

import jax
import jax.numpy as jnp
import numpy as np

from jflex.simulation._peaks import hermite_absmax, kinked_hermite_absmax, kinked_hermite_at, quintic_absmax, quintic_midpoint

H = 2.5e-3


def _cubic(y0, y1, m0, m1, h, s):
    return kinked_hermite_at(y0, y1, m0, m1, h, 0.0, 0.0, s)


def _cases(seed, n):
    """Steps of a sinusoid of 639 rad/s at random phases, amplitudes and offsets: the peak is
    inside the step, at an end, or on either sign."""
    rng = np.random.default_rng(seed)
    w = 639.0
    for _ in range(n):
        A, ph, c = rng.uniform(0.5, 2.0), rng.uniform(0, 2 * np.pi), rng.uniform(-1, 1)
        f = lambda t, k: A * w**k * np.cos(w * t + ph + k * np.pi / 2) + (c if k == 0 else 0.0)
        yield [f(0, 0), f(H, 0), f(0, 1), f(H, 1), f(0, 2), f(H, 2)]


def _fd_grad(fun, x, eps=1e-7):
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps * max(1.0, abs(x[i]))
        g[i] = (float(fun(jnp.asarray(x + e))) - float(fun(jnp.asarray(x - e)))) / (2 * e[i])
    return g


def test_peak_values_equal_dense_sampling():
    s = np.linspace(0.0, 1.0, 20001)
    for y0, y1, m0, m1, a0, a1 in _cases(0, 40):
        dense = np.max(np.abs(np.asarray(_cubic(y0, y1, m0, m1, H, jnp.asarray(s)))))
        assert abs(float(hermite_absmax(y0, y1, m0, m1, H)) - dense) <= 1e-9 * dense
        ym, mm = quintic_midpoint(y0, y1, m0, m1, a0, a1, H)
        halves = np.concatenate([np.asarray(_cubic(y0, ym, m0, mm, H / 2, jnp.asarray(s))),
                                 np.asarray(_cubic(ym, y1, mm, m1, H / 2, jnp.asarray(s)))])
        q = float(quintic_absmax(y0, y1, m0, m1, a0, a1, H))
        assert abs(q - np.max(np.abs(halves))) <= 1e-9 * q


def test_peak_gradients_equal_finite_differences():
    checked = 0
    for x in _cases(1, 25):
        x = np.asarray(x)
        for fun in (lambda v: hermite_absmax(v[0], v[1], v[2], v[3], H),
                    lambda v: quintic_absmax(v[0], v[1], v[2], v[3], v[4], v[5], H),
                    # a kink of the slope at s = 0.37 (a shaper impulse inside the step)
                    lambda v: kinked_hermite_absmax(v[0], v[1], v[2], v[3], H, 0.3 * v[2], 0.37 + 0.1 * v[4] / 639**2)):
            ad = np.asarray(jax.grad(fun)(jnp.asarray(x)))
            fd = _fd_grad(fun, x)
            scale = np.max(np.abs(fd)) + 1e-300
            assert np.max(np.abs(ad - fd)) <= 1e-6 * scale, (ad, fd)
            checked += 1
    assert checked == 75
