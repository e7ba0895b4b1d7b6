"""Bad and extreme input, table-driven: every case is refused with exit status 2 and one line
on stderr that names the key, flag or file, with no traceback, nothing created or modified in
the working folder, and within 5 s. The cases run in-process (`jflex.cli.main`), each in a
fresh folder holding the input files below."""

import time

import pytest

from jflex.cli import main

BIG = 100_000_000_000


def files(d):
    """The input files the cases refer to, as ``{name}`` in their arguments."""
    (d / "folder").mkdir()
    (d / "file.txt").write_text("not a folder\n")
    (d / "bad.toml").write_text("[plant\ncart_mass = 1\n")
    (d / "latin1.toml").write_bytes("# caf\xe9\n[plant]\ncart_mass = 1.0\n".encode("latin-1"))
    (d / "unknown.toml").write_text("[plant]\ncolour = 'red'\n")
    (d / "mistyped.toml").write_text("plant = 3\n")
    (d / "negative.toml").write_text("[plant]\ncart_mass = -1.0\n")
    (d / "inf_time.json").write_text('{"amplitudes": [0.5, 0.5], "times": [0.0, Infinity]}')
    (d / "nan_amp.json").write_text('{"amplitudes": [NaN, 1.0], "times": [0.0, 0.1]}')
    (d / "neg_amp.json").write_text('{"amplitudes": [-0.5, 1.5], "times": [0.0, 0.1]}')
    (d / "sum.json").write_text('{"amplitudes": [0.5, 0.6], "times": [0.0, 0.1]}')
    (d / "unequal.json").write_text('{"amplitudes": [1.0], "times": [0.0, 0.1]}')
    (d / "malformed.json").write_text('{"amplitudes": [1.0], ')
    (d / "list.json").write_text("[1, 2, 3]")
    (d / "latin1.json").write_bytes('{"amplitudes": [1.0], "times": [0.0], "n": "\xe9"}'.encode("latin-1"))
    (d / "empty.json").write_text("")
    (d / "good.json").write_text('{"amplitudes": [1.0], "times": [0.0]}')


def S(*items):
    """``reproduce --no-plots`` with ``--set`` items."""
    out = ["reproduce", "--no-plots"]
    for it in items:
        out += ["--set", it]
    return out


def SW(*extra):
    return ["sweep", "--samples", "4", "--vary", "plant.cart_mass=0.9:1.1", *extra]


def V(item):
    return ["sweep", "--samples", "4", "--vary", item]


CONFIG = [
    # plant
    (S("plant.cart_mass=-1"), "plant.cart_mass"), (S("plant.cart_mass=0"), "plant.cart_mass"),
    (S("plant.cart_mass=nan"), "plant.cart_mass"), (S("plant.cart_mass=inf"), "plant.cart_mass"),
    (S("plant.cart_mass=-inf"), "plant.cart_mass"), (S('plant.cart_mass="a"'), "plant.cart_mass"),
    (S("plant.cart_mass=true"), "plant.cart_mass"), (S("plant.cart_mass=[1.0, 2.0]"), "plant.cart_mass"),
    (S("plant.link_masses=[-0.05, 0.05]"), "plant.link_masses"), (S("plant.link_masses=[0.05]"), "link_masses"),
    (S("plant.link_masses=[nan, 0.05]"), "plant.link_masses"), (S("plant.link_masses=[]"), "link_masses"),
    (S('plant.link_masses="x"'), "plant.link_masses"), (S("plant.link_masses=[0.05, inf]"), "plant.link_masses"),
    (S("plant.link_lengths=[0.0, 1.0]"), "plant.link_lengths"), (S("plant.link_lengths=[1.0, -1.0]"), "plant.link_lengths"),
    (S("plant.link_lengths=[1.0, nan]"), "plant.link_lengths"), (S("plant.joint_stiffness=[-5.0, 500.0]"), "plant.joint_stiffness"),
    (S("plant.joint_stiffness=[5.0, inf]"), "plant.joint_stiffness"), (S("plant.joint_stiffness=[5.0]"), "joint_stiffness"),
    (S("plant.gravity=-9.8"), "plant.gravity"), (S("plant.gravity=nan"), "plant.gravity"),
    (S("plant.gravity=inf"), "plant.gravity"), (S('plant.gravity="g"'), "plant.gravity"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=0}"), "plant.beam.n_links"),
    (S(f"plant.beam={{length=2.0, EI=5.0, rho_A=0.05, n_links={BIG}}}"), "plant.beam.n_links"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=2.5}"), "plant.beam.n_links"),
    (S("plant.beam={length=2.0, EI=0.0, rho_A=0.05, n_links=4}"), "plant.beam.EI"),
    (S("plant.beam={length=2.0, EI=nan, rho_A=0.05, n_links=4}"), "plant.beam.EI"),
    (S("plant.beam={length=inf, EI=5.0, rho_A=0.05, n_links=4}"), "plant.beam.length"),
    (S("plant.beam={length=2.0, EI=5.0, n_links=4}"), "rho_A"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=4, colour=1}"), "plant.beam.colour"),
    (S("plant.beam=3"), "plant.beam"),
    # lqr
    (S("lqr.Q=[1.0, 2.0, 3.0]"), "lqr.Q"), (S("lqr.Q=[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]"), "lqr.Q"),
    (S("lqr.Q=[nan, 0.0, 0.0, 0.0, 0.0, 0.0]"), "lqr.Q"), (S('lqr.Q="automatic"'), "lqr.Q"),
    (S("lqr.Q=[[1.0, 2.0], [3.0, 4.0]]"), "lqr.Q"), (S("lqr.R=0"), "lqr.R"), (S("lqr.R=-1"), "lqr.R"),
    (S('lqr.Q=["a", 1, 1, 1, 1, 1]'), "lqr.Q"), (S("lqr.Q=[[1.0, 2.0], [3.0]]"), "lqr.Q"), (S("lqr.Q=[true, 1, 1, 1, 1, 1]"), "lqr.Q"),
    (S("lqr.R=nan"), "lqr.R"), (S("lqr.R=inf"), "lqr.R"), (S("lqr.R=[1.0, 2.0]"), "lqr.R"), (S('lqr.R="x"'), "lqr.R"),
    # observer
    (S("observer.poles=[]"), "observer.poles"), (S('observer.poles=["-20"]'), "observer.poles"),
    (S('observer.poles=["a", "b", "c", "d", "e"]'), "observer.poles"), (S("observer.poles=[1, 2, 3, 4, 5]"), "observer.poles"),
    (S('observer.poles="manual"'), "observer.poles"), (S('observer.poles=["-20", "-22+60j", "-22+60j", "-60", "-61"]'), "observer.poles"),
    (S("observer.poles=3"), "observer.poles"), (S("observer.poles=[true, -1, -2, -3, -4]"), "observer.poles"),
    # simulation
    (S("simulation.t_final=0"), "simulation.t_final"), (S("simulation.t_final=-1"), "simulation.t_final"),
    (S("simulation.t_final=inf"), "simulation.t_final"), (S("simulation.t_final=nan"), "simulation.t_final"),
    (S("simulation.t_final=1e308"), "simulation.t_final"), (S('simulation.t_final="10"'), "simulation.t_final"),
    (S("simulation.dt=0"), "simulation.dt"), (S("simulation.dt=-1"), "simulation.dt"), (S("simulation.dt=nan"), "simulation.dt"),
    (S("simulation.dt=1e-308"), "simulation.dt"), (S("simulation.dt=20"), "simulation.dt"), (S("simulation.dt=0.0003"), "simulation.dt"),
    (S("simulation.dt=1e-9"), "simulation.dt"), (S("simulation.t_final=1e6"), "reproduce"),
    (S("simulation.move=nan"), "simulation.move"), (S("simulation.move=inf"), "simulation.move"),
    (S("simulation.saturation=-1"), "simulation.saturation"), (S("simulation.saturation=nan"), "simulation.saturation"),
    (S("simulation.saturation=inf"), "simulation.saturation"), (S("simulation.noise_std=-1"), "simulation.noise_std"),
    (S("simulation.noise_std=nan"), "simulation.noise_std"), (S("simulation.noise_seed=-1"), "simulation.noise_seed"),
    (S("simulation.noise_seed=2.5"), "simulation.noise_seed"), (S('simulation.noise_seed="x"'), "simulation.noise_seed"),
    (S("simulation.initial_angles=[0.1]"), "simulation.initial_angles"),
    (S("simulation.initial_angles=[nan, 0.0]"), "simulation.initial_angles"), (S('simulation.initial_angles="x"'), "simulation.initial_angles"),
    (S("simulation.settle_x_tol=-1"), "simulation.settle_x_tol"), (S("simulation.settle_x_tol=nan"), "simulation.settle_x_tol"),
    (S("simulation.settle_theta_tol_deg=-1"), "simulation.settle_theta_tol_deg"),
    (S("simulation.bound=0"), "simulation.bound"), (S("simulation.bound=-1"), "simulation.bound"),
    (S("simulation.bound=nan"), "simulation.bound"), (S("simulation.bound=inf"), "simulation.bound"),
    # [shaper]
    (S("shaper.amplitudes=[0.5, 0.6]", "shaper.times=[0.0, 0.1]"), "[shaper]"),
    (S("shaper.amplitudes=[-0.5, 1.5]", "shaper.times=[0.0, 0.1]"), "[shaper]"),
    (S("shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, inf]"), "[shaper]"),
    (S("shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, nan]"), "[shaper]"),
    (S("shaper.amplitudes=[1.0]", "shaper.times=[0.0, 0.1]"), "[shaper]"),
    (S('shaper.amplitudes="a"', "shaper.times=[0.0]"), "shaper.amplitudes"),
    # unknown keys and types
    (S("plant.colour=1"), "plant.colour"), (S("simulation.foo=1"), "simulation.foo"), (S("foo.bar=1"), "foo"),
    (S("plant=1"), "plant"), (S("simulation=3"), "simulation"),
    # [tuning], through jflex tune
    (["tune", "--set", "tuning.steps=-1"], "tuning.steps"), (["tune", "--set", "tuning.learning_rate=0"], "tuning.learning_rate"),
    (["tune", "--set", "tuning.learning_rate=nan"], "tuning.learning_rate"), (["tune", "--set", 'tuning.optimizer="sgd2"'], "tuning.optimizer"),
    (["tune", "--set", "tuning.t_final=1e308"], "tuning.t_final"), (["tune", "--set", "tuning.t_final=0.0005"], "tuning.t_final"),
    (["tune", "--set", 'tuning.tune=["K"]'], "tuning.tune"), (["tune", "--set", "tuning.tune=[]"], "tuning.tune"),
    (["tune", "--set", "tuning.seed=-1"], "tuning.seed"), (["tune", "--set", "tuning.u_max=inf"], "tuning.u_max"),
    (["tune", "--set", "tuning.robust.samples=0"], "tuning.robust.samples"),
    (["tune", "--set", "tuning.robust.stiffness_error=1.0"], "tuning.robust.stiffness_error"),
    (["tune", "--set", 'tuning.robust.mode="best"'], "tuning.robust.mode"),
    (["tune", "--set", "tuning.shaper.impulses=1"], "tuning.shaper.impulses"),
    (["tune", "--set", 'tuning.shaper.init="{d}/missing.json"', "--set", 'tuning.tune=["shaper"]'], "missing.json"),
    # the digital controller
    (S("controller.sample_period=-0.001"), "controller.sample_period"), (S("controller.sample_period=nan"), "controller.sample_period"),
    (S("controller.sample_period=inf"), "controller.sample_period"), (S('controller.sample_period="5ms"'), "controller.sample_period"),
    (S("controller.sample_period=0.0005"), "controller.sample_period"), (S("controller.sample_period=0.0025"), "controller.sample_period"),
    (S("controller.sample_period=0.005", "controller.delay=0.006"), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.delay=-0.001"), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.delay=nan"), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.delay=0.0015"), "controller.delay"),
    (S("controller.delay=0.001"), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.encoder_resolution=-1e-5"), "controller.encoder_resolution"),
    (S("controller.sample_period=0.005", "controller.encoder_resolution=inf"), "controller.encoder_resolution"),
    (S("controller.encoder_resolution=1e-5"), "controller.encoder_resolution"), (S("controller.rate=100"), "controller.rate"),
]

SET_SYNTAX = [
    (["reproduce", "--set", "bogus"], "bogus"), (["reproduce", "--set", "=1"], "=1"), (["reproduce", "--set", "plant.=1"], "plant.=1"),
    (["reproduce", "--set", ".x=1"], ".x=1"), (["reproduce", "--set", "plant.gravity="], "plant.gravity="),
    (["reproduce", "--set", "plant.gravity=nine"], "plant.gravity=nine"), (["reproduce", "--set", "plant..gravity=1"], "plant..gravity"),
    (["reproduce", "--set", "plant.gravity=[1,"], "plant.gravity=[1,"), (["reproduce", "--set", "simulation.noise_seed=18446744073709551616"], "noise_seed"),
]

VARY = [
    (V("plant.cart_mass"), "plant.cart_mass"), (V("plant.cart_mass=1"), "plant.cart_mass=1"), (V("plant.cart_mass=a:b"), "plant.cart_mass"),
    (V("plant.cart_mass=2:1"), "plant.cart_mass"), (V("plant.cart_mass=-1:1"), "plant.cart_mass"), (V("plant.gravity=-10:-9"), "plant.gravity"),
    (V("plant.link_masses=0.04:0.06"), "plant.link_masses"), (V("plant.link_masses[5]=0.04:0.06"), "plant.link_masses[5]"),
    (V("plant.cart_mass[0]=1:2"), "plant.cart_mass[0]"), (V("plant.colour=1:2"), "plant.colour"), (V("plant.cart_mass=nan:1"), "plant.cart_mass"),
    (V("plant.cart_mass=1:inf"), "plant.cart_mass"), (V("plant.joint_stiffness[0]=-5:5"), "plant.joint_stiffness[0]"),
    (V("plant.cart_mass=-200%:+20%"), "plant.cart_mass"), (V("lqr.R=1:2"), "lqr.R"),
    (V("controller.sample_period=0:0.01"), "controller.sample_period"), (V("controller.sample_period=0.0001:0.01"), "controller.sample_period"),
    (V("controller.sample_period=0.01:nan"), "controller.sample_period"), (V("controller.delay=0:0.001"), "controller.delay"),
    (V("controller.colour=1:2"), "controller.colour"), (V("controller.sample_period[0]=0.001:0.01"), "controller.sample_period"),
    (["sweep", "--samples", "4", "--set", "controller.sample_period=0.005", "--vary", "controller.delay=0:0.01"], "controller.delay"),
    (["sweep", "--samples", "4", "--vary", "controller.sample_period=0.002:0.01", "--vary", "controller.delay=0:0.005"], "controller.delay"),
    (["sweep", "--samples", "4", "--set", "controller.sample_period=0.005", "--vary", "controller.encoder_resolution=-1:1"], "controller.encoder_resolution"),
    (["sweep", "--samples", "4", "--vary", "plant.cart_mass=1:2", "--vary", "plant.cart_mass=1:3"], "plant.cart_mass"),
    (["sweep", "--samples", "4"], "vary"),
]

FLAGS = [
    (["sweep", "--samples", "0", "--vary", "plant.cart_mass=1:2"], "--samples"), (["sweep", "--samples", "-5", "--vary", "plant.cart_mass=1:2"], "--samples"),
    (["sweep", "--samples", "x", "--vary", "plant.cart_mass=1:2"], "--samples"), (["sweep", "--samples", "1e3", "--vary", "plant.cart_mass=1:2"], "--samples"),
    (["sweep", "--grid", "0", "--vary", "plant.cart_mass=1:2"], "--grid"),
    (["sweep", "--samples", "4", "--grid", "4", "--vary", "plant.cart_mass=1:2"], "--grid"),
    (["sweep", "--vary", "plant.cart_mass=1:2"], "--samples"),
    (SW("--seed", "-1"), "--seed"), (SW("--seed", "18446744073709551616"), "--seed"), (SW("--seed", "x"), "--seed"),
    (SW("--chunk", "0"), "--chunk"), (SW("--metric", "bogus"), "--metric"), (SW("--case", "bogus"), "bogus"),
    (SW("--case", "tuned"), "[shaper]"), (SW("--resume"), "resume"), (SW("--redesign", "--case", "{d}/good.json"), "redesign"),
    (["sweep", "--samples", str(10**12), "--vary", "plant.cart_mass=1:2"], "sweep"),
    (["sweep", "--grid", "1000000", "--vary", "plant.cart_mass=1:2", "--vary", "plant.gravity=9:10", "--vary", "plant.link_masses[0]=0.04:0.06"], "sweep"),
    (["reproduce", "--frobnicate"], "--frobnicate"), (["tune", "--steps", "-1"], "--steps"), (["tune", "--steps", "x"], "--steps"),
    (["tune", "--seed", "-1"], "--seed"), (["tune", "--resume"], "resume"),
    (["shaper", "bogus"], "bogus"), (["shaper", "zv"], "--omega-n"), (["shaper", "zv", "--omega-n", "-1"], "--omega-n"),
    (["shaper", "zv", "--omega-n", "nan"], "--omega-n"), (["shaper", "zv", "--omega-n", "inf"], "--omega-n"),
    (["shaper", "zv", "--omega-n", "1e308"], "--omega-n"),
    (["shaper", "zv", "--omega-n", "5", "--zeta", "1"], "--zeta"), (["shaper", "zv", "--omega-n", "5", "--zeta", "-0.1"], "--zeta"),
    (["shaper", "zv", "--omega-n", "5", "--zeta", "nan"], "--zeta"), (["shaper", "ei", "--omega-n", "5", "--vtol", "0"], "--vtol"),
    (["shaper", "robust"], "--mode"), (["shaper", "robust", "--mode", "5,0", "--band", "2:1"], "--band"),
    (["shaper", "robust", "--mode", "5,0", "--band", "x"], "--band"), (["shaper", "robust", "--mode", "5", "--band", "0.9:1.1"], "--mode"),
    (["shaper", "robust", "--mode", "5,0"], "--band"), (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--starts", "0"], "--starts"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--seed", "-1"], "--seed"),
    (["shaper", "robust", "--mode", "-5,0", "--band", "0.9:1.1"], "--mode"), (["shaper", "robust", "--mode", "5,1.5", "--band", "0.9:1.1"], "--mode"),
    (["shaper", "robust", "--mode", "5,0", "--band", "nan:1.1"], "--band"),
    (["modes", "--count", "0"], "--count"), (["modes", "--count", "x"], "--count"), (["bogus"], "bogus"),
    (["animate", "--exaggerate", "nan"], "--exaggerate"), (["animate", "--fps", "0"], "--fps"),
    (["animate", "--case", "bogus"], "bogus"),
]

INPUT_FILES = [
    (["reproduce", "--config", "{d}/missing.toml"], "missing.toml"), (["reproduce", "--config", "{d}/folder"], "folder"),
    (["reproduce", "--config", "{d}/latin1.toml"], "latin1.toml"), (["reproduce", "--config", "{d}/bad.toml"], "bad.toml"),
    (["reproduce", "--config", "{d}/unknown.toml"], "plant.colour"), (["reproduce", "--config", "{d}/mistyped.toml"], "plant"),
    (["reproduce", "--config", "{d}/negative.toml"], "plant.cart_mass"), (["sweep", "--config", "{d}/bad.toml", "--samples", "2", "--vary", "plant.cart_mass=1:2"], "bad.toml"),
    (["tune", "--config", "{d}/latin1.toml"], "latin1.toml"), (["modes", "--config", "{d}/folder"], "folder"),
    (SW("--case", "{d}/missing.json"), "missing.json"), (SW("--case", "{d}/folder.json"), "folder.json"),
    (SW("--case", "{d}/inf_time.json"), "inf_time.json"), (SW("--case", "{d}/nan_amp.json"), "nan_amp.json"),
    (SW("--case", "{d}/neg_amp.json"), "neg_amp.json"), (SW("--case", "{d}/sum.json"), "sum.json"),
    (SW("--case", "{d}/unequal.json"), "unequal.json"), (SW("--case", "{d}/malformed.json"), "malformed.json"),
    (SW("--case", "{d}/list.json"), "list.json"), (SW("--case", "{d}/latin1.json"), "latin1.json"), (SW("--case", "{d}/empty.json"), "empty.json"),
    (["tune", "--set", 'tuning.tune=["shaper"]', "--set", 'tuning.shaper.init="{d}/malformed.json"'], "malformed.json"),
    (["tune", "--set", 'tuning.tune=["shaper"]', "--set", 'tuning.shaper.init="{d}/inf_time.json"'], "inf_time.json"),
]

OUTPUT_PATHS = [
    (["reproduce", "--no-plots", "--json", "{d}/folder"], "--json"), (["reproduce", "--no-plots", "--json", "{d}/file.txt/x.json"], "--json"),
    (["reproduce", "--no-plots", "--json", ""], "--json"), (["reproduce", "--out", "{d}/file.txt"], "--out"),
    (["reproduce", "--out", "{d}/file.txt/figs"], "--out"),
    (SW("--json", "{d}/folder"), "--json"), (SW("--plot", "{d}/folder"), "--plot"), (SW("--npz", "{d}/folder"), "--npz"),
    (SW("--npz", "{d}/file.txt/x.npz"), "--npz"), (SW("--checkpoint", "{d}/file.txt"), "--checkpoint"),
    (SW("--checkpoint", "{d}/file.txt/ck"), "--checkpoint"),
    (["tune", "--json", "{d}/folder"], "--json"), (["tune", "--write-config", "{d}/folder"], "--write-config"),
    (["tune", "--checkpoint", "{d}/file.txt"], "--checkpoint"), (["tune", "--plot", "{d}/file.txt/p.png"], "--plot"),
    (["shaper", "zv", "--omega-n", "5", "--json", "{d}/folder"], "--json"), (["shaper", "zv", "--omega-n", "5", "--plot", "{d}/folder"], "--plot"),
    (["modes", "--plot", "{d}/folder"], "--plot"), (["modes", "--json", "{d}/file.txt/m.json"], "--json"),
    (["animate", "--out", "{d}/folder"], "--out"), (["animate", "--out", "{d}/move.mp4"], "--out"),
]

CASES = CONFIG + SET_SYNTAX + VARY + FLAGS + INPUT_FILES + OUTPUT_PATHS


def test_there_are_at_least_150_cases():
    assert len(CASES) >= 150 and len({tuple(a) for a, _ in CASES}) == len(CASES)


def _snapshot(d):
    return {str(p.relative_to(d)): (p.stat().st_mtime_ns, p.stat().st_size if p.is_file() else -1)
            for p in d.rglob("*")}


@pytest.mark.parametrize("argv, names", CASES, ids=[" ".join(a)[:80] for a, _ in CASES])
def test_bad_input_is_refused_in_one_line(argv, names, tmp_path, monkeypatch, capsys):
    files(tmp_path)
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    before = _snapshot(tmp_path)
    t0 = time.perf_counter()
    try:
        code = main(argv)
    except SystemExit as e:             # argparse's refusals
        code = e.code
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("jflex: error:"), err
    assert names.replace("{d}", str(tmp_path)) in lines[0], lines[0]
    assert "Traceback" not in err
    assert _snapshot(tmp_path) == before, "a file was created or modified"
    assert elapsed < 5.0, f"{elapsed:.1f} s"
