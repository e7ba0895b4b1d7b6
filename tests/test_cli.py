"""The command line and config boundary: bad input is one line on stderr and exit 2."""

import json
import os
import subprocess
import sys

import pytest

import jflex
from jflex.cli import main

BAD_SETS = [
    ("plant.cart_mass=0", "plant.cart_mass"),
    ("plant.link_lengths=[1.0, -1.0]", "plant.link_lengths"),
    ("plant.joint_stiffness=[-1.0, 500.0]", "plant.joint_stiffness"),
    ("lqr.Q=[1, 2, 3]", "lqr.Q"),
    ("lqr.Q=[[1,2,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,1,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1]]", "symmetric"),
    ("lqr.Q=[1, -1, 0, 0, 0, 0]", "semi-definite"),
    ("lqr.R=0", "lqr.R"),
    ("lqr.R=-3", "positive definite"),
    ('observer.poles=["-20", "-22+60j"]', "observer.poles"),
    ('observer.poles=["-20", "-22+60j", "-22-61j", "-60+69j", "-60-69j"]', "conjugation"),
    ("plant.nonsense=3", "unknown config key 'plant.nonsense'"),
    ("simulation.t_final=-1", "simulation.t_final"),
    ("simulation.dt=0.003", "whole number of steps"),
    ("noequals", "malformed"),
    ("plant.gravity=nine", "TOML literal"),
]


@pytest.mark.parametrize("item,expected", BAD_SETS)
def test_bad_config_is_refused_by_the_library(item, expected):
    with pytest.raises(ValueError, match=expected.replace("[", r"\[").replace("(", r"\(")):
        jflex.design_from_config(jflex.resolve_config(sets=[item]))


def test_unstabilisable_plant_is_refused():
    # a cart-pole's modes are always reachable through the mass coupling, so test the check on
    # an (A, B) pair with an unstable mode that the input cannot move
    import numpy as np

    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ValueError, match="not stabilisable"):
        jflex.check_stabilisable(A, B)


def _run(*args):
    env = dict(os.environ, JFLEX_CACHE_DIR="off")       # no compilation cache in the user's home
    return subprocess.run([sys.executable, "-m", "jflex.cli", *args], capture_output=True, text=True, env=env)


@pytest.mark.parametrize("args", [["reproduce", "--set", "plant.cart_mass=-1"],
                                  ["reproduce", "--set", "bogus"],
                                  ["reproduce", "--config", "/nonexistent.toml"],
                                  ["reproduce", "--frobnicate"]])
def test_cli_bad_input_is_one_line_and_exit_2(args):
    r = _run(*args)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("jflex: error:"), r.stderr
    assert "Traceback" not in r.stderr


def test_reproduce_writes_the_json_schema(tmp_path, capsys):
    out = tmp_path / "out.json"
    code = main(["reproduce", "--no-plots", "--json", str(out), "--set", "simulation.t_final=0.5"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "TABLE III" in printed and "TABLE IV" in printed
    # the paper's values as numbers (not "(1)"), and no negative zero anywhere
    assert "(1.0000)" in printed and "(10.0000)" in printed and "(1)" not in printed
    assert "-0.000" not in printed and "−0.000" not in printed
    res = json.loads(out.read_text())
    for key in ("config", "open_loop_eigs", "closed_loop_eigs", "ctrb_rank", "obsv_rank", "lqr_gain",
                "observer_gain", "shapers", "table4", "margins", "accuracy"):
        assert key in res
    for loop in ("observer", "state_feedback"):
        assert {"gain_margin_db", "phase_margin_deg", "delay_margin_s", "disk_margin"} <= set(res["margins"][loop])
    assert res["ctrb_rank"] == 6 and res["obsv_rank"] == 6
    assert len(res["shapers"]) == 3 and res["shapers"][0]["omega_n"] < res["shapers"][1]["omega_n"]
    assert set(res["table4"]) == {"unshaped", "one_mode", "two_mode", "three_mode"}
    for case in res["table4"].values():
        for key in ("x_max", "theta1_max_deg", "theta2_max_deg", "dx_max", "dtheta1_max", "dtheta2_max", "u_max"):
            assert isinstance(case[key], float)
    assert res["config"]["simulation"]["t_final"] == 0.5


def test_config_file_and_set_override(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[plant]\ngravity = 9.81\n[lqr]\nR = 10\n")
    cfg = jflex.resolve_config(f, ["lqr.R=20"])
    assert cfg["plant"]["gravity"] == 9.81 and cfg["lqr"]["R"] == 20
    assert cfg["simulation"] == jflex.DEFAULTS["simulation"]        # untouched sections stay default
    text = jflex.to_toml(cfg)
    g = tmp_path / "round.toml"
    g.write_text(text)
    assert jflex.resolve_config(g) == cfg


def test_tuning_plugs_its_section_and_command_into_jflex():
    """[tuning] and `jflex tune` reach jflex through entry points, not imports."""
    from tuning._spec import DEFAULTS as TUNING

    assert "tuning" not in jflex.DEFAULTS and jflex.config_defaults()["tuning"] == TUNING
    assert jflex.resolve_config(sets=["tuning.steps=3"])["tuning"]["steps"] == 3
    assert "tune" in {c.name for c in jflex.cli._main.commands()}


def test_every_section_is_checked_by_one_mechanism(monkeypatch):
    """jflex's own sections are `Section`s like a plug-in's: `config_defaults` is made of their
    defaults, and `validate_config` reaches each section only through its ``validate``. A section
    whose check is swapped for one that refuses everything refuses a default config."""
    from jflex.configuration import _config
    from jflex.schema import Section

    own = _config.own_sections()
    assert [s.name for s in own] == list(jflex.DEFAULTS) and all(isinstance(s, Section) for s in own)
    assert {s.name: s.defaults for s in own} == {k: v for k, v in jflex.config_defaults().items() if k != "tuning"}
    cfg = jflex.config_defaults()
    for name in jflex.DEFAULTS:
        def refusing(designs=True, name=name):
            return [s._replace(validate=_refuse(s.name)) if s.name == name else s for s in own]
        monkeypatch.setattr(_config, "own_sections", refusing)
        with pytest.raises(ValueError, match=f"^refused {name}$"):
            _config.validate_config(cfg)
    monkeypatch.undo()
    _config.validate_config(cfg)


def _refuse(name):
    def check(cfg):
        raise ValueError(f"refused {name}")
    return check



def test_a_closed_pipe_ends_quietly():
    """``jflex shaper … | true``: the reader is gone before the first write; no traceback, no
    'Exception ignored' at exit, the SIGPIPE status 141."""
    import subprocess
    import sys

    cmd = f'"{sys.executable}" -c "import sys; from jflex.cli import entry; sys.exit(entry())" shaper zv --omega-n 2'
    env = dict(os.environ, JFLEX_CACHE_DIR="off")       # no compilation cache in the user's home
    r = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd} | true; echo $?"], capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.stderr == "" and r.stdout.strip() == "141"
    r = subprocess.run(["bash", "-c", f"{cmd} > /dev/null; echo $?"], capture_output=True, text=True, timeout=120,
                       env=env)
    assert r.stdout.strip() == "0" and r.stderr == ""      # an open output: the ordinary status


def test_the_compilation_cache_folder(tmp_path, monkeypatch):
    """``JFLEX_CACHE_DIR`` picks the folder of the console script's persistent compilation
    cache, ``off`` disables it; a compiled program lands there (checked in a fresh process, so
    this session's JAX settings stay as they are)."""
    import subprocess
    import sys

    from jflex.runs._compile_cache import ENV, cache_dir

    monkeypatch.setenv(ENV, "off")
    assert cache_dir() is None
    monkeypatch.setenv(ENV, "OFF ")
    assert cache_dir() is None
    monkeypatch.setenv(ENV, str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv(ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "jflex" / "xla"
    code = ("import os, jax, jflex.runs._compile_cache as c; c.MIN_COMPILE_S = 0; d = c.use_compilation_cache(); "
            "jax.jit(lambda x: x * 2.0)(1.0).block_until_ready(); print(d, len(os.listdir(d)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, **{ENV: str(tmp_path / "c")}))
    d, n = out.stdout.split()
    assert d == str(tmp_path / "c") and int(n) >= 1, out.stderr[-1000:]


def test_fixed_never_prints_a_negative_zero():
    from jflex.report._report import fixed

    assert fixed(-1e-9, 3) == "0.000" and fixed(-0.0, 2) == "0.00" and fixed(-0.0006, 3) == "-0.001"
    assert fixed(1.0, 4, 9) == "   1.0000" and fixed(-2.5, 1) == "-2.5"
