"""Identification from the cart encoder alone: records of x only (5e-5 m noise, 10 µm encoder)
made by the independent SciPy rig (tests/_rig.py) in the PD loop, on five rigs whose stiffnesses
are up to ±15 % from the paper's and whose damping and friction the fit does not know. All six
values are fitted from the paper's start (the stated starts, no damping, no friction); the
higher mode is found by the staged start of `tuning._cart_only`."""

import numpy as np
import pytest

import jflex
from tuning._cart_only import _candidates, held_modes
from tuning._identification import identify_plant

from _rig import RigParams, record

T = 1e-3
KEYS = ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]", "plant.joint_damping[0]", "plant.joint_damping[1]",
        "plant.cart_friction", "plant.cart_coulomb"]
# (stiffnesses, dampers, viscous N·s/m, Coulomb N): +15/−15 %, −12/+12 %, +6/−6 %, −6/+8 %, +12/−12 %
RIGS = [([5.75, 425.0], [0.01, 0.006], 0.3, 0.2), ([4.4, 560.0], [0.02, 0.004], 0.2, 0.3),
        ([5.3, 470.0], [0.005, 0.01], 0.4, 0.15), ([4.7, 540.0], [0.015, 0.008], 0.25, 0.25),
        ([5.6, 440.0], [0.008, 0.005], 0.35, 0.1)]


def _cart_record(i: int, seconds: float = 10.0) -> jflex.Record:
    """Rig ``i``'s PD-loop PRBS record (2 N, 0.1–200 Hz) of x alone, ``seconds`` long."""
    k, c, viscous, coulomb = RIGS[i]
    rig = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array(k), 9.8, np.array(c), viscous,
                    coulomb, 0.01)
    _, u = jflex.excitation("prbs", seconds, 1000.0, 2.0, (0.1, 200.0), seed=20 + i)
    rec = record(rig, u, T, seed=40 + i, x_noise=5e-5, encoder=1e-5, outputs=("x",), pd=(20.0, 4.0))
    return jflex.Record(f"cart{i}.csv", rec["time"], rec["u"], {"x": rec["x"]}, T)


@pytest.mark.parametrize("i", range(len(RIGS)))
def test_six_values_from_the_cart_encoder_alone(i):
    """Exit 0 (converged), k1 within 2 %, viscous and Coulomb friction within 5 %, and k2 within
    3 std or named in a warning as undetermined. Measured: k1 within 0.2 %, the friction within
    2.5 %, k2 within 2.5 std on all five."""
    k, _, viscous, coulomb = RIGS[i]
    res = identify_plant(jflex.resolve_config(), [_cart_record(i)], KEYS).results
    assert res["converged"], res["failure"]
    p = {key: v["value"] for key, v in res["parameters"].items()}
    assert abs(p["plant.joint_stiffness[0]"] / k[0] - 1) < 0.02, p
    assert abs(p["plant.cart_friction"] / viscous - 1) < 0.05, p
    assert abs(p["plant.cart_coulomb"] / coulomb - 1) < 0.05, p
    k2 = res["parameters"]["plant.joint_stiffness[1]"]
    named = any("plant.joint_stiffness[1]" in w for w in res["warnings"])
    assert named or (k2["std"] is not None and abs(k2["value"] - k[1]) < 3 * k2["std"]), (k2, res["warnings"])


def test_the_second_stiffness_alone_from_the_cart_encoder():
    """k2 alone from 500 (truth 440), every other value known, on 6 s of x: the scan alone places
    it (no other value to fit first). Such a fit was once reported converged at 669 ± 0.25 for
    480 (issue 38's record); with the scan's cart start taken from the first noisy sample instead
    of shifted to its best, this one ended at 849 (exit 1). Measured now: 439.92 ± 0.36."""
    k, c, viscous, coulomb = RIGS[4]
    rec = _cart_record(4, seconds=6.0)
    cfg = jflex.resolve_config(sets=[f"plant.joint_stiffness=[{k[0]}, 500.0]", f"plant.joint_damping={c}",
                                     f"plant.cart_friction={viscous}", f"plant.cart_coulomb={coulomb}"])
    res = identify_plant(cfg, [rec], ["plant.joint_stiffness[1]"]).results
    assert res["converged"], res["failure"]
    p = res["parameters"]["plant.joint_stiffness[1]"]
    assert abs(p["value"] - k[1]) < 3 * p["std"], p


def test_only_a_cart_only_record_stages_the_higher_stiffnesses():
    """The staged start holds the stiffnesses above the first joint's (with their dampers) where x
    is the only output, and nothing where an angle is recorded too."""
    from tuning._identification import prepare

    t = np.arange(2000) * T
    wave = np.sin(7.0 * t)
    rec = jflex.Record("x.csv", t, wave, {"x": 1e-3 * wave}, T)
    prob, _, _ = prepare(jflex.resolve_config(), [rec], KEYS, initial="rest", segment=0.5)
    assert held_modes(prob) == [(1, 3)]
    both = jflex.Record("xt.csv", t, wave, {"x": 1e-3 * wave, "theta1": 1e-4 * wave}, T)
    prob, _, _ = prepare(jflex.resolve_config(), [both], KEYS, initial="rest", segment=0.5)
    assert held_modes(prob) == []


def test_the_candidates_are_the_lowest_local_minima_apart():
    """`_candidates`: the lowest local minima along each damper's row, 2 % apart in the stiffness."""
    from tuning import _cart_only as co

    ks = np.linspace(np.log(250.0), np.log(1000.0), co.POINTS)
    grid = np.zeros((2 * co.POINTS, 2))
    grid[:, 0] = np.concatenate([ks, ks])
    grid[:, 1] = np.repeat([0.0, 1.0], co.POINTS)
    bumps = lambda centres, depths: 1.0 - sum(d * np.exp(-((ks - np.log(c)) / 0.004) ** 2)
                                              for c, d in zip(centres, depths))
    error = np.concatenate([bumps([300.0, 440.0, 443.0], [0.5, 0.9, 0.8]), bumps([600.0, 800.0], [0.7, 0.3])])
    got = [(float(np.exp(g[0])), int(g[1])) for g in _candidates(grid, error, 0)]
    # 443 is within 2 % of 440; each within a grid step (0.23 %) of its bump's centre
    np.testing.assert_allclose([c for c, _ in got], [440.0, 600.0, 300.0, 800.0], rtol=2.5e-3)
    assert [r for _, r in got] == [0, 1, 0, 1]
