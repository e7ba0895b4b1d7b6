"""Trust, round three: one test per class of wrong refusal, leaked line or drop-in edge, each
written against the mechanism that lets the class through."""

import os
import subprocess
import sys

import control
import jax
import numpy as np
import pytest

import jflex
import jflex.python_control as jpc
from jflex.report._report import fixed, margin_line
from jflex.cli import main


def _one_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("jflex: error:"), err
    return err[0]


# 1. validation per command: a section the command does not use does not refuse it
def test_a_dt_that_does_not_divide_tuning_t_final_is_refused_by_tune_alone(capsys):
    sets = ["--set", "simulation.dt=0.0015", "--set", "simulation.t_final=9.0"]
    assert main(["modes", *sets]) == 0
    capsys.readouterr()
    assert main(["tune", *sets, "--set", "tuning.steps=1"]) == 2
    line = _one_line(capsys)
    assert "tuning.t_final = 5.0" in line and "simulation.dt = 0.0015" in line


# every check that [tuning] makes of the rest of the config, or of a file, is tune's alone: each
# of these refuses tune, and no other command (all of them together, in one run of each); the
# section's own values (a type, a range, a distribution without its file) every command checks
TUNING_ONLY = [
    (["tuning.tune=[\"Q\", \"compensation\"]"], "controller.friction_compensation"),
    (["tuning.tune=[\"Q\", \"integral\"]"], "lqr.integral"),
    (["tuning.robust.distribution=\"identified\"", "tuning.robust.identified=\"missing.json\""], "missing.json"),
    (["tuning.tune=[\"shaper\"]", "tuning.shaper.init=\"missing.json\""], "missing.json"),
    (["tuning.t_final=1.0", "simulation.dt=0.0015", "simulation.t_final=0.9"], "tuning.t_final"),
    (["tuning.robust.vertices=true", "plant.beam={length=2.0, EI=10.0, rho_A=0.05, n_links=5}",
      "lqr.Q=\"auto\"", "observer.poles=\"auto\""], "tuning.robust.vertices"),
]


def _sets(items):
    return [a for item in items for a in ("--set", item)]


@pytest.mark.parametrize("items, names", TUNING_ONLY, ids=[" ".join(i) for i, _ in TUNING_ONLY])
def test_what_tuning_asks_of_the_config_refuses_tune_alone(items, names, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", *_sets(items), "--set", "tuning.steps=1", "--no-progress"]) == 2
    assert names in _one_line(capsys)
    assert main(["modes", *_sets(items)]) == 0, capsys.readouterr().err


def test_no_command_but_tune_reads_what_tuning_asks(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    every = _sets(["tuning.tune=[\"shaper\", \"compensation\", \"integral\"]",
                   "tuning.robust.distribution=\"identified\"", "tuning.robust.identified=\"missing.json\"",
                   "tuning.shaper.init=\"missing.json\"", "tuning.t_final=1.0", "simulation.dt=0.0015",
                   "simulation.t_final=0.9"])
    for argv in (["reproduce", "--no-plots", "--no-step-check"],
                 ["sweep", "--samples", "2", "--vary", "plant.cart_mass=0.9:1.1", "--no-progress"]):
        assert main([*argv, *every]) == 0, capsys.readouterr().err
        capsys.readouterr()


# 2. one formatter for missing values
def test_a_missing_value_prints_as_a_dash_in_every_table():
    assert fixed(None, 3, 6) == "     —" and fixed(float("nan"), 2) == "—" and fixed(-0.0001, 2) == "0.00"
    r = {"gain_margin_db": float("inf"), "phase_margin_deg": None, "crossover_rad_s": None, "delay_margin_s": None,
         "disk_margin": 0.5}
    line = margin_line("observer-based", r)
    assert "— rad/s" in line and "delay — ms" in line


# 4. bad values accepted or ignored
def test_a_scalar_shaper_is_refused(capsys):
    assert main(["modes", "--set", "shaper.amplitudes=0", "--set", "shaper.times=[]"]) == 2
    assert "shaper.amplitudes = 0" in _one_line(capsys)


def test_a_set_of_a_key_the_identified_file_draws_is_refused(tmp_path, capsys):
    assert main(["sweep", "--identified", "docs/identify/identified.json", "--set", "plant.cart_coulomb=0.3",
                 "--samples", "4", "--json", str(tmp_path / "s.json")]) == 2
    line = _one_line(capsys)
    assert "--set plant.cart_coulomb=0.3" in line and "--identified" in line
    assert not (tmp_path / "s.json").exists()


def test_animate_writes_the_json_it_is_given(tmp_path, capsys):
    out = tmp_path / "a.json"
    assert main(["animate", "--set", "simulation.t_final=0.2", "--fps", "10", "--out", str(tmp_path / "a.gif"),
                 "--json", str(out)]) == 0
    import json

    data = json.loads(out.read_text())
    assert data["jflex_version"] == jflex.__version__ and data["frames"] >= 2 and data["diverged"] is False


# 6. the robust shaper designed in normalised frequency
def test_the_robust_shaper_is_the_same_at_any_frequency_scale():
    small = jflex.shaping.shortest_shaper([(3.0, 0.0)], [(0.9, 1.1)], starts=8, iters=200)
    huge = jflex.shaping.shortest_shaper([(3e9, 0.0)], [(0.9, 1.1)], starts=8, iters=200)
    np.testing.assert_array_equal(np.asarray(huge.shaper.amplitudes), np.asarray(small.shaper.amplitudes))
    np.testing.assert_allclose(np.asarray(huge.shaper.times) * 1e9, np.asarray(small.shaper.times), rtol=1e-12)
    assert huge.max_vibration_in_band == small.max_vibration_in_band


# 7. words that say what is wrong
def test_a_file_name_that_is_not_utf8_is_called_so(tmp_path, capsys):
    name = os.fsdecode(bytes(tmp_path) + b"/a\xff.json")
    assert main(["modes", "--json", name]) == 2
    line = _one_line(capsys)
    assert "not UTF-8" in line and "control character" not in line


# 8. the environment checked at the boundary
def test_an_unknown_xla_flag_is_one_line_naming_xla_flags():
    env = dict(os.environ, XLA_FLAGS="--xla_no_such_flag")
    r = subprocess.run([sys.executable, "-m", "jflex.cli", "modes"], env=env, capture_output=True, text=True,
                       timeout=300)
    err = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert err[0].startswith("jflex: error: XLA_FLAGS=") and "--xla_no_such_flag" in err[0]


# 9. the drop-in at its edges: python-control's answer, or a clean exception
A2, B2 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])


@pytest.mark.parametrize("call", [
    lambda m: m.margin(control.tf([2], [1])),
    lambda m: m.stability_margins(control.tf([0], [1, 1])),
    lambda m: m.stability_margins(3),
    lambda m: m.stability_margins(control.tf([1, 2, 3], [1, 1])),
    lambda m: m.stability_margins(control.tf([1, 2, 3], [1, 1]), returnall=True),
], ids=["margin-static-gain", "margins-zero", "margins-number", "margins-improper", "margins-improper-all"])
def test_the_drop_in_answers_as_python_control_at_its_edges(call):
    import control.margins

    ours, theirs = call(jpc), call(control.margins)
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        np.testing.assert_allclose(np.atleast_1d(np.asarray(a, dtype=float)), np.atleast_1d(np.asarray(b, dtype=float)),
                                   rtol=1e-9)


@pytest.mark.parametrize("call, words", [
    (lambda: jpc.lqr(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), np.eye(1)), "at least one state"),
    (lambda: jax.jit(lambda p: jpc.place(A2, B2, p))(np.array([-1.0, -2.0, -3.0])), "maximum number of poles is 2"),
    (lambda: jpc.disk_margins(control.tf([1], [1, 1]), np.array([0.1, np.nan, 1.0])), "not finite"),
], ids=["lqr-0x0", "jit-place-too-many-poles", "disk-margins-nan"])
def test_the_drop_in_raises_a_clean_value_error_where_python_control_fails(call, words, capfd):
    with pytest.raises(ValueError, match=words):
        call()
    assert "DGGES" not in capfd.readouterr().out


# 3. one line, not two: a tune whose sampled loop is unstable
def test_a_tune_at_an_unstable_sample_period_says_so_in_one_line(capsys):
    code = main(["tune", "--set", "controller.sample_period=0.05", "--set", "tuning.steps=2",
                 "--set", "tuning.t_final=1.0", "--set", "simulation.t_final=3.0", "--no-progress"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 1 and len(err) == 1, err
    assert "sampled loop is unstable at controller.sample_period = 0.05 s" in err[0]


# 2 and 7. the printed report of a 4-link beam: the paper's missing entries a dash, never nan;
# Table I the beam's links, not the paper's defaults; "auto" poles as the word
BEAM = "plant.beam={length=2.0, EI=10.0, rho_A=0.05, n_links=%d}"


def test_the_report_of_a_beam_says_what_was_used_and_dashes_what_the_paper_lacks(tmp_path, capsys):
    assert main(["reproduce", "--set", BEAM % 4, "--set", 'lqr.Q="auto"', "--set", 'observer.poles="auto"',
                 "--set", "simulation.t_final=1.0", "--no-plots", "--no-step-check", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out.lower()
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.strip().startswith(("K[", "L["))}
    assert rows["K[9]"][1:] == ["—", "—"] and rows["L[6]"][1:] == ["—"]
    masses = next(line for line in out.splitlines() if "Link masses" in line)
    assert masses.split("]")[0].count(",") == 3, masses        # four links used, beside the paper's two
    assert "observer poles = auto" in out


# 3. the LQR refusal of a 20-link beam at 1 ms is one line: SciPy's warning of its candidate
# solvers does not leak beside it (read at the file descriptors)
def test_an_lqr_refusal_of_a_20_link_beam_is_one_line(capfd):
    assert main(["reproduce", "--set", BEAM % 20, "--set", 'lqr.Q="auto"', "--set", 'observer.poles="auto"',
                 "--set", "simulation.dt=0.001", "--no-plots"]) == 2
    out, err = capfd.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert out == "" and len(lines) == 1 and lines[0].startswith("jflex: error: lqr: no solver met the checks"), err
