"""This tree's rollout against an earlier commit's, in one process: results and speed.

The earlier commit's ``jflex`` is unpacked from git into a temporary folder and imported as
``jflex_prev`` beside this tree's ``jflex``. Both then compute, each through its own API:

- every `Metrics` leaf of the four Table IV cases (the config's 10 s at its 1 ms step), and every
  metric of a 1024-sample Monte Carlo sweep (±20 % on both stiffnesses and both link masses,
  seed 7): the largest relative difference of each, 0 meaning bit-identical;
- compile time, forward time (a vmapped batch of perturbed plants, 1024 × 10 s by default) and
  the reverse-mode gradient of a scalar loss (256 × 2 s), both at a 2.5 ms step, timed
  alternately old/new so that both see the same minutes of a drifting machine; the new/old
  ratio is the median of the pairs' ratios; the gradient/forward ratio of each at the
  gradient's size;
- the size of each optimised XLA program (fusions, operations);
- with ``--floor``, a third program in the alternation: this tree's loop with no metric but the
  divergence flag (the integration alone), and the old revision's time over it
  (``old_over_floor``): the largest speed-up that any change to the metrics' work could give.

    python benchmarks/against_previous.py --rev 678ded3 --json FILE [--batch 1024 --t-final 10
        --grad-batch 256 --grad-t-final 2 --dt 0.0025 --pairs 9] [--floor]
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from jflex.internal import use_host_devices

use_host_devices()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jflex  # noqa: E402
from _setup import forward_of, loss_of, stiffness_batch  # noqa: E402  (this folder's)
from throughput import machine  # noqa: E402  (this folder's)

ROOT = Path(__file__).resolve().parents[1]
VARY = ["plant.joint_stiffness[0]=-20%:+20%", "plant.joint_stiffness[1]=-20%:+20%",
        "plant.link_masses[0]=-20%:+20%", "plant.link_masses[1]=-20%:+20%"]


def import_revision(rev: str, where: Path):
    """The ``jflex`` package of git revision ``rev``, imported as ``jflex_prev``."""
    subprocess.run(f"git -C {ROOT} archive {rev} jflex | tar -x -C {where}", shell=True, check=True)
    spec = importlib.util.spec_from_file_location("jflex_prev", where / "jflex" / "__init__.py",
                                                  submodule_search_locations=[str(where / "jflex")])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["jflex_prev"] = mod
    spec.loader.exec_module(mod)
    return mod


def max_diff(a, b) -> float:
    """The largest |a − b| / max(|a|, |b|) over the fields both have (0 where equal, NaN-equal
    included; inf where shapes differ)."""
    da, db = _fields(a), _fields(b)
    worst = 0.0
    for k in da.keys() & db.keys():
        x, y = np.asarray(da[k], dtype=float), np.asarray(db[k], dtype=float)
        if x.shape != y.shape:
            return float("inf")
        same = (x == y) | (np.isnan(x) & np.isnan(y))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(x - y) / np.maximum(np.abs(x), np.abs(y))
        worst = max(worst, float(np.max(np.where(same, 0.0, rel), initial=0.0)))
    return worst


def _fields(m) -> dict:
    """A result's leaves by name (a NamedTuple's fields, a dict's keys)."""
    return dict(m._asdict()) if hasattr(m, "_asdict") else dict(m)


def table4_cases(prev, cfg):
    """Per case, the largest relative difference of any Metrics field, old against new."""
    d_old, d_new = prev.design_from_config(cfg), jflex.design_from_config(cfg)
    out = {}
    for case in jflex.CASES:
        m_old, _ = prev.simulate_jit(prev.experiment(cfg, case, d_old))
        m_new, _ = jflex.simulate_jit(jflex.experiment(cfg, case, d_new))
        out[case] = max_diff(m_old, m_new)
    return out


def sweep_stages(pkg):
    """A revision's sweep stages: its ``internal.sweep``, or for a revision from before it the
    module the earlier layout kept them in (``_sweep``, read by name from that revision's tree)."""
    internal = getattr(pkg, "internal", None)
    return getattr(internal, "sweep", None) or importlib.import_module(f"{pkg.__name__}._sweep")


def sweep(prev, cfg, samples: int):
    """Per sweep metric, the largest relative difference old against new."""
    results = []
    for mod in (sweep_stages(prev), jflex.internal.sweep):
        varies = mod.parse_varies(VARY, jflex.plant_from_config(cfg))
        values = mod.draw(varies, samples=samples, seed=7)
        results.append(mod.run(mod.setup(cfg, varies, "two_mode"), values, progress=False)[0])
    return {k: max_diff({k: results[0][k]}, {k: results[1][k]}) for k in results[1] if k in results[0]}


def _inputs(mod, cfg, batch: int):
    """``(plants, design, reference, observer, options)`` of revision ``mod``'s API: the
    two-mode case and ``batch`` plants, stiffnesses ±10 % (seed 0)."""
    d = mod.design_from_config(cfg)
    ref, obs = mod.case_inputs(d, "two_mode", 1.0, mod.linearize_jit(d.plant))
    return stiffness_batch(d.plant, batch, shard=False), d, ref, obs, mod.default_options(2)


def programs(prev, cfg, batch: int, t_final: float, dt: float):
    """Old and new ``(forward, grad, args)``: the vmapped two-mode rollout over perturbed
    plants and the gradient of a scalar loss of it w.r.t. plants and design."""
    out = {}
    for name, mod in (("old", prev), ("new", jflex)):
        plants, d, ref, obs, opts = _inputs(mod, cfg, batch)
        forward = forward_of(mod.rollout, ref, opts, t_final=t_final, dt=dt, observer=obs)
        loss = loss_of(forward)
        out[name] = (jax.jit(forward), jax.jit(jax.grad(loss, argnums=(0, 1))), (plants, d))
    return out


def floor_programs(cfg, batch: int, t_final: float, dt: float):
    """``(forward, grad, args)`` of this tree's loop with its accumulators cut to the divergence
    flag: the integration alone, no peak search and no settling (what no change to the metrics
    can go below). Its gradient is that of the final states' sum."""
    from jflex.internal import only_metrics, rollout_parts as parts, run_parts as run

    plants, d, ref, obs, opts = _inputs(jflex, cfg, batch)

    def one(p, design):
        return run(only_metrics(parts(p, design, ref, opts, t_final=t_final, dt=dt, observer=obs),
                                ("divergence",)))[0]

    def forward(ps, design):
        return jax.vmap(one, in_axes=(0, None))(ps, design)

    def loss(ps, design):
        return jnp.mean(forward(ps, design).state.z)

    return jax.jit(forward), jax.jit(jax.grad(loss, argnums=(0, 1))), (plants, d)


def timed(f, args) -> float:
    t = time.perf_counter()
    jax.block_until_ready(f(*args))
    return time.perf_counter() - t


def compile_time(f, args) -> float:
    """Trace + XLA compilation of ``f`` (a jitted function) through a fresh function object, so
    that no cache of an earlier compilation answers."""
    fresh = jax.jit(lambda *a: f.__wrapped__(*a))
    t = time.perf_counter()
    fresh.lower(*args).compile()
    return time.perf_counter() - t


def program_size(f, args) -> dict:
    """Fusions and operations of the optimised XLA program (equal counts: equal work)."""
    text = f.lower(*args).compile().as_text()
    return {"fusions": text.count(" fusion("), "ops": len(re.findall(r"= \w+\[[^\]]*\]\S* \w+\(", text))}


def speed(fwd_progs, grad_progs, pairs: int) -> dict:
    """Compile, forward and gradient times, old and new alternately (``pairs`` of each); the
    ratio new/old is the median of the pairs' ratios, each pair taken in the same minute.
    ``fwd_progs`` and ``grad_progs`` map old/new to ``(forward, grad, args)`` (`programs`): the
    forward of the first and the gradient of the second are timed."""
    names = list(fwd_progs)
    jobs = {name: {"forward": (fwd_progs[name][0], fwd_progs[name][2]),
                   "grad": (grad_progs[name][1], grad_progs[name][2])} for name in names}
    res = {k: {"compile_s": [], "grad_compile_s": [], "forward_s": [], "grad_s": []} for k in names}
    for _ in range(3):
        for name in names:
            res[name]["compile_s"].append(compile_time(*jobs[name]["forward"]))
            res[name]["grad_compile_s"].append(compile_time(*jobs[name]["grad"]))
    # the first calls compile (their times are kept apart)
    first = {name: {f"{k}_s": timed(*jobs[name][k]) for k in ("forward", "grad")} for name in names}
    for _ in range(pairs):
        for name in names:
            res[name]["forward_s"].append(timed(*jobs[name]["forward"]))
            res[name]["grad_s"].append(timed(*jobs[name]["grad"]))
    ratio = {k: statistics.median(n / o for o, n in zip(res["old"][k], res["new"][k])) for k in res["new"]}
    floor = ({k: statistics.median(o / f for o, f in zip(res["old"][k], res["floor"][k]))
              for k in ("forward_s", "grad_s")} if "floor" in res else None)
    return {"runs": res, "old_over_floor": floor, "median": {n: {k: statistics.median(v) for k, v in r.items()} for n, r in res.items()},
            "first_call": first, "new_over_old": ratio, "old_over_new": {k: 1.0 / v for k, v in ratio.items()},
            "grad_over_forward": {n: _grad_over_forward(grad_progs[n]) for n in names},
            "program": {n: {k: program_size(*jobs[n][k]) for k in ("forward", "grad")} for n in names}}


def _grad_over_forward(prog, repeat: int = 3) -> float:
    """The median ratio of gradient to forward time of one program's batch and horizon, timed
    alternately."""
    fwd, grad, args = prog
    timed(fwd, args)
    return statistics.median(timed(grad, args) / timed(fwd, args) for _ in range(repeat))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD~1", help="the earlier commit (default HEAD~1)")
    ap.add_argument("--json", required=True)
    ap.add_argument("--batch", type=int, default=1024, help="forward batch")
    ap.add_argument("--t-final", type=float, default=10.0, help="forward horizon (s)")
    ap.add_argument("--grad-batch", type=int, default=256)
    ap.add_argument("--grad-t-final", type=float, default=2.0, help="gradient horizon (s)")
    ap.add_argument("--dt", type=float, default=0.0025, help="the rollouts' step (s)")
    ap.add_argument("--samples", type=int, default=1024, help="sweep samples for the equality check")
    ap.add_argument("--pairs", type=int, default=9, help="alternating old/new timing pairs")
    ap.add_argument("--skip-equality", action="store_true")
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--floor", action="store_true",
                    help="also time this tree's integration alone (no metric but divergence) in the alternation")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        prev = import_revision(args.rev, Path(tmp))
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev], capture_output=True,
                             text=True).stdout.strip()
        cfg = jflex.resolve_config()
        out = {"rev": rev, "machine": machine(), "devices": jax.device_count(), "batch": args.batch, "dt": args.dt}
        if not args.skip_equality:
            out["table4_max_diff"] = table4_cases(prev, cfg)
            out["sweep_max_diff"] = sweep(prev, cfg, args.samples)
            print("Table IV, largest difference per case:", out["table4_max_diff"])
            print("sweep, largest difference of any metric:", max(out["sweep_max_diff"].values()))
        if args.skip_speed:
            Path(args.json).write_text(json.dumps(out, indent=2))
            return
        fwd = programs(prev, cfg, args.batch, args.t_final, args.dt)
        grad = programs(prev, cfg, args.grad_batch, args.grad_t_final, args.dt)
        if args.floor:
            fwd["floor"] = floor_programs(cfg, args.batch, args.t_final, args.dt)
            grad["floor"] = floor_programs(cfg, args.grad_batch, args.grad_t_final, args.dt)
        out["t_final"], out["grad_batch"], out["grad_t_final"] = args.t_final, args.grad_batch, args.grad_t_final
        out["speed"] = speed(fwd, grad, args.pairs)
        print("medians:", json.dumps(out["speed"]["median"], indent=1))
        print("new / old (median of the pairs' ratios):", json.dumps(out["speed"]["new_over_old"], indent=1))
        print("programs:", json.dumps(out["speed"]["program"]))
        if args.floor:
            print("old / floor (the integration alone):", json.dumps(out["speed"]["old_over_floor"]))
    Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
