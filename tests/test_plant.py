"""The N-link plant against eq. (2), an independent autodiff Lagrangian, and physics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import jflex


def lagrangian_reference(plant):
    """M, n+g+Kq from T − V written directly from the point-mass positions (autodiff)."""
    m, l = plant.link_masses, plant.link_lengths
    N = m.shape[0]

    def positions(q):
        phi = jnp.cumsum(q[1:])
        xs, ys, bx, by = [], [], q[0], 0.0
        for i in range(N):
            xs.append(bx + 0.5 * l[i] * jnp.sin(phi[i]))
            ys.append(by + 0.5 * l[i] * jnp.cos(phi[i]))
            bx, by = bx + l[i] * jnp.sin(phi[i]), by + l[i] * jnp.cos(phi[i])
        return jnp.stack(xs), jnp.stack(ys)

    def lagrangian(q, dq):
        (px, py), (vx, vy) = jax.jvp(positions, (q,), (dq,))
        T = 0.5 * plant.cart_mass * dq[0] ** 2 + 0.5 * jnp.sum(m * (vx**2 + vy**2))
        V = plant.gravity * jnp.sum(m * py) + 0.5 * jnp.sum(plant.joint_stiffness * q[1:] ** 2)
        return T - V

    def M(q, dq):
        return jax.hessian(lagrangian, argnums=1)(q, dq)

    def rest(q, dq):
        # d/dt ∂L/∂q̇ − ∂L/∂q = M q̈ + (∂²L/∂q̇∂q) q̇ − ∂L/∂q
        mixed = jax.jacfwd(jax.grad(lagrangian, argnums=1), argnums=0)(q, dq)
        return mixed @ dq - jax.grad(lagrangian, argnums=0)(q, dq)

    return M, rest


def random_plant(rng, N):
    return jflex.make_plant(rng.uniform(0.5, 2), rng.uniform(0.02, 0.3, N), rng.uniform(0.2, 1.5, N),
                            rng.uniform(1, 300, N), 9.8)


@pytest.mark.parametrize("N", [1, 2, 4])
def test_closed_form_equals_autodiff_lagrangian(N):
    rng = np.random.default_rng(N)
    plant = random_plant(rng, N)
    M_ref, rest_ref = lagrangian_reference(plant)
    for _ in range(3):
        q = jnp.asarray(rng.normal(size=N + 1))
        dq = jnp.asarray(rng.normal(size=N + 1) * 2)
        np.testing.assert_allclose(jflex.mass_matrix(plant, q), M_ref(q, dq), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jflex.bias_forces(plant, q, dq), rest_ref(q, dq), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("N", [1, 3])
def test_gravity_jacobian_at_rest_equals_autodiff_lagrangian(N):
    from jflex.plant._plant import gravity_jacobian_at_rest

    plant = random_plant(np.random.default_rng(10 + N), N)
    _, rest_ref = lagrangian_reference(plant)
    zero = jnp.zeros(N + 1)
    # the rest forces' Jacobian less the springs' is gravity's
    J = jax.jacfwd(lambda q: rest_ref(q, zero))(zero) - jnp.diag(jnp.concatenate([jnp.zeros(1), plant.joint_stiffness]))
    np.testing.assert_allclose(gravity_jacobian_at_rest(plant), J, rtol=1e-12, atol=1e-12)


def test_mass_matrix_equals_eq2():
    plant = jflex.make_plant(1.3, [0.07, 0.11], [0.9, 1.2], [5, 500])
    M, m1, m2 = 1.3, 0.07, 0.11
    l1, l2 = 0.9, 1.2
    q = jnp.asarray([0.3, 0.4, -0.7])
    C1, C12, C2 = np.cos(0.4), np.cos(0.4 - 0.7), np.cos(-0.7)
    expected = np.array([
        [M + m1 + m2, (m1 / 2 + m2) * l1 * C1 + m2 * l2 / 2 * C12, m2 * l2 / 2 * C12],
        [0, m1 * l1**2 / 4 + m2 * l1**2 + m2 * (l2**2 / 4 + l1 * l2 * C2), m2 * l2**2 / 4 + m2 * l1 * l2 / 2 * C2],
        [0, 0, m2 * l2**2 / 4]])
    expected = np.triu(expected) + np.triu(expected, 1).T
    np.testing.assert_allclose(jflex.mass_matrix(plant, q), expected, rtol=1e-14)
    # eq. (4): gravity vector
    S1, S12 = np.sin(0.4), np.sin(0.4 - 0.7)
    g = 9.8
    np.testing.assert_allclose(jflex.gravity_forces(plant, q),
                               [0, -(m1 / 2 + m2) * g * l1 * S1 - m2 * g * l2 / 2 * S12, -m2 * g * l2 / 2 * S12],
                               rtol=1e-14)


def test_inverse_dynamics_undoes_forward_dynamics():
    rng = np.random.default_rng(3)
    plant = random_plant(rng, 3)
    q, dq = jnp.asarray(rng.normal(size=4)), jnp.asarray(rng.normal(size=4))
    ddq = jflex.forward_dynamics(plant, q, dq, 2.5)
    tau = jflex.inverse_dynamics(plant, q, dq, ddq)
    np.testing.assert_allclose(tau, [2.5, 0, 0, 0], atol=1e-11)


def test_unforced_motion_conserves_energy():
    plant = jflex.make_plant(1.0, [0.05, 0.05], [1, 1], [5, 50])
    f = jax.jit(lambda q, dq: jflex.forward_dynamics(plant, q, dq, 0.0))

    def rhs(t, s):
        return np.concatenate([s[3:], np.asarray(f(s[:3], s[3:]))])

    s0 = np.array([0.0, 0.3, -0.2, 0.5, 0.0, 1.0])
    sol = solve_ivp(rhs, (0, 2), s0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 2, 21))
    E = [float(jflex.energy(plant, s[:3], s[3:])) for s in sol.y.T]
    assert np.ptp(E) < 1e-8 * abs(E[0]) + 1e-10
    # and it is not trivially constant: the motion exchanges kinetic and potential energy
    T = [float(jflex.plant._plant.kinetic_energy(plant, s[:3], s[3:])) for s in sol.y.T]
    assert np.ptp(T) > 1e-3


@pytest.mark.parametrize("bad", [dict(cart_mass=0.0), dict(link_masses=[0.05, -1]),
                                 dict(link_lengths=[1, 0]), dict(joint_stiffness=[-5, 500])])
def test_bad_plant_is_refused(bad):
    args = dict(cart_mass=1.0, link_masses=[0.05, 0.05], link_lengths=[1, 1], joint_stiffness=[5, 500])
    args.update(bad)
    with pytest.raises(ValueError, match=list(bad)[0]):
        jflex.make_plant(**args)
