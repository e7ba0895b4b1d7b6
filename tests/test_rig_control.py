"""Friction the controller compensates and friction it did not model: the Stribeck term of the
plant against the tests' own rig (`_rig`), and the compensated loop, continuous and digital,
against independent SciPy integrations of that rig (the compensation law written again here)."""

import jax
import numpy as np
import pytest
import scipy.linalg

import jflex
from jflex.simulation._scipy_reference import reference_rollout

from _rig import RigParams, accelerations as rig_accelerations
from test_discrete_design import _design_here, _two_mode_shaper, held

# the worked example's rig (docs/identify/rig.toml, without its sensors) with stiction 1.5× Coulomb
RIG = ["plant.joint_stiffness=[5.6, 440.0]", "plant.joint_damping=[0.01, 0.006]", "plant.cart_friction=0.3",
       "plant.cart_coulomb=0.2"]
STICTION = RIG + ["plant.cart_stiction=0.3", "plant.stribeck_velocity=0.02"]


def _rig(plant):
    p = jflex.with_terms(plant)
    return RigParams(float(p.cart_mass), np.asarray(p.link_masses), np.asarray(p.link_lengths),
                     np.asarray(p.joint_stiffness), float(p.gravity), np.asarray(p.joint_damping),
                     float(p.cart_friction), float(p.cart_coulomb), float(p.coulomb_velocity),
                     float(p.cart_stiction), float(p.stribeck_velocity))


def test_the_stribeck_term_equals_the_independent_derivation():
    plant = jflex.plant_from_config(jflex.resolve_config(sets=STICTION))
    rig = _rig(plant)
    rng = np.random.default_rng(5)
    # cart velocities across the Stribeck velocity (0.02 m/s), where the level moves from F_s to F_c
    for v in [0.0, 1e-3, -5e-3, 0.01, 0.02, -0.03, 0.05, 0.2]:
        q, dq, u = rng.normal(size=3) * [0.3, 0.2, 0.1], np.array([v, *rng.normal(size=2) * 0.5]), rng.normal()
        np.testing.assert_allclose(jflex.forward_dynamics(plant, q, dq, u), rig_accelerations(rig, q, dq, u),
                                   rtol=1e-10, atol=1e-10)
    # the friction force at rest-ward velocities: the breakaway level F_s, far above it F_c
    from jflex.plant._plant import cart_friction_force
    assert float(cart_friction_force(plant, 1.0)) == pytest.approx(0.3 * 1.0 + 0.2 * np.tanh(100.0), rel=1e-12)
    assert float(cart_friction_force(plant, 1e-4)) == pytest.approx(0.3e-4 + 0.3 * np.tanh(0.01), rel=1e-4)


def test_no_stiction_is_absent_and_a_zero_array_adds_nothing():
    plant = jflex.plant_from_config(jflex.resolve_config(sets=RIG + ["plant.cart_stiction=0.0"]))
    assert plant.cart_stiction is None
    full = jflex.with_terms(plant)          # the zero array a fit or a sweep carries
    assert float(full.cart_stiction) == 0.0
    x = np.array([0.1, 0.02, -0.01])
    for v in [0.0, 0.004, -0.03, 0.5]:
        dq = np.array([v, 0.1, -0.2])
        np.testing.assert_array_equal(jflex.forward_dynamics(full, x, dq, 0.7), jflex.forward_dynamics(plant, x, dq, 0.7))


@pytest.mark.parametrize("sets, key", [
    (["plant.cart_coulomb=0.2", "plant.cart_stiction=0.1"], "plant.cart_stiction"),
    (["plant.cart_stiction=-1"], "plant.cart_stiction"),
    (["plant.cart_stiction=0.3", "plant.stribeck_velocity=0"], "plant.stribeck_velocity"),
    (RIG + ['controller.friction_compensation="maybe"'], "controller.friction_compensation"),
    (RIG + ['controller.friction_compensation="estimate"', "controller.compensation_gain=-1"],
     "controller.compensation_gain"),
    (RIG + ['controller.friction_compensation="estimate"', "controller.compensation_gain=nan"],
     "controller.compensation_gain"),
    (RIG + ['controller.friction_compensation="nominal"', "controller.coulomb=-0.2"], "controller.coulomb"),
    (RIG + ['controller.friction_compensation="nominal"', "controller.viscous=inf"], "controller.viscous"),
    (RIG + ['controller.friction_compensation="nominal"', "controller.coulomb_velocity=0"],
     "controller.coulomb_velocity"),
    (['controller.friction_compensation="estimate"'], "controller.friction_compensation"),
])
def test_bad_values_are_one_line_naming_the_key(cli_error, tmp_path, sets, key):
    out = tmp_path / "r.json"
    line = cli_error(["reproduce", "--no-plots", "--json", str(out), *[a for s in sets for a in ("--set", s)]])
    assert key in line, line
    assert not out.exists()


def _experiment(sets, case, mode, t_final):
    cfg = jflex.resolve_config(sets=sets + [f'controller.friction_compensation="{mode}"', f"simulation.t_final={t_final}"])
    return jflex.experiment(cfg, case)


def _cells(m):
    return np.concatenate([np.asarray(m.q_max), np.asarray(m.dq_max), [float(m.u_max)]])


def assert_equals_the_rig(exp, t_final: float, **reference):
    """Every Table IV cell of ``exp``'s rollout within 0.1 % of DOP853 on the tests' own rig (the
    compensation and the integral written again in `reference_rollout`)."""
    m = jflex.simulate_jit(exp)[0]
    rig = _rig(exp.plant)
    r = reference_rollout(exp.plant, exp.design, exp.reference, t_final=t_final, observer=bool(exp.observer),
                          accelerations=lambda q, dq, u: rig_accelerations(rig, q, dq, u),
                          compensation=exp.compensation, **reference)
    np.testing.assert_allclose(_cells(m), np.concatenate([r["q_max"], r["dq_max"], [r["u_max"]]]), rtol=1e-3)
    return m, r


@pytest.mark.parametrize("mode", ["estimate", "nominal"])
@pytest.mark.parametrize("case", ["unshaped", "two_mode"])
def test_the_compensated_loop_equals_an_independent_integration_of_the_rig(mode, case):
    """1.2 s on the rig with stiction (past the unshaped peaks and the two-mode shaper's impulses
    within it): every Table IV cell within 0.1 % of DOP853 on the tests' own rig."""
    exp = _experiment(STICTION, case, mode, 1.2)
    assert exp.compensation is not None and exp.compensation.mode == mode
    assert_equals_the_rig(exp, 1.2)


def test_compensation_changes_the_loop_and_none_is_the_uncompensated_one():
    """The added force is there (u differs), and "none" runs the loop without it bit for bit."""
    none = jflex.simulate_jit(_experiment(RIG, "two_mode", "none", 1.0))[0]
    plain = jflex.resolve_config(sets=RIG + ["simulation.t_final=1.0"])
    np.testing.assert_array_equal(_cells(jflex.simulate_jit(jflex.experiment(plain, "two_mode"))[0]), _cells(none))
    est = jflex.simulate_jit(_experiment(RIG, "two_mode", "estimate", 1.0))[0]
    assert not np.allclose(_cells(est), _cells(none), rtol=1e-6)


def _nominal_velocity_here(A_cl, b, nd, shaper, dU, t):
    """The design model's cart velocity at ``t``: each impulse's step response
    ``ΔU_i ∫₀^{t−t_i} e^{A s} b ds``, from SciPy's expm of ``[[A, b], [0, 0]]``."""
    nx = A_cl.shape[0]
    z = np.zeros(nx)
    for a, ti in zip(*shaper):
        if ti <= t + 1e-12:
            X = scipy.linalg.expm(np.block([[A_cl, b[:, None]], [np.zeros((1, nx + 1))]]) * (t - ti))
            z += dU * a * X[:nx, nx]
    return z[nd]


def _sampled_reference(exp, law, shaper, T, t_final, grid=2e-5):
    """The digital loop with compensation, written out: at each sample x̂ = (y, L y + w), the
    velocity v (x̂'s, or the design model's at the sample), the Coulomb belief c = F̂_c tanh(v/v̂_s),
    the force still pending taken net of it, p = u₋ − c;
    u = K₀ r − K x̂ − K_u p + g(ĉ_v v + c), w⁺ = F w + G y + H₀ (u − c) + H₁ p; DOP853 on the rig
    between samples, the force held."""
    plant, comp = exp.plant, exp.compensation
    n, nx, nd = plant.n_dof, 2 * plant.n_dof, exp.design.plant.n_dof
    rig = _rig(plant)
    g, cv, fc, vs = (float(getattr(comp, k)) for k in ("gain", "viscous", "coulomb", "velocity"))
    model = jflex.linearize(exp.design.plant)
    A, b = np.asarray(model.A), np.asarray(model.B)[:, 0]
    K_cont = np.asarray(exp.design.K)
    A_cl = A - np.outer(b, K_cont)
    A_i, t_i = shaper
    k_lo = np.floor(t_i / T + 1e-9)
    frac = t_i / T - k_lo
    out = {"q_max": np.zeros(n), "dq_max": np.zeros(n), "u_max": 0.0}

    def hold(x, a, b_, u):
        return held(lambda q, dq, f: rig_accelerations(rig, q, dq, f), x, a, b_, u, grid, out)

    x, w, u_prev = np.zeros(nx), np.zeros(nx - 1), 0.0
    K = law["K"]
    for j in range(int(np.ceil(t_final / T - 1e-9))):
        t = j * T
        y = x[0]
        r = float(exp.reference.move) * np.sum(A_i * ((1 - frac) * (k_lo <= j) + frac * (k_lo + 1 <= j)))
        x_hat = np.concatenate([[y], law["L"] * y + w])
        if comp.mode == "nominal":
            v = _nominal_velocity_here(A_cl, b, nd, shaper, K_cont[0] * float(exp.reference.move), t)
        else:
            v = x_hat[nd]
        c = fc * np.tanh(v / vs)
        p = u_prev - c
        u_new = K[0] * r - K @ x_hat - law["Ku"] * p + g * (cv * v + c)
        w = law["F"] @ w + law["G"] * y + law["H0"] * (u_new - c) + law["H1"] * p
        x = hold(x, t, min(t + T, t_final), u_new)
        u_prev = u_new
        out["u_max"] = max(out["u_max"], abs(u_new))
    return out


@pytest.mark.parametrize("mode, sets, dt", [("estimate", RIG, 1e-3), ("nominal", RIG, 1e-3),
                                            ("estimate", STICTION, 2.5e-4)])
def test_the_compensated_discrete_design_equals_an_independent_sampled_data_simulation(mode, sets, dt):
    """At 5 ms with ``design = "discrete"`` (its law computed by the tests' own design, its
    shaper by ZVD's closed form on that law's modes), 2 s of the two-mode move on the rig: every
    Table IV cell within 0.1 % of the written-out sampled loop (measured at 1 ms: 3e-5). With
    stiction the compensated cart creeps through zero velocity, where the friction turns by 0.3 N
    within ±0.01 m/s in well under a millisecond and kicks the 639 rad/s mode: at the default
    1 ms the integration's dθ2 peak is 0.27 % off (converging with the step: 0.017 % at 0.25 ms),
    so that rig is checked at 0.25 ms."""
    T = 0.005
    exp = _experiment(sets + [f"controller.sample_period={T}", 'controller.design="discrete"', f"simulation.dt={dt}"],
                      "two_mode", mode, 2.0)
    law = _design_here(exp.design, jflex.linearize(exp.design.plant), T, 0.0)
    shaper = _two_mode_shaper(law)
    np.testing.assert_allclose(np.asarray(exp.reference.shaper.times)[np.argsort(shaper[1])][:3],
                               np.sort(shaper[1])[:3], atol=1e-9)
    m = jflex.simulate_jit(exp)[0]
    ref = _sampled_reference(exp, law, shaper, T, 2.0)
    np.testing.assert_allclose(_cells(m), np.concatenate([ref["q_max"], ref["dq_max"], [ref["u_max"]]]), rtol=1e-3)


def test_the_nominal_velocity_equals_its_closed_form(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "two_mode", 1.0, model)
    h, steps = 1e-3, 2500
    v = np.asarray(jax.jit(jflex.nominal_velocity, static_argnums=(2, 3))(d, ref, h, steps))
    A_cl = np.asarray(model.A) - np.asarray(model.B) @ np.asarray(d.K)[None, :]
    shaper = (np.asarray(ref.shaper.amplitudes), np.asarray(ref.shaper.times))
    for k in [0, 1, 250, 499, 500, 1111, 2500]:
        here = _nominal_velocity_here(A_cl, np.asarray(model.B)[:, 0], 3, shaper, float(d.K[0]), k * h)
        assert v[k] == pytest.approx(here, rel=1e-9, abs=1e-12), k


@pytest.mark.parametrize("args, word", [(("estimate", -0.3, 0.2, 0.01), "viscous"), (("nominal", 0.3, 0.2, 0.0), "velocity"),
                                        (("estimate", 0.3, float("nan"), 0.01), "coulomb"),
                                        (("sometimes", 0.3, 0.2, 0.01), "mode")])
def test_the_library_refuses_a_bad_compensation(args, word):
    with pytest.raises(ValueError, match=word):
        jflex.compensation(*args)
    assert jflex.compensation("none", 0.3, 0.2, 0.01) is None
