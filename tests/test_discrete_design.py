"""The digital controller designed for its rate (``controller.design = "discrete"``): it equals an
independent sampled-data simulation whose design is computed here (SciPy's expm for the held
plant with the delay, python-control's dlqr and place, ZVD shapers on this design's own sampled
modes by their closed form, DOP853 between samples); it is stable at 5 ms where the emulation
is not, keeps the continuous design's settling time there, converges to the continuous design
as the period shrinks, and reproduce prints and writes the sampled loop's margins."""

import json
import subprocess
import sys

import control
import jax
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import jflex
from jflex.synthesis._margins import sampled_margins
from jflex.synthesis._sampling import sampled_radius


def _design_here(d, model, T, delay):
    """The discrete design, written out: held plant (Φ, Γ₀, Γ₁) by one matrix exponential each,
    the gain by control.dlqr on (x, u₋) with weights Q T, R T, the observer's gain by
    control.place with the continuous observer's poles mapped by e^{pT}."""
    A, B = np.asarray(model.A), np.asarray(model.B).reshape(-1, 1)
    nx = A.shape[0]

    def held(t):
        X = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, nx + 1))]]) * t)
        return X[:nx, :nx], X[:nx, nx]

    E2, g2 = held(T - delay)
    E1, g1 = held(delay)
    Phi, G0, G1 = E2 @ E1, g2, E2 @ g1
    Pa = np.block([[Phi, G1[:, None]], [np.zeros((1, nx + 1))]])
    Ga = np.concatenate([G0, [1.0]])[:, None]
    Qa = scipy.linalg.block_diag(np.asarray(d.Q) * T, [[0.0]])
    Ka = control.dlqr(Pa, Ga, Qa, np.asarray(d.R) * T)[0][0]
    poles = np.exp(np.linalg.eigvals(np.asarray(d.observer.F)) * T)
    Lg = control.place(Phi[1:, 1:].T, Phi[0:1, 1:].T, poles)[0]
    F = Phi[1:, 1:] - np.outer(Lg, Phi[0, 1:])
    G = F @ Lg + Phi[1:, 0] - Lg * Phi[0, 0]
    H0, H1 = G0[1:] - Lg * G0[0], G1[1:] - Lg * G1[0]
    z = np.linalg.eigvals(Pa - Ga @ Ka[None, :])
    s = np.log(z[np.abs(z) > 0].astype(complex)) / T
    s = s[s.imag > 1e-9 * np.abs(s)]
    s = s[np.argsort(np.abs(s))]
    return dict(K=Ka[:nx], Ku=Ka[nx], L=Lg, F=F, G=G, H0=H0, H1=H1, wn=np.abs(s), zeta=-s.real / np.abs(s))


def _zvd(wn, zeta):
    """ZVD by its closed form (Singer & Seering): three impulses half a damped period apart."""
    K = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    td = np.pi / (wn * np.sqrt(1 - zeta**2))
    return np.array([1, 2 * K, K**2]) / (1 + K) ** 2, np.array([0.0, td, 2 * td])


def _two_mode_shaper(law):
    (a1, t1), (a2, t2) = _zvd(law["wn"][0], law["zeta"][0]), _zvd(law["wn"][1], law["zeta"][1])
    return np.outer(a1, a2).ravel(), np.add.outer(t1, t2).ravel()


def held(accelerations, x, a, b, u, grid, out):
    """The state after the force ``u`` held over ``[a, b]`` from ``x`` (DOP853, rtol 1e-11), the
    peaks of its dense output on a ``grid`` (s) folded into ``out["q_max"]``, ``out["dq_max"]``;
    ``accelerations(q, dq, u)`` is the plant's."""
    if b <= a:
        return x
    n = x.size // 2
    sol = solve_ivp(lambda t, x: np.concatenate([x[n:], np.asarray(accelerations(x[:n], x[n:], u))]), (a, b), x,
                    method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    Z = sol.sol(np.linspace(a, b, max(2, int(np.ceil((b - a) / grid)) + 1)))
    out["q_max"] = np.maximum(out["q_max"], np.abs(Z[:n]).max(1))
    out["dq_max"] = np.maximum(out["dq_max"], np.abs(Z[n:]).max(1))
    return sol.y[:, -1]


def _reference(exp, law, shaper, T, delay, resolution, t_final, grid=2e-5):
    """The sampled-data loop: at each sample the cart position (quantised), x̂ = (y, L y + w),
    u = K₀ r − K x̂ − K_u u₋, w⁺ = F w + G y + H₀ u + H₁ u₋; the force applied ``delay`` later
    and held; each shaper impulse at (k + f)T acting as (1 − f) at sample k and f at k + 1.
    Peaks from the dense output on a 20 µs grid."""
    plant, observer = exp.plant, bool(exp.observer)
    n, nx = plant.n_dof, 2 * plant.n_dof
    A_i, t_i = shaper
    k_lo = np.floor(t_i / T + 1e-9)
    frac = t_i / T - k_lo
    fd = jax.jit(lambda q, dq, u: jflex.forward_dynamics(plant, q, dq, u))
    out = {"q_max": np.zeros(n), "dq_max": np.zeros(n), "u_max": 0.0}

    def hold(x, a, b, u):
        return held(fd, x, a, b, u, grid, out)

    x, w, u, u_prev = np.zeros(nx), np.zeros(nx - 1), 0.0, 0.0
    K = law["K"]
    for j in range(int(np.ceil(t_final / T - 1e-9))):
        t = j * T
        y = resolution * np.round(x[0] / resolution) if resolution else x[0]
        r = float(exp.reference.move) * np.sum(A_i * ((1 - frac) * (k_lo <= j) + frac * (k_lo + 1 <= j)))
        x_hat = np.concatenate([[y], law["L"] * y + w]) if observer else np.concatenate([[y], x[1:]])
        u_new = K[0] * r - K @ x_hat - law["Ku"] * u_prev
        w = law["F"] @ w + law["G"] * y + law["H0"] * u_new + law["H1"] * u_prev
        t_end, t_act = min(t + T, t_final), min(t + delay, t_final)
        x = hold(x, t, t_act, u)
        u, u_prev = u_new, u_new
        if t_act < t_final:
            out["u_max"] = max(out["u_max"], abs(u))
        x = hold(x, t_act, t_end, u)
    return out


def _config(T, delay=0.0, resolution=0.0, t_final=4.0, extra=()):
    return jflex.resolve_config(sets=[f"simulation.t_final={t_final}", f"controller.sample_period={T}",
                                      f"controller.delay={delay}", f"controller.encoder_resolution={resolution}",
                                      'controller.design="discrete"', *extra])


@pytest.mark.parametrize("case, delay, resolution", [("two_mode", 0.0, 0.0), ("two_mode", 0.002, 0.0),
                                                     ("two_mode", 0.0, 1e-5), ("unshaped", 0.005, 0.0)])
def test_equals_an_independent_sampled_data_simulation_at_5_ms(case, delay, resolution):
    """At 5 ms (no delay; a 2 ms delay; a 10 µm encoder; full-state feedback with a whole
    period's delay): every Table IV cell within 0.1 % of the reference over 4 s (measured:
    ≤ 1e-4, the rate of the 639 rad/s mode). The delay and the encoder together are left out:
    there the two simulations, 1e-9 apart, round one sample to different encoder levels, and the
    aliased 639 rad/s mode's rate then chatters differently, at 1 % of its peak."""
    cfg = _config(0.005, delay, resolution)
    exp = jflex.experiment(cfg, case)
    law = _design_here(exp.design, jflex.linearize(exp.design.plant), 0.005, delay)
    shaper = _two_mode_shaper(law) if case == "two_mode" else (np.ones(1), np.zeros(1))
    m = jflex.simulate_jit(exp)[0]
    ref = _reference(exp, law, shaper, 0.005, delay, resolution, 4.0)
    np.testing.assert_allclose(np.asarray(m.q_max), ref["q_max"], rtol=1e-3)
    np.testing.assert_allclose(np.asarray(m.dq_max), ref["dq_max"], rtol=1e-3)
    assert float(m.u_max) == pytest.approx(ref["u_max"], rel=1e-3)


def test_stable_at_5_ms_and_the_settling_time_of_the_continuous_design():
    """The paper's plant at 5 ms: the emulated design's sampled loop is unstable (modulus > 1),
    the one designed for the rate is stable and its two-mode t_s is within 10 % of the
    continuous loop's; the sampled loop's margins say the same as its modulus."""
    d = jflex.design_from_config(jflex.resolve_config())
    model = jflex.linearize(d.plant)
    emu = sampled_radius(model.A, model.B, d, 0.005, method="emulation")
    dis = sampled_radius(model.A, model.B, d, 0.005, method="discrete")
    assert emu["radius"] > 1 and dis["radius"] < 1
    for method, r in (("emulation", emu), ("discrete", dis)):
        assert sampled_margins(d, model, 0.005, 0.0, method)["closed_loop_stable"] == r["stable"]
    cont = jflex.summary(jflex.simulate_jit(jflex.experiment(jflex.resolve_config(), "two_mode"))[0])
    dig = jflex.summary(jflex.simulate_jit(jflex.experiment(_config(0.005, t_final=10.0), "two_mode"))[0])
    assert dig["settled"] and dig["t_s"] == pytest.approx(cont["t_s"], rel=0.10)


def test_converges_to_the_continuous_design_as_the_period_shrinks():
    """dt = 1e-4: at sample_period = dt every Table IV cell of the two-mode case is within 0.1 %
    of the continuous loop's, and the largest difference falls as the period does (4, 1, 0.1 ms)."""
    worst = []
    for T in (4e-3, 1e-3, 1e-4):
        cfg = _config(T, t_final=4.0, extra=["simulation.dt=1e-4"])
        e = jflex.experiment(cfg, "two_mode")
        cont = jflex.table4(jflex.simulate_jit(jflex.experiment(cfg, "two_mode").replace(sampling=None))[0])
        dig = jflex.table4(jflex.simulate_jit(e)[0])
        worst.append(max(abs(dig[k] / cont[k] - 1) for k in cont))
    assert worst[0] > worst[1] > worst[2] and worst[2] <= 1e-3, worst


def test_reproduce_prints_and_writes_the_sampled_loops_margins(tmp_path):
    out = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "jflex.cli", "reproduce", "--no-plots", "--no-step-check",
                           "--set", "simulation.t_final=3", "--set", "controller.sample_period=0.005",
                           "--set", 'controller.design="discrete"', "--json", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(out.read_text())
    assert res["controller"]["design"] == "discrete"
    radius = res["controller"]["sampled_loop"]["observer"]["radius"]
    assert radius < 1 and f"{radius:.6f}" in proc.stdout
    sampled = res["margins"]["sampled"]
    assert sampled["closed_loop_stable"] and 0 < sampled["phase_margin_deg"] < 90
    assert "margins of the sampled loop" in proc.stdout


def test_a_sweep_counts_an_unstable_sampled_loop_as_diverged():
    """Over controller.sample_period (2, 3, 5 ms, 1 s horizon) the emulated loop is unstable by a
    hair from 2.75 ms (modulus 1.000007 at 3 ms): the rollout stays within its bound, but the sweep
    reports those samples as diverged, with a per-sample sampled_radius equal to
    jflex.sampled_radius; designed for the rate, none diverges."""
    from jflex.runs import _sweep
    for method, unstable in (("emulation", [False, True, True]), ("discrete", [False, False, False])):
        cfg = jflex.resolve_config(sets=["simulation.t_final=1", f'controller.design="{method}"'])
        varies = _sweep.parse_varies(["controller.sample_period=0.002:0.005"], jflex.plant_from_config(cfg), cfg)
        values = np.array([[0.002], [0.003], [0.005]])
        s = _sweep.setup(cfg, varies, "two_mode", chunk=3)
        metrics, _ = _sweep.run(s, values, progress=False)
        d = s.experiment.design
        model = jflex.linearize(d.plant)
        want = [sampled_radius(model.A, model.B, d, T, method=method)["radius"] for T in values[:, 0]]
        np.testing.assert_allclose(metrics["sampled_radius"], want, rtol=1e-12)
        assert metrics["diverged"].astype(bool).tolist() == unstable, (method, metrics["sampled_radius"])
