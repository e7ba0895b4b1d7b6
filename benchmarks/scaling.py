"""How the rollout's wall time grows with the batch, the horizon and the number of links.

    python benchmarks/scaling.py --json FILE [--plot FILE.png] [--quick] [--one-device]

Each point is the median of repeated runs after compilation (compile time listed apart). The
N-link plants are uniform beams (jflex.internal.beam_plant, L = 2 m, EI = 10 N·m², ρA = 0.05 kg/m) under the
paper's weights on x, θ1 and ẋ, with observer poles -20 and -(20+6k) ± (40+25k)i. On CPU a
batch that divides evenly is sharded over one single-threaded host device per core, as in
benchmarks/throughput.py (``--one-device``: not).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

if "--one-device" not in sys.argv:
    from jflex.internal import use_host_devices

    use_host_devices()

import jax  # noqa: E402  (after XLA_FLAGS)
import numpy as np  # noqa: E402

import jflex  # noqa: E402
from jflex.internal import beam_plant  # noqa: E402
from jflex import default_options, rollout  # noqa: E402
from _setup import stiffness_batch  # noqa: E402  (this folder's)


def design_for(n_links):
    if n_links == 2:
        cfg = jflex.resolve_config()
        d = jflex.design_from_config(cfg)
        plant, model = d.plant, jflex.linearize_jit(d.plant)
    else:
        plant = beam_plant(2.0, 10.0, 0.05, n_links)
        n = 2 * (n_links + 1)
        Q = np.zeros(n)
        Q[0], Q[1], Q[n_links + 1] = 5000.0, 500.0, 20.0
        poles = [-20.0] + sum(([complex(-(20 + 6 * k), 40 + 25 * k), complex(-(20 + 6 * k), -(40 + 25 * k))]
                               for k in range(n_links)), [])
        cfg = jflex.resolve_config(sets=[f"plant.beam={{length = 2.0, EI = 10.0, rho_A = 0.05, n_links = {n_links}}}",
                                         f"lqr.Q={Q.tolist()}", f"observer.poles={[str(p) for p in poles]}"])
        d = jflex.design_from_config(cfg)
        plant, model = d.plant, jflex.linearize_jit(d.plant)
    ref = jflex.step_reference(jflex.mode_shaper(d, 2, model))
    return plant, d, ref


def time_batch(plant, d, ref, batch, t_final, dt=1e-3, repeat=3):
    plants = stiffness_batch(plant, batch)
    f = jax.jit(jax.vmap(lambda p: rollout(p, d, ref, default_options(plant.n_links), t_final=t_final, dt=dt)[0]))
    t = time.perf_counter()
    f.lower(plants).compile()
    compile_s = time.perf_counter() - t
    jax.block_until_ready(f(plants))
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(f(plants))
        times.append(time.perf_counter() - t)
    wall = float(np.median(times))
    return {"batch": batch, "t_final": t_final, "n_links": plant.n_links, "wall_s": wall,
            "compile_s": compile_s, "sim_s_per_s": batch * t_final / wall}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--plot")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--one-device", action="store_true", help="no host-device sharding on CPU")
    args = ap.parse_args()
    batches = [1, 16, 256, 1024] if args.quick else [1, 16, 256, 1024, 4096, 16384, 65536]
    horizons = [0.5, 1.0, 2.0] if args.quick else [1.0, 2.0, 5.0, 10.0]
    links = [2, 3, 5] if args.quick else [2, 3, 5, 10, 20]
    rows = {"batch": [], "horizon": [], "links": []}
    plant, d, ref = design_for(2)
    for b in batches:
        rows["batch"].append(time_batch(plant, d, ref, b, 0.5, repeat=1 if b > 4096 else 3))
        print("batch", rows["batch"][-1], flush=True)
    for T in horizons:
        rows["horizon"].append(time_batch(plant, d, ref, 64, T))
        print("horizon", rows["horizon"][-1], flush=True)
    for n in links:
        p, dn, rn = design_for(n)
        rows["links"].append(time_batch(p, dn, rn, 64, 0.5))
        print("links", rows["links"][-1], flush=True)
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=2)
    if args.plot:
        plot(rows, args.plot)


def plot(rows, path):
    """The three tables of ``rows`` (as written to the JSON) as log–log plots, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, (key, xk, label) in zip(axes, [("batch", "batch", "batch (0.5 s moves)"),
                                           ("horizon", "t_final", "horizon (s), batch 64"),
                                           ("links", "n_links", "links, batch 64, 0.5 s")]):
        x = [r[xk] for r in rows[key]]
        ax.loglog(x, [r["wall_s"] for r in rows[key]], "o-", label="wall s")
        ax.loglog(x, [r["sim_s_per_s"] for r in rows[key]], "s--", label="sim-s per wall s")
        if key != "batch":   # a few points on less than two decades: label them, not the decades
            ax.set_xticks(x, [f"{v:g}" for v in x])
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend()
    fig.suptitle("jflex rollout scaling (2-core CPU, dt = 1 ms)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
