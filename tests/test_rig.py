"""Checks of the independent reference rig (tests/_rig.py) against physics and the paper."""
import numpy as np
import pytest

from _rig import (PAPER, RigParams, accelerations, energy, mass_matrix, positions, record,
                  simulate_forced, simulate_pd, write_csv)

# a softer 3-link plant: exercises N > 2 with modes slow enough for short runs
THREE = RigParams(0.8, np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5]), np.array([4.0, 3.0, 1.5]))


def _energies(p, states):
    n1 = states.shape[1] // 2
    return np.array([energy(p, s[:n1], s[n1:]) for s in states])


def test_energy_conserved_unforced_undamped():
    x0 = np.array([0.0, 0.3, -0.2, 0.25, 0.1, 0.5, 0.0, -1.0])  # large angles: nonlinear motion
    states = simulate_forced(THREE, np.zeros(20), 0.1, x0=x0)  # 2 s
    e = _energies(THREE, states)
    assert np.ptp(states[:, 1]) > 0.3  # it did move
    assert np.max(np.abs(e - e[0])) <= 1e-8 * abs(e[0])


def test_energy_never_increases_with_damping_and_friction():
    p = PAPER._replace(joint_damping=np.array([0.01, 0.02]), cart_friction=0.5, cart_coulomb=0.2)
    x0 = np.array([0.0, 0.2, 0.01, 0.3, 0.0, 0.0])
    states = simulate_forced(p, np.zeros(50), 0.01, x0=x0)  # 0.5 s
    e = _energies(p, states)
    assert np.all(np.diff(e) <= 1e-10 * abs(e[0]))
    assert e[-1] < e[0] - 1e-3  # and it does dissipate


def test_linearisation_at_rest_has_the_papers_open_loop_eigenvalues():
    h, n1 = 1e-6, 3
    a = np.zeros((2 * n1, 2 * n1))
    a[:n1, n1:] = np.eye(n1)
    for j in range(2 * n1):
        e = np.zeros(2 * n1)
        e[j] = h
        a[n1:, j] = (accelerations(PAPER, e[:n1], e[n1:], 0.0)
                     - accelerations(PAPER, -e[:n1], -e[n1:], 0.0)) / (2 * h)
    lam = np.linalg.eigvals(a)
    assert np.sort(np.abs(lam))[:2] == pytest.approx([0, 0], abs=1e-6)  # the cart's double integrator
    oscillatory = np.sort(lam.imag[lam.imag > 1e-3])
    assert oscillatory == pytest.approx([5.886, 638.925], abs=1e-3)  # to the printed digits
    assert np.max(np.abs(lam.real)) < 1e-6  # undamped


def _paper_mass(p, q):
    """Eq. (2) of the paper for N = 2, point masses at the link midpoints (m l²/4)."""
    mc, (m1, m2), (l1, l2) = p.cart_mass, p.link_masses, p.link_lengths
    c1, c2, c12 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    m11 = mc + m1 + m2
    m12 = (m1 / 2 + m2) * l1 * c1 + m2 * l2 / 2 * c12
    m13 = m2 * l2 / 2 * c12
    m22 = m1 * l1**2 / 4 + m2 * l1**2 + m2 * (l2**2 / 4 + l1 * l2 * c2)
    m23 = m2 * l2**2 / 4 + m2 * l1 * l2 / 2 * c2
    m33 = m2 * l2**2 / 4
    return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])


def _paper_bias(p, q, dq):
    """n(q, q̇) + g(q) + K q: eq. (3) is garbled in the text, so n comes from the Christoffel
    symbols of eq. (2)'s M by central differences; g is eq. (4), K eq. (5)."""
    (m1, m2), (l1, l2), g = p.link_masses, p.link_lengths, p.gravity
    h, dm = 1e-5, np.zeros((3, 3, 3))  # dm[k] = ∂M/∂q_k
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        dm[k] = (_paper_mass(p, q + e) - _paper_mass(p, q - e)) / (2 * h)
    mdot = np.einsum("kij,k->ij", dm, dq)
    n = mdot @ dq - 0.5 * np.einsum("kij,i,j->k", dm, dq, dq)
    s1, s12 = np.sin(q[1]), np.sin(q[1] + q[2])
    grav = np.array([0.0, -(m1 / 2 + m2) * g * l1 * s1 - m2 * g * l2 / 2 * s12, -m2 * g * l2 / 2 * s12])
    return n + grav + np.concatenate([[0.0], p.joint_stiffness * q[1:]])


def test_matches_the_papers_equations_of_motion():
    rng = np.random.default_rng(1)
    p = PAPER._replace(link_masses=np.array([0.3, 0.2]), link_lengths=np.array([0.7, 0.4]))  # unequal
    for _ in range(5):
        q, dq, u = rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3), rng.uniform(-5, 5)
        assert mass_matrix(p, q) == pytest.approx(_paper_mass(p, q), abs=1e-14)
        residual = _paper_mass(p, q) @ accelerations(p, q, dq, u) + _paper_bias(p, q, dq)
        assert residual == pytest.approx([u, 0.0, 0.0], abs=1e-7)


def test_centre_of_mass_follows_the_applied_force_exactly():
    # Only u acts horizontally on cart + pole (gravity is vertical, springs internal), so the horizontal
    # centre of mass is a double integrator: x_cm(t_{k+1}) = x_cm + v_cm T + u_k T²/(2 M_tot), exactly,
    # whatever the pole does. This checks the zero-order hold too.
    rng = np.random.default_rng(2)
    u, period = rng.uniform(-3, 3, 10), 0.05
    states = simulate_forced(PAPER, u, period)
    m = PAPER.link_masses
    m_tot = PAPER.cart_mass + m.sum()
    x_cm = np.array([(PAPER.cart_mass * s[0] + m @ positions(PAPER, s[:3])[:, 0]) / m_tot for s in states])
    v = np.concatenate([[0.0], np.cumsum(u) * period / m_tot])
    expect = np.concatenate([[0.0], np.cumsum(v[:-1] * period + u * period**2 / (2 * m_tot))])
    assert np.ptp(states[:, 1]) > 1e-3  # the pole swings meanwhile
    assert x_cm == pytest.approx(expect, abs=1e-10)


def test_pd_loop_applies_the_sampled_law():
    rng = np.random.default_rng(3)
    u_exc, kp, kd, period = rng.uniform(-1, 1, 10), 20.0, 5.0, 0.02
    states, applied = simulate_pd(PAPER, u_exc, period, kp, kd)
    assert applied == pytest.approx(u_exc - kp * states[:-1, 0] - kd * states[:-1, 3], abs=1e-15)
    assert simulate_forced(PAPER, applied, period) == pytest.approx(states, abs=1e-14)


def test_record_and_csv(tmp_path):
    u, period = np.full(8, 0.5), 0.01
    clean = record(PAPER, u, period, seed=0, x_noise=0.0, outputs=("x", "theta1", "theta2"))
    states = simulate_forced(PAPER, u, period)
    assert list(clean) == ["time", "u", "x", "theta1", "theta2"]
    assert clean["time"] == pytest.approx(np.arange(8) * period)
    assert np.array_equal(clean["x"], states[:-1, 0]) and np.array_equal(clean["theta2"], states[:-1, 2])

    noisy = record(PAPER, u, period, seed=5, x_noise=1e-4, encoder=1e-5, theta_noise=1e-3,
                   outputs=("x", "theta1"), pd=(10.0, 2.0))
    assert np.array_equal(noisy["x"], record(PAPER, u, period, seed=5, x_noise=1e-4, encoder=1e-5,
                                             theta_noise=1e-3, outputs=("x", "theta1"), pd=(10.0, 2.0))["x"])
    assert np.allclose(noisy["x"] / 1e-5, np.round(noisy["x"] / 1e-5), atol=1e-6)
    assert not np.array_equal(noisy["u"], u)  # the PD loop's applied force is logged
    with pytest.raises(ValueError, match="theta3"):
        record(PAPER, u[:1], period, seed=0, outputs=("theta3",))

    path = tmp_path / "rec.csv"
    write_csv(path, noisy, comment="rig seed 5")
    lines = path.read_text().splitlines()
    assert lines[:2] == ["# rig seed 5", "time,u,x,theta1"] and len(lines) == 10
    back = np.loadtxt(path, delimiter=",", skiprows=2)
    assert np.array_equal(back, np.column_stack([noisy[n] for n in ("time", "u", "x", "theta1")]))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_cross_check_against_jflex(n):
    # OPTIONAL cross-check: jflex's own forward dynamics (Lagrangian, JAX) at zero damping and friction.
    # The rig must not import jflex; only this test does.
    import jax.numpy as jnp
    import jflex

    rng = np.random.default_rng(10 + n)
    p = RigParams(1.2, rng.uniform(0.05, 0.5, n), rng.uniform(0.3, 1.2, n), rng.uniform(1.0, 500.0, n))
    plant = jflex.make_plant(p.cart_mass, p.link_masses, p.link_lengths, p.joint_stiffness, p.gravity)
    for _ in range(4):
        q, dq, u = rng.uniform(-2, 2, n + 1), rng.uniform(-3, 3, n + 1), rng.uniform(-5, 5)
        ours = accelerations(p, q, dq, u)
        theirs = np.asarray(jflex.forward_dynamics(plant, jnp.asarray(q), jnp.asarray(dq), u))
        assert np.max(np.abs(ours - theirs)) <= 1e-10 * max(1.0, np.max(np.abs(ours)))
