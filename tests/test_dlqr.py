"""`jflex.dlqr` and `jflex.dare` against python-control: its own dlqr test cases, 120 random
stabilisable systems (K and S within 1e-8 relative), the cross weight N, and the gradient of
`dlqr_gain` in A, B, Q, R and N against central differences."""

import control as ct
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jflex


def test_dlqr_3args_and_4args():
    """statefbk_test.check_DLQR: A = 0 needs no feedback, S = Q."""
    Q, R = np.array([[10.0]]), np.array([[2.0]])
    for args in ((ct.ss(0.0, 1.0, 1.0, 0.0, 0.1), Q, R), (np.array([[0.0]]), np.array([[1.0]]), Q, R)):
        K, S, E = jflex.dlqr(*args)
        np.testing.assert_array_almost_equal(S, Q)
        np.testing.assert_array_almost_equal(K, 0.0)
        np.testing.assert_array_almost_equal(E, 0.0)


def test_dlqr_call_format_and_dare_is_stabilising():
    np.random.seed(6)
    sys = ct.drss(2, 3, 2)
    Q, R, N = np.eye(2), np.eye(2), np.zeros((2, 2))
    Kref, Sref, _ = jflex.dlqr(sys.A, sys.B, Q, R)
    for args in ((sys, Q, R), (sys, Q, R, N)):
        K, S, _ = jflex.dlqr(*args)
        np.testing.assert_array_almost_equal(Kref, K)
        np.testing.assert_array_almost_equal(Sref, S)
    with pytest.raises(jflex.LqrError, match="not enough input"):
        jflex.dlqr(sys.A, sys.B)
    with pytest.raises(jflex.LqrError, match="continuous-time"):
        jflex.dlqr(ct.ss(sys.A, sys.B, sys.C, sys.D, 0), Q, R)
    # statefbk_test.test_dare: A = diag(0.5, 2), B = I: the closed loop inside the unit circle
    A, B = np.diag([0.5, 2.0]), np.eye(2)
    K, S, E = jflex.dlqr(A, B, np.eye(2), np.eye(2))
    assert np.all(np.abs(np.asarray(E)) < 1)
    np.testing.assert_allclose(np.asarray(jflex.dare(A, B, np.eye(2), np.eye(2))), S, rtol=1e-12)


def test_dlqr_equals_control_on_random_systems():
    rng = np.random.default_rng(2026)
    worst = 0.0
    for _ in range(120):
        n, m = int(rng.integers(1, 7)), int(rng.integers(1, 3))
        A = rng.normal(size=(n, n)) * rng.uniform(0.3, 1.3)         # stable and unstable
        B = rng.normal(size=(n, m))
        Q = np.diag(10 ** rng.uniform(-2, 2, n))
        R = np.diag(10 ** rng.uniform(-2, 2, m))
        K, S, E = jflex.dlqr(A, B, Q, R)
        Kc, Sc, Ec = ct.dlqr(A, B, Q, R)
        for mine, ref in ((K, Kc), (S, Sc)):
            worst = max(worst, np.linalg.norm(np.asarray(mine) - ref) / np.linalg.norm(ref))
        assert np.max(np.abs(np.asarray(E))) < 1
    assert worst < 1e-8, worst


def test_cross_weight_equals_control():
    rng = np.random.default_rng(4)
    for _ in range(10):
        n, m = int(rng.integers(2, 5)), 1
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        Q, R, N = np.eye(n), np.eye(m), 0.2 * rng.normal(size=(n, m)) / np.sqrt(n)
        K, S, _ = jflex.dlqr(A, B, Q, R, N)
        Kc, Sc, _ = ct.dlqr(A, B, Q, R, N)
        np.testing.assert_allclose(np.asarray(K), Kc, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(np.asarray(S), Sc, rtol=1e-8, atol=1e-10)


def test_the_gain_gradient_equals_central_differences():
    rng = np.random.default_rng(9)
    args = [jnp.asarray(rng.normal(size=(3, 3))), jnp.asarray(rng.normal(size=(3, 1))),
            jnp.asarray(np.diag([1.0, 2.0, 0.5])), jnp.asarray([[0.7]]), jnp.asarray(0.1 * rng.normal(size=(3, 1)))]
    f = jax.jit(lambda *a: jnp.sum(jflex.dlqr_gain(*a)[0] ** 2) + jnp.sum(jflex.dlqr_gain(*a)[1]))
    grads = jax.grad(f, argnums=(0, 1, 2, 3, 4))(*args)
    for k, (x, g) in enumerate(zip(args, grads)):
        for idx in np.ndindex(x.shape):
            if k == 2 and idx[0] != idx[1]:
                continue            # Q is symmetric: its gradient is the symmetric part
            e = 1e-6 * max(1.0, abs(float(x[idx])))
            up = [a if j != k else a.at[idx].add(e) for j, a in enumerate(args)]
            dn = [a if j != k else a.at[idx].add(-e) for j, a in enumerate(args)]
            fd = (float(f(*up)) - float(f(*dn))) / (2 * e)
            assert abs(float(g[idx]) - fd) <= 1e-6 * max(1.0, abs(fd)), (k, idx, float(g[idx]), fd)
