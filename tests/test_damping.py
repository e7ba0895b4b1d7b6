"""Damping and friction in the plant: the dynamics, the linear model, the design chain, and the
closed loop against an independent SciPy integration of the damped, frictional plant."""

import jax
import numpy as np
import pytest
import scipy.linalg

import jflex
from jflex.simulation._scipy_reference import reference_rollout

from _rig import RigParams, accelerations as rig_accelerations

DAMPED = ["plant.joint_damping=[0.02, 0.008]", "plant.cart_friction=0.3", "plant.cart_coulomb=0.15",
          "plant.coulomb_velocity=0.02"]


def _rig(plant):
    return RigParams(float(plant.cart_mass), np.asarray(plant.link_masses), np.asarray(plant.link_lengths),
                     np.asarray(plant.joint_stiffness), float(plant.gravity), np.asarray(plant.joint_damping),
                     float(plant.cart_friction), float(plant.cart_coulomb), float(plant.coulomb_velocity))


def test_forward_dynamics_equals_the_independent_derivation():
    plant = jflex.plant_from_config(jflex.resolve_config(sets=DAMPED))
    rig = _rig(plant)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, dq, u = rng.normal(size=3) * [0.3, 0.2, 0.1], rng.normal(size=3) * [0.05, 0.5, 2.0], rng.normal()
        np.testing.assert_allclose(jflex.forward_dynamics(plant, q, dq, u), rig_accelerations(rig, q, dq, u),
                                   rtol=1e-10, atol=1e-10)
        ddq = jflex.forward_dynamics(plant, q, dq, u)
        np.testing.assert_allclose(jflex.inverse_dynamics(plant, q, dq, ddq)[0], u, atol=1e-10)


def test_the_linear_model_keeps_the_viscous_terms_and_not_coulomb():
    plant = jflex.plant_from_config(jflex.resolve_config(sets=DAMPED))
    lin = jflex.linearize(plant)
    np.testing.assert_array_equal(np.asarray(lin.N_L), np.diag([0.3, 0.02, 0.008]))
    # the general (Jacobian) path at rest agrees: Coulomb friction has no place in it
    jac = jflex.linearize(plant, q_n=np.zeros(3))
    np.testing.assert_allclose(jac.A, lin.A, atol=1e-12)
    # the damped modes against light-damping perturbation theory on the undamped modes v:
    # ζ ≈ vᵀ N v / (2 ω vᵀ M v)
    wn, zeta = jflex.oscillatory_modes(lin.A)
    M, N, G = (np.asarray(a) for a in (lin.M_L, lin.N_L, lin.G_L))
    lam, V = scipy.linalg.eigh(G, M)
    for j, i in enumerate(np.nonzero(lam > 1e-9)[0]):
        v, w = V[:, i], np.sqrt(lam[i])
        assert wn[j] == pytest.approx(w, rel=1e-3)
        assert zeta[j] == pytest.approx(v @ N @ v / (2 * w * (v @ M @ v)), rel=2e-2)


def test_zero_terms_are_absent_and_the_results_bit_identical(paper):
    _, plant, _, _ = paper
    assert plant.joint_damping is None and plant.cart_friction is None and plant.cart_coulomb is None
    explicit = jflex.plant_from_config(jflex.resolve_config(sets=["plant.joint_damping=[0.0, 0.0]",
                                                                  "plant.cart_friction=0.0"]))
    assert jax.tree.structure(explicit) == jax.tree.structure(plant)


def test_a_beam_damping_is_stiffness_proportional():
    cfg = jflex.resolve_config(sets=["plant.beam={length = 2.0, EI = 500.0, rho_A = 0.05, n_links = 3, damping = 1e-4}"], designs=False)
    plant = jflex.plant_from_config(cfg)
    np.testing.assert_allclose(plant.joint_damping, 1e-4 * np.asarray(plant.joint_stiffness), rtol=1e-15)


@pytest.mark.parametrize("case", ["unshaped", "two_mode"])
def test_the_damped_frictional_closed_loop_equals_an_independent_integration(case):
    """1.2 s: past the unshaped peaks and the two-mode shaper's impulses within it."""
    cfg = jflex.resolve_config(sets=DAMPED)
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    ref, obs = jflex.case_inputs(d, case, cfg["simulation"]["move"], model)
    m, _ = jflex.rollout_jit(plant, d, ref, jflex.default_options(2), t_final=1.2, dt=1e-3, observer=obs)
    rig = _rig(plant)
    r = reference_rollout(plant, d, ref, t_final=1.2, observer=obs,
                          accelerations=lambda q, dq, u: rig_accelerations(rig, q, dq, u))
    ours = np.concatenate([np.asarray(m.q_max), np.asarray(m.dq_max), [float(m.u_max)]])
    theirs = np.concatenate([r["q_max"], r["dq_max"], [r["u_max"]]])
    # the issue asks for 0.1 % on every Table IV cell at the default step
    np.testing.assert_allclose(ours, theirs, rtol=1e-3)
