"""Integral action (``lqr.integral``): the design equals python-control's ``lqr(...,
integral_action=)``, the integrating loop (with and without friction compensation, continuous,
saturated, and digital in both designs) equals independent integrations of the tests' own rig,
and the analyses (modes, sampled loop, margins) see the augmented loop."""

import control
import numpy as np
import pytest
import scipy.linalg

import jflex
from jflex.synthesis._margins import loop_transfer
from jflex.synthesis._sampling import sampled_closed_loop
from jflex.simulation._scipy_reference import reference_rollout

from _rig import accelerations as rig_accelerations
from test_discrete_design import held
from test_rig_control import RIG, _cells, _nominal_velocity_here, _rig, assert_equals_the_rig

W = 1e4


def _cfg(*sets):
    return jflex.resolve_config(sets=[f"lqr.integral={W}", *sets])


def _augmented(model):
    A, B = np.asarray(model.A), np.asarray(model.B)
    nx = A.shape[0]
    A_a = np.block([[A, np.zeros((nx, 1))], [np.eye(1, nx), np.zeros((1, 1))]])
    return A_a, np.vstack([B, [[0.0]]])


def test_the_design_equals_python_controls_integral_action():
    d = jflex.design_from_config(_cfg(*RIG))
    model = jflex.linearize(d.plant)
    sys = control.ss(np.asarray(model.A), np.asarray(model.B), np.eye(6), 0)
    K, S, E = control.lqr(sys, scipy.linalg.block_diag(np.asarray(d.Q), W), np.asarray(d.R),
                          integral_action=np.eye(1, 6))
    np.testing.assert_allclose(np.append(np.asarray(d.K), float(d.Ki)), K[0], rtol=1e-8)
    # the closed-loop modes the shapers use are the augmented loop's
    A_a, B_a = _augmented(model)
    e = np.linalg.eigvals(A_a - B_a @ K)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(np.asarray(jflex.closed_loop_matrix(d, model)))),
                               np.sort_complex(e), rtol=1e-8)
    wn, _ = jflex.closed_loop_modes(d)
    osc = e[e.imag > 1e-9]
    np.testing.assert_allclose(wn, np.sort(np.abs(osc)), rtol=1e-8)


@pytest.mark.parametrize("mode, case, band", [("none", "unshaped", 0), ("none", "two_mode", 0), ("estimate", "two_mode", 0),
                                              ("nominal", "two_mode", 0), ("nominal", "two_mode", 0.01)])
def test_the_integrating_loop_equals_an_independent_integration_of_the_rig(mode, case, band):
    """1.2 s of the move on the rig: every Table IV cell within 0.1 % of DOP853 (measured ≤ 4e-4,
    full-state feedback's unshaped dθ2); with a 1 cm gate on the integrand too."""
    exp = jflex.experiment(_cfg(*RIG, f'controller.friction_compensation="{mode}"', "simulation.t_final=1.2",
                                f"lqr.integral_band={band}"), case)
    assert exp.design.Ki is not None
    assert_equals_the_rig(exp, 1.2)


def test_the_integral_stands_still_while_the_force_is_saturated():
    """At a 3 N limit the two-mode move saturates at its start: the loop equals the reference in
    which ξ stops while |u| is cut (every Table IV cell within 0.1 %), and differs from the loop
    without the limit. At 0.1 ms: the limit's switching kicks the 639 rad/s mode, whose rate's
    peak the 1 ms step misses by 6 % without integral action and by 19 % with it (measured;
    0.03 % at 0.1 ms)."""
    sat, T = 3.0, 2.0
    exp = jflex.experiment(_cfg(*RIG, f"simulation.saturation={sat}", f"simulation.t_final={T}", "simulation.dt=1e-4"),
                           "two_mode")
    m, r = assert_equals_the_rig(exp, T, saturation=sat)
    assert float(m.u_max) == pytest.approx(sat, rel=1e-9)
    rig = _rig(exp.plant)
    no_limit = reference_rollout(exp.plant, exp.design, exp.reference, t_final=T,
                                 accelerations=lambda q, dq, u: rig_accelerations(rig, q, dq, u))
    assert abs(no_limit["q_max"][0] / r["q_max"][0] - 1) > 1e-2     # the limit matters to the test


def _laws_here(d, model, T, method):
    """The digital law written out: emulation (the continuous K, K_i, the observer held by expm)
    or designed for the rate (control.dlqr on (x, u₋, ξ) with ξ⁺ = ξ + T x₀, weights Q T, 0,
    W T; the sampled observer by control.place)."""
    A, B = np.asarray(model.A), np.asarray(model.B)
    nx = A.shape[0]
    L, F, G, H = (np.asarray(v) for v in d.observer)
    if method == "emulation":
        m = F.shape[0]
        X = scipy.linalg.expm(np.block([[F, G[:, None], H[:, None]], [np.zeros((2, m + 2))]]) * T)
        return dict(K=np.asarray(d.K), Ku=0.0, Ki=float(d.Ki), L=L, F=X[:m, :m], G=X[:m, m], H0=X[:m, m + 1],
                    H1=np.zeros(m))
    X = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, nx + 1))]]) * T)
    Phi, G0 = X[:nx, :nx], X[:nx, nx]
    Pa = np.zeros((nx + 2, nx + 2))
    Pa[:nx, :nx], Pa[nx + 1, 0], Pa[nx + 1, nx + 1] = Phi, T, 1.0
    Ga = np.zeros((nx + 2, 1))
    Ga[:nx, 0], Ga[nx, 0] = G0, 1.0
    Qa = scipy.linalg.block_diag(np.asarray(d.Q) * T, [[0.0]], [[W * T]])
    Ka = control.dlqr(Pa, Ga, Qa, np.asarray(d.R) * T)[0][0]
    Lg = control.place(Phi[1:, 1:].T, Phi[0:1, 1:].T, np.exp(np.linalg.eigvals(F) * T))[0]
    Fd = Phi[1:, 1:] - np.outer(Lg, Phi[0, 1:])
    return dict(K=Ka[:nx], Ku=Ka[nx], Ki=Ka[nx + 1], L=Lg, F=Fd, G=Fd @ Lg + Phi[1:, 0] - Lg * Phi[0, 0],
                H0=G0[1:] - Lg * G0[0], H1=np.zeros(nx - 1), Pa=Pa, Ga=Ga)


def _sampled_here(exp, law, T, t_final, grid=2e-5):
    """The digital integrating loop: at each sample x̂ = (y, L y + w), the compensation's velocity
    v and Coulomb belief c (none without compensation), p = u₋ − c,
    u = K₀ r − K x̂ − K_u p − K_i ξ + g(ĉ_v v + c), w⁺ = F w + G y + H₀ (u − c) + H₁ p,
    ξ⁺ = ξ + T (y − r) (times exp(−((y − r)/band)²) with a band); DOP853 on the rig between samples. The shaper is the experiment's
    (its own test checks it)."""
    plant, comp, d = exp.plant, exp.compensation, exp.design
    n, nx = plant.n_dof, 2 * plant.n_dof
    rig = _rig(plant)
    A_i, t_i = (np.asarray(v) for v in (exp.reference.shaper.amplitudes, exp.reference.shaper.times))
    k_lo = np.floor(t_i / T + 1e-9)
    frac = t_i / T - k_lo
    out = {"q_max": np.zeros(n), "dq_max": np.zeros(n), "u_max": 0.0}
    move = float(exp.reference.move)
    model = jflex.linearize(d.plant)
    A_n, b_n = np.asarray(model.A), np.asarray(model.B)[:, 0]
    K_c = np.asarray(d.K)
    A_cl, b_cl = A_n - np.outer(b_n, K_c), b_n         # the nominal move leaves the integral out

    def hold(x, a, b, u):
        return held(lambda q, dq, f: rig_accelerations(rig, q, dq, f), x, a, b, u, grid, out)

    x, w, xi, u_prev = np.zeros(nx), np.zeros(nx - 1), 0.0, 0.0
    K = law["K"]
    for j in range(int(np.ceil(t_final / T - 1e-9))):
        t, y = j * T, x[0]
        r = move * np.sum(A_i * ((1 - frac) * (k_lo <= j) + frac * (k_lo + 1 <= j)))
        x_hat = np.concatenate([[y], law["L"] * y + w])
        u_new, c = K[0] * r - K @ x_hat - law["Ki"] * xi, 0.0
        if comp is not None:
            v = (_nominal_velocity_here(A_cl, b_cl, n, (A_i, t_i), K_c[0] * move, t) if comp.mode == "nominal"
                 else x_hat[n])
            c = float(comp.coulomb) * np.tanh(v / float(comp.velocity))
            u_new += float(comp.gain) * (float(comp.viscous) * v + c)
        p = u_prev - c
        u_new -= law["Ku"] * p
        w = law["F"] @ w + law["G"] * y + law["H0"] * (u_new - c) + law["H1"] * p
        band = exp.design.integral_band
        xi += T * (y - r) * (1.0 if band is None else np.exp(-((y - r) / float(band)) ** 2))
        x = hold(x, t, min(t + T, t_final), u_new)
        u_prev = u_new
        out["u_max"] = max(out["u_max"], abs(u_new))
    return out


@pytest.mark.parametrize("method, mode, band", [("emulation", "none", 0), ("discrete", "none", 0),
                                                ("discrete", "estimate", 0), ("discrete", "nominal", 0),
                                                ("discrete", "nominal", 0.01)])
def test_the_digital_integrating_loop_equals_an_independent_sampled_data_simulation(method, mode, band):
    """At 5 ms, 2 s of the two-mode move on the rig: every Table IV cell within 0.1 % of the loop
    written out here (measured ≤ 1e-4); with a 1 cm gate on the integrand too."""
    T = 0.005
    exp = jflex.experiment(_cfg(*RIG, f"controller.sample_period={T}", f'controller.design="{method}"',
                                f'controller.friction_compensation="{mode}"', "simulation.t_final=2",
                                f"lqr.integral_band={band}"), "two_mode")
    law = _laws_here(exp.design, jflex.linearize(exp.design.plant), T, method)
    m = jflex.simulate_jit(exp)[0]
    ref = _sampled_here(exp, law, T, 2.0)
    np.testing.assert_allclose(_cells(m), np.concatenate([ref["q_max"], ref["dq_max"], [ref["u_max"]]]), rtol=1e-3)


def test_the_discrete_law_and_the_sampled_loop_see_the_integrator():
    """The rate's gains equal control.dlqr's on (x, u₋, ξ), and the sampled loop on (x, w, u₋, ξ)
    has the full-state regulator's and the observer's poles (separation)."""
    T = 0.005
    d = jflex.design_from_config(_cfg())
    model = jflex.linearize(d.plant)
    law = _laws_here(d, model, T, "discrete")
    from jflex.synthesis._discrete_design import checked_discrete_law

    mine = checked_discrete_law(d, T, 0.0)
    np.testing.assert_allclose([*np.asarray(mine.K), float(mine.Ku), float(mine.Ki)],
                               [*law["K"], law["Ku"], law["Ki"]], rtol=1e-7)
    M = sampled_closed_loop(model.A, model.B, d, T, method="discrete")
    assert M.shape == (6 + 5 + 1 + 1,) * 2
    want = np.concatenate([np.linalg.eigvals(law["Pa"] - law["Ga"] @ np.r_[law["K"], law["Ku"], law["Ki"]][None, :]),
                           np.exp(np.linalg.eigvals(np.asarray(d.observer.F)) * T)])
    got = np.linalg.eigvals(M)
    for z in want:
        assert np.min(np.abs(got - z)) < 1e-7 * max(1.0, abs(z)), z


def test_the_margins_loop_closes_to_the_rollouts_linear_loop():
    """The loop broken at the plant input (with the controller's integrator), closed in negative
    feedback, has the poles of the rollout's linearised loop."""
    d = jflex.design_from_config(_cfg())
    model = jflex.linearize(d.plant)
    closed = control.feedback(loop_transfer(d, model), 1).poles()
    L = np.asarray(jflex.closed_loop_linear(d.plant, d, True, model)[0])
    assert L.shape == (12, 12)
    np.testing.assert_allclose(np.sort_complex(closed), np.sort_complex(np.linalg.eigvals(L)), rtol=1e-7, atol=1e-9)
    full = control.feedback(loop_transfer(d, model, observer=False), 1).poles()
    np.testing.assert_allclose(np.sort_complex(full),
                               np.sort_complex(np.linalg.eigvals(np.asarray(jflex.closed_loop_matrix(d, model)))),
                               rtol=1e-7, atol=1e-9)


def test_the_integrator_removes_the_steady_state_error_of_coulomb_friction():
    """The rig's Coulomb friction (0.2 N) leaves the paper's cart 2.5 mm short after 10 s; a
    design integrating at W = 1e5 ends within 0.1 mm of the target (measured 0.05 mm)."""
    ends = {}
    for sets in ([], ["lqr.integral=1e5"]):
        cfg = jflex.resolve_config(sets=RIG + sets)
        m, traj = jflex.simulate_jit(jflex.experiment(cfg, "two_mode"), save_every=100)
        ends[bool(sets)] = float(np.asarray(traj.q)[-1, 0])
    assert abs(ends[False] - 1.0) > 2e-3
    assert abs(ends[True] - 1.0) < 1e-4


@pytest.mark.parametrize("sets, key", [(["lqr.integral=-1"], "lqr.integral"), (["lqr.integral=nan"], "lqr.integral"),
                                       (["lqr.integral=inf"], "lqr.integral"), (["lqr.integral=1e60"], "lqr.integral"),
                                       (["lqr.integral=true"], "lqr.integral"), (['lqr.integral="auto"'], "lqr.integral"),
                                       (["lqr.integral_band=0.01"], "lqr.integral_band"),
                                       (["lqr.integral=1e4", "lqr.integral_band=-0.01"], "lqr.integral_band")])
def test_a_bad_weight_is_one_line_naming_the_key(cli_error, tmp_path, sets, key):
    out = tmp_path / "r.json"
    line = cli_error(["reproduce", "--no-plots", "--json", str(out), *[a for s in sets for a in ("--set", s)]])
    assert key in line, line
    assert not out.exists()


def test_a_smooth_reference_is_refused_with_integral_action():
    d = jflex.design_from_config(_cfg())
    with pytest.raises(ValueError, match="integral action"):
        jflex.rollout(d.plant, d, jflex.min_jerk_reference(2.0), jflex.default_options(2), t_final=1.0, dt=1e-3)
