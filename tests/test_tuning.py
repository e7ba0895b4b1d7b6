"""Gradient tuning (issue 6): the objective's gradient, convergence, resume, no recompilation,
and the [tuning] boundary. Short horizons (3.2 s: the paper's two-mode move settles at 2.87 s)."""

import jax
import numpy as np
import pytest

import jflex
import tuning
from jflex.cli import main

SHORT = ["simulation.t_final=3.2", "tuning.t_final=3.2"]
R_ONLY = SHORT + ['tuning.tune=["R"]', "tuning.learning_rate=0.2", 'tuning.schedule="constant"']


@pytest.fixture(scope="module")
def r_tuner():
    """One compiled tuner (R only), shared by the convergence and resume tests."""
    return tuning.Tuner(jflex.resolve_config(sets=R_ONLY), steps=20)


def test_objective_gradient_equals_finite_differences():
    problem = tuning.make_problem(jflex.resolve_config(sets=SHORT))
    loss = tuning.make_loss(problem)
    p0 = tuning.start_params(problem)
    (value, m), grad = jax.jit(jax.value_and_grad(loss, has_aux=True))(p0)
    assert 2.8 < float(m.t_settle) < 2.95          # the paper's two-mode settling (2.87 s)
    f = jax.jit(lambda p: loss(p)[0])
    eps = 1e-3                                     # log-parameter step: FD error ~ eps² · J'''
    for key, i in [("log_q", 0), ("log_q", 1), ("log_q", 3), ("log_r", None)]:
        def shifted(e):
            p = dict(p0)
            p[key] = p0[key] + e if i is None else p0[key].at[i].add(e)
            return float(f(p))
        fd = (shifted(eps) - shifted(-eps)) / (2 * eps)
        ad = float(grad[key] if i is None else grad[key][i])
        assert abs(ad - fd) <= 2e-3 * abs(fd) + 1e-6, (key, i, ad, fd)
    assert abs(float(grad["log_r"])) > 0.1          # the weights do move the settling time


def test_tuning_converges_to_the_grid_minimum(r_tuner):
    res = r_tuner.run(progress=False)
    # an independent search: the same objective on a grid of R (one parameter)
    loss = tuning.make_loss(r_tuner.problem)
    f = jax.jit(lambda lr: loss({"log_r": lr})[0])
    grid = np.linspace(np.log(50) - 2.5, np.log(50) + 0.3, 29)
    J = np.array([float(f(g)) for g in grid])
    assert res.best_step > 0
    best = res.history["objective"][res.best_step]
    assert best <= J.min() + 0.01, (best, J.min())
    assert res.history["objective"][res.best_step] < 0.8 * res.history["objective"][0]
    # the kept design is feasible and faster in an ordinary rollout, not just in the surrogate
    assert res.after["u_max"] <= 10.0 and res.after["settled"]
    assert res.after["t_s"] < res.before["t_s"] - 0.5
    assert res.traces == 1                          # one compilation for all steps


def test_resume_equals_uninterrupted(r_tuner, interrupted_and_resumed):
    full, resumed = interrupted_and_resumed(r_tuner, at=6)
    assert resumed.history == full.history          # bit for bit, every step
    assert resumed.best_step == full.best_step
    np.testing.assert_array_equal(resumed.params["log_r"], full.params["log_r"])
    assert resumed.config == full.config
    assert r_tuner.traces == 1                      # no recompilation per step or per run


def test_resume_of_another_run_is_refused(r_tuner, tmp_path):
    from tuning import _checkpoint

    _checkpoint.save(tmp_path, 1, r_tuner.initial_state(), {"objective": [1.0]}, r_tuner.fingerprint)
    other = tuning.Tuner(jflex.resolve_config(sets=R_ONLY + ["tuning.seed=3"]), steps=20)
    with pytest.raises(ValueError, match="different tuning run"):
        other.run(checkpoint=tmp_path, resume=True, progress=False, evaluate_result=False)


def test_cli_writes_json_and_a_replayable_config(tmp_path, capsys):
    out, toml = tmp_path / "t.json", tmp_path / "t.toml"
    # zero steps: the JSON and config plumbing without another compilation of the step
    assert main(["tune", *sum([["--set", s] for s in SHORT], []), "--steps", "0", "--no-progress",
                 "--json", str(out), "--write-config", str(toml)]) == 0
    import json

    res = json.loads(out.read_text())
    for key in ("Q", "R", "K", "shapers", "history", "before", "after"):
        assert key in res
    assert (tmp_path / "t.png").exists()
    rep = tmp_path / "r.json"
    assert main(["reproduce", "--config", str(toml), "--no-plots", "--json", str(rep)]) == 0
    replay = json.loads(rep.read_text())["table4"]["two_mode"]
    assert replay["t_s"] == pytest.approx(res["after"]["t_s"], rel=1e-9)
    assert replay["u_max"] == pytest.approx(res["after"]["u_max"], rel=1e-9)


@pytest.mark.parametrize("item,expected", [
    ("tuning.learning_rate=-1", "tuning.learning_rate"),
    ('tuning.optimizer="newton"', "tuning.optimizer"),
    ('tuning.case="four_mode"', "tuning.case"),
    ('tuning.tune=["Q", "K"]', "tuning.tune"),
    ("tuning.robust.stiffness_error=1.5", "tuning.robust.stiffness_error"),
    ('tuning.robust.mode="median"', "tuning.robust.mode"),
    ("tuning.t_final=0.0015", "whole number of steps"),
    ("tuning.steps=2.5", "tuning.steps"),
    ("tuning.nonsense=1", "unknown config key 'tuning.nonsense'"),
])
def test_bad_tuning_value_is_one_line(item, expected, cli_error):
    assert expected in cli_error(["tune", "--set", item, "--steps", "1"])


def test_warmup_rises_linearly_then_follows_the_schedule():
    from tuning._tune import make_optimizer

    spec = tuning.tuning_spec(jflex.resolve_config(sets=["tuning.warmup=10", "tuning.learning_rate=0.2"]))
    opt = make_optimizer(spec, 110)
    params = {"p": jax.numpy.zeros(())}
    state = opt.init(params)
    steps = []
    for _ in range(12):   # Adam's first steps are ±lr for a constant gradient: the rate itself
        upd, state = opt.update({"p": jax.numpy.ones(())}, state, params)
        steps.append(-float(upd["p"]))
    np.testing.assert_allclose(steps[:11], 0.2 * np.arange(11) / 10, rtol=1e-6, atol=1e-12)
    assert 0.2 * 0.99 < steps[11] < 0.2    # the cosine decay, just begun


def test_robust_batch_with_the_corners_of_the_box():
    plant = jflex.plant_from_config(jflex.resolve_config())
    b = tuning.perturbed_plants(plant, 5, 0.2, 0.1, seed=0, vertices=True)
    k = np.asarray(b.joint_stiffness) / np.asarray(plant.joint_stiffness)
    m = np.asarray(b.link_masses) / np.asarray(plant.link_masses)
    assert k.shape == m.shape == (5 + 16, 2)
    assert np.all(np.abs(k[:5] - 1) <= 0.2) and np.all(np.abs(m[:5] - 1) <= 0.1)
    corners = {tuple(np.round(np.concatenate([k[i], m[i]]), 12)) for i in range(5, 21)}
    assert corners == {(a, b, c, d) for a in (0.8, 1.2) for b in (0.8, 1.2) for c in (0.9, 1.1) for d in (0.9, 1.1)}
