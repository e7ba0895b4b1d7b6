"""The frictional rig's sweep against the frictionless plant's, at the same step, in one process.

Both sweeps run the same controller, the worked example's (`docs/identify/codesign.toml`:
friction compensation, integral action, its tuned shaper), over the same plants (both joint
stiffnesses ±2 %); the frictionless one has the plant's damping, viscous and Coulomb friction
(and any stiction) set to zero, the controller's belief of the friction kept. Each is compiled
once, then timed alternately, ``--rounds`` pairs, medians reported as simulated seconds per wall
second, with their ratio.

    python benchmarks/friction_speed.py --json benchmarks/results-friction-speed.json [--samples 512] [--rounds 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from jflex.internal import use_host_devices

use_host_devices()

import jax  # noqa: E402

import jflex  # noqa: E402
from jflex.internal import sweep as _sweep  # noqa: E402
from throughput import machine  # noqa: E402

CONFIG = "docs/identify/codesign.toml"
FRICTIONLESS = ["plant.joint_damping=[]", "plant.cart_friction=0.0", "plant.cart_coulomb=0.0", "plant.cart_stiction=0.0"]
VARY = ["plant.joint_stiffness[0]=-2%:+2%", "plant.joint_stiffness[1]=-2%:+2%"]


def _belief(cfg: dict) -> list[str]:
    """The controller's friction belief made explicit (it defaults to the plant's values)."""
    comp = jflex.experiment(cfg, "tuned").compensation
    if comp is None:
        return []
    return [f"controller.viscous={float(comp.viscous)!r}", f"controller.coulomb={float(comp.coulomb)!r}",
            f"controller.coulomb_velocity={float(comp.velocity)!r}"]


def _setup(sets: list[str], samples: int, dt: float):
    cfg = jflex.resolve_config(CONFIG, sets=[f"simulation.dt={dt}", *sets])
    plant = jflex.plant_from_config(cfg)
    varies = _sweep.parse_varies(VARY, plant, cfg)
    s = _sweep.setup(cfg, varies, "tuned", chunk=samples)
    t = time.perf_counter()
    run = s.compile()
    compile_s = time.perf_counter() - t
    values = _sweep.draw(varies, samples=samples, seed=0)
    return run, values, compile_s, float(cfg["simulation"]["t_final"])


def _time(run, values) -> float:
    t = time.perf_counter()
    out = run(values)
    jax.block_until_ready(out)
    return time.perf_counter() - t


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True)
    p.add_argument("--samples", type=int, default=512)
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--dt", type=float, default=1e-3)
    args = p.parse_args(argv)
    base = jflex.resolve_config(CONFIG)
    belief = _belief(base)
    runs = {"frictional": _setup(belief, args.samples, args.dt),
            "frictionless": _setup(belief + FRICTIONLESS, args.samples, args.dt)}
    for run, values, _, _ in runs.values():       # the first call of each outside the timing
        _time(run, values)
    times = {k: [] for k in runs}
    for _ in range(args.rounds):
        for k, (run, values, _, _) in runs.items():
            times[k].append(_time(run, values))
    t_final = runs["frictional"][3]
    rate = {k: args.samples * t_final / statistics.median(v) for k, v in times.items()}
    out = {"machine": machine(), "config": CONFIG, "samples": args.samples, "dt": args.dt, "t_final": t_final,
           "rounds": args.rounds, "wall_s": times, "compile_s": {k: v[2] for k, v in runs.items()},
           "simulated_s_per_wall_s": rate, "ratio_frictional_over_frictionless": rate["frictional"] / rate["frictionless"]}
    for k in runs:
        print(f"{k:13s} median {statistics.median(times[k]):.3f} s of {args.rounds} "
              f"({rate[k]:,.0f} simulated s per wall s), compile {runs[k][2]:.1f} s")
    print(f"frictional / frictionless: {out['ratio_frictional_over_frictionless']:.3f}")
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
