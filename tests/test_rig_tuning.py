"""Tuning on the frictional rig: the integral weight and the compensation gain are tunable, their
gradients equal central differences, and a start that settles beyond the tuning horizon is still
improved (a grown horizon, or the band-excess term), where a fixed horizon leaves it flat."""

import jax
import numpy as np
import pytest

import jflex
import tuning
from test_rig_control import RIG

START_LATE = RIG + ["tuning.t_final=3.0", 'tuning.tune=["Q", "R"]']     # the paper's design settles at 5.9 s


def _run(*sets, steps=6):
    res = tuning.Tuner(jflex.resolve_config(sets=[*START_LATE, *sets]), steps=steps).run(progress=False)
    return res, res.history["objective"]


def test_a_start_settling_past_the_horizon_is_improved_by_a_grown_horizon():
    """Measured: t_s 5.90 → 4.71 s in 8 steps over the grown 8.86 s horizon."""
    res, obj = _run()
    assert res.grown is not None and res.grown[0] == pytest.approx(res.before["t_s"])
    assert res.horizon == pytest.approx(1.5 * res.grown[0], abs=1e-3) and res.horizon > 3.0
    assert all(b < a for a, b in zip(obj, obj[1:])), obj
    assert res.after["t_s"] < res.before["t_s"] - 0.5


def test_a_fixed_horizon_is_flat_and_the_band_excess_term_keeps_a_gradient():
    """Over a fixed 3 s horizon the smooth settling time saturates at 3 s: the objective does not
    move. With ``weight_tail`` it falls and the design settles earlier (measured 5.90 → 4.70 s)."""
    res, obj = _run('tuning.horizon="fixed"', steps=3)
    assert res.grown is None and max(obj) - min(obj) < 1e-9
    res, obj = _run('tuning.horizon="fixed"', "tuning.weight_tail=1.0")
    assert all(b < a for a, b in zip(obj, obj[1:])), obj
    assert res.after["t_s"] < res.before["t_s"] - 0.5


def test_the_gradient_in_the_integral_weight_and_the_compensation_gain_equals_central_differences():
    """Over a 6 s horizon, which the start (t_s 4.5 s) settles within; one gradient, both keys."""
    cfg = jflex.resolve_config(sets=RIG + ["lqr.integral=1e4", 'controller.friction_compensation="estimate"',
                                           'tuning.tune=["integral", "compensation"]', "tuning.t_final=6.0"])
    problem = tuning.make_problem(cfg)
    params = tuning.start_params(problem)
    assert set(params) == {"log_integral", "log_compensation"}
    loss = jax.jit(lambda p: tuning.make_loss(problem)(p)[0])
    grad = jax.grad(loss)(params)
    eps = 1e-4
    for key in ("log_integral", "log_compensation"):
        up, down = (dict(params, **{key: params[key] + s * eps}) for s in (1, -1))
        fd = (loss(up) - loss(down)) / (2 * eps)
        assert abs(float(grad[key])) > 1e-3, key          # the objective responds to it
        assert float(grad[key]) == pytest.approx(float(fd), rel=1e-4), key


def test_the_tuned_values_are_written_back(tmp_path):
    cfg = jflex.resolve_config(sets=RIG + ["lqr.integral=1e4", 'controller.friction_compensation="nominal"',
                                           'tuning.tune=["integral", "compensation"]', "tuning.t_final=2.0"])
    res = tuning.Tuner(cfg, steps=2).run(progress=False, evaluate_result=False)
    if res.best_step >= 0:
        assert res.config["lqr"]["integral"] == pytest.approx(float(np.exp(res.params["log_integral"])))
        assert res.config["controller"]["compensation_gain"] == pytest.approx(
            float(np.exp(res.params["log_compensation"])))
    replay = jflex.design_from_config(res.config)
    assert replay.Ki is not None


@pytest.mark.parametrize("sets, key", [
    (['tuning.tune=["integral"]'], "lqr.integral"),
    (['tuning.tune=["compensation"]'], "controller.friction_compensation"),
    (['tuning.tune=["compensation"]', 'controller.friction_compensation="estimate"', "controller.compensation_gain=0"],
     "controller.compensation_gain"),
    (['tuning.horizon="sometimes"'], "tuning.horizon"),
    (["tuning.weight_tail=-1"], "tuning.weight_tail"),
])
def test_a_tuning_of_what_the_config_lacks_is_one_line(cli_error, tmp_path, sets, key):
    out = tmp_path / "t.json"
    line = cli_error(["tune", "--steps", "1", "--json", str(out), *[a for s in RIG + sets for a in ("--set", s)]])
    assert key in line, line
    assert not out.exists()


def test_the_batch_spreads_the_coulomb_force_and_a_start_from_the_config_shaper():
    cfg = jflex.resolve_config(sets=RIG + ['tuning.robust.mode="worst"', "tuning.robust.samples=8",
                                           "tuning.robust.coulomb_error=0.5", 'tuning.tune=["R", "shaper"]',
                                           "shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, 0.3]",
                                           'tuning.shaper.init="config"', "tuning.shaper.impulses=4"])
    problem = tuning.make_problem(cfg)
    f = np.asarray(problem.plants.cart_coulomb) / 0.2
    assert f.shape == (8,) and np.all((f >= 0.5) & (f <= 1.5)) and np.ptp(f) > 0.3
    A, t = (np.asarray(v) for v in (problem.shaper0.amplitudes, problem.shaper0.times))
    # the config's two impulses, each scaled by 1 − 2 × PAD_AMPLITUDE for the two padding impulses
    scale = 1.0 - 2 * tuning._shaper.PAD_AMPLITUDE
    assert np.isclose(np.sum(A[t == 0.0]), 0.5 * scale) and np.isclose(np.sum(A[np.isclose(t, 0.3)]), 0.5 * scale)
    assert A.size == 4 and np.isclose(np.sum(A), 1.0)


@pytest.mark.parametrize("sets, key", [
    (["tuning.robust.coulomb_error=1.5"], "tuning.robust.coulomb_error"),
    (['tuning.tune=["R", "shaper"]', 'tuning.shaper.init="config"'], "tuning.shaper.init"),
])
def test_a_bad_spread_or_an_empty_start_shaper_is_one_line(cli_error, tmp_path, sets, key):
    out = tmp_path / "t.json"
    line = cli_error(["tune", "--steps", "1", "--json", str(out), *[a for s in RIG + sets for a in ("--set", s)]])
    assert key in line, line
    assert not out.exists()
