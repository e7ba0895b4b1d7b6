"""Cost of each stage of the pipeline against the number of links N (issue 8): the design chain
(LQR, observer, closed-loop modes, ZVD shapers), a batch of rollouts (a sweep chunk), and one
tuning step (value and gradient of the objective through design and rollout).

Uniform beams (length 2 m, EI 10 N·m², ρA 0.05 kg/m, cart 1 kg) with ``lqr.Q = "auto"`` and
``observer.poles = "auto"``; two-mode shaping.

    python benchmarks/pipeline_links.py --json benchmarks/results-pipeline-links.json [--links 2 3 5 10 20]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import numpy as np

import jflex
from jflex.internal import sweep as _sweep
from tuning import make_loss, make_problem, start_params


def beam_cfg(n_links: int, t_final: float) -> dict:
    return jflex.resolve_config(sets=[
        f"plant.beam={{length = 2.0, EI = 10.0, rho_A = 0.05, n_links = {n_links}}}",
        'lqr.Q="auto"', 'observer.poles="auto"', f"simulation.t_final={t_final}",
        f"tuning.t_final={t_final}"])


def timed(f, *a):
    t = time.perf_counter()
    jax.block_until_ready(f(*a))
    first = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(f(*a))
    return first, time.perf_counter() - t


def one(n_links: int, batch: int, t_final: float) -> dict:
    cfg = beam_cfg(n_links, t_final)
    t = time.perf_counter()
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    wn, zeta = jflex.closed_loop_modes(d, None, model)
    design_s = time.perf_counter() - t
    row = {"n_links": n_links, "design_s": design_s,
           "closed_loop_omega_n": [float(w) for w in wn[:3]], "closed_loop_zeta": [float(z) for z in zeta[:3]]}
    varies = _sweep.parse_varies([f"plant.joint_stiffness[{n_links - 1}]=-20%:+20%"], plant)
    s = _sweep.setup(cfg, varies, "two_mode", chunk=batch)
    vals = _sweep.draw(varies, samples=batch, seed=0)
    first, again = timed(s.run_chunk, vals)
    out = s.run_chunk(vals)
    row.update(sweep_chunk_first_s=first, sweep_chunk_s=again, batch=batch, t_final=t_final,
               sim_s_per_s=batch * t_final / again, diverged=int(np.sum(np.asarray(out["diverged"]))),
               observer_gain_max=float(np.max(np.abs(np.asarray(d.observer.L)))))
    problem = make_problem(cfg)
    vg = jax.jit(jax.value_and_grad(lambda p: make_loss(problem)(p)[0]))
    first, again = timed(vg, start_params(problem))
    row.update(tune_step_first_s=first, tune_step_s=again)
    print(row)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="benchmarks/results-pipeline-links.json")
    ap.add_argument("--links", type=int, nargs="+", default=[2, 3, 5, 10, 20])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--t-final", type=float, default=1.0)
    args = ap.parse_args()
    rows = [one(n, args.batch, args.t_final) for n in args.links]
    out = {"machine": f"{platform.machine()}, {jax.device_count()} {jax.devices()[0].platform} device(s), "
                      f"python {platform.python_version()}, jax {jax.__version__}", "rows": rows}
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
