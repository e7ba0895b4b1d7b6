"""python-control's own `lqr` test cases (statefbk_test.py, matlab_test.py), run against
`jflex.lqr`: the integrator, the call with a `StateSpace`, the cross weight N; and the gradient
of `lqr_gain` with N against central differences."""

import control as ct
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jflex


def check_lqr(K, S, poles, Q, R):
    """statefbk_test.check_LQR: the scalar integrator's S = √(QR), K = S/R, pole −K."""
    S_expected = np.sqrt(Q @ R)
    K_expected = S_expected / R
    np.testing.assert_array_almost_equal(S, S_expected)
    np.testing.assert_array_almost_equal(K, K_expected)
    np.testing.assert_array_almost_equal(poles, -np.squeeze(K_expected))


def test_lqr_integrator():
    A, B, Q, R = (np.array([[X]]) for X in [0.0, 1.0, 10.0, 2.0])
    check_lqr(*jflex.lqr(A, B, Q, R), Q, R)
    check_lqr(*jflex.lqr(0.0, 1.0, 10.0, 2.0), Q, R)             # scalars, as control accepts


def test_lqr_3args():
    sys = ct.ss(0.0, 1.0, 1.0, 0.0)
    Q, R = (np.array([[X]]) for X in [10.0, 2.0])
    check_lqr(*jflex.lqr(sys, Q, R), Q, R)


def test_lqr_call_format():
    np.random.seed(5)
    sys = ct.rss(2, 3, 2)
    Q, R, N = np.eye(sys.nstates), np.eye(sys.ninputs), np.zeros((sys.nstates, sys.ninputs))
    Kref, Sref, Eref = jflex.lqr(sys.A, sys.B, Q, R)
    for args in ((sys, Q, R), (sys, Q, R, N)):
        K, S, E = jflex.lqr(*args)
        np.testing.assert_array_almost_equal(Kref, K)
        np.testing.assert_array_almost_equal(Sref, S)
        np.testing.assert_array_almost_equal(np.sort_complex(Eref), np.sort_complex(E))
    Kc, Sc, _ = ct.lqr(sys, Q, R)
    np.testing.assert_allclose(Kref, Kc, rtol=1e-9, atol=1e-12)
    with pytest.raises(jflex.LqrError, match="has shape"):
        jflex.lqr(sys.A, sys.C, Q, R)                             # inconsistent dimensions
    with pytest.raises(jflex.LqrError, match="not enough input"):
        jflex.lqr(sys.A, sys.B)
    with pytest.raises(jflex.LqrError, match="discrete-time"):
        jflex.lqr(ct.ss(sys.A, sys.B, sys.C, sys.D, 0.1), Q, R)


def test_cross_weight_equals_control():
    """Random stabilisable systems with a cross weight N (the joint weight kept PSD)."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        n, m = int(rng.integers(2, 6)), int(rng.integers(1, 3))
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        Q, R = np.eye(n), np.eye(m)
        N = 0.3 * rng.normal(size=(n, m)) / np.sqrt(n * m)
        K, S, E = jflex.lqr(A, B, Q, R, N)
        Kc, Sc, Ec = ct.lqr(A, B, Q, R, N)
        np.testing.assert_allclose(np.asarray(K), Kc, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(np.asarray(S), Sc, rtol=1e-8, atol=1e-10)
    with pytest.raises(jflex.LqrError, match="not positive semi-definite"):     # matlab_test's testLQR_warning
        jflex.lqr(np.array([[-2, 3, 1], [-1, 0, 0], [0, 1, 0]]), np.array([[-1, 0, 0]]).T, np.eye(3), np.eye(1),
                  np.array([[1, 1, 2]]).T)


def test_the_cross_weighted_gain_is_differentiable():
    rng = np.random.default_rng(2)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 1))
    Q, R = np.eye(3), np.eye(1)
    N0 = jnp.asarray(0.2 * rng.normal(size=(3, 1)))
    f = jax.jit(lambda N: jnp.sum(jflex.lqr_gain(A, B, Q, R, N)[0] ** 2))
    g = np.asarray(jax.grad(f)(N0))
    for i in range(3):
        e = jnp.zeros((3, 1)).at[i, 0].set(1e-6)
        fd = (float(f(N0 + e)) - float(f(N0 - e))) / 2e-6
        assert abs(g[i, 0] - fd) <= 1e-6 * max(1.0, abs(fd)), (i, g[i, 0], fd)
    Ks = jax.vmap(lambda s: jflex.lqr_gain(A, B, Q, R, s * N0)[0])(jnp.linspace(0.5, 1.5, 4))
    for s, K in zip(np.linspace(0.5, 1.5, 4), Ks):
        np.testing.assert_allclose(np.asarray(K), ct.lqr(A, B, Q, R, s * np.asarray(N0))[0], rtol=1e-8)
