"""An experiment designed by gradient against the default PRBS, on records of the independent rig.

The rig (tests/_rig.py, SciPy DOP853, shares no code with jflex): the damped, frictional plant
of tests/test_identify_verdict.py, in the PD loop (20 N/m, 4 N·s/m), recording x (5e-5 m noise,
10 µm encoder), θ1 and θ2 (2e-4 rad). Six values are fitted: both stiffnesses, both joint
dampings, viscous and Coulomb friction.

1. A pilot: the default PRBS (±2 N, 0.1–200 Hz) of --duration s, identified from the paper's
   values. Its values are the design model, as a user designs the next experiment on what the
   first one gave.
2. The designs (`jflex excite --design d-optimal` and `a-optimal` in the library): the same
   duration, the same force bound (|excitation| ≤ 2 N), the same loop and the same track (the
   PRBS's own largest |x| in the design model).
3. For each of --seeds noise seeds: a rig record of the PRBS (its own PRBS seed and noise seed)
   and of each designed excitation (the noise seed), each identified from the pilot's values.

Reported per experiment and value: the design model's predicted std, the median of the stds the
fits report, the spread (std) of the fitted values over the seeds, and each experiment's worst-
determined value (the largest median relative std).

    python benchmarks/experiment_design.py [--duration 4] [--seeds 10] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

import jflex
from tuning import Setting, design_experiment, identify_plant, noise_levels

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _rig import RigParams, record  # noqa: E402  (the independent rig)

T = 1e-3
KEYS = ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]", "plant.joint_damping[0]",
        "plant.joint_damping[1]", "plant.cart_friction", "plant.cart_coulomb"]
TRUTH = [5.4, 440.0, 0.01, 0.006, 0.3, 0.2]
RIG = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array([5.4, 440.0]), 9.8,
                np.array([0.01, 0.006]), 0.3, 0.2, 0.01)
OUTPUTS = ("x", "theta1", "theta2")
SENSORS = ["simulation.noise_std=5e-5", "controller.encoder_resolution=1e-5", "controller.sample_period=0.001",
           "sensors.theta_noise=2e-4"]


def _record(u_exc, seed: int):
    rec = record(RIG, u_exc, T, seed=seed, x_noise=5e-5, encoder=1e-5, theta_noise=2e-4, outputs=OUTPUTS,
                 pd=(20.0, 4.0))
    return jflex.Record(f"seed{seed}.csv", rec["time"], rec["u"], {k: rec[k] for k in OUTPUTS}, T)


def _fit(cfg, u_exc, seed: int) -> dict:
    res = identify_plant(cfg, [_record(u_exc, seed)], KEYS).results
    return {"converged": bool(res["converged"]),
            "value": [res["parameters"][k]["value"] for k in KEYS],
            "std": [res["parameters"][k]["std"] for k in KEYS]}


def _config_at(values, sets=()):
    k1, k2, c1, c2, cv, fc = values
    return jflex.resolve_config(sets=[f"plant.joint_stiffness=[{k1!r}, {k2!r}]", f"plant.joint_damping=[{c1!r}, {c2!r}]",
                                      f"plant.cart_friction={cv!r}", f"plant.cart_coulomb={fc!r}", *SENSORS, *sets],
                                designs=False)


def _summary(fits: list[dict], predicted) -> dict:
    v = np.array([f["value"] for f in fits])
    s = np.array([f["std"] for f in fits], dtype=float)
    rel = np.median(s / v, axis=0)
    return {"converged": int(sum(f["converged"] for f in fits)), "predicted_std": list(map(float, predicted)),
            "median_std": np.median(s, axis=0).tolist(), "spread": np.std(v, axis=0, ddof=1).tolist(),
            "median_relative_std": rel.tolist(), "worst": KEYS[int(np.argmax(rel))], "worst_relative": float(rel.max()),
            "within_3_std": int(np.sum(np.all(np.abs(v - TRUTH) < 3 * s, axis=1)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--json")
    a = ap.parse_args()
    start = time.perf_counter()
    _, prbs0 = jflex.excitation("prbs", a.duration, 1 / T, 2.0, (0.1, 200.0), seed=100)
    pilot = identify_plant(jflex.resolve_config(), [_record(prbs0, 100)], KEYS).results
    prior = [pilot["parameters"][k]["value"] for k in KEYS]
    cfg = _config_at(prior)
    st = Setting(a.duration, 1 / T, 2.0, (0.1, 200.0), "pd", (20.0, 4.0), 0.0, OUTPUTS,
                 noise_levels(jflex.sensors_from_config(cfg), OUTPUTS), 1)
    plant = jflex.plant_from_config(cfg)
    xs = jflex.pd_rollout_jit(plant, prbs0, T, jflex.PD(20.0, 4.0), np.zeros(prbs0.size), 0.0)[0]
    st = st._replace(track=2 * float(np.max(np.abs(np.asarray(xs)[:, 0]))))
    out = {"machine": platform.processor() or platform.machine(), "duration": a.duration, "seeds": a.seeds,
           "prior": prior, "truth": TRUTH, "keys": KEYS, "track": st.track, "experiments": {}}
    designs = {}
    for criterion in ("d-optimal", "a-optimal"):
        t0 = time.perf_counter()
        d = design_experiment(cfg, KEYS, st, criterion=criterion, steps=a.steps)
        designs[criterion] = d
        out.setdefault("design_wall_s", {})[criterion] = time.perf_counter() - t0
        print(f"{criterion}: designed in {out['design_wall_s'][criterion]:.1f} s, scale {d.scale:.3f}", flush=True)
    prbs_fits = [_fit(cfg, jflex.excitation("prbs", a.duration, 1 / T, 2.0, (0.1, 200.0), seed=s)[1], s)
                 for s in range(a.seeds)]
    out["experiments"]["prbs"] = _summary(prbs_fits, designs["d-optimal"].prbs_std)
    for criterion, d in designs.items():
        out["experiments"][criterion] = _summary([_fit(cfg, d.excitation, s) for s in range(a.seeds)], d.std)
    out["wall_s"] = time.perf_counter() - start
    for name, e in out["experiments"].items():
        print(f"{name:10s} converged {e['converged']}/{a.seeds}, within 3 std {e['within_3_std']}/{a.seeds}, "
              f"worst {e['worst']} {e['worst_relative']:.3g}")
        for k, p, m, s in zip(KEYS, e["predicted_std"], e["median_std"], e["spread"]):
            print(f"   {k:26s} predicted {p:10.3g} reported {m:10.3g} ({m / p:5.2f}×) spread {s:10.3g}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
