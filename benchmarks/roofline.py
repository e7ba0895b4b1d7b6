"""The rollout's roofline on this machine: work per plant step, achieved against peak, and where
the time goes.

Runs, in one process, on one single-threaded XLA host device per core (as `jflex sweep` and
``benchmarks/throughput.py`` do):

- **work per plant step**: the arithmetic of the compiled rollout's loop that runs a step
  (`loop_step_work`: the inner loops' bodies, each elementwise operation counted once per
  element as XLA's cost analysis counts it, the peak search's conditional with its smooth
  branch), forward and gradient. Also XLA's cost analysis of 2, 3 and 4 steps of the vmapped
  loop fully unrolled (`per_step`; the 4−3 and 3−2 differences), an upper bound: unrolled, XLA
  evaluates the loop's constants' producers again inside every step's fusions.
- **achieved**: the forward of ``--batch`` plants × ``--t-final`` s at ``--dt`` (the issue's
  1024 × 10 s at 2.5 ms), timed (median of 5), as GFlop/s (from the loop's count) and GB/s
  (from the unrolled count's bytes).
- **peak**, measured in the same run on the same devices: a dense float64 matmul (each device
  its own 1024² product), a fused elementwise FMA chain on cache-resident data (what a batched
  step's loops can reach at best; also on one device alone: the two cores share most of it),
  and streaming copies of a cache-sized and of a memory-sized array.
- **before the first step**: the forward (``--batch`` × ``--t-final``) and the gradient (a
  quarter of the batch × 2 s) against the same programs two steps long.
- **floor**: the loop with no metric but the divergence flag — the integration alone — timed
  alternately with the whole rollout, its work per step, and the time it would take at the
  elementwise peak: no change to the metrics' work can make the forward faster than this.
- **layout probe**: the integrator's 11 × 11 predictor alone, batch-major (as ``vmap`` lays a
  batch out) against batch-minor (the batch the contiguous, SIMD axis), alternately timed.
- **profile**: ``jax.profiler`` trace of the forward over ``--profile-t-final`` s; the time of
  each compiled fusion, with the source lines that make it.

    python benchmarks/roofline.py --json FILE [--batch 1024 --t-final 10 --dt 0.0025] [--quick]
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import math
import re
import statistics
import sys
import tempfile
from pathlib import Path

from jflex.internal import use_host_devices

use_host_devices()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402
from jax.sharding import NamedSharding, PartitionSpec  # noqa: E402

import jflex  # noqa: E402
from jflex.internal import (StepInputs, block_inputs, checkpoint_block, matvec, only_metrics,  # noqa: E402
                            rollout_parts as parts, run_parts as run, step_of)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _setup import forward_of, loss_of, sharding, stiffness_batch  # noqa: E402  (this folder's)
from throughput import machine, timed  # noqa: E402  (this folder's)


def setup(batch: int):
    """The paper's design, the two-mode case and ``batch`` plants (stiffnesses ±10 %), sharded."""
    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    plant = d.plant
    ref, obs = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], jflex.linearize_jit(plant))
    return stiffness_batch(plant, batch), d, ref, obs, jflex.default_options(plant.n_links)


def costs(compiled) -> dict:
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    return {k: float(ca.get(k, 0.0)) for k in ("flops", "transcendentals", "bytes accessed")}


def unrolled(plants, d, ref, obs, opts, dt: float, n: int, grad: bool):
    """The compiled program of ``n`` steps of the vmapped loop from its first carry, unrolled
    (``grad``: the gradient of the carry's sum with respect to the plants and the design)."""
    def one(p, design):
        s = parts(p, design, ref, opts, t_final=n * dt, dt=dt, observer=obs)
        kicks, dus = block_inputs(s.imp, s.carry0.state.k, n)
        inputs = StepInputs(s.nus[:-1], s.nus[1:], kicks, dus)
        carry, _ = lax.scan(lambda c, i: (step_of(s, c, i), None), s.carry0, inputs, unroll=n)
        return carry

    def total(ps, design):
        carry = jax.vmap(one, in_axes=(0, None))(ps, design)
        return sum(jnp.sum(x) for x in jax.tree.leaves(carry) if jnp.issubdtype(x.dtype, jnp.floating))

    f = jax.grad(total, argnums=(0, 1)) if grad else (lambda ps, design: jax.vmap(one, in_axes=(0, None))(ps, design))
    return jax.jit(f).lower(plants, d).compile()


_ARITH = ("add", "subtract", "multiply", "divide", "maximum", "minimum", "negate", "abs", "select", "compare",
          "and", "or", "not", "convert", "round-nearest-even", "round-nearest-afz", "floor", "ceil", "clamp",
          "sign", "is-finite", "remainder")
_TRANSCENDENTAL = ("sqrt", "rsqrt", "cbrt", "exponential", "exponential-minus-one", "log", "log-plus-one",
                   "power", "sine", "cosine", "tanh", "atan2")


def _computations(hlo: str) -> dict:
    """Each computation of an HLO module's text: its instruction lines."""
    comps, current = {}, None
    for line in hlo.splitlines():
        head = re.match(r"^(?:ENTRY )?%([\w.\-]+) \(.*\{$", line)
        if head:
            current = comps.setdefault(head.group(1), [])
        elif current is not None and line.startswith("  "):
            current.append(line)
    return comps


def _work(comps: dict, name: str, branch: int | None) -> tuple[int, int]:
    """``(flops, transcendentals)`` of one run of computation ``name`` and what it calls, each
    elementwise operation counted once per element (as XLA's cost analysis does); of a
    conditional only branch ``branch`` (None: every branch)."""
    flops = trans = 0
    for line in comps[name]:
        m = re.match(r"\s+(?:ROOT )?%[\w.\-]+ = \w+\[([\d,]*)\]\S* ([\w\-]+)\(", line)
        if m:
            size = math.prod(int(x) for x in m.group(1).split(",") if x)
            flops += size if m.group(2) in _ARITH else 0
            trans += size if m.group(2) in _TRANSCENDENTAL else 0
        branches = re.search(r"branch_computations=\{([^}]*)\}", line)
        called = ([b.strip(" %") for b in branches.group(1).split(",")] if branches else
                  re.findall(r"(?:calls|to_apply)=%([\w.\-]+)", line))
        if branches and branch is not None:
            called = called[branch:branch + 1]
        for sub in called:
            f, tr = _work(comps, sub, branch)
            flops, trans = flops + f, trans + tr
    return flops, trans


def loop_step_work(compiled, n_steps: int, batch: int) -> dict:
    """The arithmetic per plant of one step of the compiled rollout: the bodies of its inner
    loops (those run ``checkpoint_block(n_steps)`` times inside a loop run
    ``n_steps / block`` times; a gradient has three: the forward, the backward's recompute and
    its transpose), over the device's ``batch``. A conditional counts once with its first
    branch (the peak search's smooth steps, all but a handful; index 0 is the false branch of
    ``lax.cond``) and once with every branch."""
    text = compiled.as_text()
    comps, block = _computations(text), checkpoint_block(n_steps)
    loops = []
    for name, lines in comps.items():
        for line in lines:
            if " while(" in line:
                trip = re.search(r'"known_trip_count":\{"n":"(\d+)"', line)
                loops.append((name, re.search(r"body=%([\w.\-]+)", line).group(1), int(trip.group(1)) if trip else 0))
    outer = {body for _, body, trip in loops if trip == n_steps // block}
    inner = [body for parent, body, trip in loops if trip == block and parent in outer]
    smooth = [_work(comps, b, 0) for b in inner]
    every = [_work(comps, b, None) for b in inner]
    return {"loops": len(inner), "flops": sum(f for f, _ in smooth) / batch,
            "transcendentals": sum(tr for _, tr in smooth) / batch,
            "flops_every_branch": sum(f for f, _ in every) / batch}


def _device_batch(plants) -> int:
    """The plants on one device (a sharded program's counts are one device's part)."""
    return jax.tree.leaves(plants)[0].addressable_shards[0].data.shape[0]


def per_step(plants, d, ref, obs, opts, dt: float, grad: bool) -> dict:
    """Flops, transcendentals and bytes of one plant step (the unrolled programs' differences).
    A sharded program's cost analysis is that of one device's part: its share of the batch.
    An upper bound: unrolled, XLA fuses the loop's constants' producers into every step's
    fusions and evaluates them again there (`loop_step_work` counts the loop that runs)."""
    batch = _device_batch(plants)
    c = [costs(unrolled(plants, d, ref, obs, opts, dt, n, grad)) for n in (2, 3, 4)]
    out = {}
    for k in c[0]:
        out[k.replace(" ", "_")] = (c[2][k] - c[1][k]) / batch
        out[k.replace(" ", "_") + "_3_minus_2"] = (c[1][k] - c[0][k]) / batch
    return out


def peaks() -> dict:
    """This machine's float64 peaks on the same devices, each device working on its own part."""
    nd, sh = len(jax.devices()), sharding()
    n = 1024
    a = jax.device_put(jnp.asarray(np.random.default_rng(1).standard_normal((nd, n, n))), sh)
    mm = jax.jit(lambda x: jnp.einsum("bij,bjk->bik", x, x))
    jax.block_until_ready(mm(a))
    matmul = nd * 2 * n**3 / timed(mm, a, repeat=5)

    # a fused elementwise chain of fused multiply-adds on data that stays in the L1/L2 caches
    m, reps, chain = 4096, 2000, 32
    x = jax.device_put(jnp.linspace(0.1, 0.2, nd * m).reshape(nd, m), sh)

    def fma(v):
        def body(i, y):
            for _ in range(chain):
                y = y * 0.999 + 1e-4
            return y
        return lax.fori_loop(0, reps, body, v)

    f = jax.jit(fma)
    jax.block_until_ready(f(x))
    elementwise = nd * m * reps * chain * 2 / timed(f, x, repeat=5)
    # the same on one device alone (`against_previous.py` runs there): these cores share it
    x1 = jnp.linspace(0.1, 0.2, m).reshape(1, m)
    jax.block_until_ready(f(x1))
    elementwise_one = m * reps * chain * 2 / timed(f, x1, repeat=5)

    def stream(elems: int, reps: int) -> float:
        y = jax.device_put(jnp.ones((nd, elems)), sh)
        g = jax.jit(lambda v: lax.fori_loop(0, reps, lambda i, w: w * 1.000001, v))
        jax.block_until_ready(g(y))
        return nd * elems * 8 * 2 * reps / timed(g, y, repeat=5)

    return {"matmul_gflops": matmul / 1e9, "elementwise_fma_gflops": elementwise / 1e9,
            "elementwise_fma_gflops_one_device": elementwise_one / 1e9,
            "stream_cache_gbs": stream(16384, 2000) / 1e9, "stream_memory_gbs": stream(1 << 24, 5) / 1e9}


def _programs(ref, obs, opts, dt: float, batch: int, t_final: float):
    """``(forward, grad, (plants, design))`` of ``batch`` plants of `setup` over ``t_final``:
    the vmapped rollout and the gradient of a scalar loss of it (plants and design)."""
    plants, d = setup(batch)[:2]
    forward = forward_of(jflex.rollout, ref, opts, t_final=t_final, dt=dt, observer=obs)
    return jax.jit(forward), jax.jit(jax.grad(loss_of(forward), argnums=(0, 1))), (plants, d)


def setup_share(ref, obs, opts, dt: float, batch: int, t_final: float, grad_batch: int, grad_t_final: float) -> dict:
    """What a rollout costs before its first step (the loop's exponentials, the impulses' kicks,
    the design's checks): the forward and the gradient at their horizons against the same
    programs two steps long, timed alternately."""
    def programs(n, t):
        return _programs(ref, obs, opts, dt, n, t)

    jobs = {"forward": programs(batch, t_final)[0::2], "forward_2_steps": programs(batch, 2 * dt)[0::2],
            "grad": programs(grad_batch, grad_t_final)[1:], "grad_2_steps": programs(grad_batch, 2 * dt)[1:]}
    for f, a in jobs.values():
        jax.block_until_ready(f(*a))
    times = {k: [] for k in jobs}
    for _ in range(5):
        for k, (f, a) in jobs.items():
            times[k].append(timed(f, *a, repeat=1))
    med = {k: statistics.median(v) for k, v in times.items()}
    return {**{f"{k}_s": v for k, v in med.items()}, "forward_share": med["forward_2_steps"] / med["forward"],
            "grad_share": med["grad_2_steps"] / med["grad"], "batch": batch, "t_final": t_final,
            "grad_batch": grad_batch, "grad_t_final": grad_t_final}


def grad_loop_work(ref, obs, opts, dt: float, batch: int, t_final: float) -> dict:
    """`loop_step_work` of the gradient of `_programs`' loss for ``batch`` plants."""
    _, grad, args = _programs(ref, obs, opts, dt, batch, t_final)
    return {**loop_step_work(grad.lower(*args).compile(), int(round(t_final / dt)), _device_batch(args[0])),
            "batch": batch, "t_final": t_final}


def floor(plants, d, ref, obs, opts, dt: float, t_final: float, full, peak_gflops: float) -> dict:
    """The loop with no metric but the divergence flag (the integration alone) against the whole
    rollout ``full``, timed alternately (5 pairs, medians), with its work per step and the time
    it would take at ``peak_gflops``: what no change to the metrics' work can go below."""
    def one(p, design):
        return run(only_metrics(parts(p, design, ref, opts, t_final=t_final, dt=dt, observer=obs),
                                ("divergence",)))[0]

    bare = jax.jit(jax.vmap(one, in_axes=(0, None))).lower(plants, d).compile()   # timed and counted
    jax.block_until_ready(bare(plants, d))
    runs = {"floor_s": [], "full_s": []}
    for _ in range(5):
        runs["floor_s"].append(timed(bare, plants, d, repeat=1))
        runs["full_s"].append(timed(full, plants, d, repeat=1))
    n_steps = int(round(t_final / dt))
    work = loop_step_work(bare, n_steps, _device_batch(plants))
    plant_steps = jax.tree.leaves(plants)[0].shape[0] * n_steps
    med = {k: statistics.median(v) for k, v in runs.items()}
    return {"per_plant_step": work, "runs": runs, **med, "full_over_floor": med["full_s"] / med["floor_s"],
            "floor_gflops": work["flops"] * plant_steps / med["floor_s"] / 1e9,
            "floor_at_elementwise_peak_s": work["flops"] * plant_steps / (peak_gflops * 1e9)}


def layout_probe(batch: int, nz: int, steps: int) -> dict:
    """The integrator's predictor alone (``z ← Eᵀz`` by `jflex.internal.matvec`, a per-plant
    nz × nz matrix, clipped to ±1 so nothing folds away) over ``steps`` steps, in
    the two layouts a batch can have: batch-major, as ``vmap`` lays it out (each plant's vector
    contiguous, the batch the outer loop), and batch-minor (the same code on arrays with a
    trailing batch axis, so every elementwise loop runs along the batch). ns per plant step."""
    nd, sh = len(jax.devices()), sharding()
    rng = np.random.default_rng(2)
    E = rng.standard_normal((batch, nz, nz)) * (0.9 / nz**0.5)
    z0 = rng.standard_normal((batch, nz))

    def predict(Et, z):
        return lax.fori_loop(0, steps, lambda i, v: jnp.clip(matvec(Et, v), -1.0, 1.0), z)

    major = jax.jit(jax.vmap(predict))
    minor_sh = NamedSharding(sh.mesh, PartitionSpec(None, None, "b"))
    minor = jax.jit(predict)
    args_major = (jax.device_put(jnp.asarray(E), sh), jax.device_put(jnp.asarray(z0), sh))
    args_minor = (jax.device_put(jnp.asarray(E.transpose(1, 2, 0)), minor_sh),
                  jax.device_put(jnp.asarray(z0.T), NamedSharding(sh.mesh, PartitionSpec(None, "b"))))
    out_major, out_minor = major(*args_major), minor(*args_minor)
    same = float(np.max(np.abs(np.asarray(out_major) - np.asarray(out_minor).T)))
    t_major, t_minor = [], []
    for _ in range(5):                       # alternately, the same minutes for both
        t_major.append(timed(major, *args_major, repeat=1))
        t_minor.append(timed(minor, *args_minor, repeat=1))
    per = 1e9 / (batch * steps)
    return {"nz": nz, "steps": steps, "batch_major_ns_per_plant_step": statistics.median(t_major) * per,
            "batch_minor_ns_per_plant_step": statistics.median(t_minor) * per,
            "minor_speedup": statistics.median(t_major) / statistics.median(t_minor), "max_abs_difference": same}


def _frames(hlo: str) -> dict:
    """stack_frame_id → ``file:line`` of the frame's own location (the innermost call)."""
    sections = {}
    for name in ("FileNames", "FileLocations", "StackFrames"):
        m = re.search(rf"^{name}\n((?:\d+ .*\n)*)", hlo, re.M)
        sections[name] = dict(re.findall(r"^(\d+) (.*)$", m.group(1), re.M)) if m else {}
    files = {k: Path(v.strip('"')).name for k, v in sections["FileNames"].items()}
    locs = {}
    for k, v in sections["FileLocations"].items():
        file_id, line = re.search(r"file_name_id=(\d+)", v).group(1), re.search(r" line=(\d+)", v).group(1)
        locs[k] = f"{files.get(file_id, '?')}:{line}"
    return {k: locs.get(re.search(r"file_location_id=(\d+)", v).group(1), "?")
            for k, v in sections["StackFrames"].items()}


def fusion_sources(hlo: str) -> dict:
    """Each instruction of the compiled program to what it computes: the last part of its
    op_name and the commonest source lines among the operations fused into it."""
    frames, comps = _frames(hlo), _computations(hlo)
    where = {}
    for body in comps.values():
        for line in body:
            m = re.match(r"\s*(?:ROOT )?%([\w.\-]+) = ", line)
            if not m:
                continue
            called = re.search(r"calls=%([\w.\-]+)", line)
            inner = "\n".join(comps.get(called.group(1), [])) if called else line
            ids = collections.Counter(re.findall(r"stack_frame_id=(\d+)", inner))
            op = re.search(r'op_name="([^"]*)"', line)
            where[m.group(1)] = {"op": "/".join(op.group(1).split("/")[-2:]) if op else "",
                                 "source": [frames.get(i, "?") for i, _ in ids.most_common(3)]}
    return where


def _exclusive(events) -> dict:
    """Per name, ``[calls, exclusive ns]`` of one trace line's events: a container's time less
    the time of the events nested in it (a conditional holds its branch's fusions)."""
    per = collections.defaultdict(lambda: [0, 0.0])
    stack = []                                  # (end_ns, name) of the open containers
    for e in sorted(events, key=lambda e: (e.start_ns, -e.duration_ns)):
        while stack and e.start_ns >= stack[-1][0]:
            stack.pop()
        if stack:
            per[stack[-1][1]][1] -= e.duration_ns
        per[e.name][0] += 1
        per[e.name][1] += e.duration_ns
        stack.append((e.start_ns + e.duration_ns, e.name))
    return per


def profile(fwd, plants, d, top: int, n_steps: int) -> dict:
    """The trace of one forward call of ``n_steps``: exclusive time per compiled instruction,
    largest first, and how many instructions a step runs on each device."""
    compiled = fwd.lower(plants, d).compile()        # the program traced is the one whose text is read
    jax.block_until_ready(compiled(plants, d))
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp):
            jax.block_until_ready(compiled(plants, d))
        path = sorted(glob.glob(f"{tmp}/**/*.xplane.pb", recursive=True))[-1]
        data = jax.profiler.ProfileData.from_file(path)
    per = collections.defaultdict(lambda: [0, 0.0])
    for plane in data.planes:
        for line in plane.lines if "CPU" in plane.name else ():
            if line.name == "python":
                continue
            for name, (c, ns) in _exclusive([e for e in line.events if not e.name.startswith("end: ")]).items():
                if not name.startswith("ThunkExecutor"):      # the program's own container
                    per[name][0] += c
                    per[name][1] += ns
    where = fusion_sources(compiled.as_text())
    total = sum(v[1] for v in per.values())
    rows = sorted(per.items(), key=lambda kv: -kv[1][1])
    calls = sum(v[0] for v in per.values())
    return {"total_instruction_s": total / 1e9, "instructions": len(per),
            "calls_per_step_per_device": calls / n_steps / len(jax.devices()),
            "top": [{"name": k, "calls": c, "s": ns / 1e9, "share": ns / total, **where.get(k, {})}
                    for k, (c, ns) in rows[:top]]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=0.0025)
    ap.add_argument("--profile-t-final", type=float, default=1.0)
    ap.add_argument("--top", type=int, default=15, help="fusions listed in the profile")
    ap.add_argument("--quick", action="store_true", help="batch 64, 1 s")
    args = ap.parse_args()
    if args.quick:
        args.batch, args.t_final = 64, 1.0
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    plants, d, ref, obs, opts = setup(args.batch)

    step = per_step(plants, d, ref, obs, opts, args.dt, grad=False)
    grad_step = per_step(plants, d, ref, obs, opts, args.dt, grad=True)

    def forward(ps, design, t_final):
        return jax.vmap(lambda p: jflex.rollout(p, design, ref, opts, t_final=t_final, dt=args.dt,
                                                observer=obs)[0])(ps)

    # one compilation, timed and counted
    fwd = jax.jit(lambda ps, design: forward(ps, design, args.t_final)).lower(plants, d).compile()
    n_steps = int(round(args.t_final / args.dt))
    loop = {"forward": loop_step_work(fwd, n_steps, _device_batch(plants)),
            "grad": grad_loop_work(ref, obs, opts, args.dt, max(args.batch // 4, 2), min(2.0, args.t_final))}
    jax.block_until_ready(fwd(plants, d))
    fwd_s = timed(fwd, plants, d, repeat=5)
    plant_steps = args.batch * n_steps
    achieved = {"forward_s": fwd_s, "ns_per_plant_step": fwd_s / plant_steps * 1e9,
                "ns_per_plant_step_per_core": fwd_s / plant_steps * 1e9 * len(jax.devices()),
                "gflops": loop["forward"]["flops"] * plant_steps / fwd_s / 1e9,
                "gbs": step["bytes_accessed"] * plant_steps / fwd_s / 1e9,
                "sim_s_per_s": args.batch * args.t_final / fwd_s}
    peak = peaks()
    achieved["of_matmul_peak"] = achieved["gflops"] / peak["matmul_gflops"]
    achieved["of_elementwise_peak"] = achieved["gflops"] / peak["elementwise_fma_gflops"]
    achieved["of_cache_stream"] = achieved["gbs"] / peak["stream_cache_gbs"]
    bare = floor(plants, d, ref, obs, opts, args.dt, args.t_final, fwd, peak["elementwise_fma_gflops"])
    probe = layout_probe(args.batch, 11, 2000)
    before_loop = setup_share(ref, obs, opts, args.dt, args.batch, args.t_final, max(args.batch // 4, 2),
                              min(2.0, args.t_final))
    prof_fwd = jax.jit(lambda ps, design: forward(ps, design, args.profile_t_final))
    prof = profile(prof_fwd, plants, d, args.top, int(round(args.profile_t_final / args.dt)))

    out = {"machine": machine(), "devices": len(jax.devices()), "batch": args.batch, "t_final": args.t_final,
           "dt": args.dt, "case": "two_mode", "loop_step": loop, "per_plant_step": step, "grad_per_plant_step": grad_step,
           "achieved": achieved, "peak": peak, "floor": bare, "layout_probe": probe, "setup": before_loop, "profile_t_final": args.profile_t_final, "profile": prof}
    Path(args.json).write_text(json.dumps(out, indent=2))
    print(f"machine: {out['machine']}")
    print(f"the loop's step per plant: forward {loop['forward']['flops']:.0f} flop "
          f"({loop['forward']['flops_every_branch']:.0f} with every branch), gradient {loop['grad']['flops']:.0f} flop "
          f"in {loop['grad']['loops']} loops ({loop['grad']['flops_every_branch']:.0f})")
    print(f"unrolled, per plant step: {step['flops']:.0f} flop, {step['transcendentals']:.0f} transcendentals, "
          f"{step['bytes_accessed']:.0f} bytes (3−2: {step['flops_3_minus_2']:.0f} flop); gradient "
          f"{grad_step['flops']:.0f} flop, {grad_step['bytes_accessed']:.0f} bytes")
    print(f"achieved: {achieved['ns_per_plant_step_per_core']:.0f} ns per plant step per core, "
          f"{achieved['gflops']:.2f} GFlop/s, {achieved['gbs']:.1f} GB/s, {achieved['sim_s_per_s']:.0f} sim s/s")
    print("peak: " + ", ".join(f"{k} {v:.1f}" for k, v in peak.items()))
    print(f"floor (the integration alone): {bare['per_plant_step']['flops']:.0f} flop a step, "
          f"{bare['floor_s']:.3f} s against {bare['full_s']:.3f} s for the whole rollout, "
          f"{bare['floor_gflops']:.1f} GFlop/s; at the elementwise peak {bare['floor_at_elementwise_peak_s']:.3f} s")
    print(f"before the first step: {before_loop['forward_share']:.0%} of the forward, "
          f"{before_loop['grad_share']:.0%} of the gradient ({before_loop['grad_batch']} × {before_loop['grad_t_final']} s)")
    print(f"layout probe (11 × 11 predictor): batch-major {probe['batch_major_ns_per_plant_step']:.1f}, "
          f"batch-minor {probe['batch_minor_ns_per_plant_step']:.1f} ns per plant step "
          f"({probe['minor_speedup']:.2f}×)")
    print(f"profile: {prof['calls_per_step_per_device']:.1f} instructions run per step on each device")
    for r in prof["top"]:
        print(f"{r['share']:6.1%} {r['calls']:7d} {r['name']:32s} {r.get('op', ''):28s} {' '.join(r.get('source', []))}")


if __name__ == "__main__":
    main()
