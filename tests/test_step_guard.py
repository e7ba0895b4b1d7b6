"""The step-size guard: a step far too coarse is reported with its estimated error and a step to
use; the default step and 2.5 ms pass it."""

import json

import numpy as np

import jflex
from jflex.report import _paper
from jflex.runs._step_guard import STEP_TOL, step_error, suggested_step
from jflex.configuration._experiment import design_from_config, experiment, simulate_jit
from jflex.cli import main

CASES = ["unshaped", "one_mode", "two_mode", "three_mode"]


def _cells(cfg, d):
    return {c: jflex.summary(simulate_jit(experiment(cfg, c, d))[0]) for c in CASES}


def test_dt_005_is_warned_with_its_error_and_a_step(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["reproduce", "--no-plots", "--set", "simulation.dt=0.05", "--json", str(out)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(err) == 1 and err[0].startswith("jflex: warning: simulation.dt = 0.05 s is too coarse"), err
    acc = json.loads(out.read_text())["accuracy"]
    assert not acc["ok"] and acc["estimated_error"] > 10 * STEP_TOL and acc["probe_dt"] == 0.025
    assert f"try simulation.dt = {acc['suggested_dt']:g}" in err[0] and acc["suggested_dt"] <= 0.0025
    # the warning is real: the cell named is off the paper's printed value by far more than the
    # guard allows (the converged values are within 25 % of the printed ones, every cell)
    printed = dict(zip(_paper.TABLE4_KEYS, _paper.TABLE4[acc["case"]]))[acc["cell"]]
    coarse = json.loads(out.read_text())["table4"][acc["case"]][acc["cell"]]
    assert abs(coarse - printed) / printed > 1.0


def test_the_default_step_and_2_5_ms_pass_the_guard():
    """Over the first 3 s, to keep the test short (the cells there are within 0.7 % of the 10 s
    ones; the step is what is tested, and the probe runs at the same horizon)."""
    for dt in (0.001, 0.0025):
        cfg = jflex.resolve_config(sets=[f"simulation.dt={dt}", "simulation.t_final=3.0"])
        d = design_from_config(cfg)
        est = step_error(cfg, d, CASES, _cells(cfg, d))
        assert est.ok and est.suggested_dt is None and 0 < est.error < STEP_TOL, (dt, est)


def test_the_suggested_step_divides_the_horizon():
    assert suggested_step(0.05, 3.6, 10.0) == 0.001                # 0.05·√(0.005/3.6) = 1.9 ms
    assert suggested_step(0.005, 0.23, 10.0) == 0.0005
    assert suggested_step(0.01, 0.006, 10.0) == 0.005               # at most dt/2
    h = suggested_step(0.03, 1.0, 0.9)
    assert np.isclose(0.9 / h, round(0.9 / h)) and h <= 0.03 * np.sqrt(STEP_TOL)


def test_a_probe_that_diverges_is_the_finding_and_the_json_is_still_written(tmp_path, monkeypatch, capsys):
    """The probe at dt/2 reported as diverged (the test's stand-in for a loop that only the finer
    step destabilises): one warning line that says so, and the JSON written with the finding."""
    real = jflex.runs._step_guard.summary
    monkeypatch.setattr(jflex.runs._step_guard, "summary", lambda tr: {**real(tr), "diverged": True})
    out = tmp_path / "r.json"
    code = main(["reproduce", "--no-plots", "--set", "simulation.t_final=1.6", "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0
    assert len(err) == 1 and err[0].startswith("jflex: warning:") and "diverges at dt/2" in err[0], err
    assert "far too coarse" in err[0] and "simulation.dt = 0.0001" in err[0], err
    acc = json.loads(out.read_text())["accuracy"]
    assert acc["probe_diverged"] is True and acc["estimated_error"] is None and acc["ok"] is False
    assert acc["suggested_dt"] == 1e-4


def test_a_diverged_probe_suggests_a_tenth_of_the_step():
    assert suggested_step(0.01, float("inf"), 10.0) == 1e-3
    assert suggested_step(0.004, float("inf"), 2.0) == 2.5e-4     # the largest 1, 2, 2.5 or 5 × 10^k up to 4e-4
