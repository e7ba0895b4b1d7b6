"""The physical limit: the minimum-time rest-to-rest move of the linear model under |u| ≤ u_max.

The linearised plant (``jflex.linearize`` of the config's plant) is driven by an input held
constant over steps of ``--dt`` (zero-order hold, discretised exactly with SciPy's ``expm``). A
move of ``simulation.move`` metres in N steps is feasible when a linear programme (HiGHS) finds
inputs ``|u_k| ≤ u_max`` taking the state from rest at 0 to rest at the set point; the least
such N is found by bisection. The found input is checked independently, by SciPy's ``lsim``
of the continuous model with the input held (``interp=False``), and the end state's distance
from rest is reported.

No controller, observer or shaper enters: every design's settling time can be set beside this
number. (A settling time is measured to bands, 1 cm and 0.25°, so a move can settle slightly
before it would come exactly to rest; the bound is the exact rest-to-rest time.)

    python benchmarks/time_optimal.py [--config FILE.toml] [--u-max 10] [--dt 0.001 0.002 0.005]
                                      [--json benchmarks/results-time-optimal.json]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from scipy.optimize import linprog

import jflex


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``ẋ = Ax + Bu`` with ``u`` held over ``h``."""
    return jflex.internal.held_exponential_np(A, B, h)


def feasible(Ad, Bd, x_target: np.ndarray, steps: int, u_max: float):
    """Inputs ``u`` (steps,) with ``|u| ≤ u_max`` that reach ``x_target`` from rest, or None.
    The end state is ``Σ_k Ad^{N−1−k} Bd u_k`` (rows scaled to unit norm for the LP)."""
    n = Ad.shape[0]
    cols = np.empty((n, steps))
    v = Bd[:, 0].copy()
    for k in range(steps - 1, -1, -1):   # column of u_k is Ad^{N-1-k} Bd
        cols[:, k] = v
        v = Ad @ v
    scale = 1.0 / np.maximum(np.linalg.norm(cols, axis=1), 1e-300)
    res = linprog(np.zeros(steps), A_eq=cols * scale[:, None], b_eq=x_target * scale,
                  bounds=[(-u_max, u_max)] * steps, method="highs")
    return res.x if res.status == 0 else None


def minimum_time(A, B, move: float, u_max: float, h: float, t_hi: float = 5.0):
    """``(T, u)``: the least horizon (a multiple of ``h``) of a feasible move, by bisection."""
    Ad, Bd = zoh(A, B, h)
    target = np.zeros(A.shape[0])
    target[0] = move
    lo, hi = 1, int(round(t_hi / h))
    u_hi = feasible(Ad, Bd, target, hi, u_max)
    if u_hi is None:
        raise RuntimeError(f"no move within {t_hi} s: raise t_hi")
    while hi - lo > 1:                 # invariant: lo infeasible, hi feasible
        mid = (lo + hi) // 2
        u = feasible(Ad, Bd, target, mid, u_max)
        if u is None:
            lo = mid
        else:
            hi, u_hi = mid, u
    return hi * h, u_hi


def end_state(A, B, u: np.ndarray, h: float) -> np.ndarray:
    """The continuous model's state after the held inputs ``u``, by ``scipy.signal.lsim``."""
    from scipy.signal import lsim

    n = A.shape[0]
    t = h * np.arange(u.size + 1)
    _, _, x = lsim((A, B, np.eye(n), np.zeros((n, 1))), np.append(u, 0.0), t, interp=False)
    return x[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="plant config (default: the paper's)")
    ap.add_argument("--u-max", type=float, nargs="+", default=[10.0], help="input bounds (N)")
    ap.add_argument("--dt", type=float, nargs="+", default=[0.005, 0.002, 0.001], help="hold periods (s)")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    cfg = jflex.resolve_config(args.config)
    model = jflex.linearize(jflex.plant_from_config(cfg))
    A, B = np.asarray(model.A), np.asarray(model.B)
    move = float(cfg["simulation"]["move"])
    rows = []
    for u_max in args.u_max:
        for h in args.dt:
            t0 = time.perf_counter()
            T, u = minimum_time(A, B, move, u_max, h)
            x = end_state(A, B, u, h)
            x[0] -= move
            rows.append({"u_max": u_max, "dt": h, "t_min": T, "end_state_error": float(np.max(np.abs(x))),
                         "switches": int(np.sum(np.abs(np.diff(np.sign(np.round(u / u_max, 6)))) > 0)),
                         "wall_s": time.perf_counter() - t0})
            r = rows[-1]
            print(f"|u| ≤ {u_max:g} N, hold {h * 1e3:g} ms: t_min = {T:.4f} s (end state off rest by "
                  f"{r['end_state_error']:.1e}; {r['switches']} sign changes; {r['wall_s']:.1f} s)")
    if args.json:
        out = {"move_m": move, "rows": rows, "machine": f"{platform.processor() or platform.machine()}, "
               f"{platform.python_version()}", "config": args.config or "paper"}
        jflex.internal.write_json(args.json, out)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
