"""What an identification says of itself, on records of the independent SciPy rig (tests/_rig.py):
converged at the noise floor of an output that is mostly noise, a failure where the model cannot
explain its record, a value the data do not determine, a value held on its bound, and the
validation of a fitted model on a held-out record (MATLAB's compare and resid)."""

import json

import numpy as np
import pytest

import jflex
from jflex.cli import main
from tuning._identification import identify_plant
from tuning._output_error import CHI2_GAIN, STEP_IN_STD
from tuning._residuals import LAGS, correlations
from tuning._validation import summary, validated

from _rig import RigParams, record, write_csv

T = 1e-3
TRUTH = {"plant.joint_stiffness[0]": 5.4, "plant.joint_stiffness[1]": 440.0, "plant.joint_damping[0]": 0.01,
         "plant.joint_damping[1]": 0.006, "plant.cart_friction": 0.3, "plant.cart_coulomb": 0.2}
RIG = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array([5.4, 440.0]), 9.8,
                np.array([0.01, 0.006]), 0.3, 0.2, 0.01)
# the truth as a config: the plant the validation runs
TRUE_SETS = ["plant.joint_stiffness=[5.4, 440.0]", "plant.joint_damping=[0.01, 0.006]", "plant.cart_friction=0.3",
             "plant.cart_coulomb=0.2"]


def _record(name, seconds, seed, signal_seed):
    """A PD-loop record of x (5e-5 m noise, 10 µm encoder), θ1 and θ2 (2e-4 rad noise: θ2's swing
    is barely above it)."""
    _, u = jflex.excitation("prbs", seconds, 1000.0, 2.0, (0.1, 200.0), seed=signal_seed)
    rec = record(RIG, u, T, seed=seed, x_noise=5e-5, encoder=1e-5, theta_noise=2e-4,
                 outputs=("x", "theta1", "theta2"), pd=(20.0, 4.0))
    return rec


def _as_record(name, rec, samples=None):
    cut = slice(0, samples)
    return jflex.Record(name, rec["time"][cut], rec["u"][cut], {k: rec[k][cut] for k in ("x", "theta1", "theta2")}, T)


@pytest.fixture(scope="module")
def records():
    return _record("fit.csv", 4.0, seed=8, signal_seed=7), _record("held-out.csv", 3.0, seed=9, signal_seed=11)


def test_white_noise_passes_the_whiteness_test_and_a_slow_residual_does_not():
    rng = np.random.default_rng(0)
    outside = [correlations(rng.standard_normal(5000), rng.standard_normal(5000)).auto_outside for _ in range(200)]
    # Binomial(25, 0.01): on average 0.25 lags outside; more than 3 about once in 10⁴
    assert np.mean(outside) == pytest.approx(0.25, abs=0.12) and max(outside) <= 3
    t = np.arange(5000) * T
    slow = correlations(1e-4 * np.sin(2 * np.pi * t) + 1e-5 * rng.standard_normal(t.size), np.zeros(t.size))
    assert not slow.white and slow.auto_outside == LAGS
    assert slow.band == pytest.approx(2.5758 / np.sqrt(5000), rel=1e-4)
    # residuals at rounding level (an exact record) have nothing left to explain
    signal = np.sin(2 * np.pi * t)
    assert correlations(1e-13 * np.sin(7 * t), np.zeros(t.size), signal).white
    assert not correlations(1e-6 * np.sin(7 * t), np.zeros(t.size), signal).white


def test_six_values_at_the_noise_floor_converge_and_validate_on_a_held_out_record(records):
    """θ2 is mostly noise (the fit explains about 20 % of it), yet the fit is at its minimum:
    converged, every value within 3 std. On a held-out record (another seed and signal) the
    model's x fit is ≥ 95 % and its residuals are white; with k1 10 % off they are not."""
    fit_rec, held = _as_record("fit.csv", records[0]), _as_record("held-out.csv", records[1])
    out = identify_plant(jflex.resolve_config(), [fit_rec], list(TRUTH))
    res = out.results
    assert res["converged"] and res["failure"] is None, res["failure"]
    assert res["gap"]["step_std"] < STEP_IN_STD and res["gap"]["chi2"] < CHI2_GAIN
    assert res["fit_percent"]["fit.csv"]["theta2"] < 40.0          # mostly noise
    for key, value in TRUTH.items():
        p = res["parameters"][key]
        assert abs(p["value"] - value) < 3 * p["std"], (key, p, value)
    assert not res["warnings"], res["warnings"]

    good = summary(validated(out.config, held))
    assert good["fit_percent"]["x"] >= 95.0 and good["samples"] == 3000
    assert all(good["white"].values()), good
    wrong = dict(out.config, plant=dict(out.config["plant"]))
    wrong["plant"]["joint_stiffness"] = [1.1 * out.config["plant"]["joint_stiffness"][0],
                                         out.config["plant"]["joint_stiffness"][1]]
    bad = summary(validated(wrong, held))
    # measured: x 98.8 → 97.4 %, θ1 95.4 → 70.2 %, every x and θ1 lag outside the band
    assert bad["fit_percent"]["x"] < good["fit_percent"]["x"] - 1.0, (bad, good)
    assert bad["fit_percent"]["theta1"] < good["fit_percent"]["theta1"] - 10.0, (bad, good)
    assert not bad["white"]["x"] and bad["autocorrelation_outside"]["x"] > 0.5, bad


def test_a_record_the_model_cannot_fit_exits_1_with_its_reason(records, tmp_path, monkeypatch, capsys):
    """The frictional rig's record fitted by a frictionless model (the two stiffnesses and the
    Coulomb smoothing velocity, which does nothing without a Coulomb force): exit 1, the reason
    names the outputs left unexplained, and the smoothing velocity's std is not determined
    (null, with a warning), never 0."""
    monkeypatch.chdir(tmp_path)
    write_csv(tmp_path / "rig.csv", {k: v[:1500] for k, v in records[0].items()})
    code = main(["identify", "rig.csv", "--fit", "plant.joint_stiffness[0]", "--fit", "plant.joint_stiffness[1]",
                 "--fit", "plant.coulomb_velocity=0.01", "--json", "out.json"])
    err = capsys.readouterr().err.splitlines()
    assert code == 1
    assert err[-1].startswith("jflex: the fit failed after") and "the model does not explain x" in err[-1], err
    assert any("plant.coulomb_velocity is not determined by the data" in line for line in err), err
    res = json.loads((tmp_path / "out.json").read_text())
    assert res["converged"] is False and "does not explain" in res["failure"]
    assert res["parameters"]["plant.coulomb_velocity"]["std"] is None
    assert res["parameters"]["plant.joint_stiffness[0]"]["std"] > 0


def test_a_value_whose_optimum_is_beyond_its_bound_stops_on_it_with_a_warning(records):
    rec = _as_record("rig.csv", records[0], 1500)
    cfg = jflex.resolve_config(sets=TRUE_SETS)
    out = identify_plant(cfg, [rec], ["plant.joint_stiffness[1]=420:300:430"])
    p = out.results["parameters"]["plant.joint_stiffness[1]"]
    assert p["value"] == pytest.approx(430.0, rel=1e-12) and p["std"] is None and p["ci95"] is None
    assert any("ended on its bound HIGH 430" in w for w in out.results["warnings"]), out.results["warnings"]
    # the bound held: within it, the unbounded fit from the same start finds the truth
    free = identify_plant(cfg, [rec], ["plant.joint_stiffness[1]=420"]).results["parameters"]["plant.joint_stiffness[1]"]
    assert abs(free["value"] - 440.0) < 3 * free["std"]


def test_stiction_and_the_stribeck_velocity_are_identifiable_from_a_record_that_crosses_zero_velocity():
    """The rig with a breakaway force 1.5× its Coulomb force (Stribeck velocity 0.02 m/s) in the
    PD loop, whose PRBS reverses the cart hundreds of times: the Coulomb force, the breakaway
    force and the Stribeck velocity from 25 %, 17 % and 50 % off (measured on 6 s: converged in
    27 iterations, each within 1 std)."""
    rig = RIG._replace(cart_stiction=0.3, stribeck_velocity=0.02)
    _, u = jflex.excitation("prbs", 3.0, 1000.0, 2.0, (0.1, 200.0), seed=7)
    rec = record(rig, u, T, seed=8, x_noise=1e-5, encoder=1e-6, theta_noise=1e-5,
                 outputs=("x", "theta1", "theta2"), pd=(20.0, 4.0))
    cfg = jflex.resolve_config(sets=TRUE_SETS[:3])
    res = identify_plant(cfg, [_as_record("stiction.csv", rec)],
                         ["plant.cart_coulomb=0.15", "plant.cart_stiction=0.25", "plant.stribeck_velocity=0.03"]).results
    assert res["converged"], res["failure"]
    for key, value in (("plant.cart_coulomb", 0.2), ("plant.cart_stiction", 0.3), ("plant.stribeck_velocity", 0.02)):
        p = res["parameters"][key]
        assert abs(p["value"] - value) < 3 * p["std"], (key, p)


def test_an_exact_record_is_explained(tmp_path, monkeypatch, capsys):
    """A record without sensor noise (`jflex excite`'s defaults: the model's own, so its residuals
    are rounding): nothing is left to explain, and the stds are the rounding's, so converged."""
    monkeypatch.chdir(tmp_path)
    assert main(["excite", "--duration", "2", "--out", "exact.csv"]) == 0
    assert main(["identify", "exact.csv", "--fit", "plant.joint_stiffness[0]", "--json", "id.json"]) == 0
    res = json.loads((tmp_path / "id.json").read_text())
    assert res["converged"] is True and res["failure"] is None
    assert res["parameters"]["plant.joint_stiffness[0]"]["value"] == pytest.approx(5.0, rel=1e-9)


def test_a_cart_only_record_fitted_from_the_truth_converges_at_its_minimum():
    """x alone (5e-5 m noise, 10 µm encoder), 10 s of PRBS in the PD loop, the rig's stiffnesses
    +15 % and −15 % from the paper's, six values started at the truth, the output-error fit
    itself (`tuning._output_error.identify`, without the staged start of a cart-only record).
    Each step is judged on the trajectory it stands for (`tuning._output_error.chain`). With a
    merit that also charged the linearisation's defects, ½‖c/τ‖² at τ = 1e-6 of each state's
    size, this fit crept for 436 iterations (117 s) and ended "not at its minimum" (measured at
    b5f0872); now it converges in 11 (the bound below leaves room for another machine's
    arithmetic)."""
    from tuning._identification import _slowest_period, prepare
    from tuning._output_error import identify
    from tuning._segments import initial_states

    from test_cart_only import RIGS, _cart_record

    (k1, k2), (c1, c2), viscous, coulomb = RIGS[0]          # the record is rig 0's, 10 s
    truth = {"plant.joint_stiffness[0]": k1, "plant.joint_stiffness[1]": k2, "plant.joint_damping[0]": c1,
             "plant.joint_damping[1]": c2, "plant.cart_friction": viscous, "plant.cart_coulomb": coulomb}
    rec = _cart_record(0)
    cfg = jflex.resolve_config()
    prob, fits, noise = prepare(cfg, [rec], [f"{k}={v!r}" for k, v in truth.items()], initial="rest", segment=0.5)
    X0 = initial_states(prob.segments, prob.plant.n_dof, prob.period)
    theta = np.log(list(truth.values()))
    fit = identify(prob, theta, X0, noise=noise, slowest_period=_slowest_period(jflex.plant_from_config(cfg)))
    assert fit.converged, fit.gap
    assert fit.iterations <= 100, fit.iterations
    assert fit.defect < 1e-9, fit.defect
    assert np.all(np.abs(fit.theta - theta) < 3 * np.sqrt(np.diag(fit.cov))), (np.exp(fit.theta), fit.cov)
