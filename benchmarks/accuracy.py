"""Accuracy of every Table IV cell against a tight DOP853 integration, per case and step.

For each shaping case (unshaped, one-, two-, three-mode) the paper's 10 s move is integrated once
by SciPy DOP853 at rtol 1e-10 (jflex.internal.reference_rollout) and by the jflex rollout at each step;
the worst relative error over the seven cells (|x|, |θ1|, |θ2|, their rates, |u|) is written.

    python benchmarks/accuracy.py --json benchmarks/results-accuracy.json [--dt 1e-3,2e-3,2.5e-3]
"""

from __future__ import annotations

import argparse
import json
import platform

import jax
import numpy as np

import jflex
from jflex.internal import reference_rollout
from jflex import default_options, rollout_jit

jax.config.update("jax_enable_x64", True)
CELLS = ["x", "theta1", "theta2", "dx", "dtheta1", "dtheta2", "u"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--dt", default="1e-3,2e-3,2.5e-3", help="comma-separated steps (s)")
    ap.add_argument("--t-final", type=float, default=10.0)
    args = ap.parse_args()
    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    out = {"machine": platform.processor() or platform.machine(), "t_final": args.t_final,
           "reference": "DOP853 rtol 1e-10", "cells": CELLS, "worst": {}}
    for case in ("unshaped", "one_mode", "two_mode", "three_mode"):
        ref, obs = jflex.case_inputs(d, case, cfg["simulation"]["move"], model)
        r = reference_rollout(plant, d, ref, t_final=args.t_final, observer=obs)
        rc = np.concatenate([r["q_max"], r["dq_max"], [r["u_max"]]])
        for dt in (float(v) for v in args.dt.split(",")):
            m, _ = rollout_jit(plant, d, ref, default_options(plant.n_links), t_final=args.t_final, dt=dt, observer=obs)
            c = np.concatenate([np.asarray(m.q_max), np.asarray(m.dq_max), [float(m.u_max)]])
            e = np.abs(c - rc) / np.abs(rc)
            out["worst"].setdefault(case, {})[f"{dt:g}"] = {"max_rel_error": float(e.max()), "cell": CELLS[int(e.argmax())]}
            print(f"{case:>10} dt {dt:g}: worst {e.max():.2e} ({CELLS[int(e.argmax())]})", flush=True)
    with open(args.json, "w") as f:
        json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
