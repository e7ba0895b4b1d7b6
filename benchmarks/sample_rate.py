"""The slowest sample rate of the digital controller (docs/results.md "The digital controller").

For each design — the paper's two-mode design, the Q/R-tuned one (`docs/tune/tuned.toml`) and the
co-designed one (`docs/tune/codesign.toml`, its tuned shaper) — and each way of making it digital
(``controller.design``: "emulation", the continuous design run at the rate, and "discrete", a
design for the rate: a ``discrete`` row per design) the 10 s move under the digital controller at
every period from ``--step`` to ``--max`` (multiples of ``simulation.dt`` = ``--step``; no delay,
no encoder), run as one `jflex sweep` batch over ``controller.sample_period``, against the
continuous controller at the same step. The scan keeps the continuous loop's ZVD shapers; for the
discrete rows ``shaper_mode_shift_max`` is how far the sampled loop's two lowest modes lie from
them over the scan. A period
*keeps* the design when t_s is within 5 % and every Table IV peak within 1 % of the continuous
loop's; the slowest rate is the longest period that keeps it with every shorter one. Beside it,
each period's sampled-loop modulus (`jflex.sampled_radius`): the longest period whose sampled
loop is also stable (modulus < 1). Then, for tuning at a given rate: at 2 ms and 5 ms, t_s and
peak |u| of the paper's and the continuously tuned designs under that controller beside the
design tuned under it (`docs/tune/tuned_2ms.toml`, `tuned_5ms.toml`: `jflex tune --set
controller.sample_period=0.002`, resp. 0.005).

    python benchmarks/sample_rate.py [--json benchmarks/results-sample-rate.json]
                                     [--figure docs/figures/sample_rate.png]
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import jax
import numpy as np

import jflex
from jflex.internal import sweep as _sweep

ROOT = Path(__file__).resolve().parent.parent
DESIGNS = [  # label, config, case
    ("paper two-mode", None, "two_mode"),
    ("Q, R tuned, two-mode", "docs/tune/tuned.toml", "two_mode"),
    ("co-designed (Q, R, shaper)", "docs/tune/codesign.toml", "tuned"),
]
T_S_TOL, PEAK_TOL = 0.05, 0.01
RATE_TUNED = {0.002: "docs/tune/tuned_2ms.toml", 0.005: "docs/tune/tuned_5ms.toml"}


def _mode_shift(design, periods) -> float:
    """The largest relative change, over the periods, of the two lowest modes' ω_n between the
    continuous loop (whose ZVD shapers the scan runs) and the loop designed for the rate."""
    from jflex.internal import checked_discrete_law, sampled_modes

    wc = jflex.closed_loop_modes(design)[0][:2]
    shifts = []
    for T in periods:
        try:
            shifts.append(np.max(np.abs(sampled_modes(checked_discrete_law(design, T, 0.0), T)[0][:2] / wc - 1)))
        except ValueError:          # no design at this period (see _radius)
            pass
    return float(max(shifts))


def _radius(model, design, T, method) -> float:
    """The sampled loop's largest eigenvalue modulus; NaN where no controller can be designed for
    the rate (the sampled plant nearly unobservable: the 639 rad/s mode with ωT near 2πk)."""
    try:
        return jflex.sampled_radius(model.A, model.B, design, T, method=method)["radius"]
    except ValueError:
        return float("nan")


def _design(label, path, case, periods, step, method="emulation"):
    cfg = jflex.resolve_config(None if path is None else ROOT / path,
                               [f"simulation.dt={step}", f'controller.design="{method}"'])
    cont = jflex.summary(jflex.simulate_jit(jflex.experiment(cfg, case))[0])
    varies = _sweep.parse_varies([f"controller.sample_period={periods[0]}:{periods[-1]}"],
                                 jflex.plant_from_config(cfg), cfg)
    setup = _sweep.setup(cfg, varies, case, chunk=len(periods))
    t0 = time.perf_counter()
    metrics, timing = _sweep.run(setup, periods[:, None], progress=False)
    peaks = jflex.table4_names(setup.experiment.plant.n_links)
    err_ts = metrics["t_s"] / cont["t_s"] - 1
    err_pk = np.max([np.abs(metrics[k] / cont[k] - 1) for k in peaks], axis=0)
    worst_cell = [peaks[i] for i in np.argmax([np.abs(metrics[k] / cont[k] - 1) for k in peaks], axis=0)]
    model = jflex.linearize(setup.experiment.design.plant)
    radius = np.array([_radius(model, setup.experiment.design, T, method) for T in periods])
    keeps = (np.abs(err_ts) <= T_S_TOL) & (err_pk <= PEAK_TOL) & ~metrics["diverged"].astype(bool)
    run = int(np.argmin(keeps)) if not keeps.all() else len(keeps)    # the first period that fails
    slowest = float(periods[run - 1]) if run else None
    stable = radius < 1                      # NaN (no design there) is not stable
    both = keeps & stable
    run_both = int(np.argmin(both)) if not both.all() else len(both)
    extra = {"shaper_mode_shift_max": _mode_shift(setup.experiment.design, periods)} if method == "discrete" else {}
    return {"label": label, "method": method, **extra, "config": path, "case": case, "continuous": {"t_s": cont["t_s"],
            **{k: cont[k] for k in peaks}},
            "slowest_period_s": slowest, "slowest_rate_hz": None if slowest is None else 1.0 / slowest,
            "radius_at_slowest": None if slowest is None else float(radius[run - 1]),
            "no_design_periods_s": periods[np.isnan(radius)].tolist(),
            "slowest_stable_period_s": float(periods[run_both - 1]) if run_both else None,
            "per_period": {"period_s": periods.tolist(), "t_s_error": err_ts.tolist(),
                           "peak_error": err_pk.tolist(), "worst_peak": worst_cell, "radius": radius.tolist(),
                           "diverged": metrics["diverged"].astype(bool).tolist()},
            "sweep_wall_s": time.perf_counter() - t0, "sweep_run_s": timing["run_s"]}


def _at_rate(step):
    """t_s, u_max and the sampled loop's modulus of the two-mode case at each rate of
    `RATE_TUNED`, for the paper's design, the continuously tuned one and the one tuned there."""
    out = []
    for T, tuned_there in RATE_TUNED.items():
        row = {"period_s": T}
        for label, path in (("paper", None), ("tuned continuous", "docs/tune/tuned.toml"),
                            ("tuned at this rate", tuned_there)):
            cfg = jflex.resolve_config(None if path is None else ROOT / path,
                                       [f"simulation.dt={step}", f"controller.sample_period={T}"])
            exp = jflex.experiment(cfg, "two_mode")
            s = jflex.summary(jflex.simulate_jit(exp)[0])
            model = jflex.linearize(exp.design.plant)
            rho = jflex.sampled_radius(model.A, model.B, exp.design, T)["radius"]
            row[label] = {"config": path, "t_s": s["t_s"], "u_max": s["u_max"], "settled": s["settled"],
                          "radius": rho}
        out.append(row)
    return out


def _figure(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for r in results:
        p = r["per_period"]
        T = 1e3 * np.asarray(p["period_s"])
        gone = np.asarray(p["diverged"])       # a diverged rollout has no peaks to compare
        axes[0].plot(T, np.where(gone, np.nan, 100 * np.asarray(p["t_s_error"])), label=r["label"])
        axes[1].plot(T, np.where(gone, np.nan, 100 * np.asarray(p["peak_error"])), label=r["label"])
        axes[2].plot(T, np.asarray(p["radius"]) - 1, label=r["label"])
    for ax, tol in zip(axes[:2], (100 * T_S_TOL, 100 * PEAK_TOL)):
        ax.axhline(tol, color="k", ls=":", lw=1)
        ax.axhline(-tol, color="k", ls=":", lw=1) if ax is axes[0] else None
    axes[0].set(xlabel="sample period T (ms)", ylabel="t_s change vs continuous (%)", title="settling time")
    axes[1].set(xlabel="sample period T (ms)", ylabel="largest Table IV peak change (%)", title="peaks")
    axes[1].set_yscale("log")
    axes[2].axhline(0, color="k", ls=":", lw=1)
    axes[2].set(xlabel="sample period T (ms)", ylabel="sampled-loop modulus − 1 (1)", title="stability (> 0: unstable)")
    axes[2].set_yscale("symlog", linthresh=1e-6)
    axes[0].legend(fontsize=8, title="diverged rollouts left out", title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--step", type=float, default=0.00025, help="simulation.dt and the period grid (s)")
    ap.add_argument("--max", type=float, default=0.03, help="the longest period (s)")
    ap.add_argument("--json", default=str(ROOT / "benchmarks/results-sample-rate.json"))
    ap.add_argument("--figure", default=str(ROOT / "docs/figures/sample_rate.png"))
    args = ap.parse_args()
    periods = args.step * np.arange(1, int(round(args.max / args.step)) + 1)
    results = [_design(label if method == "emulation" else f"{label}, discrete", path, case, periods, args.step, method)
               for label, path, case in DESIGNS for method in ("emulation", "discrete")]
    def ms(v):
        return "none on the scan" if v is None else f"{1e3 * v:.2f} ms ({1 / v:.0f} Hz)"

    for r in results:
        print(f"{r['label']:38s} slowest period {ms(r['slowest_period_s'])}; keeping it with a stable sampled loop "
              f"{ms(r['slowest_stable_period_s'])}; sweep of {len(periods)} periods {r['sweep_run_s']:.2f} s")
    at_rate = _at_rate(args.step)
    for row in at_rate:
        print(f"at {1e3 * row['period_s']:g} ms: " + ", ".join(
            f"{k} t_s {v['t_s']:.3f} s (modulus {v['radius']:.6f})" for k, v in row.items() if k != "period_s"))
    out = {"machine": f"{platform.processor() or platform.machine()}, {jax.device_count()} CPU device(s)",
           "step_s": args.step, "tolerances": {"t_s": T_S_TOL, "peaks": PEAK_TOL}, "designs": results,
           "tuned_at_rate": at_rate}
    jflex.internal.write_json(args.json, out)
    _figure(results, args.figure)
    print(f"wrote {args.json}, {args.figure}")


if __name__ == "__main__":
    main()
