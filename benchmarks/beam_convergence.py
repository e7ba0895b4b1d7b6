"""Convergence of the lumped beam's lowest three frequencies to Euler–Bernoulli, with order.

    python benchmarks/beam_convergence.py [--json FILE]
"""

import argparse
import json

import numpy as np

import jflex  # noqa: F401  (float64)
from jflex.internal import beam_plant, clamped_free_frequencies, natural_modes


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    args = ap.parse_args()
    L, EI, rho_A = 2.0, 10.0, 0.05
    exact = clamped_free_frequencies(L, EI, rho_A)
    rows, prev = [], None
    print(f"clamped-free beam L = {L} m, EI = {EI} N·m², ρA = {rho_A} kg/m: ω = {np.round(exact, 4)} rad/s")
    print(f"{'N':>4} {'err ω1 %':>10} {'err ω2 %':>10} {'err ω3 %':>10}   observed order")
    for n in (2, 5, 10, 20, 40, 80):
        w = natural_modes(beam_plant(L, EI, rho_A, n), fixed_base=True, gravity=False)[0][:3]
        err = np.full(3, np.nan)
        err[: w.size] = np.abs(w - exact[: w.size]) / exact[: w.size]
        order = np.log(prev / err) / np.log(2.0) if prev is not None and n != 5 else np.full(3, np.nan)
        print(f"{n:>4} " + " ".join(f"{100 * e:>10.4f}" for e in err) + "   " + " ".join(f"{o:5.2f}" for o in order))
        rows.append({"n_links": n, "omega_n": w.tolist(), "rel_error": err.tolist(), "order": order.tolist()})
        prev = err
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"exact": exact.tolist(), "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
