"""The forced rollout (the identification's model) against the independent SciPy rig."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jflex

from _rig import RigParams, simulate_forced

TRUE = dict(joint_damping=[0.01, 0.006], cart_friction=0.3, cart_coulomb=0.2, coulomb_velocity=0.01)


def _pair(coulomb=0.2):
    args = {**TRUE, "cart_coulomb": coulomb}
    plant = jflex.make_plant(1.0, [0.05, 0.05], [1.0, 1.0], [5.5, 480.0], 9.8, **args)
    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array([5.5, 480.0]), 9.8,
                    np.array(args["joint_damping"]), args["cart_friction"], coulomb, args["coulomb_velocity"])
    return plant, rig


@pytest.fixture(scope="module")
def references():
    """The rig's states under a 0.3 s PRBS force, without and with Coulomb friction."""
    _, u = jflex.excitation("prbs", 0.3, 1000.0, 2.0, (0.1, 150.0), seed=1)
    return u, {c: simulate_forced(_pair(c)[1], u, 1e-3, rtol=1e-11, atol=1e-13) for c in (0.0, 0.2)}


@pytest.mark.parametrize("coulomb, substeps, bound", [(0.0, 1, 1e-8), (0.2, 1, 1e-5), (0.2, 2, 1e-6)])
def test_forced_rollout_equals_an_independent_integration(references, coulomb, substeps, bound):
    u, refs = references
    ref = refs[coulomb]
    ours = np.asarray(jflex.forced_rollout_jit(_pair(coulomb)[0], u, 1e-3, substeps=substeps))
    # measured (ETDRK4, 0.5 s): 1.5e-9 without Coulomb friction at one step a sample; with it
    # 3.8e-6 at one and 2.4e-7 at two (tanh(ẋ/v_s) turns within a few steps where the cart
    # reverses; ETD2RK gave 2.4e-3 at one step, 1.5e-4 at four)
    err = np.max(np.abs(ours - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.max(err) < bound, err


def test_the_pd_loop_logs_the_force_it_applied():
    plant, rig = _pair(0.0)
    _, u = jflex.excitation("prbs", 0.2, 1000.0, 2.0, (0.1, 150.0), seed=2)
    xs, us, ys = jflex.pd_rollout_jit(plant, u, 1e-3, jflex.PD(20.0, 4.0), jnp.zeros(u.size), 0.0)
    # the same force, replayed open loop by the rig, gives the same motion
    ref = simulate_forced(rig, np.asarray(us), 1e-3, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(xs)[:, 0], ref[:, 0], atol=2e-6 * np.max(np.abs(ref[:, 0])))
    y = np.asarray(ys)
    np.testing.assert_allclose(np.asarray(us)[1:], u[1:] - 20.0 * y[1:] - 4.0 * np.diff(y) / 1e-3, atol=1e-12)


def test_forward_mode_derivative_equals_central_differences():
    plant, _ = _pair(0.2)
    _, u = jflex.excitation("prbs", 0.2, 1000.0, 2.0, (0.1, 150.0), seed=3)
    full = jflex.with_terms(plant)

    @jax.jit
    def f(k2):
        return jflex.forced_rollout(full._replace(joint_stiffness=full.joint_stiffness.at[1].set(k2)), u, 1e-3)[-1]

    d = jax.jit(jax.jacfwd(f))(480.0)
    h = 1e-3
    fd = (f(480.0 + h) - f(480.0 - h)) / (2 * h)
    np.testing.assert_allclose(d, fd, rtol=1e-5, atol=1e-9 * np.max(np.abs(d)))
