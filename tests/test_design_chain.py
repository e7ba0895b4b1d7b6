"""Linearisation, LQR, observer and shapers against the paper and python-control / SciPy."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl
from jax.test_util import check_grads

import jflex
from jflex.report import _paper
def test_linear_model_equals_eqs_11_to_13(paper):
    _, plant, model, _ = paper
    M, m1, m2, l1, l2, g, k1, k2 = 1.0, 0.05, 0.05, 1.0, 1.0, 9.8, 5.0, 500.0
    M_L = np.array([[M + m1 + m2, (m1 / 2 + m2) * l1 + m2 * l2 / 2, m2 * l2 / 2],
                    [0, m1 * l1**2 / 4 + m2 * l1**2 + m2 * (l2**2 / 4 + l1 * l2), m2 * l2**2 / 4 + m2 * l1 * l2 / 2],
                    [0, 0, m2 * l2**2 / 4]])
    M_L = np.triu(M_L) + np.triu(M_L, 1).T
    G_L = np.array([[0, 0, 0], [0, -(m1 / 2 + m2) * g * l1 - m2 * g * l2 / 2 + k1, -m2 * g * l2 / 2],
                    [0, -m2 * g * l2 / 2, -m2 * g * l2 / 2 + k2]])
    np.testing.assert_allclose(model.M_L, M_L, rtol=1e-14)
    np.testing.assert_allclose(model.G_L, G_L, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(model.N_L, 0, atol=1e-14)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(M_L, G_L), np.zeros((3, 3))]])
    np.testing.assert_allclose(model.A, A, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(model.B[3:, 0], np.linalg.solve(M_L, [1, 0, 0]), rtol=1e-13)


def test_rest_linearisation_in_closed_form_equals_the_jacobians():
    """`linearize(plant)` takes the closed form at rest; the general path differentiates the
    inverse dynamics. Both on a three-link pole of unequal links."""
    plant = jflex.make_plant(1.3, [0.2, 0.3, 0.1], [0.5, 0.4, 0.3], [10.0, 20.0, 5.0])
    zero = np.zeros(4)
    rest, general = jflex.linearize(plant), jflex.linearize(plant, zero, zero, zero)
    for a, b in zip(rest, general):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-14, atol=1e-14)


def test_linearisation_about_a_moving_point_matches_finite_differences():
    plant = jflex.make_plant(1.0, [0.05, 0.05], [1, 1], [5, 500])
    qn, dqn, ddqn = np.array([0.2, 0.1, -0.05]), np.array([0.3, -0.2, 0.4]), np.array([1.0, 0.5, -2.0])
    lm = jflex.linearize(plant, qn, dqn, ddqn)
    eps = 1e-6
    tau = lambda q, dq, ddq: np.asarray(jflex.inverse_dynamics(plant, jnp.asarray(q), jnp.asarray(dq), jnp.asarray(ddq)))
    for j in range(3):
        e = np.eye(3)[j] * eps
        np.testing.assert_allclose(lm.G_L[:, j], (tau(qn + e, dqn, ddqn) - tau(qn - e, dqn, ddqn)) / (2 * eps), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(lm.N_L[:, j], (tau(qn, dqn + e, ddqn) - tau(qn, dqn - e, ddqn)) / (2 * eps), rtol=1e-6, atol=1e-8)


def test_open_loop_eigenvalues_and_ranks(paper):
    _, _, model, _ = paper
    e = np.linalg.eigvals(np.asarray(model.A))
    np.testing.assert_allclose(np.sort(np.abs(e.imag)), [0, 0, 5.886, 5.886, 638.925, 638.925], atol=5e-4)
    np.testing.assert_allclose(e.real, 0, atol=1e-9)
    assert jflex.matrix_rank(jflex.ctrb(model.A, model.B)) == 6
    assert jflex.matrix_rank(jflex.obsv(model.A, model.C)) == 6
    np.testing.assert_allclose(jflex.ctrb(model.A, model.B), control.ctrb(np.asarray(model.A), np.asarray(model.B)), rtol=1e-12)
    np.testing.assert_allclose(jflex.obsv(model.A, model.C), control.obsv(np.asarray(model.A), np.asarray(model.C)), rtol=1e-12)
    ss = jflex.to_statespace(model)
    assert isinstance(ss, control.StateSpace) and ss.nstates == 6


def test_damp_matches_python_control(paper):
    _, _, model, d = paper
    A = np.asarray(model.A - model.B @ d.K[None, :])
    wn, zeta, _ = jflex.damp(A)
    wc, zc, _ = control.damp(control.ss(A, np.zeros((6, 1)), np.zeros((1, 6)), 0), doprint=False)
    np.testing.assert_allclose(np.sort(wn), np.sort(wc), rtol=1e-12)
    np.testing.assert_allclose(np.sort(zeta), np.sort(zc), rtol=1e-9, atol=1e-12)


def test_lqr_gain_and_closed_loop_equal_table_II(paper):
    _, _, model, d = paper
    # Section VI prints K to 4 decimals (docs/paper-notes.md); Table II rounds it to 2
    np.testing.assert_allclose(d.K, _paper.SECTION6_K, atol=5e-5)
    np.testing.assert_allclose(np.round(np.asarray(d.K), 2), _paper.TABLE2_K, atol=1e-12)
    cl = np.linalg.eigvals(np.asarray(model.A - model.B @ d.K[None, :]))
    ref = np.asarray(_paper.CLOSED_LOOP_EIGS)
    np.testing.assert_allclose(np.sort_complex(np.round(cl, 3)), np.sort_complex(ref), atol=1.1e-3)


def test_lqr_equals_python_control_on_paper_and_random_systems(paper):
    _, _, model, d = paper
    A, B = np.asarray(model.A), np.asarray(model.B)
    Q, R = np.diag([5000, 500, 0, 20, 0, 0.0]), np.array([[50.0]])
    K, S, E = jflex.lqr(A, B, Q, R)
    Kc, Sc, Ec = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(K, Kc, rtol=1e-9)                       # stiff plant: 9 digits
    np.testing.assert_allclose(S, Sc, rtol=1e-8, atol=1e-8 * np.abs(Sc).max())
    np.testing.assert_allclose(np.sort_complex(np.asarray(E)), np.sort_complex(Ec), rtol=1e-9)
    rng = np.random.default_rng(0)
    for n, m in [(3, 1), (5, 2), (8, 3)]:
        A = rng.normal(size=(n, n))
        B = rng.normal(size=(n, m))
        H = rng.normal(size=(n, n))
        Q, R = H @ H.T, np.eye(m) + 0.1
        K, S, _ = jflex.lqr(A, B, Q, R)
        Kc, Sc, _ = control.lqr(A, B, Q, R)
        np.testing.assert_allclose(K, Kc, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(S, Sc, rtol=1e-10, atol=1e-10)


def test_lyapunov_equals_scipy():
    rng = np.random.default_rng(1)
    for n in (2, 6, 12):
        A = rng.normal(size=(n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
        Q = rng.normal(size=(n, n))
        Q = Q @ Q.T
        X = jflex.solve_continuous_lyapunov(A, Q)
        np.testing.assert_allclose(X, sl.solve_continuous_lyapunov(A, -Q), rtol=1e-10, atol=1e-12)


def test_riccati_gradients_equal_finite_differences(paper):
    _, _, model, _ = paper
    rng = np.random.default_rng(2)
    # a small random system for the full check on all four arguments ...
    # (a well-conditioned one: S of order one, so that central differences are accurate)
    A, B = 0.5 * rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    Q = np.eye(4) * 2.0
    R = np.array([[0.7, 0.1], [0.1, 1.3]])
    loss = jax.jit(lambda A, B, Q, R: jnp.sum(jnp.sin(jflex.care(A, B, Q, R))))
    check_grads(loss, (A, B, Q, R), order=1, modes=["rev"], eps=1e-6, atol=1e-6, rtol=1e-6)
    # ... and the paper's gain with respect to its weights
    A, B = np.asarray(model.A), np.asarray(model.B)
    k_of_w = jax.jit(lambda w: jnp.sum(jflex.lqr_gain(A, B, jnp.diag(w[:6]), w[6:].reshape(1, 1))[0][0] * jnp.arange(1.0, 7.0)))
    w0 = np.array([5000, 500, 10, 20, 1, 1, 50.0])
    g = jax.grad(k_of_w)(w0)
    for j in range(7):
        e = np.eye(7)[j] * 1e-4 * w0[j]
        fd = (k_of_w(w0 + e) - k_of_w(w0 - e)) / (2 * e[j])
        np.testing.assert_allclose(g[j], fd, rtol=1e-5, atol=1e-9)


def test_lqr_vmaps_over_plants():
    plants = [jflex.make_plant(1.0, [0.05, 0.05], [1, 1], [k, 500]) for k in (4.0, 5.0, 6.0)]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *plants)
    Q, R = jnp.diag(jnp.asarray([5000, 500, 0, 20, 0, 0.0])), jnp.array([[50.0]])
    Ks = jax.vmap(lambda p: jflex.lqr_gain(jflex.linearize(p).A, jflex.linearize(p).B, Q, R)[0])(stacked)
    for p, K in zip(plants, Ks):
        lm = jflex.linearize(p)
        np.testing.assert_allclose(K, control.lqr(np.asarray(lm.A), np.asarray(lm.B), Q, R)[0], rtol=1e-9)


def test_observer_gain_equals_paper_and_control_place(paper):
    cfg, _, model, d = paper
    np.testing.assert_allclose(d.observer.L, _paper.OBSERVER_L, atol=5e-3)
    A = np.asarray(model.A)
    poles = [complex(p) for p in cfg["observer"]["poles"]]
    Lc = control.place(A[1:, 1:].T, A[0:1, 1:].T, poles).ravel()
    np.testing.assert_allclose(d.observer.L, Lc, rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(np.asarray(d.observer.F))),
                               np.sort_complex(np.asarray(poles)), rtol=1e-9)
    # the estimation error obeys ė = F e: G and H make the estimate exact for any x, u
    B = np.asarray(model.B)[:, 0]
    rng = np.random.default_rng(4)
    x, u = rng.normal(size=6), 0.7
    w = x[1:] - np.asarray(d.observer.L) * x[0]              # estimate equal to the state
    xdot = A @ x + B * u
    obs = jax.tree.map(np.asarray, d.observer)
    wdot = obs.F @ w + obs.G * x[0] + obs.H * u                 # the observer's ẇ
    np.testing.assert_allclose(wdot, xdot[1:] - np.asarray(d.observer.L) * xdot[0], rtol=1e-9, atol=1e-6)


def test_place_equals_control_place_on_random_systems():
    rng = np.random.default_rng(5)
    for n in (2, 4, 7):
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
        poles = [-1 + 2j, -1 - 2j] + [-0.5 - k for k in range(n - 2)]
        np.testing.assert_allclose(jflex.place(A, B, poles), control.place(A, B, poles), rtol=1e-8, atol=1e-10)


def test_place_where_a_pole_is_an_eigenvalue_of_A_or_repeats():
    """python-control's own case (a wanted pole equal to an eigenvalue of A: the resolvent
    condition alone gave K = [nan, nan]) and repeated poles, which it could not place either."""
    A, B = np.array([[1.0, -2.0], [3.0, -4.0]]), np.array([[5.0], [7.0]])     # eigenvalues −1, −2
    np.testing.assert_allclose(jflex.place(A, B, [-2, -2.5]), [[4.5, -3.0]], rtol=1e-12)
    np.testing.assert_allclose(jflex.place(A, B, [-2, -2.5]), control.place(A, B, [-2, -2.5]), rtol=1e-12)
    for poles in ([-3.0, -3.0], [-1.0, -2.0], [-2.0, -2.0]):
        K = np.asarray(jflex.place(A, B, poles))
        # the characteristic polynomial (well conditioned, unlike a double root) is the wanted one
        np.testing.assert_allclose(np.poly(A - B @ K), np.poly(poles), rtol=1e-10, atol=1e-10)
    A2, B2 = np.array([[0.0, 1.0], [-4.0, 0.0]]), np.array([[0.0], [1.0]])    # ±2j placed onto itself
    np.testing.assert_allclose(jflex.place(A2, B2, [2j, -2j]), [[0.0, 0.0]], atol=1e-12)
    rng = np.random.default_rng(8)
    A3, B3 = rng.normal(size=(5, 5)), rng.normal(size=(5, 1))
    K = np.asarray(jflex.place(A3, B3, [-1 + 1j, -1 - 1j, -1 + 1j, -1 - 1j, -2.0]))   # a repeated pair
    np.testing.assert_allclose(np.poly(A3 - B3 @ K), np.poly([-1 + 1j, -1 - 1j, -1 + 1j, -1 - 1j, -2.0]).real,
                               rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="not finite"):                      # x₂ cannot be moved
        jflex.place(np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]), [-1.0, -2.0])


def test_table_III_shapers(paper):
    _, _, model, d = paper
    for s, (amps, times) in zip(jflex.mode_shapers(d, None, model), _paper.TABLE3):
        np.testing.assert_allclose(np.round(np.asarray(s.amplitudes), len(str(amps[0]).split(".")[1])), amps, atol=1e-12)
        np.testing.assert_allclose(np.round(np.asarray(s.times), 4), times, atol=1e-12)


@pytest.mark.parametrize("factory", [jflex.zv, jflex.zvd, jflex.zvdd])
def test_zv_family_leaves_no_vibration_at_the_design_mode(factory):
    for zeta in np.linspace(0, 0.9, 10):
        s = factory(7.0, zeta)
        assert abs(float(jnp.sum(s.amplitudes)) - 1) < 1e-14 and float(s.times[0]) == 0
        assert float(jflex.residual_vibration(s, 7.0, zeta)) < 1e-12
        # and it is a real constraint: off the design frequency vibration remains (heavy
        # damping makes every shaper nearly one impulse, so check that where it means something)
        if zeta <= 0.5:
            assert float(jflex.residual_vibration(s, 7.0 * 1.5, zeta)) > 1e-3


def test_residual_vibration_equals_superposed_impulse_responses():
    s = jflex.convolve(jflex.zvd(3.0, 0.1), jflex.zv(7.0, 0.02))
    w, z = 4.0, 0.05
    wd = w * np.sqrt(1 - z**2)
    tN = float(jnp.max(s.times))
    t = np.linspace(tN, tN + 6, 4001)
    y = sum(a * np.exp(-z * w * (t - ti)) * np.sin(wd * (t - ti)) for a, ti in zip(np.asarray(s.amplitudes), np.asarray(s.times)))
    single = np.exp(-z * w * (t - tN)) * 1.0   # envelope of one unit impulse at t_N
    amp = np.max(np.abs(y) / single)
    np.testing.assert_allclose(float(jflex.residual_vibration(s, w, z)), amp, rtol=1e-5)
    V = jflex.residual_vibration(s, jnp.linspace(1, 10, 7), 0.05)
    assert V.shape == (7,)


def test_repeated_observer_poles_are_placed_and_verified():
    """A config may ask for repeated observer poles: the observer's error dynamics F then has
    exactly the wanted characteristic polynomial (design_from_config verifies the placement)."""
    poles = ["-20", "-30", "-30", "-60+69j", "-60-69j"]
    d = jflex.design_from_config(jflex.resolve_config(sets=[f"observer.poles={poles}".replace("'", '"')]))
    np.testing.assert_allclose(np.poly(np.asarray(d.observer.F)), np.poly([complex(p) for p in poles]).real,
                               rtol=1e-9)
