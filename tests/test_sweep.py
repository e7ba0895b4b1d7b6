"""Robustness sweeps (issue 7): per-sample metrics = individual rollouts, chunks and resume,
redesign, and the boundary (sharding over devices and processes: test_distributed.py)."""

import json
import os

import numpy as np
import pytest

import jflex
from jflex.runs import _sweep
from jflex.cli import main

T = ["simulation.t_final=1.6"]
VARY = ["plant.joint_stiffness[0]=4:6", "plant.link_masses[1]=-20%:+20%"]


def run_case(plant, d, cfg, case):
    """One case of ``cfg`` under the design ``d``, rolled out on ``plant``."""
    return jflex.simulate_jit(jflex.experiment(cfg, case, d).replace(plant=plant))


@pytest.fixture(scope="module")
def small():
    cfg = jflex.resolve_config(sets=T)
    plant = jflex.plant_from_config(cfg)
    varies = _sweep.parse_varies(VARY, plant)
    values = _sweep.draw(varies, samples=10, seed=1)
    return cfg, varies, values, _sweep.setup(cfg, varies, "two_mode", chunk=4)


def test_sweep_metrics_equal_individual_rollouts(small):
    cfg, varies, values, s = small
    metrics, _ = _sweep.run(s, values, progress=False)
    d = jflex.design_from_config(cfg)
    plant = d.plant
    for i, row in enumerate(values):
        p = plant._replace(joint_stiffness=plant.joint_stiffness.at[0].set(row[0]),
                           link_masses=plant.link_masses.at[1].set(row[1]))
        m, _ = run_case(p, d, cfg, "two_mode")
        ref = jflex.summary(m)
        for k, v in jflex.table4(m).items():
            assert metrics[k][i] == pytest.approx(v, rel=1e-10, abs=1e-13), (i, k)
        assert metrics["t_s"][i] == pytest.approx(ref["t_s"], rel=1e-10)
        assert bool(metrics["diverged"][i]) == ref["diverged"]


def test_interrupted_sweep_resumes_without_loss_or_repeat(small, tmp_path):
    cfg, varies, values, s = small
    full, _ = _sweep.run(s, values, progress=False)
    done = []

    def stop_after_first(i):
        done.append(i)
        if i == 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _sweep.run(s, values, checkpoint=tmp_path, progress=False, on_chunk=stop_after_first)
    assert sorted(p.name for p in tmp_path.glob("chunk_*.npz")) == ["chunk_000000.npz"]
    resumed, _ = _sweep.run(s, values, checkpoint=tmp_path, resume=True, progress=False, on_chunk=done.append)
    assert done == [0, 1, 2]                    # chunk 0 once before the stop, then only 1 and 2
    for k in full:
        np.testing.assert_array_equal(resumed[k], full[k])
    with pytest.raises(ValueError, match="already holds chunks"):
        _sweep.run(s, values, checkpoint=tmp_path, progress=False)
    other = _sweep.draw(varies, samples=10, seed=2)
    with pytest.raises(ValueError, match="different sweep"):
        _sweep.run(s, other, checkpoint=tmp_path, resume=True, progress=False)


def test_redesign_equals_a_design_on_each_plant():
    cfg = jflex.resolve_config(sets=T)
    plant = jflex.plant_from_config(cfg)
    varies = _sweep.parse_varies(["plant.joint_stiffness[1]=300:450"], plant)
    values = np.array([[300.0], [450.0]])
    s = _sweep.setup(cfg, varies, "two_mode", redesign=True, chunk=2)
    metrics, _ = _sweep.run(s, values, progress=False)
    for i, k2 in enumerate(values[:, 0]):
        c = jflex.resolve_config(sets=T + [f"plant.joint_stiffness=[5.0, {k2}]"])
        d = jflex.design_from_config(c)
        p = d.plant
        m, _ = run_case(p, d, c, "two_mode")
        for k, v in jflex.table4(m).items():
            assert metrics[k][i] == pytest.approx(v, rel=1e-8, abs=1e-12), (i, k)


@pytest.mark.parametrize("vary,expected", [
    ("plant.stiffness[0]=1:2", "unknown plant key 'stiffness'"),
    ("plant.joint_stiffness[2]=1:2", "index 2 is out of range"),
    ("plant.joint_stiffness[0]=6:4", "LOW = 6 is above HIGH = 4"),
    ("plant.link_masses[1]=-0.01:0.05", "must stay positive"),
    ("plant.cart_mass=-150%:+20%", "must stay positive"),
    ("joint_stiffness=1:2", "malformed"),
])
def test_bad_sweep_input_is_one_line(vary, expected, cli_error):
    assert expected in cli_error(["sweep", "--vary", vary, "--samples", "4"])


def test_cli_json_keys_and_grid(tmp_path, capsys):
    out, npz = tmp_path / "s.json", tmp_path / "per-sample.dat"
    npz.write_bytes(b"an earlier file, replaced whole")
    assert main(["sweep", "--set", "simulation.t_final=1.6", "--vary", VARY[0], "--grid", "3",
                 "--case", "one_mode", "--json", str(out), "--no-progress", "--chunk", "3", "--npz", str(npz)]) == 0
    # the .npz is written atomically under exactly the name given, and that name is printed
    assert f"wrote {npz}" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["per-sample.dat", "s.json"]
    with np.load(npz) as z:
        assert z["params"].shape == (3, 1) and z["u_max"].shape == (3,)
    res = json.loads(out.read_text())
    for key in ("samples", "params", "metrics", "summary", "wall_s", "compile_s", "run_s"):
        assert key in res
    assert 0 < res["run_s"] < res["wall_s"] and res["compile_s"] > 0
    assert res["samples"] == 3 and res["params"]["plant.joint_stiffness[0]"] == [4.0, 5.0, 6.0]
    assert set(res["metrics"]) >= {"x_max", "theta1_max_deg", "theta2_max_deg", "dx_max", "u_max", "t_s", "diverged"}
    assert res["summary"]["worst"]["u_max"]["params"]["plant.joint_stiffness[0]"] in (4.0, 5.0, 6.0)


def test_host_devices_flags_respect_a_users_xla_flags(monkeypatch):
    from jflex.runs._devices import use_host_devices

    monkeypatch.setenv("XLA_FLAGS", "--mine")
    assert not use_host_devices() and os.environ["XLA_FLAGS"] == "--mine"
    monkeypatch.delenv("XLA_FLAGS")
    assert use_host_devices(3)
    assert "--xla_force_host_platform_device_count=3" in os.environ["XLA_FLAGS"]
    assert "--xla_cpu_multi_thread_eigen=false" in os.environ["XLA_FLAGS"]
