"""The identification's parts on records made by the independent SciPy rig (tests/_rig.py),
never by jflex's own rollout: the forward-mode Jacobian against central differences, the
frequency-domain start, and the output-error fit with its covariance."""

import numpy as np
import pytest

import jflex
from tuning._fit_keys import parse_fits
from tuning._frequency_start import frequency_start
from tuning._identification import identify_plant
from tuning._output_error import Problem, evaluate
from tuning._segments import cut, initial_states, segment_length

from _rig import RigParams, record

T = 1e-3
TRUE_K = [5.4, 440.0]            # the rig: +8 % and −12 % from the paper's 5 and 500


@pytest.fixture(scope="module")
def rig_record():
    """A 2 s PD-loop record at 1 kHz of x, θ1, θ2 (noise 1e-5), lightly damped, no friction."""
    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array(TRUE_K), 9.8,
                    np.array([0.004, 0.004]))
    _, u = jflex.excitation("prbs", 2.0, 1000.0, 2.0, (0.1, 200.0), seed=4)
    rec = record(rig, u, T, seed=5, x_noise=1e-5, theta_noise=1e-5, outputs=("x", "theta1", "theta2"),
                 pd=(20.0, 4.0))
    outputs = {k: rec[k] for k in ("x", "theta1", "theta2")}
    return jflex.Record("rig.csv", rec["time"], rec["u"], outputs, T)


def _problem(rec, keys, segment=0.5):
    nominal = jflex.plant_from_config(jflex.resolve_config(sets=["plant.joint_damping=[0.004, 0.004]"]))
    fits = parse_fits(keys, nominal, [rec])
    seg = cut([rec], 2, segment_length([rec], segment))
    X0 = initial_states(seg, 3, T)
    rest = np.zeros_like(X0)
    rest[:, 0] = rec.outputs["x"][0]
    return Problem(jflex.with_terms(nominal), tuple(fits), seg, T, 1, rest, False), fits, X0


def test_the_jacobian_equals_central_differences(rig_record):
    prob, fits, X0 = _problem(rig_record, ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]",
                                          "plant.joint_damping[1]"])
    theta = np.log([f.start for f in fits])
    (y, end), (dy, dend) = evaluate(prob, theta, X0, jacobian=True)
    for j in range(theta.size):
        h = np.zeros_like(theta)
        h[j] = 1e-6
        fd = (np.asarray(evaluate(prob, theta + h, X0)[0]) - np.asarray(evaluate(prob, theta - h, X0)[0])) / 2e-6
        np.testing.assert_allclose(np.asarray(dy[0])[..., j], fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))


def test_the_frequency_start_finds_the_structural_mode(rig_record):
    prob, fits, _ = _problem(rig_record, ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]"])
    theta = frequency_start(prob.plant, fits, [rig_record], np.log([f.start for f in fits]))
    # the 639 rad/s mode moves to the rig's 600 rad/s: k2 from 500 to within 1 % of 440
    assert np.exp(theta[1]) == pytest.approx(TRUE_K[1], rel=1e-2)


def test_the_95_percent_intervals_cover_the_truth_over_40_noise_seeds():
    """The issue's calibration check: one rig trajectory (1.2 s, PD loop), 40 draws of its sensor
    noise, two fitted stiffnesses; each value's 95 % interval must hold the truth in ≥ 85 % of
    the replicates (measured: 77 of the 80 intervals; z = (fit − truth)/std has mean +0.12 and
    −0.24, spread 1.06 and 1.07)."""
    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array(TRUE_K), 9.8,
                    np.array([0.004, 0.004]))
    _, u = jflex.excitation("prbs", 1.2, 1000.0, 2.0, (0.1, 200.0), seed=6)
    clean = record(rig, u, T, seed=0, x_noise=0.0, outputs=("x", "theta1", "theta2"), pd=(20.0, 4.0))
    cfg = jflex.resolve_config(sets=["plant.joint_damping=[0.004, 0.004]"])
    keys = ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]"]
    covered, z = np.zeros(2, dtype=int), []
    for seed in range(40):
        rng = np.random.default_rng(100 + seed)
        outputs = {k: clean[k] + 1e-5 * rng.standard_normal(clean[k].size) for k in ("x", "theta1", "theta2")}
        rec = jflex.Record("rig.csv", clean["time"], clean["u"], outputs, T)
        res = identify_plant(cfg, [rec], keys, segment=0.3).results
        assert res["converged"]
        covered += [p["ci95"][0] <= k <= p["ci95"][1] for p, k in zip(res["parameters"].values(), TRUE_K)]
        z.append([(p["value"] - k) / p["std"] for p, k in zip(res["parameters"].values(), TRUE_K)])
    assert np.all(covered >= 34), (covered, np.round(z, 2))


def test_six_values_of_a_damped_frictional_rig_come_back_within_three_std():
    """Both stiffnesses (+8 %, −12 %), both joint dampers, viscous and Coulomb friction, from the
    paper's start (no damping, no friction: the stated starts), on a 3 s PD-loop record of the
    independent rig with a 1 µm encoder on x."""
    truth = {"plant.joint_stiffness[0]": 5.4, "plant.joint_stiffness[1]": 440.0, "plant.joint_damping[0]": 0.01,
             "plant.joint_damping[1]": 0.006, "plant.cart_friction": 0.3, "plant.cart_coulomb": 0.2}
    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array(TRUE_K), 9.8,
                    np.array([0.01, 0.006]), 0.3, 0.2, 0.01)
    _, u = jflex.excitation("prbs", 3.0, 1000.0, 2.0, (0.1, 200.0), seed=7)
    rec = record(rig, u, T, seed=8, x_noise=1e-5, encoder=1e-6, theta_noise=1e-5,
                 outputs=("x", "theta1", "theta2"), pd=(20.0, 4.0))
    rec = jflex.Record("rig.csv", rec["time"], rec["u"], {k: rec[k] for k in ("x", "theta1", "theta2")}, T)
    res = identify_plant(jflex.resolve_config(), [rec], list(truth)).results
    assert res["converged"] and res["continuity_defect"] < 1e-6
    for key, value in truth.items():
        p = res["parameters"][key]
        assert abs(p["value"] - value) < 3 * p["std"], (key, p, value)
    # the noise levels come back from the residuals: 1e-5 on the angles, and on x with the
    # encoder's rounding, √(1e-10 + 1e-12/12)
    np.testing.assert_allclose(list(res["noise_std"].values()), 1e-5, rtol=0.1)


def _in_record_order(prob, y):
    """Segment outputs (S, L, ny) laid out along their record (one record here)."""
    seg = prob.segments
    out = np.full((int(np.max(seg.start)) + seg.u.shape[1], y.shape[2]), np.nan)
    for s in range(y.shape[0]):
        rows = seg.mask[s, :, 0] > 0
        out[seg.start[s]:seg.start[s] + int(rows.sum())] = y[s][rows]
    return out[~np.isnan(out[:, 0])]


def test_the_start_is_judged_on_each_record_run_from_rest_through_its_segments():
    """`chained`, the outputs the start's comparison reads: each record from rest, every later
    segment from the end of the one before. On a noise-free rig record from rest, cut in 0.5 s
    segments or not, it is the rig's own run (measured: within 1e-12); each segment from its
    own data-based state (rates fitted to its first samples) drifts by millimetres."""
    from tuning._identification import chained

    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array(TRUE_K), 9.8, np.array([0.004, 0.004]))
    _, u = jflex.excitation("prbs", 2.0, 1000.0, 2.0, (0.1, 200.0), seed=4)
    clean = record(rig, u, T, seed=0, x_noise=0.0, outputs=("x", "theta1", "theta2"), pd=(20.0, 4.0))
    rec = jflex.Record("rig.csv", clean["time"], clean["u"], {k: clean[k] for k in ("x", "theta1", "theta2")}, T)
    measured = np.stack([clean[k] for k in ("x", "theta1", "theta2")], axis=1)
    keys = [f"plant.joint_stiffness[0]={TRUE_K[0]}", f"plant.joint_stiffness[1]={TRUE_K[1]}"]
    for segment in (0.5, 0.0):
        prob, fits, X0 = _problem(rec, keys, segment)
        X0[prob.segments.first, 0] = 0.0          # the rig's start (the fit leaves the cart's position free)
        theta = np.log([f.start for f in fits])
        np.testing.assert_allclose(_in_record_order(prob, chained(prob, theta, X0)), measured, rtol=0, atol=1e-9)
    prob, fits, X0 = _problem(rec, keys, 0.5)
    own = _in_record_order(prob, np.asarray(evaluate(prob, np.log([f.start for f in fits]), X0)[0]))
    assert np.max(np.abs(own - measured)[:, 0]) > 1e-3        # measured: 3.6 mm of the cart's drift


def test_a_dip_of_the_force_spectrum_is_not_taken_for_a_mode():
    """A finite record's force spectrum has deep dips, and the response estimate ``S_uy / S_uu``
    divides the noise by one there: a peak no mode made. A white force with a notch at 500 rad/s
    and an output it does not move: the frequency start finds no resonance at the notch."""
    from tuning import _frequency_start

    rng = np.random.default_rng(3)
    n = 8192
    U = np.fft.rfft(rng.normal(size=n))
    w = 2 * np.pi * np.fft.rfftfreq(n, T)
    k = int(np.argmin(np.abs(w - 500.0)))
    U[k - 1:k + 2] *= 1e-3
    u = np.fft.irfft(U, n)
    rec = jflex.Record("notch.csv", np.arange(n) * T, u, {"x": 1e-3 * rng.normal(size=n)}, T)
    found = _frequency_start.measured_modes([rec], np.array([520.0]))[0]
    assert not abs(found - w[k]) < 0.01 * w[k], found
