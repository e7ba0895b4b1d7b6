"""How long an identification takes, and where the time goes.

Six values (both stiffnesses, both joint dampings, viscous and Coulomb friction) from one 20 s
record at 1 kHz of x, θ1 and θ2 (a PD-loop PRBS experiment as ``jflex excite`` makes it, the
rig's stiffnesses +12 % and −12 % from the paper's), started from the paper's values (k = [5, 500],
no damping, no friction: the stated starts). In one process: the wall time with compilation,
split into the compilation of the Jacobian program, the Jacobian and forward evaluations, and
the rest (NumPy: the condensed problem, the LM solves, the frequency-domain start, the report).

    python benchmarks/identify.py [--json benchmarks/results-identify.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax.numpy as jnp
import numpy as np

import jflex
from tuning import identify_plant
from tuning.internal import output_error as ident

TRUE = dict(joint_stiffness=[5.6, 440.0], joint_damping=[0.01, 0.006], cart_friction=0.3, cart_coulomb=0.2)
KEYS = ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]", "plant.joint_damping[0]",
        "plant.joint_damping[1]", "plant.cart_friction", "plant.cart_coulomb"]
TRUTH = [5.6, 440.0, 0.01, 0.006, 0.3, 0.2]


def make_record(seed: int = 1) -> jflex.Record:
    plant = jflex.make_plant(1.0, [0.05, 0.05], [1.0, 1.0], TRUE["joint_stiffness"], 9.8, TRUE["joint_damping"],
                             TRUE["cart_friction"], TRUE["cart_coulomb"], 0.01)
    t, u = jflex.excitation("prbs", 20.0, 1000.0, 2.0, (0.1, 200.0), seed=seed)
    rng = np.random.default_rng(seed)
    xs, us, ys = jflex.pd_rollout_jit(plant, u, 1e-3, jflex.PD(20.0, 4.0), jnp.asarray(1e-5 * rng.normal(size=u.size)),
                                      1e-6, substeps=8)
    xs = np.asarray(xs)
    outputs = {"x": np.asarray(ys), "theta1": xs[:-1, 1] + 1e-5 * rng.normal(size=u.size),
               "theta2": xs[:-1, 2] + 1e-5 * rng.normal(size=u.size)}
    return jflex.Record("bench.csv", t, np.asarray(us), outputs, 1e-3)


def timed_evaluate():
    """Wrap the model's evaluation to count and time it (the first Jacobian call compiles)."""
    log = {"jacobian": [], "forward": []}
    inner = ident.evaluate

    def evaluate(prob, theta, X, jacobian=False):
        t0 = time.perf_counter()
        out = inner(prob, theta, X, jacobian)
        log["jacobian" if jacobian else "forward"].append(time.perf_counter() - t0)
        return out

    ident.evaluate = evaluate
    return log


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default="benchmarks/results-identify.json")
    args = ap.parse_args()
    rec = make_record()
    log = timed_evaluate()
    t0 = time.perf_counter()
    out = identify_plant(jflex.resolve_config(), [rec], KEYS)
    wall = time.perf_counter() - t0
    res = out.results
    jac, fwd = np.array(log["jacobian"]), np.array(log["forward"])
    compile_s = jac[0] - np.median(jac[1:]) + fwd[0] - np.median(fwd[1:])
    params = res["parameters"]
    rows = {k: {"true": tr, "value": params[k]["value"], "std": params[k]["std"],
                "z": (params[k]["value"] - tr) / params[k]["std"]} for k, tr in zip(KEYS, TRUTH)}
    summary = {"machine": f"{platform.processor() or platform.machine()}, {jflex.__name__} on CPU",
               "record": "20 s at 1 kHz, x, theta1, theta2, PD loop, noise 1e-5, encoder 1e-6",
               "wall_s": wall, "compile_s": float(compile_s),
               "jacobian_evaluations": int(jac.size), "jacobian_s": float(jac.sum() - (jac[0] - np.median(jac[1:]))),
               "forward_evaluations": int(fwd.size), "forward_s": float(fwd.sum() - (fwd[0] - np.median(fwd[1:]))),
               "iterations": res["iterations"], "converged": res["converged"], "substeps": res["substeps"],
               "fit_percent": res["fit_percent"], "parameters": rows}
    summary["other_s"] = wall - summary["compile_s"] - summary["jacobian_s"] - summary["forward_s"]
    print(f"identify, six values, 20 s at 1 kHz: {wall:.1f} s wall ({summary['compile_s']:.1f} s compiling, "
          f"{summary['jacobian_s']:.1f} s in {jac.size} Jacobians, {summary['forward_s']:.1f} s in {fwd.size} "
          f"forward runs, {summary['other_s']:.1f} s else); {res['iterations']} iterations")
    for k, r in rows.items():
        print(f"  {k:26s} true {r['true']:<8g} fitted {r['value']:.6g} ± {r['std']:.2g}  (z {r['z']:+.2f})")
    with open(args.json, "w") as fh:
        json.dump(summary, fh, indent=1)
    print(f"  wrote {args.json}")


if __name__ == "__main__":
    main()
