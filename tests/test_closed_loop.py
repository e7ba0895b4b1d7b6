"""The closed-loop rollout against a tight SciPy reference, and its transformations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jflex
from _tolerances import BATCHED_RTOL
from jflex.simulation._reference import min_jerk_reference
from jflex.simulation._scipy_reference import reference_rollout
from jflex import default_options, rollout, rollout_jit

T_SHORT = 1.6   # s: past every impulse of the two-mode shaper's first half and the unshaped peaks


def _jflex_cells(m):
    return np.concatenate([np.asarray(m.q_max), np.asarray(m.dq_max), [float(m.u_max)]])


def _ref_cells(r):
    return np.concatenate([r["q_max"], r["dq_max"], [r["u_max"]]])


@pytest.mark.parametrize("case", ["unshaped", "one_mode", "two_mode", "three_mode"])
def test_table_IV_cells_equal_a_converged_reference(paper, case):
    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, case, cfg["simulation"]["move"], model)
    m, _ = rollout_jit(plant, d, ref, default_options(2), t_final=T_SHORT, dt=1e-3, observer=obs)
    r = reference_rollout(plant, d, ref, t_final=T_SHORT, observer=obs)
    # issue 4 asks for 0.1 %: the exponential AB2 predictor + trapezoidal corrector at 1 ms is
    # measured at ≤ 2.8e-4 in every case (θ̇2's 639 rad/s mode through the cubic Hermite peak);
    # the predictor alone gave 3.8e-3 unshaped, which this bound would catch
    np.testing.assert_allclose(_jflex_cells(m), _ref_cells(r), rtol=5e-4)


def test_other_configuration_equals_reference():
    cfg = jflex.resolve_config(sets=["plant.joint_stiffness=[8.0, 300.0]", "plant.link_masses=[0.08, 0.04]",
                                     "plant.cart_mass=1.5", "lqr.R=20", "simulation.move=0.5"])
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    ref, obs = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    m, _ = rollout_jit(plant, d, ref, jflex.options_from_config(cfg["simulation"], 2), t_final=T_SHORT, dt=1e-3, observer=obs)
    r = reference_rollout(plant, d, ref, t_final=T_SHORT, observer=obs)
    np.testing.assert_allclose(_jflex_cells(m), _ref_cells(r), rtol=2e-3)


def test_results_do_not_depend_on_the_grid(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "three_mode", cfg["simulation"]["move"], model)
    cells = [_jflex_cells(rollout_jit(plant, d, ref, default_options(2), t_final=0.8, dt=dt)[0]) for dt in (1e-3, 8e-4)]
    np.testing.assert_allclose(cells[0], cells[1], rtol=2e-3)


def test_vmap_over_plants_equals_a_loop(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    ks = [4.0, 5.0, 6.5]
    plants = [plant._replace(joint_stiffness=jnp.asarray([k, 500.0])) for k in ks]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *plants)
    f = lambda p: rollout(p, d, ref, default_options(2), t_final=0.4, dt=1e-3)[0]   # vmapped: own compile
    batched = jax.jit(jax.vmap(f))(stacked)
    for i, p in enumerate(plants):
        single = jax.jit(f)(p)
        for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(batched)):
            np.testing.assert_allclose(np.asarray(b)[i], np.asarray(a), rtol=BATCHED_RTOL, atol=1e-14)


def test_gradient_of_peaks_equals_finite_differences(paper):
    """The benchmark's loss (θ peaks and the force peak) differentiated through the whole rollout
    with respect to plant and controller parameters, against central differences."""
    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    opts = default_options(2)

    def loss(k, K):
        m = rollout(plant._replace(joint_stiffness=k), d._replace(K=K), ref, opts, t_final=1.0, dt=2.5e-3,
                    observer=obs)[0]
        return jnp.sum(m.q_max[1:]) + 0.01 * m.u_max

    f = jax.jit(loss)
    grad = jax.jit(jax.grad(loss, argnums=(0, 1)))
    gk, gK = grad(plant.joint_stiffness, d.K)
    ad, fd = [], []
    for arg, g in ((0, gk), (1, gK)):
        x0 = (plant.joint_stiffness, d.K)[arg]
        for i in range(x0.shape[0]):
            e = 3e-4 * abs(float(x0[i]))     # measured: central-difference error ∝ e² down to here
            xs = [x0.at[i].add(e), x0.at[i].add(-e)]
            vals = [float(f(*((x, d.K) if arg == 0 else (plant.joint_stiffness, x)))) for x in xs]
            ad.append(float(g[i]))
            fd.append((vals[0] - vals[1]) / (2 * e))
    ad, fd = np.asarray(ad), np.asarray(fd)
    # each component to 1e-5 of itself (the large ones agree to 1e-7), or to 1e-6 of the largest:
    # components 10⁴ times smaller than the rest (the stiff joint, the small gains) meet the
    # rollout's rounding in the difference quotient
    np.testing.assert_array_less(np.abs(ad - fd), 1e-5 * np.abs(fd) + 1e-6 * np.max(np.abs(fd)))
    assert np.max(np.abs(fd)) > 1e-3                # the peaks do depend on the gains
    # a design shared by a vmapped batch: its gradient is the sum of the members' (the loop
    # accumulates per member and sums once, `_per_member_tangent`)
    ks = jnp.stack([plant.joint_stiffness, plant.joint_stiffness * jnp.asarray([0.9, 1.1])])
    g_batch = jax.jit(jax.grad(lambda K: jnp.sum(jax.vmap(lambda k: loss(k, K))(ks))))(d.K)
    g_each = grad(ks[0], d.K)[1] + grad(ks[1], d.K)[1]     # the compiled gradient, member by member
    # to rounding, which programs of another structure (batched or not, grad of vmap or vmap
    # of grad) were seen to move by up to 2.8e-12 on this 1.5e-2 gradient (2e-10 of it, in the
    # smallest component); a sum gone wrong (a mean, a member lost) is off by its whole size
    np.testing.assert_allclose(np.asarray(g_batch), np.asarray(g_each), rtol=1e-10,
                               atol=1e-9 * float(np.max(np.abs(np.asarray(g_each)))))


def test_jit_equals_no_jit(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "one_mode", cfg["simulation"]["move"], model)
    f = lambda p: rollout(p, d, ref, default_options(2), t_final=0.05, dt=1e-3)[0]
    plain = f(plant)                 # no outer jit: eager set-up, lax.scan as called
    jitted = jax.jit(f)(plant)
    for a, b in zip(jax.tree.leaves(plain), jax.tree.leaves(jitted)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-14)


def test_feedforward_reduces_tracking_error_of_a_smooth_reference(paper):
    _, plant, _, d = paper
    ref = min_jerk_reference(1.2)
    errs = []
    for ff in (0.0, 1.0):
        _, tr = rollout_jit(plant, d, ref, default_options(2, feedforward=ff), t_final=T_SHORT, dt=1e-3,
                            observer=False, save_every=10)
        errs.append(float(jnp.max(jnp.abs(tr.q[:, 0] - tr.r))))
    assert errs[1] < 0.7 * errs[0], errs
    # and the smooth reference is integrated as accurately as a step: compare with SciPy
    m, _ = rollout_jit(plant, d, ref, default_options(2), t_final=T_SHORT, dt=1e-3, observer=False)
    r = reference_rollout(plant, d, ref, t_final=T_SHORT, observer=False)
    np.testing.assert_allclose(_jflex_cells(m), _ref_cells(r), rtol=2e-3)


def test_saturation_limits_the_force(paper):
    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, "unshaped", cfg["simulation"]["move"], model)
    free, _ = rollout_jit(plant, d, ref, default_options(2), t_final=T_SHORT, dt=1e-3, observer=obs)
    sat, _ = rollout_jit(plant, d, ref, default_options(2, saturation=4.0), t_final=T_SHORT, dt=1e-3, observer=obs)
    assert float(free.u_max) > 9.9
    assert float(sat.u_max) <= 4.0 + 1e-12
    assert float(sat.q_max[1]) < float(free.q_max[1])   # a gentler push tilts the pole less


def test_sensor_noise_is_seeded_and_reproducible(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    run = lambda seed, std: rollout_jit(plant, d, ref, default_options(2, noise_std=std, noise_key=jax.random.PRNGKey(seed)),
                                        t_final=T_SHORT, dt=1e-3)[0]
    a, b, c, clean = run(1, 1e-3), run(1, 1e-3), run(2, 1e-3), run(1, 0.0)
    assert float(a.u_max) == float(b.u_max)
    assert float(a.u_max) != float(c.u_max)
    assert float(a.u_max) != float(clean.u_max)
    np.testing.assert_allclose(float(a.q_max[0]), float(clean.q_max[0]), rtol=0.05)


def test_initial_disturbance_of_the_pole_equals_reference(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "unshaped", cfg["simulation"]["move"], model)
    opts = default_options(2, initial_angles=jnp.asarray([0.05, -0.001]))
    m, _ = rollout_jit(plant, d, ref, opts, t_final=T_SHORT, dt=1e-3, observer=False)
    r = reference_rollout(plant, d, ref, t_final=T_SHORT, observer=False, initial_angles=[0.05, -0.001])
    np.testing.assert_allclose(_jflex_cells(m), _ref_cells(r), rtol=2e-3)


def test_divergence_is_reported_as_a_value(paper):
    cfg, plant, model, d = paper
    ref, _ = jflex.case_inputs(d, "unshaped", cfg["simulation"]["move"], model)
    bad = d._replace(K=-d.K)                      # positive feedback: the loop is unstable
    m, _ = rollout_jit(plant, bad, ref, default_options(2, bound=50.0), t_final=T_SHORT, dt=1e-3, observer=False)
    assert bool(m.diverged)
    assert 0 < float(m.t_diverged) < T_SHORT
    assert all(np.all(np.isfinite(np.asarray(x))) for x in (m.q_max, m.dq_max, m.u_max))
    ok, _ = rollout_jit(plant, d, ref, default_options(2), t_final=T_SHORT, dt=1e-3, observer=False)
    assert not bool(ok.diverged) and float(ok.t_diverged) == np.inf


def test_cli_reports_divergence_in_one_line_and_json(tmp_path, capsys):
    import json

    from jflex.cli import main

    out = tmp_path / "r.json"
    code = main(["reproduce", "--no-plots", "--json", str(out), "--set", "simulation.t_final=0.5",
                 "--set", "simulation.bound=0.3"])
    err = capsys.readouterr().err
    assert code == 1
    assert "diverged at t =" in err and "nan" not in capsys.readouterr().out.lower()
    res = json.loads(out.read_text())
    assert all(res["table4"][c]["diverged"] for c in res["table4"])
    assert all(res["table4"][c]["t_diverged"] > 0 for c in res["table4"])
