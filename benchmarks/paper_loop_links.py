"""The paper's closed loop on a pole modelled with many links (issue 8's study).

The paper's pole read as a physical object: a soft joint at the cart (5 N·m/rad) carrying a
uniform beam with EI = 500 N·m² and ρA = 0.05 kg/m, 2 m long. Lumped by the beam rule of
`jflex.internal.beam_plant` (midpoint masses ρA·l, joint springs EI/l) into N links it is, for N = 2, exactly
the paper's model (masses 0.05 kg, lengths 1 m, springs 5 and 500). The paper's controller —
K, the observer and the two-mode ZVD shapers, all designed on the 2-link model — runs on the
N-link plant; it sees the plant only through the measured cart position.

    python benchmarks/paper_loop_links.py --json benchmarks/results-paper-loop-links.json
"""

from __future__ import annotations

import argparse
import json
import platform

import jax
import jax.numpy as jnp
import numpy as np

import jflex
from jflex import oscillatory_modes
from jflex.internal import beam_plant

EI, RHO_A, LENGTH, K_BASE = 500.0, 0.05, 2.0, 5.0


def pole(n_links: int) -> jflex.Plant:
    return beam_plant(LENGTH, EI, RHO_A, n_links, cart_mass=1.0, gravity=9.8, base_stiffness=K_BASE)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="benchmarks/results-paper-loop-links.json")
    ap.add_argument("--links", type=int, nargs="+", default=[2, 3, 4, 6, 8, 12, 16, 20])
    args = ap.parse_args()
    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    _, model = d.plant, jflex.linearize_jit(d.plant)
    opts0 = jflex.options_from_config(cfg["simulation"], 2)
    rows = []
    for n in args.links:
        p = pole(n)
        opts = opts0._replace(initial_angles=jnp.zeros(n))
        lin = jflex.linearize(p)
        row = {"n_links": n, "open_loop_omega_n": [float(w) for w in oscillatory_modes(np.asarray(lin.A))[0][:3]]}
        for case in ("two_mode", "one_mode"):
            ref, _ = jflex.case_inputs(d, case, cfg["simulation"]["move"], model)
            m, _ = jflex.rollout_jit(p, d, jflex.padded(ref), opts, t_final=10.0, dt=1e-3,
                                     observer=jnp.asarray(True))
            s = jflex.summary(m)
            row[case] = {"x_max": s["x_max"], "theta1_max_deg": s["theta1_max_deg"],
                         "theta_max_deg": max(s[f"theta{i}_max_deg"] for i in range(1, n + 1)),
                         "u_max": s["u_max"], "t_s": s["t_s"], "settled": s["settled"], "diverged": s["diverged"],
                         "residual_max_deg": max(s["residual_deg"])}
        print(row)
        rows.append(row)
    out = {"machine": f"{platform.machine()}, jax {jax.__version__}", "rows": rows,
           "pole": {"EI": EI, "rho_A": RHO_A, "length": LENGTH, "base_stiffness": K_BASE}}
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
