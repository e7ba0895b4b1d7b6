"""Experiments designed by gradient (`jflex excite --design`): the Fisher information against
finite differences of the rollout, the design's gradient against central differences, and a
designed experiment identified on records of the independent SciPy rig (tests/_rig.py): its
values better determined than under the PRBS of the same force bound, duration and loop, and
the stds the fits report as the design predicted. benchmarks/experiment_design.py measures the
same over ten seeds of six values."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

import jflex
from jflex.cli import main
from tuning._experiment_design import Setting, _start, _value_and_grad, design_experiment, information, lines
from tuning._experiment_design import noise_levels
from tuning._fit_keys import parse_fits, plant_at
from tuning._identification import identify_plant

from _rig import RigParams, record

T = 1e-3
KEYS = ["plant.joint_stiffness[0]", "plant.joint_damping[0]", "plant.cart_friction", "plant.cart_coulomb"]
RIG = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array([5.4, 440.0]), 9.8,
                np.array([0.01, 0.006]), 0.3, 0.2, 0.01)
SETS = ["plant.joint_stiffness=[5.4, 440.0]", "plant.joint_damping=[0.01, 0.006]", "plant.cart_friction=0.3",
        "plant.cart_coulomb=0.2", "simulation.noise_std=5e-5", "controller.encoder_resolution=1e-5",
        "controller.sample_period=0.001", "sensors.theta_noise=2e-4"]
OUTPUTS = ("x", "theta1")


def _setting(cfg, duration, track=0.0):
    return Setting(duration, 1 / T, 2.0, (0.1, 200.0), "pd", (20.0, 4.0), track, OUTPUTS,
                   noise_levels(jflex.sensors_from_config(cfg), OUTPUTS), 1)


@pytest.fixture(scope="module")
def model():
    cfg = jflex.resolve_config(sets=SETS, designs=False)
    plant = jflex.with_terms(jflex.plant_from_config(cfg))
    fits = tuple(parse_fits(KEYS, plant, []))
    return cfg, plant, fits, np.array([f.start for f in fits])


def test_the_information_equals_finite_differences_of_the_rollout(model):
    cfg, plant, fits, values = model
    st = _setting(cfg, 0.4)
    _, u = jflex.excitation("prbs", 0.4, 1 / T, 2.0, (0.1, 200.0), seed=3)
    sigma = np.array(st.sigma)

    def outputs(log_values, x0=0.0):
        xs = jflex.forced_rollout_jit(plant_at(plant, fits, jnp.exp(log_values)), u, T,
                                      x0=jnp.zeros(6).at[0].set(x0))
        return np.asarray(xs)[:-1][:, [0, 1]] / sigma

    z, h = np.log(values), 1e-5
    cols = [(outputs(z + h * e) - outputs(z - h * e)) / (2 * h) for e in np.eye(z.size)]
    cols.append((outputs(z, h) - outputs(z, -h)) / (2 * h))
    J = np.stack([c.ravel() for c in cols], axis=1)
    F = J.T @ J
    P = z.size
    schur = F[:P, :P] - np.outer(F[:P, P], F[P, :P]) / F[P, P]
    got = np.asarray(information(plant, fits, jnp.asarray(values), jnp.asarray(u), st=st))
    np.testing.assert_allclose(got, schur, rtol=1e-5)


def _rig_fit(cfg, u_exc, seed):
    rec = record(RIG, u_exc, T, seed=seed, x_noise=5e-5, encoder=1e-5, theta_noise=2e-4, outputs=OUTPUTS,
                 pd=(20.0, 4.0))
    r = jflex.Record(f"seed{seed}.csv", rec["time"], rec["u"], {k: rec[k] for k in OUTPUTS}, T)
    return identify_plant(cfg, [r], KEYS).results


def _gradient_check(cfg, plant, fits, values, st):
    """The design's gradient at its start against central differences of its objective along a
    random direction (the program the design runs, so compiled once for both)."""
    t = jnp.arange(round(st.duration / T)) * T
    freqs = jnp.asarray(lines(plant, st.duration, st.band, 1 / T))
    params = _start(np.asarray(freqs))
    args = (t, plant, fits, jnp.asarray(values), st, "a-optimal", freqs)
    _, grad = _value_and_grad(params, *args)
    direction = {k: jnp.asarray(np.random.default_rng(0).standard_normal(v.shape)) for k, v in params.items()}
    h = 1e-5
    plus, _ = _value_and_grad({k: params[k] + h * direction[k] for k in params}, *args)
    minus, _ = _value_and_grad({k: params[k] - h * direction[k] for k in params}, *args)
    along = sum(float(jnp.vdot(grad[k], direction[k])) for k in params)
    assert along == pytest.approx(float(plus - minus) / (2 * h), rel=1e-5)


def test_a_designed_experiment_is_identified_on_the_rig_as_it_predicted(model):
    """1.5 s, four values; the design model is the rig's values. The design's gradient equals
    central differences. Measured: the worst-determined value's predicted relative std falls
    from the PRBS's by a factor of about 10, and the stds the rig's fits report are within a
    few % of the prediction; the test asks ≤ ½ and 30 %."""
    cfg, plant, fits, values = model
    st = _setting(cfg, 1.5, track=0.3)
    _gradient_check(cfg, plant, fits, values, st)
    d = design_experiment(cfg, KEYS, st, criterion="a-optimal", steps=20)
    assert np.max(np.abs(d.excitation)) < 2.0 and np.max(np.abs(d.x)) <= 0.15 + 1e-12
    assert np.max(d.std / values) <= 0.5 * np.max(d.prbs_std / values), (d.std, d.prbs_std)
    res = _rig_fit(cfg, d.excitation, seed=1)          # ten seeds: benchmarks/experiment_design.py
    assert res["converged"], res["failure"]
    for key, predicted, truth in zip(KEYS, d.std, values):
        p = res["parameters"][key]
        assert p["std"] == pytest.approx(predicted, rel=0.3), (key, p, predicted)
        assert abs(p["value"] - truth) < 4 * p["std"], (key, p, truth)


def test_the_cli_writes_the_excitation_and_the_prediction(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    sets = [a for s in SETS for a in ("--set", s)]
    assert main(["excite", *sets, "--design", "d-optimal", "--fit", "plant.cart_coulomb", "--fit",
                 "plant.joint_stiffness[0]=5.5", "--duration", "0.5", "--design-steps", "0", "--no-progress",
                 "--out", "d.csv", "--json", "d.json"]) == 0
    out = capsys.readouterr().out
    assert "predicted std" in out and "plant.cart_coulomb" in out
    j = json.loads((tmp_path / "d.json").read_text())
    assert j["signal"] == "designed" and j["design"]["criterion"] == "d-optimal" and j["design"]["steps"] == 0
    assert j["design"]["values"]["plant.joint_stiffness[0]"] == 5.5
    assert all(s > 0 for s in j["design"]["predicted_std"].values())
    header = next(line for line in (tmp_path / "d.csv").read_text().splitlines() if not line.startswith("#"))
    assert header == "time,u,x,excitation"
    rec = jflex.read_record(str(tmp_path / "d.csv"), n_links=2)
    assert sorted(rec.outputs) == ["x"]                      # the excitation column is not an output


@pytest.mark.parametrize("extra, words", [
    (["--design", "d-optimal"], ("--design d-optimal", "--fit")),
    (["--fit", "plant.cart_coulomb"], ("--fit", "--design")),
    (["--track", "1"], ("--track", "--design")),
    (["--design", "d-optimal", "--fit", "plant.cart_coulomb", "--signal", "chirp"], ("--signal", "--design")),
    (["--design", "d-optimal", "--fit", "plant.cart_coulomb", "--track", "-1"], ("--track -1", "positive")),
    (["--design", "d-optimal", "--fit", "plant.nothing"], ("--fit plant.nothing", "unknown")),
])
def test_bad_design_flags_are_refused_in_one_line(extra, words, tmp_path, capsys):
    code = main(["excite", "--set", "simulation.noise_std=5e-5", *extra, "--duration", "0.5",
                 "--out", str(tmp_path / "d.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not (tmp_path / "d.csv").exists()


def test_a_design_without_sensor_noise_is_refused(tmp_path, capsys):
    code = main(["excite", "--design", "d-optimal", "--fit", "plant.cart_coulomb=0.1", "--duration", "0.5",
                 "--out", str(tmp_path / "d.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "simulation.noise_std" in err, err
