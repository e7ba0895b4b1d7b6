"""Is the gradient design's shortest shaper the global one? A convex check (issue 5).

On a fixed grid of impulse times the shortest-shaper problem is convex: ``A ≥ 0, ΣA = 1,
|Σ A_k e^{iωt_k}| ≤ vtol`` at every band frequency is a set of second-order cones. Replacing each
circle by the 64-gon around it (``Re(z e^{−iφ}) ≤ vtol`` for 64 angles φ) makes it a linear
programme, solved globally by HiGHS; bisection on the duration gives the shortest duration on that
time grid. The 64-gon admits |z| up to ``vtol / cos(π/64)``, so the LP is compared with the
gradient design run at that relaxed limit: if the design is no longer than the LP's global optimum
on a fine time grid, no shorter basin exists that the grid can see.

    python benchmarks/shaper_lp_check.py --json benchmarks/results-shaper-lp-check.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import numpy as np
from scipy.optimize import linprog

from jflex.shaping import shortest_shaper

jax.config.update("jax_enable_x64", True)


def lp_feasible(T, lo, hi, vtol, n_times, n_freq, n_angles):
    """A shaper with impulses on ``n_times + 1`` equally spaced times in [0, T] (periods) and
    ``|Σ A e^{2πi r t}| ≤ vtol`` (as a polygon) at ``n_freq`` ratios r in [lo, hi]?"""
    t = np.linspace(0.0, T, n_times + 1)
    ph = 2 * np.pi * np.outer(np.linspace(lo, hi, n_freq), t)
    phi = 2 * np.pi * np.arange(n_angles) / n_angles
    rows = (np.cos(phi)[:, None, None] * np.cos(ph) + np.sin(phi)[:, None, None] * np.sin(ph)).reshape(-1, t.size)
    res = linprog(np.zeros(t.size), A_ub=rows, b_ub=np.full(rows.shape[0], vtol), A_eq=np.ones((1, t.size)),
                  b_eq=[1.0], bounds=(0, None), method="highs")
    return res.status == 0


def lp_shortest(width, vtol, T_lo, T_hi, n_times=340, n_freq=400, n_angles=64, steps=11):
    lo, hi = 1 - width / 2, 1 + width / 2
    for _ in range(steps):
        mid = 0.5 * (T_lo + T_hi)
        if lp_feasible(mid, lo, hi, vtol, n_times, n_freq, n_angles):
            T_hi = mid
        else:
            T_lo = mid
    return T_lo, T_hi


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--widths", default="0.8", help="comma-separated band widths (ζ = 0, ω/ω_n around 1)")
    args = ap.parse_args()
    vtol, n_angles = 0.05, 64
    relaxed = vtol / np.cos(np.pi / n_angles)
    out = {"machine": platform.processor() or platform.machine(), "vtol": vtol, "n_angles": n_angles, "rows": {}}
    for width in (float(w) for w in args.widths.split(",")):
        t0 = time.perf_counter()
        exact = shortest_shaper([(2 * np.pi, 0.0)], [(1 - width / 2, 1 + width / 2)], vtol).duration
        loose = shortest_shaper([(2 * np.pi, 0.0)], [(1 - width / 2, 1 + width / 2)], relaxed).duration
        lo, hi = lp_shortest(width, vtol, 0.9 * loose, 1.1 * loose, n_angles=n_angles)
        row = {"gradient_periods": exact, "gradient_relaxed_periods": loose, "lp_periods": [lo, hi],
               "lp_time_grid": 340, "seconds": time.perf_counter() - t0}
        out["rows"][str(width)] = row
        print(f"width {width}: gradient design {exact:.5f} periods at V ≤ {vtol}; at V ≤ {relaxed:.5f}: "
              f"gradient {loose:.5f}, LP global on the time grid [{lo:.5f}, {hi:.5f}]  ({row['seconds']:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
