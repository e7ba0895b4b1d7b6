"""The digital controller (`[controller]`): it converges to the continuous one, it equals an
independent sampled-data simulation written out here (SciPy between samples, the discrete
observer by its own matrix exponential, the shaper's impulses split between samples), its
sampled loop's spectrum equals python-control's discretised loop, and gradients through it
equal finite differences."""

import json

import jax
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import jflex
from _tolerances import BATCHED_RTOL
from jflex.synthesis._sampling import sampled_closed_loop, sampled_radius, sampling


def _digital(cfg, case, sampled):
    e = jflex.experiment(cfg, case).replace(sampling=sampled)
    return jflex.simulate_jit(e)[0], e


def test_converges_to_the_continuous_loop_at_a_tenth_of_a_millisecond():
    """sample_period = 1e-4 (dt = 1e-4): every Table IV cell of every case within 0.1 % of the
    continuous loop at the same step (measured: 4.6e-4 at worst, two_mode's dθ2; the sampled
    loop's error is first order in the period, the ZOH's half-period lag)."""
    cfg = jflex.resolve_config(sets=["simulation.dt=1e-4", "controller.sample_period=1e-4"])
    for case in jflex.CASES:
        e = jflex.experiment(cfg, case)
        assert e.sampling is not None
        cont = jflex.table4(jflex.simulate_jit(e.replace(sampling=None))[0])
        dig = jflex.table4(jflex.simulate_jit(e)[0])
        for k in cont:
            assert dig[k] == pytest.approx(cont[k], rel=1e-3), (case, k, dig[k], cont[k])


def _reference(exp, T, delay, resolution, t_final, grid=2e-5):
    """An independent sampled-data simulation: the plant by DOP853 between the controller's
    instants, the force held; at each sample the cart position (quantised), the reduced-order
    observer w⁺ = Φw + Γ_y y + Γ_u u discretised here by expm, and u = K₀ r − K x̂; the force
    applied ``delay`` later. Each shaper impulse at (k + f)T acts as (1 − f) at sample k and f at
    k + 1. Peaks from the dense output on a 20 µs grid."""
    plant, d, ref = exp.plant, exp.design, exp.reference
    observer = bool(exp.observer)
    n, nx = plant.n_dof, 2 * plant.n_dof
    K = np.asarray(d.K)
    L, F, G, H = (np.asarray(a) for a in d.observer)
    m = F.shape[0]
    X = scipy.linalg.expm(np.block([[F, G[:, None], H[:, None]], [np.zeros((2, m + 2))]]) * T)
    Phi, Gy, Gu = X[:m, :m], X[:m, m], X[:m, m + 1]
    A_i, t_i = np.asarray(ref.shaper.amplitudes), np.asarray(ref.shaper.times)
    k_lo = np.floor(t_i / T + 1e-9)
    frac = t_i / T - k_lo
    fd = jax.jit(lambda q, dq, u: jflex.forward_dynamics(plant, q, dq, u))
    out = {"q_max": np.zeros(n), "dq_max": np.zeros(n), "u_max": 0.0, "t_settle": 0.0}

    def hold(x, a, b, u):
        if b <= a:
            return x
        sol = solve_ivp(lambda t, x: np.concatenate([x[n:], np.asarray(fd(x[:n], x[n:], u))]), (a, b), x,
                        method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
        Z = sol.sol(np.linspace(a, b, max(2, int(np.ceil((b - a) / grid)) + 1)))
        ts = np.linspace(a, b, Z.shape[1])
        out["q_max"] = np.maximum(out["q_max"], np.abs(Z[:n]).max(1))
        out["dq_max"] = np.maximum(out["dq_max"], np.abs(Z[n:]).max(1))
        viol = (np.abs(Z[0] - float(ref.move)) > 0.01) | (np.abs(Z[1]) > np.deg2rad(0.25))
        if viol.any():
            out["t_settle"] = max(out["t_settle"], ts[np.nonzero(viol)[0][-1]])
        return sol.y[:, -1]

    x, w, u = np.zeros(nx), np.zeros(m), 0.0
    for j in range(int(np.ceil(t_final / T - 1e-9))):
        t = j * T
        y = resolution * np.round(x[0] / resolution) if resolution else x[0]
        r = float(ref.move) * np.sum(A_i * ((1 - frac) * (k_lo <= j) + frac * (k_lo + 1 <= j)))
        x_hat = np.concatenate([[y], L * y + w]) if observer else np.concatenate([[y], x[1:]])
        u_new = K[0] * r - K @ x_hat
        w = Phi @ w + Gy * y + Gu * u_new
        t_end, t_act = min(t + T, t_final), min(t + delay, t_final)
        x = hold(x, t, t_act, u)
        u = u_new
        if t_act < t_final:
            out["u_max"] = max(out["u_max"], abs(u))
        x = hold(x, t_act, t_end, u)
    return out


@pytest.mark.parametrize("case, delay, resolution", [("two_mode", 0.0, 0.0), ("two_mode", 0.002, 1e-5),
                                                     ("unshaped", 0.005, 0.0)])
def test_equals_an_independent_sampled_data_simulation_at_5_ms(case, delay, resolution):
    """At 5 ms (the paper's two-mode design, with a 2 ms delay and a 10 µm encoder; full-state
    feedback with a whole period's delay): peaks, force and settling time within 0.1 % of the
    reference over 4 s (measured: ≤ 1e-4, the peaks of the 639 rad/s mode's rate)."""
    cfg = jflex.resolve_config(sets=["simulation.t_final=4", "controller.sample_period=0.005",
                                     f"controller.delay={delay}", f"controller.encoder_resolution={resolution}"])
    exp = jflex.experiment(cfg, case)
    m = jflex.simulate_jit(exp)[0]
    ref = _reference(exp, 0.005, delay, resolution, 4.0)
    np.testing.assert_allclose(np.asarray(m.q_max), ref["q_max"], rtol=1e-3)
    np.testing.assert_allclose(np.asarray(m.dq_max), ref["dq_max"], rtol=1e-3)
    assert float(m.u_max) == pytest.approx(ref["u_max"], rel=1e-3)
    assert float(m.t_settle) == pytest.approx(ref["t_settle"], rel=1e-3)


def _control_loop_poles(d, model, T, delay_samples: int, observer: bool):
    """Poles of the sampled loop built with python-control: the plant discretised by
    ``control.c2d`` (ZOH), a whole-sample delay as 1/z, the observer discretised by c2d too,
    the loop closed by ``control.feedback``."""
    import control

    nx = model.A.shape[0]
    C = np.zeros((1, nx))
    C[0, 0] = 1.0
    K = np.asarray(d.K)
    L, F, G, H = (np.asarray(a) for a in d.observer)
    if observer:
        obs = control.c2d(control.ss(F, np.column_stack([G, H]), np.eye(F.shape[0]), 0), T, "zoh")
        # the controller from (y, u) to its output −K x̂ = −(K₀ + K_u L) y − K_u w
        Ku, ky = K[1:][None, :], K[0] + K[1:] @ L
        ctrl = control.ss(obs.A, obs.B, -Ku @ obs.C, np.array([[-ky, 0.0]]), T)
        plant = control.c2d(control.ss(model.A, model.B, C, 0), T, "zoh")
    else:
        ctrl = None
        plant = control.c2d(control.ss(model.A, model.B, np.eye(nx), 0), T, "zoh")
    if delay_samples:
        plant = control.series(control.ss([[0.0]], [[1.0]], [[1.0]], 0, T), plant)
    if not observer:
        return control.feedback(plant, control.ss([], [], [], K[None, :], T)).poles()
    # u = ctrl(y, u): solve the algebraic loop through u by the controller's u-input
    A_c, B_c, C_c, D_c = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    Ap, Bp, Cp = plant.A, plant.B, plant.C
    # state (xp, xc): u = C_c xc + D_c[:, 0] y (D_c[:, 1] = 0), y = Cp xp
    top = np.hstack([Ap + Bp @ D_c[:, :1] @ Cp, Bp @ C_c])
    u_row = np.hstack([D_c[:, :1] @ Cp, C_c])
    bot = np.hstack([B_c[:, :1] @ Cp, A_c]) + B_c[:, 1:] @ u_row
    return np.linalg.eigvals(np.vstack([top, bot]))


@pytest.mark.parametrize("T", [0.002, 0.005, 0.02])
@pytest.mark.parametrize("observer", [True, False])
def test_sampled_loop_spectrum_equals_python_control(T, observer):
    """The sampled loop's largest eigenvalue modulus equals that of the loop python-control
    builds from c2d (no delay, and a whole period of delay), to 1e-9."""
    d = jflex.design_from_config(jflex.resolve_config())
    model = jflex.linearize(d.plant)
    for delay_samples in (0, 1):
        mine = sampled_radius(model.A, model.B, d, T, delay_samples * T, observer)["radius"]
        theirs = np.max(np.abs(_control_loop_poles(d, model, T, delay_samples, observer)))
        assert mine == pytest.approx(theirs, rel=1e-9), (T, observer, delay_samples)


def test_sampled_loop_predicts_the_rollout():
    """At 50 ms the sampled loop is unstable (modulus 1.12): the rollout diverges; at 1 ms
    every mode decays and the rollout settles."""
    d = jflex.design_from_config(jflex.resolve_config())
    model = jflex.linearize(d.plant)
    assert sampled_radius(model.A, model.B, d, 0.05)["radius"] > 1.1
    assert sampled_radius(model.A, model.B, d, 0.001)["radius"] < 1
    cfg = jflex.resolve_config()
    assert bool(_digital(cfg, "two_mode", sampling(0.05))[0].diverged)
    m = _digital(cfg, "two_mode", sampling(0.001))[0]
    assert not bool(m.diverged) and bool(m.settled)
    # the closed-form loop matrix has the plant, the observer and the held force as its state
    assert sampled_closed_loop(model.A, model.B, d, 0.001).shape == (6 + 5 + 1,) * 2


def test_gradient_through_the_digital_rollout_equals_central_differences():
    """d t_settle_soft / d log R through the design and the sampled rollout (5 ms, 2 ms delay),
    against central differences (tuning for a given rate relies on it)."""
    cfg = jflex.resolve_config(sets=["simulation.t_final=3", "controller.sample_period=0.005",
                                     "controller.delay=0.002"])
    exp = jflex.experiment(cfg, "two_mode")
    model = jflex.linearize(exp.design.plant)
    poles = jax.numpy.asarray(jflex.observer_poles(cfg, 5))

    def loss(log_r):
        d = jflex.design(exp.design.plant, exp.design.Q, jax.numpy.exp(log_r)[None, None], poles, model)
        return jflex.simulate(exp.replace(design=d))[0].t_settle_soft

    f = jax.jit(jax.value_and_grad(loss))
    x0 = float(np.log(50.0))
    _, g = f(x0)
    eps = 1e-4
    fd = (f(x0 + eps)[0] - f(x0 - eps)[0]) / (2 * eps)
    assert np.isfinite(float(g))
    assert float(g) == pytest.approx(float(fd), rel=1e-4, abs=1e-8)


def test_sweep_over_the_sample_period_equals_single_rollouts():
    """A sweep's samples, periods drawn on the integration grid, equal one rollout each."""
    from jflex.runs import _sweep
    cfg = jflex.resolve_config(sets=["simulation.t_final=3"])
    plant = jflex.plant_from_config(cfg)
    varies = _sweep.parse_varies(["controller.sample_period=0.001:0.01"], plant, cfg)
    values = _sweep.on_grid(varies, _sweep.draw(varies, samples=3, seed=2), 0.001)
    assert np.allclose(values / 0.001, np.round(values / 0.001), rtol=0, atol=1e-12)
    s = _sweep.setup(cfg, varies, "two_mode", chunk=3)
    metrics, _ = _sweep.run(s, values, progress=False)
    # a batch of three is another program than a single rollout: BATCHED_RTOL says why and how much
    for i, T in enumerate(values[:, 0]):
        one = jflex.summary(_digital(cfg, "two_mode", sampling(T))[0])
        assert metrics["t_s"][i] == pytest.approx(one["t_s"], rel=BATCHED_RTOL)
        assert metrics["theta1_max_deg"][i] == pytest.approx(one["theta1_max_deg"], rel=BATCHED_RTOL)


def test_discrete_controller_statespace_equals_scipy_zoh():
    """The discrete hybrid controller from (r, y) to u: the observer discretised by SciPy's
    cont2discrete (ZOH) and the gain closed around it here."""
    from scipy.signal import cont2discrete

    d = jflex.design_from_config(jflex.resolve_config())
    T = 0.005
    ss = jflex.controller_statespace(d, sample_period=T)
    assert ss.dt == T
    L, F, G, H = (np.asarray(a) for a in d.observer)
    Ad, Bd, *_ = cont2discrete((F, np.column_stack([G, H]), np.eye(F.shape[0]), 0), T, "zoh")
    K = np.asarray(d.K)
    K0, Ku = K[0], K[1:][None, :]
    ky = K0 + float(Ku[0] @ L)
    Ac = Ad - Bd[:, 1:] @ Ku
    Bc = np.column_stack([Bd[:, 1] * K0, Bd[:, 0] - Bd[:, 1] * ky])
    np.testing.assert_allclose(ss.A, Ac, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ss.B, Bc, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ss.C, -Ku, rtol=1e-12)
    np.testing.assert_allclose(ss.D, [[K0, -ky]], rtol=1e-12)


def test_reproduce_reports_an_unstable_period_as_diverged(tmp_path, capsys):
    """A period at which the sampled loop is unstable is a result, not bad input: exit 1, one
    line naming the observer-based cases with the modulus (full-state feedback, the unshaped case, is
    still stable at 50 ms: modulus 0.999994); JSON ``controller`` holds the period and the
    spectrum."""
    from jflex.cli import main

    out = tmp_path / "r.json"
    rc = main(["reproduce", "--no-plots", "--no-step-check", "--set", "controller.sample_period=0.05",
               "--set", "simulation.t_final=2", "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and "sampled loop is unstable" in err[0] and "eigenvalue modulus 1.12" in err[0], err
    assert all(c in err[0] for c in ("one_mode", "two_mode", "three_mode")) and "unshaped" not in err[0], err
    data = json.loads(out.read_text())
    ctrl = data["controller"]
    assert ctrl["sample_period"] == 0.05 and ctrl["delay"] == 0.0 and ctrl["encoder_resolution"] == 0.0
    assert ctrl["sampled_loop"]["observer"]["stable"] is False
    assert ctrl["sampled_loop"]["observer"]["radius"] == pytest.approx(1.12198, rel=1e-4)
    assert ctrl["sampled_loop"]["state_feedback"]["stable"] is True
    assert all(data["table4"][c]["diverged"] for c in ("one_mode", "two_mode", "three_mode"))
    assert not data["table4"]["unshaped"]["diverged"]


def test_tune_for_a_given_rate(tmp_path, capsys):
    """``jflex tune`` with a sampled controller tunes through the sampled rollout: its JSON
    ``after`` is the digital loop's (a 5 ms rollout of the tuned config equals it) and holds the
    sampled loop's modulus before and after."""
    from jflex.cli import main

    out, cfg_out = tmp_path / "t.json", tmp_path / "t.toml"
    rc = main(["tune", "--steps", "2", "--no-progress", "--set", "controller.sample_period=0.005",
               "--set", "tuning.t_final=2", "--set", "simulation.t_final=3", "--json", str(out),
               "--write-config", str(cfg_out)])
    text = capsys.readouterr().out
    assert "sampled loop (controller.sample_period = 0.005 s)" in text
    data = json.loads(out.read_text())
    assert set(data["sampled_loop"]) == {"before", "after"}
    tuned = jflex.resolve_config(cfg_out)
    assert tuned["controller"]["sample_period"] == 0.005
    replay = jflex.summary(jflex.simulate_jit(jflex.experiment(tuned, "two_mode"))[0])
    assert replay["t_s"] == pytest.approx(data["after"]["t_s"], rel=1e-9)
    assert rc == (0 if data["after"]["settled"] and data["sampled_loop"]["after"]["stable"] else 1)


@pytest.mark.parametrize("given, word", [(dict(period=0.0025), "sample_period"), (dict(period=0.002, delay=0.003), "delay"),
                                         (dict(period=0.0), "period"), (dict(period=0.002, resolution=-1.0), "resolution")])
def test_library_refuses_a_sampling_off_the_grid(given, word):
    """The library's rollout checks a concrete `Sampling` as the config's [controller] is checked."""
    e = jflex.experiment(jflex.resolve_config(sets=["simulation.t_final=0.01"]), "two_mode")
    with pytest.raises(ValueError, match=word):
        jflex.simulate(e.replace(sampling=sampling(**given)))
