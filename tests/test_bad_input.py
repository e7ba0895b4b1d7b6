"""Bad and extreme input, table-driven: every case is refused with exit status 2 (1 for a diverged
result) and one line on stderr that names the key, flag, file or address, with no traceback,
nothing on stdout (a refusal) and nothing created or modified in the working folder; the
streams are read at their file descriptors. The cases run in-process (`jflex.cli.main`),
each in a fresh folder holding the input files below; the launcher addresses of a sweep worker
run as ``python -m jflex.cli`` (a worker that got as far as `jax.distributed` would be one for
the rest of the process), each under a time limit that only catches a hang."""

import os
import subprocess
import sys
import threading
import uuid

import pytest

from jflex.cli import main

from _processes import carrying

BIG = 100_000_000_000
HUGE = str(10**30)          # beyond every 64-bit integer


def _record(step: float, duration: float) -> str:
    """A record (time, u, x) of ``duration`` s sampled every ``step`` s: a square-wave force and a
    slow sine of the cart (not a simulated one: the cases are refused before any fit)."""
    n = int(round(duration / step)) + 1
    rows = [f"{k * step:.6g},{1.0 if (k // 25) % 2 == 0 else -1.0:g},{0.01 * ((k % 50) / 50.0):.6g}"
            for k in range(n)]
    return "time,u,x\n" + "\n".join(rows) + "\n"


def files(d):
    """The input files the cases refer to, as ``{d}/name`` in their arguments."""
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
    # configs
    (d / "good.toml").write_text("[plant]\ncart_mass = 1.0\n")
    (d / "bad_lqr.toml").write_text('[lqr]\nR = "x"\n')
    (d / "bad_tuning.toml").write_text("[tuning]\nsteps = -1\n")
    (d / "bad_sensors.toml").write_text("[sensors]\ntheta_noise = -1.0\n")
    (d / "nested.toml").write_text("[plant]\ncart_mass = {value = 1.0}\n")
    (d / "overflow.toml").write_text("[plant]\ncart_mass = 1e309\n")
    (d / "dup_key.toml").write_text("[plant]\ncart_mass = 1.0\ncart_mass = 2.0\n")
    (d / "binary.toml").write_bytes(b"\x00\x01\x02\xff\xfe")
    (d / "array_table.toml").write_text("[[plant]]\ncart_mass = 1.0\n")
    (d / "unknown_section.toml").write_text("[plot]\ndpi = 100\n")
    (d / "shaper_late.toml").write_text("[shaper]\namplitudes = [0.5, 0.5]\ntimes = [0.0, 20.0]\n")
    (d / "shaper_bool.toml").write_text("[shaper]\namplitudes = [true]\ntimes = [0.0]\n")
    # shaper files
    (d / "str_amp.json").write_text('{"amplitudes": ["0.5", "0.5"], "times": [0.0, 0.1]}')
    (d / "bool_amp.json").write_text('{"amplitudes": [true], "times": [0.0]}')
    (d / "bool_time.json").write_text('{"amplitudes": [1.0], "times": [false]}')
    (d / "late.json").write_text('{"amplitudes": [0.5, 0.5], "times": [0.0, 20.0]}')
    (d / "huge_time.json").write_text('{"amplitudes": [0.5, 0.5], "times": [0.0, 1e300]}')
    (d / "neg_time.json").write_text('{"amplitudes": [1.0], "times": [-0.1]}')
    (d / "null_amp.json").write_text('{"amplitudes": null, "times": [0.0]}')
    (d / "nested_amp.json").write_text('{"amplitudes": [[1.0]], "times": [[0.0]]}')
    (d / "no_times.json").write_text('{"amplitudes": [1.0]}')
    # identifications (jflex identify --json), for sweep --identified and [tuning.robust]
    ident = '{{"keys": ["{k}"], "parameters": {{"{k}": {{"value": {v}}}}}, "covariance": [[{c}]]}}'
    (d / "ident.json").write_text(ident.format(k="plant.cart_mass", v="1.0", c="0.0001"))
    (d / "ident_neg.json").write_text(ident.format(k="plant.cart_mass", v="1.0", c="-1.0"))
    (d / "ident_nan.json").write_text(ident.format(k="plant.cart_mass", v="1.0", c="NaN"))
    (d / "ident_zero.json").write_text(ident.format(k="plant.cart_mass", v="0.0", c="0.0001"))
    (d / "ident_bool.json").write_text(ident.format(k="plant.cart_mass", v="true", c="0.0001"))
    (d / "ident_str.json").write_text(ident.format(k="plant.cart_mass", v='"1.0"', c="0.0001"))
    (d / "ident_key.json").write_text(ident.format(k="plant.link_masses[5]", v="0.05", c="0.0001"))
    (d / "ident_nokeys.json").write_text("{}")
    # records (jflex identify)
    (d / "good.csv").write_text(_record(0.02, 4.0))
    (d / "fast.csv").write_text(_record(0.01, 4.0))
    (d / "brief.csv").write_text(_record(0.02, 0.1))
    (d / "empty.csv").write_text("")
    (d / "header_only.csv").write_text("time,u,x\n")
    (d / "no_x.csv").write_text("time,u\n0,0\n0.02,0\n0.04,0\n")
    (d / "nonnumeric.csv").write_text("time,u,x\n0,0,0\n0.02,abc,0\n0.04,0,0\n")
    (d / "nan_field.csv").write_text("time,u,x\n0,0,0\n0.02,nan,0\n0.04,0,0\n")
    (d / "inf_field.csv").write_text("time,u,x\n0,0,0\n0.02,0,1e309\n0.04,0,0\n")
    (d / "short_row.csv").write_text("time,u,x\n0,0,0\n0.02,0\n0.04,0,0\n")
    (d / "backwards.csv").write_text("time,u,x\n0,0,0\n0.04,0,0\n0.02,0,0\n")
    (d / "uneven.csv").write_text("time,u,x\n0,0,0\n0.02,0,0\n0.06,0,0\n0.08,0,0\n")
    (d / "one_row.csv").write_text("time,u,x\n0,0,0\n")
    (d / "dup_header.csv").write_text("time,u,x,x\n0,0,0,0\n0.02,0,0,0\n")
    (d / "blank_header.csv").write_text("time,,x\n0,0,0\n0.02,0,0\n")
    (d / "theta3.csv").write_text("time,u,x,theta3\n0,0,0,0\n0.02,0,0,0\n")
    (d / "latin1.csv").write_bytes("# caf\xe9\ntime,u,x\n0,0,0\n0.02,0,0\n".encode("latin-1"))
    (d / "binary.csv").write_bytes(b"\x00\xff\xfe\x01,\x02\n")
    # named pipes: a reader that opens one blocks until a writer comes (see _unblock_fifos)
    for name in ("fifo.toml", "fifo.json", "fifo.csv"):
        os.mkfifo(d / name)


def S(*items):
    """``reproduce --no-plots`` with ``--set`` items."""
    out = ["reproduce", "--no-plots"]
    for it in items:
        out += ["--set", it]
    return out


def _sets(items):
    return [a for it in items for a in ("--set", it)]


def M(*items):
    """``modes`` with ``--set`` items."""
    return ["modes", *_sets(items)]


def A(*items):
    """``animate`` (to move.gif in the working folder) with ``--set`` items."""
    return ["animate", *_sets(items)]


def T(*items):
    """``tune`` with ``--set`` items."""
    return ["tune", *_sets(items)]


def E(*extra, duration="0.5", rate="100", band="0.1:20", out="{d}/rec.csv"):
    """``excite``: a short record (a case that is not refused writes it at once)."""
    argv = ["excite"]
    for flag, v in (("--duration", duration), ("--sample-rate", rate), ("--band", band), ("--out", out)):
        if v is not None:
            argv += [flag, v]
    return argv + list(extra)


def ES(*items):
    return E(*_sets(items))


def I(*extra, record="{d}/good.csv", fit="plant.cart_mass"):
    """``identify`` of one record, fitting ``fit``."""
    argv = ["identify", record]
    if fit is not None:
        argv += ["--fit", fit]
    return argv + ["--no-progress", *extra]


def IS(*items):
    return I(*_sets(items))


def SW(*extra):
    return ["sweep", "--samples", "4", "--vary", "plant.cart_mass=0.9:1.1", *extra]


def SWS(*items):
    return SW(*_sets(items))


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

# ---- config values: the keys the tables above leave out --------------------------------------

Q6_ASYMMETRIC = "[" + ", ".join("[" + ", ".join("2.0" if (i, j) == (0, 1) else ("1.0" if i == j else "0.0")
                                               for j in range(6)) + "]" for i in range(6)) + "]"

CONFIG_MORE = [
    # plant
    (S("plant.joint_damping=[-0.1, 0.1]"), "plant.joint_damping"), (S("plant.joint_damping=[0.1]"), "joint_damping"),
    (S("plant.joint_damping=[nan, 0.1]"), "plant.joint_damping"), (S('plant.joint_damping="x"'), "plant.joint_damping"),
    (S("plant.joint_damping=[0.1, inf]"), "plant.joint_damping"),
    (S("plant.cart_friction=-1"), "plant.cart_friction"), (S("plant.cart_friction=nan"), "plant.cart_friction"),
    (S("plant.cart_friction=inf"), "plant.cart_friction"), (S('plant.cart_friction="x"'), "plant.cart_friction"),
    (S("plant.cart_coulomb=-1"), "plant.cart_coulomb"), (S("plant.cart_coulomb=nan"), "plant.cart_coulomb"),
    (S("plant.coulomb_velocity=0"), "plant.coulomb_velocity"), (S("plant.coulomb_velocity=-1"), "plant.coulomb_velocity"),
    (S("plant.coulomb_velocity=nan"), "plant.coulomb_velocity"),
    (S("plant.cart_mass={value=1.0}"), "plant.cart_mass"), (S("plant.cart_mass=1e308"), "plant.cart_mass"),
    (S("plant.joint_stiffness=[5.0, 1e308]"), "plant.joint_stiffness"), (S("plant.link_masses=[1e308, 0.05]"), "plant.link_masses"),
    (S("plant.link_lengths=[1.0]"), "link_lengths"), (S("plant.link_lengths=[1.0, 1.0, 1.0]"), "link_lengths"),
    (S('plant.link_lengths="x"'), "plant.link_lengths"), (S("plant.link_masses=[true, 0.05]"), "plant.link_masses"),
    (S("plant.joint_stiffness=[[5.0], [500.0]]"), "plant.joint_stiffness"),
    (S("plant.gravity={g=9.8}"), "plant.gravity"), (S("plant.gravity=true"), "plant.gravity"),
    (S("plant.gravity=1e308"), "plant.gravity"), (S("plant.gravity=[9.8]"), "plant.gravity"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=-0.05, n_links=4}"), "plant.beam.rho_A"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=nan, n_links=4}"), "plant.beam.rho_A"),
    (S("plant.beam={length=0.0, EI=5.0, rho_A=0.05, n_links=4}"), "plant.beam.length"),
    (S("plant.beam={length=-2.0, EI=5.0, rho_A=0.05, n_links=4}"), "plant.beam.length"),
    (S("plant.beam={length=2.0, EI=inf, rho_A=0.05, n_links=4}"), "plant.beam.EI"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=-1}"), "plant.beam.n_links"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=true}"), "plant.beam.n_links"),
    (S('plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links="4"}'), "plant.beam.n_links"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=4, damping=-1.0}"), "plant.beam.damping"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=4, base_stiffness=nan}"), "plant.beam.base_stiffness"),
    (S("plant.beam={}"), "plant.beam"), (S("plant.beam=[1, 2]"), "plant.beam"),
    (S("plant.beam={length=2.0, EI=5.0, rho_A=0.05, n_links=4}", "plant.joint_damping=[0.1, 0.1, 0.1, 0.1]"),
     "plant.joint_damping"),
    # lqr
    (S("lqr.Q=[1e308, 500.0, 0.0, 20.0, 0.0, 0.0]"), "lqr.Q"), (S("lqr.Q=[inf, 500.0, 0.0, 20.0, 0.0, 0.0]"), "lqr.Q"),
    (S(f"lqr.Q={Q6_ASYMMETRIC}"), "lqr.Q"), (S("lqr.Q={a=1}"), "lqr.Q"), (S("lqr.Q=true"), "lqr.Q"),
    (S("lqr.Q=[1, 1, 1, 1, 1, 1, 1]"), "lqr.Q"), (S('lqr.Q="auto "'), "lqr.Q"), (S("lqr.Q=-1"), "lqr.Q"),
    (S("lqr.R=1e308"), "lqr.R"), (S("lqr.R={a=1}"), "lqr.R"), (S("lqr.R=true"), "lqr.R"), (S("lqr.R=[[-1.0]]"), "lqr.R"),
    (S("lqr.R=-inf"), "lqr.R"), (S("lqr.foo=1"), "lqr.foo"), (S("lqr=[1]"), "lqr"),
    # observer
    (S('observer.poles=["-20", "-21", "-22", "-23"]'), "observer.poles"),
    (S('observer.poles=["-20", "-21", "-22", "-23", "-24", "-25"]'), "observer.poles"),
    (S('observer.poles=["-20", "-22+60j", "-22-60j", "-60+69j", "nan"]'), "observer.poles"),
    (S('observer.poles=["-20", "-22+60j", "-22-60j", "-60+69j", "-inf"]'), "observer.poles"),
    (S('observer.poles=["-20", "-22+60j", "-22-61j", "-60+69j", "-60-69j"]'), "observer.poles"),
    (S('observer.poles=["-20", "0", "-30", "-40", "-50"]'), "observer.poles"),
    (S("observer.poles={a=1}"), "observer.poles"), (S("observer.poles=[[-20.0]]"), "observer.poles"),
    (S('observer.poles="Auto"'), "observer.poles"), (S("observer.foo=1"), "observer.foo"),
    # simulation
    (S("simulation.t_final={a=1}"), "simulation.t_final"), (S("simulation.t_final=true"), "simulation.t_final"),
    (S("simulation.t_final=10.0005"), "simulation.t_final"), (S("simulation.dt=true"), "simulation.dt"),
    (S('simulation.dt="0.001"'), "simulation.dt"), (S("simulation.dt=inf"), "simulation.dt"),
    (S("simulation.dt=0.003"), "simulation.dt"), (S("simulation.dt=11"), "simulation.dt"),
    (S('simulation.move="x"'), "simulation.move"), (S("simulation.move=true"), "simulation.move"),
    (S('simulation.saturation="x"'), "simulation.saturation"), (S("simulation.noise_std=inf"), "simulation.noise_std"),
    (S('simulation.noise_std="x"'), "simulation.noise_std"), (S("simulation.noise_seed=1e3"), "simulation.noise_seed"),
    (S("simulation.noise_seed=true"), "simulation.noise_seed"),
    (S("simulation.noise_seed=9223372036854775808"), "simulation.noise_seed"),
    (S("simulation.initial_angles=[0.1, 0.2, 0.3]"), "simulation.initial_angles"),
    (S("simulation.initial_angles=[inf, 0.0]"), "simulation.initial_angles"),
    (S("simulation.initial_angles=[[0.1], [0.2]]"), "simulation.initial_angles"),
    (S("simulation.settle_x_tol=inf"), "simulation.settle_x_tol"), (S('simulation.settle_x_tol="x"'), "simulation.settle_x_tol"),
    (S("simulation.settle_theta_tol_deg=nan"), "simulation.settle_theta_tol_deg"),
    (S("simulation.settle_theta_tol_deg=inf"), "simulation.settle_theta_tol_deg"),
    (S('simulation.bound="x"'), "simulation.bound"), (S("simulation.bound=true"), "simulation.bound"),
    # [shaper]
    (S("shaper.amplitudes=[true]", "shaper.times=[0.0]"), "shaper.amplitudes"),
    (S('shaper.amplitudes=["0.5", "0.5"]', "shaper.times=[0.0, 0.1]"), "shaper.amplitudes"),
    (S("shaper.amplitudes=[1.0]", 'shaper.times=["0"]'), "shaper.times"),
    (S("shaper.amplitudes=[1.0]", "shaper.times=[-0.1]"), "[shaper]"),
    (S("shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, 20.0]"), "shaper"),
    (S("shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, 1e300]"), "shaper"),
    (S("shaper.amplitudes=[0.5, 0.5]"), "[shaper]"), (S("shaper.foo=1"), "shaper.foo"), (S("shaper=3"), "shaper"),
    (S("shaper.amplitudes={a=1}", "shaper.times=[0.0]"), "shaper.amplitudes"),
    # [sensors]
    (S("sensors.theta_noise=nan"), "sensors.theta_noise"), (S("sensors.theta_noise=inf"), "sensors.theta_noise"),
    (S('sensors.theta_noise="x"'), "sensors.theta_noise"), (S("sensors.theta_noise=true"), "sensors.theta_noise"),
    (S("sensors.theta_noise=[0.1]"), "sensors.theta_noise"), (S("sensors.theta_noise={a=1}"), "sensors.theta_noise"),
    (S("sensors.foo=1"), "sensors.foo"), (S("sensors=1"), "sensors"),
    # [controller]
    (S('controller.design="bogus"'), "controller.design"), (S("controller.design=1"), "controller.design"),
    (S("controller.design=true"), "controller.design"), (S("controller.sample_period=true"), "controller.sample_period"),
    (S("controller.sample_period={a=1}"), "controller.sample_period"), (S("controller.sample_period=1e308"), "controller.sample_period"),
    (S("controller.sample_period=[0.005]"), "controller.sample_period"),
    (S("controller.sample_period=0.005", 'controller.delay="x"'), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.delay=inf"), "controller.delay"),
    (S("controller.sample_period=0.005", "controller.encoder_resolution=nan"), "controller.encoder_resolution"),
    (S("controller.sample_period=0.005", 'controller.encoder_resolution="x"'), "controller.encoder_resolution"),
    (S("controller=1"), "controller"),
]

TUNING = [
    (T("tuning.steps=2.5"), "tuning.steps"), (T("tuning.steps=true"), "tuning.steps"), (T('tuning.steps="10"'), "tuning.steps"),
    (T(f"tuning.steps={HUGE}"), "tuning.steps"), (T("tuning.optimizer=1"), "tuning.optimizer"),
    (T("tuning.learning_rate=inf"), "tuning.learning_rate"), (T("tuning.learning_rate=-0.1"), "tuning.learning_rate"),
    (T('tuning.learning_rate="x"'), "tuning.learning_rate"), (T('tuning.schedule="linear"'), "tuning.schedule"),
    (T("tuning.schedule=1"), "tuning.schedule"), (T("tuning.warmup=-1"), "tuning.warmup"), (T("tuning.warmup=2.5"), "tuning.warmup"),
    (T("tuning.seed=2.5"), "tuning.seed"), (T(f"tuning.seed={HUGE}"), "tuning.seed"), (T('tuning.case="bogus"'), "tuning.case"),
    (T("tuning.case=1"), "tuning.case"), (T('tuning.tune=["Q", "Q"]'), "tuning.tune"), (T('tuning.tune="Q"'), "tuning.tune"),
    (T("tuning.tune=[1]"), "tuning.tune"), (T("tuning.t_final=0"), "tuning.t_final"), (T("tuning.t_final=nan"), "tuning.t_final"),
    (T("tuning.t_final=-1"), "tuning.t_final"), (T("tuning.u_max=0"), "tuning.u_max"), (T("tuning.u_max=-1"), "tuning.u_max"),
    (T("tuning.u_max=nan"), "tuning.u_max"), (T("tuning.theta_max_deg=0"), "tuning.theta_max_deg"),
    (T("tuning.theta_max_deg=nan"), "tuning.theta_max_deg"), (T("tuning.weight_u=-1"), "tuning.weight_u"),
    (T("tuning.weight_u=inf"), "tuning.weight_u"), (T("tuning.weight_theta=nan"), "tuning.weight_theta"),
    (T("tuning.soft_rate=0"), "tuning.soft_rate"), (T("tuning.soft_rate=inf"), "tuning.soft_rate"),
    (T("tuning.soft_width=0"), "tuning.soft_width"), (T("tuning.soft_width=0.6"), "tuning.soft_width"),
    (T("tuning.zero_floor=0"), "tuning.zero_floor"), (T("tuning.zero_floor=2"), "tuning.zero_floor"),
    (T("tuning.robust.mode=1"), "tuning.robust.mode"), (T("tuning.robust.samples=-1"), "tuning.robust.samples"),
    (T("tuning.robust.samples=2.5"), "tuning.robust.samples"), (T(f"tuning.robust.samples={HUGE}"), "tuning.robust.samples"),
    (T("tuning.robust.stiffness_error=-0.1"), "tuning.robust.stiffness_error"),
    (T("tuning.robust.stiffness_error=nan"), "tuning.robust.stiffness_error"),
    (T("tuning.robust.mass_error=1.0"), "tuning.robust.mass_error"),
    (T("tuning.robust.worst_temperature=-1"), "tuning.robust.worst_temperature"),
    (T('tuning.robust.vertices="yes"'), "tuning.robust.vertices"), (T("tuning.robust.vertices=1"), "tuning.robust.vertices"),
    (T('tuning.robust.distribution="gauss"'), "tuning.robust.distribution"),
    (T('tuning.robust.distribution="identified"'), "tuning.robust.identified"),
    (T('tuning.robust.distribution="identified"', 'tuning.robust.identified="{d}/missing.json"'), "missing.json"),
    (T('tuning.robust.distribution="identified"', 'tuning.robust.identified="{d}/ident_key.json"'), "ident_key.json"),
    (T('tuning.robust.distribution="identified"', 'tuning.robust.identified="{d}/ident_neg.json"'), "ident_neg.json"),
    (T('tuning.robust.distribution="identified"', 'tuning.robust.identified="{d}/ident.json"', "tuning.robust.vertices=true"),
     "tuning.robust.vertices"),
    (T("tuning.robust.foo=1"), "tuning.robust.foo"), (T("tuning.robust=1"), "tuning.robust"),
    (T("tuning.shaper.impulses=33"), "tuning.shaper.impulses"), (T("tuning.shaper.impulses=2.5"), "tuning.shaper.impulses"),
    (T("tuning.shaper.init=5"), "tuning.shaper.init"), (T('tuning.shaper.init="zvd"'), "tuning.shaper.init"),
    (T("tuning.shaper.max_duration=0"), "tuning.shaper.max_duration"),
    (T("tuning.shaper.max_duration=nan"), "tuning.shaper.max_duration"),
    (T("tuning.shaper.max_duration=-1"), "tuning.shaper.max_duration"), (T("tuning.shaper.foo=1"), "tuning.shaper.foo"),
    (T('tuning.case="unshaped"', 'tuning.tune=["shaper"]'), "tuning.case"), (T("tuning.foo=1"), "tuning.foo"),
    (T("tuning=1"), "tuning"),
]

# every command checks every section of the config, also the sections it does not use
EVERY_SECTION = [
    ('lqr.R="x"', "lqr.R"), ("lqr.Q=[nan, 0.0, 0.0, 0.0, 0.0, 0.0]", "lqr.Q"), ("observer.poles=[1, 2, 3, 4, 5]", "observer.poles"),
    ("simulation.dt=0", "simulation.dt"), ("simulation.t_final=nan", "simulation.t_final"),
    ("shaper={amplitudes=[0.5, 0.6], times=[0.0, 0.1]}", "[shaper]"), ("sensors.theta_noise=-1", "sensors.theta_noise"),
    ("controller.sample_period=nan", "controller.sample_period"), ("tuning.learning_rate=0", "tuning.learning_rate"),
    ("tuning.robust.samples=0", "tuning.robust.samples"), ("plant.cart_mass=-1", "plant.cart_mass"), ("lqr.colour=1", "lqr.colour"),
]
EVERY_COMMAND = (
    [(M(it), n) for it, n in EVERY_SECTION] + [(A(it), n) for it, n in EVERY_SECTION]
    + [(ES(it), n) for it, n in EVERY_SECTION] + [(IS(it), n) for it, n in EVERY_SECTION]
    + [(SWS(it), n) for it, n in EVERY_SECTION] + [(T(it), n) for it, n in EVERY_SECTION if not it.startswith("tuning.")]
    + [(S(it), n) for it, n in EVERY_SECTION
       if it.startswith(("sensors.", "tuning.", "shaper=", "lqr.colour"))]
    + [([cmd, *pre, "--config", "{d}/" + f], n) for f, n in (("bad_lqr.toml", "lqr.R"), ("bad_tuning.toml", "tuning.steps"),
                                                             ("bad_sensors.toml", "sensors.theta_noise"))
       for cmd, pre in (("reproduce", ["--no-plots"]), ("modes", []), ("animate", []))]
    + [(E("--config", "{d}/" + f), n) for f, n in (("bad_lqr.toml", "lqr.R"), ("bad_tuning.toml", "tuning.steps"))]
    + [(I("--config", "{d}/" + f), n) for f, n in (("bad_lqr.toml", "lqr.R"), ("bad_tuning.toml", "tuning.steps"))]
    + [(SW("--config", "{d}/" + f), n) for f, n in (("bad_lqr.toml", "lqr.R"), ("bad_tuning.toml", "tuning.steps"))]
    + [(["tune", "--config", "{d}/bad_lqr.toml"], "lqr.R"), (["tune", "--config", "{d}/bad_sensors.toml"], "sensors.theta_noise")]
)

SET_SYNTAX_MORE = [
    # a line break inside one --set must not smuggle in (or silently drop) a second key
    (["reproduce", "--set", "plant.gravity=9.8\nplant.cart_mass=-1"], "plant.gravity"),
    (["reproduce", "--set", "plant.gravity=9.8\n[plant]\ncart_mass=-1"], "plant.gravity"),
    (["reproduce", "--set", "plant.gravity=9.8\r\nlqr.R=1"], "plant.gravity"),
    (["reproduce", "--set", "lqr.R=1\nlqr.R=2"], "lqr.R"),
    (["modes", "--set", "plant.gravity=9.8\nplant.cart_mass=-1"], "plant.gravity"),
    (E("--set", "plant.gravity=9.8\nplant.cart_mass=-1"), "plant.gravity"),
    (["reproduce", "--set", ""], "--set"), (["reproduce", "--set", " =1"], " =1"),
    (["reproduce", "--set", "plant gravity=1"], "plant gravity"), (["reproduce", "--set", "PLANT.gravity=1"], "PLANT"),
    (["reproduce", "--set", "plant.gravity.x=1"], "plant.gravity"), (["reproduce", "--set", "plant.gravity==1"], "plant.gravity"),
    (["reproduce", "--set", "plant.gravity=1979-05-27"], "plant.gravity"),
    (["reproduce", "--set", "plant.gravity=9.8 9.8"], "plant.gravity"), (["reproduce", "--set", "plant.gravity=9.8,"], "plant.gravity"),
    (["reproduce", "--set", "plant.gravity='''9.8'''"], "plant.gravity"), (["reproduce", "--set", "plant.beam.n_links=3"], "plant.beam"),
    (["reproduce", "--set", "plant.link_masses[0]=0.1"], "plant.link_masses[0]"),
    (["reproduce", "--set", "plant.cart_mass=1", "--set", "plant.cart_mass=-1"], "plant.cart_mass"),
    (["reproduce", "--set", "simulation.noise_seed=-9223372036854775809"], "simulation.noise_seed"),
]

VARY_MORE = [
    (V("plant.cart_mass=1:2:3"), "plant.cart_mass"), (V("plant.cart_mass=:2"), "plant.cart_mass"),
    (V("plant.cart_mass=1:"), "plant.cart_mass"), (V("=1:2"), "=1:2"), (V("plant.cart_mass=1;2"), "plant.cart_mass"),
    (V("plant.link_masses[-1]=0.04:0.06"), "plant.link_masses[-1]"), (V("plant.link_masses[a]=0.04:0.06"), "plant.link_masses[a]"),
    (V("plant.link_masses[]=0.04:0.06"), "plant.link_masses[]"), (V("plant.link_masses[2]=0.04:0.06"), "plant.link_masses[2]"),
    (V("plant.cart_mass=1e308:1e309"), "plant.cart_mass"), (V("plant.cart_mass=0:1"), "plant.cart_mass"),
    (V("plant.cart_mass=-inf:1"), "plant.cart_mass"), (V("plant.gravity=+20%:-20%"), "plant.gravity"),
    (V("plant.cart_mass=-100%:+20%"), "plant.cart_mass"), (V("plant.cart_mass=nan%:+20%"), "plant.cart_mass"),
    (V("simulation.dt=0.001:0.002"), "simulation.dt"), (V("lqr.Q[0]=1:2"), "lqr.Q[0]"), (V("plant.beam.EI=1:2"), "plant.beam.EI"),
    (V("plant.link_lengths[1]=0:1"), "plant.link_lengths[1]"), (V("plant.link_lengths=1:2"), "plant.link_lengths"),
    (V("plant.cart_coulomb=-1:1"), "plant.cart_coulomb"), (V("plant.coulomb_velocity=0:1"), "plant.coulomb_velocity"),
    (V("controller.sample_period=0.005:1e308"), "controller.sample_period"), (V("controller.design=1:2"), "controller.design"),
    (V("tuning.steps=1:2"), "tuning.steps"), (V("sensors.theta_noise=0:1"), "sensors.theta_noise"),
    (V(""), "--vary"),
    (["sweep", "--samples", "4", "--identified", "{d}/ident.json", "--vary", "plant.cart_mass=1:2"], "plant.cart_mass"),
]

FLAGS_MORE = [
    # sweep
    (["sweep", "--samples", HUGE, "--vary", "plant.cart_mass=1:2"], "--samples"),
    (["sweep", "--grid", HUGE, "--vary", "plant.cart_mass=1:2"], "--grid"),
    (["sweep", "--grid", "-1", "--vary", "plant.cart_mass=1:2"], "--grid"), (["sweep", "--grid", "x", "--vary", "plant.cart_mass=1:2"], "--grid"),
    (["sweep", "--samples", "", "--vary", "plant.cart_mass=1:2"], "--samples"),
    (SW("--chunk", HUGE), "--chunk"), (SW("--chunk", "-1"), "--chunk"), (SW("--chunk", "x"), "--chunk"),
    (SW("--seed", "1e3"), "--seed"), (SW("--seed", HUGE), "--seed"), (SW("--metric", ""), "--metric"), (SW("--case", ""), "case"),
    (SW("--processes", "0"), "--processes"), (SW("--processes", "-1"), "--processes"), (SW("--processes", "x"), "--processes"),
    (SW("--processes", "1000"), "--processes"), (SW("--processes", HUGE), "--processes"),
    (SW("--processes", "2", "--coordinator", "localhost:1234"), "--processes"),
    (SW("--processes", "2", "--set", "plant.cart_mass=-1"), "plant.cart_mass"),
    (SW("--processes", "2", "--case", "{d}/missing.json"), "missing.json"), (SW("--processes", "2", "--metric", "bogus"), "--metric"),
    (SW("--processes", "2", "--vary", "plant.colour=1:2"), "plant.colour"), (SW("--processes", "2", "--resume"), "resume"),
    (SW("--processes", "2", "--redesign", "--case", "{d}/good.json"), "redesign"),
    (SW("--processes", "2", "--json", "{d}/folder"), "--json"),
    (SW("--num-processes", "0", "--coordinator", "localhost:1234", "--process-id", "0"), "--num-processes"),
    (SW("--num-processes", HUGE, "--coordinator", "localhost:1234", "--process-id", "0"), "--num-processes"),
    (SW("--num-processes", "2", "--coordinator", "localhost:1234", "--process-id", "-1"), "--process-id"),
    (SW("--num-processes", "2", "--coordinator", "localhost:1234", "--process-id", HUGE), "--process-id"),
    (SW("--num-processes", "2", "--coordinator", "localhost:1234", "--process-id", "x"), "--process-id"),
    (SW("--identified", "{d}/missing.json"), "missing.json"), (SW("--identified", "{d}/list.json"), "list.json"),
    (SW("--identified", "{d}/malformed.json"), "malformed.json"), (SW("--identified", "{d}/good.json"), "good.json"),
    (SW("--identified", "{d}/folder"), "folder"), (SW("--identified", "{d}/latin1.json"), "latin1.json"),
    (SW("--identified", "{d}/ident_neg.json"), "ident_neg.json"), (SW("--identified", "{d}/ident_nan.json"), "ident_nan.json"),
    (SW("--identified", "{d}/ident_zero.json"), "ident_zero.json"), (SW("--identified", "{d}/ident_bool.json"), "ident_bool.json"),
    (SW("--identified", "{d}/ident_str.json"), "ident_str.json"), (SW("--identified", "{d}/ident_key.json"), "ident_key.json"),
    (SW("--identified", "{d}/ident_nokeys.json"), "ident_nokeys.json"),
    (["sweep", "--grid", "4", "--identified", "{d}/ident.json"], "--identified"),
    # tune
    (["tune", "--steps", HUGE], "--steps"), (["tune", "--seed", HUGE], "--seed"), (["tune", "--steps", "1e3"], "--steps"),
    (["tune", "--steps", ""], "--steps"), (["tune", "--seed", "x"], "--seed"),
    (["tune", "--frobnicate"], "--frobnicate"),
    # shaper
    (["shaper", "zv", "--omega-n", "x"], "--omega-n"), (["shaper", "zv", "--omega-n", "0"], "--omega-n"),
    (["shaper", "zv", "--omega-n", "1e10"], "--omega-n"), (["shaper", "zv", "--omega-n", "-inf"], "--omega-n"),
    (["shaper", "zvd", "--omega-n", "5", "--zeta", "inf"], "--zeta"), (["shaper", "zvd", "--omega-n", "5", "--zeta", "1e308"], "--zeta"),
    (["shaper", "zvd", "--omega-n", "5", "--zeta", "1.5"], "--zeta"), (["shaper", "mzv", "--omega-n", "nan"], "--omega-n"),
    (["shaper", "ei", "--omega-n", "5", "--vtol", "1"], "--vtol"), (["shaper", "ei", "--omega-n", "5", "--vtol", "nan"], "--vtol"),
    (["shaper", "ei", "--omega-n", "5", "--vtol", "-0.1"], "--vtol"), (["shaper", "2hump_ei", "--omega-n", "5", "--vtol", "1e308"], "--vtol"),
    (["shaper", "3hump_ei", "--omega-n", "1e308"], "--omega-n"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--starts", HUGE], "--starts"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--seed", HUGE], "--seed"),
    (["shaper", "robust", "--mode", "5,0,1", "--band", "0.9:1.1"], "--mode"), (["shaper", "robust", "--mode", "nan,0", "--band", "0.9:1.1"], "--mode"),
    (["shaper", "robust", "--mode", "x", "--band", "0.9:1.1"], "--mode"), (["shaper", "robust", "--mode", "1e10,0", "--band", "0.9:1.1"], "--mode"),
    (["shaper", "robust", "--mode", "5,0", "--mode", "6,0", "--band", "0.9:1.1"], "--band"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0:1"], "--band"), (["shaper", "robust", "--mode", "5,0", "--band", "0.9:inf"], "--band"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--vtol", "0"], "--vtol"),
    (["shaper", "zv", "--omega-n", "5", "--config", "{d}/bad.toml"], "bad.toml"),
    (["shaper", "zv", "--omega-n", "5", "--config", "{d}/missing.toml"], "missing.toml"),
    (["shaper", "zv", "--omega-n", "5", "--config", "{d}/fifo.toml"], "fifo.toml"),
    (["shaper", "zv", "--omega-n", "5", "--set", 'lqr.R="x"'], "--set"),
    # modes
    (["modes", "--count", HUGE], "--count"), (["modes", "--count", "-1"], "--count"), (["modes", "--count", "1e3"], "--count"),
    (["modes", "--count", ""], "--count"), (["modes", "--frobnicate"], "--frobnicate"),
    # animate
    (["animate", "--fps", "100000"], "--fps"), (["animate", "--fps", HUGE], "--fps"), (["animate", "--fps", "-1"], "--fps"),
    (["animate", "--fps", "x"], "--fps"), (["animate", "--fps", "2.5"], "--fps"), (["animate", "--exaggerate", "0"], "--exaggerate"),
    (["animate", "--exaggerate", "-1"], "--exaggerate"), (["animate", "--exaggerate", "inf"], "--exaggerate"),
    (["animate", "--exaggerate", "1e308"], "--exaggerate"), (["animate", "--exaggerate", "x"], "--exaggerate"),
    (["animate", "--case", "tuned"], "[shaper]"), (["animate", "--case", ""], "case"),
    # excite
    (E("--signal", "bogus"), "--signal"), (E("--amplitude", "0"), "--amplitude"), (E("--amplitude", "-1"), "--amplitude"),
    (E("--amplitude", "nan"), "--amplitude"), (E("--amplitude", "inf"), "--amplitude"), (E("--amplitude", "x"), "--amplitude"),
    (E(band="x"), "--band"), (E(band="2:1"), "--band"), (E(band="0:60"), "--band"), (E(band="-1:2"), "--band"),
    (E(band="nan:1"), "--band"), (E(band="1:inf"), "--band"), (E(band=""), "--band"),
    (E(duration="0"), "--duration"), (E(duration="-1"), "--duration"), (E(duration="nan"), "--duration"),
    (E(duration="inf"), "--duration"), (E(duration="1e308"), "--duration"), (E(duration="0.001"), "--duration"),
    (E(duration="x"), "--duration"), (E(duration="1e6", rate="1000"), "--duration"),
    (E(rate="0"), "--sample-rate"), (E(rate="-1"), "--sample-rate"), (E(rate="nan"), "--sample-rate"),
    (E(rate="inf"), "--sample-rate"), (E(rate="x"), "--sample-rate"),
    (E("--loop", "closed"), "--loop"), (E("--pd", "x"), "--pd"), (E("--pd", "0,4"), "--pd"), (E("--pd", "20,-1"), "--pd"),
    (E("--pd", "nan,4"), "--pd"), (E("--pd", "20"), "--pd"), (E("--pd", "1,2,3"), "--pd"), (E("--pd", "inf,4"), "--pd"),
    (E("--outputs", "theta1"), "--outputs"), (E("--outputs", "x,theta9"), "--outputs"), (E("--outputs", "x,x"), "--outputs"),
    (E("--outputs", ""), "--outputs"), (E("--outputs", "bogus"), "--outputs"),
    (E("--seed", "-1"), "--seed"), (E("--seed", HUGE), "--seed"), (E("--seed", "x"), "--seed"),
    (E(out=None), "--out"), (E("--frobnicate"), "--frobnicate"),
    # identify
    (I(fit="plant.colour"), "plant.colour"), (I(fit="bogus"), "bogus"), (I(fit="plant.cart_mass=-1"), "plant.cart_mass"),
    (I(fit="plant.cart_mass=nan"), "plant.cart_mass"), (I(fit="plant.cart_mass=x"), "plant.cart_mass"),
    (I(fit="plant.gravity=1e309"), "plant.gravity"), (I(fit="plant.joint_stiffness[5]"), "plant.joint_stiffness[5]"),
    (I(fit="plant.link_masses"), "plant.link_masses"), (I(fit="plant.cart_mass[0]"), "plant.cart_mass[0]"),
    (I("--fit", "plant.cart_mass"), "plant.cart_mass"), (I(fit=None), "--fit"), (I(fit=""), "--fit"),
    (I("--columns", "x"), "--columns"), (I("--columns", "x=nosuch"), "nosuch"), (I("--columns", "bogus=x"), "bogus"),
    (I("--columns", "theta9=x"), "theta9"), (I("--columns", "x=a", "--columns", "x=b"), "--columns"),
    (I("--initial", "bogus"), "--initial"), (I("--noise", "x=-1"), "--noise"), (I("--noise", "bogus=0.1"), "bogus"),
    (I("--noise", "x"), "--noise"), (I("--noise", "x=nan"), "--noise"), (I("--noise", "x=inf"), "--noise"),
    (I("--noise", "x=1", "--noise", "x=2"), "--noise"), (I("--segment", "-1"), "--segment"), (I("--segment", "nan"), "--segment"),
    (I("--segment", "inf"), "--segment"), (I("--segment", "x"), "--segment"), (I("--segment", "-inf"), "--segment"),
    (["identify", "--fit", "plant.cart_mass"], "DATA.csv"),
    (["bogus", "--help"], "bogus"), ([""], "''"),
]

INPUT_FILES_MORE = [
    # a named pipe as an input never blocks the run
    *[([*c, "--config", "{d}/fifo.toml", "--set", "plant.cart_mass=-1"], "fifo.toml")
      for c in (["reproduce", "--no-plots"], ["modes"], ["animate"], ["tune"], E(), I(), SW())],
    (SW("--case", "{d}/fifo.json"), "fifo.json"), (["animate", "--case", "{d}/fifo.json"], "fifo.json"),
    (SW("--identified", "{d}/fifo.json"), "fifo.json"), (I(record="{d}/fifo.csv"), "fifo.csv"),
    (T('tuning.tune=["shaper"]', 'tuning.shaper.init="{d}/fifo.json"'), "fifo.json"),
    (T('tuning.robust.distribution="identified"', 'tuning.robust.identified="{d}/fifo.json"'), "fifo.json"),
    # configs
    *[([*c, "--config", "{d}/" + f], n) for c in (["modes"], ["animate"], E(), I(), ["tune"], SW())
      for f, n in (("missing.toml", "missing.toml"), ("folder", "folder"), ("latin1.toml", "latin1.toml"), ("bad.toml", "bad.toml"))
      if (c, f) not in ((["modes"], "folder"), (["tune"], "latin1.toml"), (SW(), "bad.toml"))],
    (["reproduce", "--config", "{d}/file.txt"], "file.txt"), (["reproduce", "--config", ""], "--config"),
    (["reproduce", "--config", "{d}/nested.toml"], "plant.cart_mass"), (["reproduce", "--config", "{d}/overflow.toml"], "plant.cart_mass"),
    (["reproduce", "--config", "{d}/dup_key.toml"], "dup_key.toml"), (["reproduce", "--config", "{d}/binary.toml"], "binary.toml"),
    (["reproduce", "--config", "{d}/array_table.toml"], "plant"), (["reproduce", "--config", "{d}/unknown_section.toml"], "plot"),
    (["reproduce", "--no-plots", "--config", "{d}/shaper_late.toml"], "shaper"),
    (["reproduce", "--no-plots", "--config", "{d}/shaper_bool.toml"], "shaper.amplitudes"),
    (["modes", "--config", "{d}/shaper_late.toml"], "shaper"),
    # shaper files
    *[(SW("--case", "{d}/" + f), f) for f in ("str_amp.json", "bool_amp.json", "bool_time.json", "late.json", "huge_time.json",
                                             "neg_time.json", "null_amp.json", "nested_amp.json", "no_times.json")],
    *[(["animate", "--case", "{d}/" + f], f) for f in ("missing.json", "nan_amp.json", "sum.json", "str_amp.json", "bool_amp.json",
                                                      "late.json", "huge_time.json", "malformed.json", "empty.json", "list.json")],
    (["animate", "--case", "{d}/folder.json"], "folder.json"),
    (["animate", "--set", "simulation.t_final=0.5", "--case", "{d}/late.json"], "late.json"),
    (SWS("shaper.amplitudes=[0.5, 0.5]", "shaper.times=[0.0, 20.0]") + ["--case", "tuned"], "shaper"),
    *[(T('tuning.tune=["shaper"]', f'tuning.shaper.init="{{d}}/{f}"'), f)
      for f in ("str_amp.json", "bool_amp.json", "late.json", "huge_time.json", "folder.json", "list.json", "sum.json")],
    # records
    *[(I(record="{d}/" + f), f) for f in ("missing.csv", "empty.csv", "header_only.csv", "no_x.csv", "nonnumeric.csv",
                                        "nan_field.csv", "inf_field.csv", "short_row.csv", "backwards.csv", "uneven.csv",
                                        "one_row.csv", "dup_header.csv", "blank_header.csv", "theta3.csv", "latin1.csv",
                                        "binary.csv", "brief.csv")],
    (I(record="{d}/folder"), "folder"), (I("{d}/fast.csv"), "fast.csv"),
]

OUTPUT_PATHS_MORE = [
    # reproduce
    (["reproduce", "--out", ""], "--out"), (["reproduce", "--no-plots", "--json", "{d}/file.txt/sub/x.json"], "--json"),
    (["reproduce", "--no-plots", "--config", "{d}/good.toml", "--json", "{d}/good.toml"], "--json"),
    (["reproduce", "--out", "{d}/figs", "--json", "{d}/figs/fig5.png"], "--json"),
    # sweep
    (SW("--json", ""), "--json"), (SW("--npz", ""), "--npz"), (SW("--plot", ""), "--plot"), (SW("--checkpoint", ""), "--checkpoint"),
    (SW("--json", "{d}/r.out", "--npz", "{d}/r.out"), "--npz"), (SW("--json", "{d}/r.out", "--plot", "{d}/r.out"), "--plot"),
    (SW("--plot", "{d}/r.out", "--npz", "{d}/r.out"), "--npz"), (SW("--json", "{d}/ck", "--checkpoint", "{d}/ck"), "--checkpoint"),
    (["sweep", "--samples", "10000", "--vary", "plant.cart_mass=0.9:1.1", "--set", "simulation.t_final=0.01",
      "--json", "{d}/r.npz"], "--json"),
    (SW("--case", "{d}/good.json", "--json", "{d}/good.json"), "--json"),
    (["sweep", "--samples", "4", "--vary", "plant.gravity=9:10", "--identified", "{d}/ident.json", "--json", "{d}/ident.json"],
     "--json"),
    (SW("--config", "{d}/good.toml", "--json", "{d}/good.toml"), "--json"),
    (SW("--plot", "{d}/file.txt/p.png"), "--plot"), (SW("--json", "{d}/file.txt/x.json"), "--json"),
    # tune
    (["tune", "--json", ""], "--json"), (["tune", "--write-config", ""], "--write-config"), (["tune", "--plot", ""], "--plot"),
    (["tune", "--checkpoint", ""], "--checkpoint"), (["tune", "--json", "{d}/t.json", "--plot", "{d}/t.json"], "--plot"),
    (["tune", "--write-config", "{d}/t.toml", "--json", "{d}/t.toml"], "--write-config"),
    (["tune", "--json", "{d}/t.png"], "--json"),
    (["tune", "--config", "{d}/good.toml", "--write-config", "{d}/good.toml"], "--write-config"),
    (T('tuning.tune=["shaper"]', 'tuning.shaper.init="{d}/good.json"') + ["--json", "{d}/good.json"], "--json"),
    (["tune", "--json", "{d}/file.txt/t.json"], "--json"), (["tune", "--write-config", "{d}/file.txt/t.toml"], "--write-config"),
    # shaper
    (["shaper", "zv", "--omega-n", "5", "--json", ""], "--json"), (["shaper", "zv", "--omega-n", "5", "--plot", ""], "--plot"),
    (["shaper", "zv", "--omega-n", "5", "--json", "{d}/s.out", "--plot", "{d}/s.out"], "--plot"),
    (["shaper", "zv", "--omega-n", "5", "--json", "{d}/file.txt/s.json"], "--json"),
    (["shaper", "robust", "--mode", "5,0", "--band", "0.9:1.1", "--json", "{d}/folder"], "--json"),
    # modes
    (["modes", "--json", "{d}/folder"], "--json"), (["modes", "--json", ""], "--json"), (["modes", "--plot", ""], "--plot"),
    (["modes", "--json", "{d}/m.out", "--plot", "{d}/m.out"], "--plot"), (["modes", "--plot", "{d}/file.txt/m.png"], "--plot"),
    (["modes", "--config", "{d}/good.toml", "--json", "{d}/good.toml"], "--json"),
    # animate
    (["animate", "--out", "{d}/file.txt/a.gif"], "--out"), (["animate", "--out", ""], "--out"), (["animate", "--out", "{d}/a.png"], "--out"),
    (["animate", "--json", ""], "--json"), (["animate", "--json", "{d}/folder"], "--json"),
    (["animate", "--json", "{d}/a.gif", "--out", "{d}/a.gif"], "--out"),
    (["animate", "--case", "{d}/good.json", "--json", "{d}/good.json"], "--json"),
    # excite
    (E(out="{d}/folder"), "--out"), (E(out=""), "--out"), (E(out="{d}/file.txt/r.csv"), "--out"), (E("--json", "{d}/folder"), "--json"),
    (E("--json", "{d}/rec.csv"), "--out"), (E("--config", "{d}/good.toml", out="{d}/good.toml"), "--out"),
    # identify
    (I("--json", "{d}/folder"), "--json"), (I("--write-config", "{d}/folder"), "--write-config"),
    (I("--plot", "{d}/file.txt/p.png"), "--plot"), (I("--json", "{d}/good.csv"), "--json"),
    (I("--write-config", "{d}/good.csv"), "--write-config"), (I("--json", "{d}/i.out", "--plot", "{d}/i.out"), "--plot"),
    (I("--write-config", "{d}/i.out", "--json", "{d}/i.out"), "--write-config"), (I("--json", ""), "--json"),
    (I("--config", "{d}/good.toml", "--write-config", "{d}/good.toml"), "--write-config"),
]

# ---- a worker of a sweep over several machines: the launcher's address and indices ------------

def W(coordinator, processes="2", process_id="1", *extra):
    argv = ["sweep", "--samples", "2", "--vary", "plant.cart_mass=0.9:1.1", "--no-progress"]
    if coordinator is not None:
        argv += ["--coordinator", coordinator]
    if processes is not None:
        argv += ["--num-processes", processes]
    if process_id is not None:
        argv += ["--process-id", process_id]
    return argv + list(extra)


DISTRIBUTED = [
    (W("foo"), "foo"), (W("host:"), "host:"), (W(":123"), ":123"), (W("localhost:abc"), "localhost:abc"),
    (W("localhost:0"), "localhost:0"), (W("localhost:99999"), "localhost:99999"), (W("localhost:-1"), "localhost:-1"),
    (W("nosuch.invalid:1234"), "nosuch.invalid:1234"), (W(""), "--coordinator"), (W("localhost:1234:5"), "localhost:1234:5"),
    (W("[::1]"), "[::1]"), (W("http://localhost:1234"), "http://localhost:1234"), (W("foo", process_id="0"), "foo"),
    (W("localhost:1234", process_id="2"), "--process-id"), (W("localhost:1234", "1", "5"), "--process-id"),
    (W("localhost:1234", None, None), "--num-processes"), (W(None, "2", "0"), "--coordinator"),
    (W("localhost:1234", "2", "1", "--set", "plant.cart_mass=-1"), "plant.cart_mass"),
    (W("localhost:1234", "2", "1", "--vary", "plant.colour=1:2"), "plant.colour"),
    (W("localhost:1234", "2", "1", "--json", "{d}/folder"), "--json"),
]

# the run's environment (main reads it in-process): refused, or ignored with one line
ENVIRONMENT = [
    ("JFLEX_CACHE_DIR", "   "), ("JFLEX_CACHE_DIR", "\t"), ("JFLEX_CACHE_DIR", " \n "),
    ("JFLEX_CACHE_DIR", "{d}/file.txt"), ("JFLEX_CACHE_DIR", "{d}/file.txt/cache"),
]

# a diverged result: exit 1 and one line saying so (nothing asked to be written)
DIVERGED = [
    (SW("--set", "controller.sample_period=0.004", "--set", "simulation.t_final=1", "--no-progress"), "diverged"),
    (["sweep", "--grid", "2", "--vary", "plant.cart_mass=0.9:1.1", "--case", "one_mode", "--set",
      "controller.sample_period=0.004", "--set", "simulation.t_final=1", "--no-progress"], "diverged"),
    (["reproduce", "--no-plots", "--no-step-check", "--set", "controller.sample_period=0.004", "--set",
      "simulation.t_final=1"], "diverged"),
]

CASES = (CONFIG + SET_SYNTAX + VARY + FLAGS + INPUT_FILES + OUTPUT_PATHS + CONFIG_MORE + TUNING + EVERY_COMMAND
         + SET_SYNTAX_MORE + VARY_MORE + FLAGS_MORE + INPUT_FILES_MORE + OUTPUT_PATHS_MORE)


def test_there_are_at_least_400_cases():
    every = [tuple(a) for a, _ in CASES + DISTRIBUTED + DIVERGED] + [("env", *e) for e in ENVIRONMENT]
    assert len(every) >= 400 and len(set(every)) == len(every)


def _snapshot(d):
    return {str(p.relative_to(d)): (p.stat().st_mtime_ns, p.stat().st_size if p.is_file() else -1)
            for p in d.rglob("*")}


class _StartedWorkers(BaseException):
    """A refused run started a process (the launcher's workers): not caught by `main`."""


def _no_workers(*args, **kwargs):
    raise _StartedWorkers(f"a process was started for input that must be refused: {args[0] if args else kwargs}")


class _Unblocker:
    """While a case runs, a reader blocked on one of the folder's named pipes is let go (a writer
    opens the pipe and closes it: the reader sees an empty file), and the pipe is remembered, so
    that a run that would block forever fails instead."""

    def __init__(self, d):
        self.fifos = [p for p in d.iterdir() if p.name.startswith("fifo.")]
        self.blocked, self.stop = [], threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self.stop.wait(1.0):
            for p in self.fifos:
                try:
                    fd = os.open(p, os.O_WRONLY | os.O_NONBLOCK)   # succeeds only with a reader there
                except OSError:
                    continue
                os.close(fd)
                self.blocked.append(p.name)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()


def _refused(argv, d, monkeypatch, capfd):
    """Run ``jflex ARGV`` in-process in ``d``: (exit status, stdout, stderr, the pipes it blocked
    on). Both streams are read at their file descriptors, so a line that a compiled library
    (LAPACK, XLA) writes past Python's streams is seen as well."""
    monkeypatch.chdir(d)
    monkeypatch.setattr(subprocess, "Popen", _no_workers)
    with _Unblocker(d) as fifos:
        try:
            code = main(argv)
        except SystemExit as e:             # argparse's refusals
            code = e.code
    out, err = capfd.readouterr()
    return code, out, err, fifos.blocked


def _one_line(err, names):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert names in lines[0], lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("argv, names", CASES, ids=[" ".join(a)[:80] for a, _ in CASES])
def test_bad_input_is_refused_in_one_line(argv, names, tmp_path, monkeypatch, capfd):
    files(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    before = _snapshot(tmp_path)
    code, out, err, blocked = _refused(argv, tmp_path, monkeypatch, capfd)
    assert not blocked, f"the run blocked on the named pipe {blocked[0]}"
    assert code == 2, (code, err)
    assert out == "", f"a refusal printed on stdout: {out[-500:]!r}"
    assert _one_line(err, names.replace("{d}", str(tmp_path))).startswith("jflex: error:")
    assert _snapshot(tmp_path) == before, "a file was created or modified"


@pytest.mark.parametrize("argv, names", DIVERGED, ids=[" ".join(a)[:80] for a, _ in DIVERGED])
def test_a_diverged_result_is_exit_1_and_one_line(argv, names, tmp_path, monkeypatch, capfd):
    files(tmp_path)
    before = _snapshot(tmp_path)
    code, _, err, _ = _refused(argv, tmp_path, monkeypatch, capfd)
    assert code == 1, (code, err)
    _one_line(err, names)
    assert _snapshot(tmp_path) == before, "a file was created or modified"


@pytest.mark.parametrize("name, value", ENVIRONMENT, ids=[f"{n}={v!r}" for n, v in ENVIRONMENT])
def test_a_bad_environment_is_refused_or_ignored_in_one_line(name, value, tmp_path, monkeypatch, capfd):
    files(tmp_path)
    monkeypatch.setenv(name, value.replace("{d}", str(tmp_path)))
    before = _snapshot(tmp_path)
    code, _, err, _ = _refused(["shaper", "zv", "--omega-n", "5"], tmp_path, monkeypatch, capfd)
    assert code in (0, 2), (code, err)
    _one_line(err, name)
    assert _snapshot(tmp_path) == before, "a file was created or modified"


# only a hang ends here: a worker that cannot reach its coordinator must say so and stop
HANG_S = 120


@pytest.mark.parametrize("argv, names", DISTRIBUTED, ids=[" ".join(a[6:])[:80] for a, _ in DISTRIBUTED])
def test_a_bad_launcher_address_is_refused_in_one_line(argv, names, tmp_path):
    files(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    before = _snapshot(tmp_path)
    marker = uuid.uuid4().hex            # inherited by every process the run starts
    env = dict(os.environ, JFLEX_CACHE_DIR="off", JFLEX_TEST_MARKER=marker)
    env.setdefault("JAX_PLATFORMS", "cpu")
    try:
        r = subprocess.run([sys.executable, "-m", "jflex.cli", *argv], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=HANG_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"jflex {' '.join(argv)} hangs (no end after {HANG_S} s)")
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert _one_line(r.stderr, names).startswith("jflex: error:")
    assert _snapshot(tmp_path) == before, "a file was created or modified"
    assert not carrying("JFLEX_TEST_MARKER", marker), "the refused run left a process behind"
