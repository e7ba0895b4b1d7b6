"""Issue 28, trust round two: shaper files of JSON numbers only and inside the run's horizon (a
config's [shaper] past it said), the start written back exactly, a non-finite objective said and stopped at, an unsettled tuned
design said, step counts bounded. Short horizons (3.2 s: the paper's two-mode move settles at
2.87 s)."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

import jflex
import tuning
from jflex.cli import main

SHORT = ["simulation.t_final=3.2", "tuning.t_final=3.2"]
SWEEP = ["sweep", "--samples", "2", "--vary", "plant.cart_mass=0.9:1.1", "--set", "simulation.t_final=0.2"]


def _sets(items):
    return sum([["--set", s] for s in items], [])


@pytest.mark.parametrize("content,key,shown", [
    ('{"amplitudes": ["0.5", "0.5"], "times": [0.0, 0.1]}', "amplitudes", '"0.5"'),
    ('{"amplitudes": [0.5, 0.5], "times": [0.0, "0.1"]}', "times", '"0.1"'),
    ('{"amplitudes": [true, 0.0], "times": [0.0, 0.1]}', "amplitudes", "true"),
    ('{"amplitudes": [0.5, 0.5], "times": [false, 0.1]}', "times", "false"),
    ('{"amplitudes": "0.5", "times": [0.0]}', "amplitudes", '"0.5"'),
])
def test_a_shaper_file_of_strings_or_booleans_is_refused(content, key, shown, tmp_path, cli_error):
    path = tmp_path / "s.json"
    path.write_text(content)
    line = cli_error(SWEEP + ["--case", str(path)])
    assert str(path) in line and f"'{key}' holds {shown}" in line and "JSON numbers" in line
    line = cli_error(["tune", "--set", 'tuning.tune=["shaper"]', "--set", f'tuning.shaper.init="{path}"'])
    assert f"tuning.shaper.init = '{path}'" in line and f"'{key}' holds {shown}" in line


@pytest.mark.parametrize("late", [0.2, 0.5, 1e300])
def test_an_impulse_at_or_beyond_the_horizon_is_refused_or_said(late, tmp_path, cli_error):
    path = tmp_path / "late.json"
    path.write_text(json.dumps({"amplitudes": [0.5, 0.5], "times": [0.0, late]}))
    line = cli_error(SWEEP + ["--case", str(path)])
    assert str(path) in line and f"t = {late:.6g} s" in line and "simulation.t_final = 0.2 s" in line
    # the config's [shaper] too (jflex tune warns when it writes one that ends past simulation.t_final)
    line = cli_error(["reproduce", "--no-plots", "--set", "simulation.t_final=0.2", "--set", "shaper.amplitudes=[0.5, 0.5]",
                      "--set", f"shaper.times=[0.0, {late!r}]"])
    assert line.startswith("jflex: error: [shaper]: an impulse at t =") and "simulation.t_final = 0.2 s" in line
    line = cli_error(["tune", "--set", 'tuning.tune=["shaper"]', "--set", f'tuning.shaper.init="{path}"',
                      "--set", "tuning.t_final=0.2", "--set", "tuning.shaper.max_duration=1e301"])
    assert str(path) in line and f"t = {late:.6g} s" in line and "tuning.t_final = 0.2 s" in line


def test_a_shaper_inside_the_horizon_is_accepted(tmp_path, recwarn):
    path = tmp_path / "ok.json"
    # the last impulse one step before the end acts; a zero one beyond it acts on nothing
    path.write_text(json.dumps({"amplitudes": [0.5, 0.5, 0.0], "times": [0.0, 0.199, 5.0]}))
    cfg = jflex.resolve_config(sets=["simulation.t_final=0.2", "shaper.amplitudes=[0.5, 0.5, 0.0]",
                                     "shaper.times=[0.0, 0.199, 5.0]"])
    case = jflex.parse_case(str(path), cfg)
    np.testing.assert_array_equal(np.asarray(case.shaper.times), [0.0, 0.199, 5.0])
    assert not [w for w in recwarn if "shaper" in str(w.message)]


def test_a_tuned_shaper_past_the_replay_horizon_is_said(capsys):
    from tuning.cli import _report_late_shaper

    cfg = jflex.resolve_config(sets=['tuning.tune=["R", "shaper"]', "simulation.t_final=3.2"])
    spec = tuning.tuning_spec(cfg, running=False)
    _report_late_shaper(SimpleNamespace(shaper={"times": [0.0, 3.1]}), cfg, spec)
    assert capsys.readouterr().err == ""
    _report_late_shaper(SimpleNamespace(shaper={"times": [0.0, 3.47]}), cfg, spec)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jflex: warning: the tuned shaper's impulse at t = 3.47 s")
    assert "simulation.t_final = 3.2 s" in err[0] and "tuning.shaper.max_duration" in err[0]


@pytest.fixture(scope="module")
def problem():
    return tuning.make_problem(jflex.resolve_config(sets=SHORT))


def test_the_start_is_written_back_exactly(problem):
    from tuning._tune import tuned_config

    start = tuning.start_params(problem)
    assert tuned_config(problem, start) == problem.cfg      # zeros of Q stay zeros, no round-off
    moved = {**start, "log_q": start["log_q"].at[0].add(0.1)}
    q = tuned_config(problem, moved)["lqr"]["Q"]
    q0 = problem.cfg["lqr"]["Q"]
    assert q[0] == pytest.approx(q0[0] * np.exp(0.1), rel=1e-12)
    assert q[1:] == q0[1:] and q.count(0.0) == q0.count(0.0) > 0   # unmoved entries: the config's own
    assert tuned_config(problem, moved)["lqr"]["R"] == problem.cfg["lqr"]["R"]


def test_a_non_finite_objective_stops_the_run_with_a_warning(tmp_path, capsys):
    out = tmp_path / "t.json"
    # a rate of 1e30 sends the weights to 0 or ∞ in one step: the objective of step 1 is NaN
    rc = main(["tune", *_sets(SHORT + ["tuning.learning_rate=1e30"]), "--steps", "3", "--no-progress",
               "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0 and len(err) == 1, err
    assert err[0].startswith("jflex: warning: the objective became non-finite at step 1 of 3")
    assert "kept step 0" in err[0] and "lower tuning.learning_rate (now 1e+30)" in err[0]
    res = json.loads(out.read_text())
    assert res["stopped"] == {"step": 1, "non_finite": "objective"}
    assert len(res["history"]["objective"]) == 1 and np.isfinite(res["history"]["objective"][0])
    assert res["best_step"] == 0 and res["config"]["lqr"] == jflex.resolve_config(sets=SHORT)["lqr"]


def test_a_start_that_is_not_finite_is_a_failure(capsys):
    from tuning.cli import _report_stop

    spec = tuning.tuning_spec(jflex.resolve_config(), running=False)
    assert _report_stop(SimpleNamespace(stopped=(0, "gradient"), steps=5, best_step=-1), spec) is True
    assert _report_stop(SimpleNamespace(stopped=(2, "gradient"), steps=5, best_step=-1), spec) is False
    assert _report_stop(SimpleNamespace(stopped=None), spec) is False
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "the gradient is not finite at the start (step 0)" in err[0]
    assert err[1].startswith("jflex: warning: the gradient became non-finite at step 2 of 5")
    assert "kept the start" in err[1]


def test_an_unsettled_tuned_design_is_said_in_one_line(capsys):
    # a 1 s horizon: the two-mode move (2.87 s) settles in neither the start nor the tuned design
    rc = main(["tune", *_sets(["simulation.t_final=1.0", "tuning.t_final=1.0"]), "--steps", "0", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1, err
    assert "the tuned design does not settle within the horizon simulation.t_final = 1 s" in err[0]
    assert "raise simulation.t_final" in err[0]


VARY = ["--vary", "plant.cart_mass=0.9:1.1"]


@pytest.mark.parametrize("argv,flag", [
    (["tune", "--steps", "10**30"], "--steps"), (["tune", "--steps", str(10**30)], "--steps"),
    (["tune", "--steps", "-1"], "--steps"), (["sweep", "--samples", str(10**30), *VARY], "--samples"),
    (["sweep", "--grid", str(2**63), *VARY], "--grid"), (["sweep", "--samples", "2", "--chunk", str(2**63), *VARY], "--chunk"),
])
def test_step_and_sample_counts_are_bounded(argv, flag, capsys):
    with pytest.raises(SystemExit) as e:        # argparse's type refuses it, before anything runs
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1, err
    assert err[0].startswith(f"jflex: error: argument {flag}: ")
