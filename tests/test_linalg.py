"""The plain-op linear algebra and scalar dynamics used inside vmapped scans."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl

import jflex
from jflex.numerics._linalg import expm, spd_solve
from jflex.plant._plant import dynamics_constants, forward_dynamics_scalar


def test_spd_solve_equals_numpy():
    rng = np.random.default_rng(0)
    for n in (1, 3, 8):
        H = rng.normal(size=(n, n))
        M = H @ H.T + np.eye(n)
        for b in (rng.normal(size=n), rng.normal(size=(n, 3))):
            np.testing.assert_allclose(spd_solve(jnp.asarray(M), jnp.asarray(b)), np.linalg.solve(M, b), rtol=1e-11, atol=1e-12)


def test_expm_equals_scipy_on_the_stiff_closed_loop(paper):
    _, plant, _, d = paper
    from jflex import closed_loop_linear

    L = np.asarray(closed_loop_linear(plant, d, True)[0])
    for h in (0.0, 1e-4, 1e-3, 1e-2):
        ref = sl.expm(L * h)
        # ‖L h‖₁ reaches ~4·10³ at h = 10 ms: ten squarings amplify rounding to ~1e-10 of the
        # largest entry in either implementation, so agreement is asked to 1e-9 of it
        np.testing.assert_allclose(expm(jnp.asarray(L * h)), ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    g = jax.grad(lambda s: jnp.sum(expm(jnp.asarray(L) * s)))(1e-3)
    fd = (np.sum(sl.expm(L * (1e-3 + 1e-8))) - np.sum(sl.expm(L * (1e-3 - 1e-8)))) / 2e-8
    np.testing.assert_allclose(g, fd, rtol=1e-5)


def test_expm_and_its_vjp_equal_scipy_on_non_normal_matrices():
    """The custom VJP (block-triangular Fréchet formula, structure kept) against SciPy, on
    matrices whose norm is far above their powers' (the case the ‖A⁴‖^{1/4} scaling is for).
    The reference is SciPy's Padé `expm` of the block matrix: its `expm_frechet` is 3e-6 off on
    the first matrix, where the eigen-decomposition formula (Daleckii–Krein) agrees with both."""
    rng = np.random.default_rng(3)
    for A in (np.array([[-1.0, 1e6], [0.0, -2.0]]), np.triu(rng.normal(size=(8, 8))) * 5,
              rng.normal(size=(12, 12)) * 3):
        G = rng.normal(size=A.shape)
        ref = sl.expm(A)
        np.testing.assert_allclose(expm(jnp.asarray(A)), ref, rtol=0, atol=1e-13 * np.abs(ref).max())
        vjp = jax.grad(lambda a: jnp.sum(expm(a) * G))(jnp.asarray(A))
        n = A.shape[0]
        vref = sl.expm(np.block([[A.T, G], [np.zeros_like(A), A.T]]))[:n, n:]
        np.testing.assert_allclose(vjp, vref, rtol=0, atol=1e-12 * np.abs(vref).max())
        # the VJP scales by A alone (it is linear in the cotangent): a cotangent far larger
        # than A must not cost accuracy
        big = jax.grad(lambda a: jnp.sum(expm(a) * G * 1e9))(jnp.asarray(A))
        np.testing.assert_allclose(big, vref * 1e9, rtol=0, atol=1e-12 * 1e9 * np.abs(vref).max())
    assert np.all(np.isnan(np.asarray(expm(jnp.eye(3) * 1e30))))   # beyond max_squarings: NaN


@pytest.mark.parametrize("N", [1, 2, 5])
def test_scalar_forward_dynamics_equals_matrix_form(N):
    rng = np.random.default_rng(N)
    p = jflex.make_plant(1.2, rng.uniform(0.02, 0.2, N), rng.uniform(0.3, 1.2, N), rng.uniform(1, 300, N))
    for _ in range(3):
        q, dq = jnp.asarray(rng.normal(size=N + 1)), jnp.asarray(rng.normal(size=N + 1))
        ref = jflex.forward_dynamics(p, q, dq, 1.3)
        got = forward_dynamics_scalar(dynamics_constants(p), q, dq, 1.3)
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * float(jnp.max(jnp.abs(ref))))


def test_a_batch_of_64_rollouts_runs(paper):
    """Regression: batched LAPACK kernels inside the scan deadlocked XLA-CPU at batch ≥ 16."""
    cfg, plant, model, d = paper
    from jflex import default_options, rollout

    ref, _ = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    plants = jax.vmap(lambda s: plant._replace(joint_stiffness=plant.joint_stiffness * s))(jnp.linspace(0.8, 1.2, 64))
    m = jax.jit(jax.vmap(lambda p: rollout(p, d, ref, default_options(2), t_final=0.05, dt=1e-3)[0]))(plants)
    assert m.q_max.shape == (64, 3) and bool(jnp.all(jnp.isfinite(m.q_max)))


def test_sincos_equals_numpy_with_its_derivative():
    from jflex.numerics._trig import sincos

    x = np.concatenate([np.random.default_rng(1).uniform(-1e3, 1e3, 200_000),
                        np.linspace(-7, 7, 20_001), [0.0, np.pi / 4, np.pi / 2, -np.pi]])
    s, c = jax.jit(sincos)(jnp.asarray(x))
    assert np.max(np.abs(np.asarray(s) - np.sin(x))) < 4e-16
    assert np.max(np.abs(np.asarray(c) - np.cos(x))) < 4e-16
    ds = jax.vmap(jax.grad(lambda t: sincos(t)[0]))(jnp.asarray(x[:2000]))
    dc = jax.vmap(jax.grad(lambda t: sincos(t)[1]))(jnp.asarray(x[:2000]))
    np.testing.assert_allclose(ds, np.cos(x[:2000]), atol=1e-14)
    np.testing.assert_allclose(dc, -np.sin(x[:2000]), atol=1e-14)

