"""``jflex tune``: the command-line face of `tuning.tune_lqr`."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import jflex
from jflex.cli import Command, add_common_arguments, check_not_inputs, count_int, save_json, seed_int

from ._spec import TuningSpec, tuning_spec
from ._tune import tune_lqr


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--steps", type=count_int, metavar="N", help="optimiser steps (default tuning.steps)")
    p.add_argument("--seed", type=seed_int, metavar="S", help="seed of the robust batch (default tuning.seed)")
    p.add_argument("--checkpoint", metavar="DIR", help="save the state after every step (atomically)")
    p.add_argument("--resume", action="store_true", help="continue the run saved in --checkpoint DIR")
    p.add_argument("--write-config", metavar="FILE.toml", help="write the tuned design as a config, with "
                   "a tuned shaper as its [shaper] (jflex reproduce --config FILE.toml replays it)")
    p.add_argument("--plot", metavar="FILE.png", help="convergence plot (default: next to --json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _rows(n_links: int) -> list[str]:
    """The table's rows: settling and the input first, then the other Table IV cells."""
    return ["t_s", "u_max", *[k for k in jflex.table4_names(n_links) if k != "u_max"]]


def _table(before: dict, after: dict, n_links: int) -> str:
    lines = [f"  {'':18s}{'before':>14s}{'tuned':>14s}"]
    for k in _rows(n_links):
        if k in before and k in after:
            lines.append(f"  {k:18s}{before[k]:14.4f}{after[k]:14.4f}")
    return "\n".join(lines)


def _check_budget(cfg: jflex.Config, spec: TuningSpec, args) -> None:
    """Each step: value and gradient of the tuning rollouts (about four forward passes), over
    the robust batch when there is one."""
    steps = spec.steps if args.steps is None else args.steps
    batch = 1 + (spec.robust.samples if spec.robust.mode != "none" else 0)
    n = 2 * jflex.plant_from_config(cfg).n_dof
    b = jflex.internal.estimate_budget(spec.t_final, cfg.simulation.dt, n, rollouts=max(steps, 1) * batch * 4,
                                       batched=batch > 1)
    jflex.internal.check_budget(b, args.force, f"tune ({steps} steps)")


def _divergences(res, case: str) -> list[str]:
    """The words for each of the start's and the tuned design's rollouts that diverged."""
    return [f"the {when} {case} rollout diverged at t = {r['t_diverged']:.4f} s"
            for when, r in (("start", res.before), ("tuned", res.after)) if r is not None and r["diverged"]]


def _report_divergence(res, case: str, skip: bool = False) -> None:
    """A line per diverged rollout (none with ``skip``: an unstable sampled loop says it in its
    own line, `_sampled_loop`)."""
    for words in [] if skip else _divergences(res, case):
        print(f"jflex: {words}", file=sys.stderr)
    for when, r in (("start", res.robust_before), ("tuned", res.robust_after)):
        if r is not None and r["diverged"]:
            print(f"jflex: {r['diverged']} of the {r['samples']} robust-batch rollouts of the {when} design "
                  f"diverged", file=sys.stderr)


def _report_stop(res, spec: TuningSpec) -> bool:
    """One line on stderr when a non-finite objective or gradient stopped the run: a warning
    after a finite step (the best step before it is kept); True when the start itself is not
    finite (nothing was tuned: a failure)."""
    if res.stopped is None:
        return False
    k, what = res.stopped
    if k == 0:
        print(f"jflex: the {what} is not finite at the start (step 0): nothing was tuned; check the "
              f"start design over tuning.t_final = {spec.t_final:g} s", file=sys.stderr)
        return True
    kept = f"step {res.best_step}" if res.best_step >= 0 else "the start (no feasible step)"
    print(f"jflex: warning: the {what} became non-finite at step {k} of {res.steps}: stopped there and kept "
          f"{kept}; lower tuning.learning_rate (now {spec.learning_rate:g})", file=sys.stderr)
    return False


def _report_unsettled(res, cfg: jflex.Config) -> None:
    """One line on stderr when the tuned design's ordinary rollout (that did not diverge) does
    not settle within the horizon, and what to change."""
    if res.after["settled"] or res.after["diverged"]:
        return
    start = "" if not res.before["settled"] else f"; the start settles at {res.before['t_s']:.4f} s"
    print(f"jflex: the tuned design does not settle within the horizon simulation.t_final = "
          f"{cfg.simulation.t_final:g} s{start or ' (nor does the start)'}: raise simulation.t_final "
          f"(and tuning.t_final, so that the tuning rollouts see it settle)", file=sys.stderr)


def _report_late_shaper(res, cfg: jflex.Config, spec: TuningSpec) -> None:
    """One warning line when the tuned shaper has an impulse at or beyond simulation.t_final:
    the ordinary rollouts (and a replay of the written config) end before it acts."""
    t_final, last = cfg.simulation.t_final, res.shaper["times"][-1]
    if "shaper" in spec.tune and last >= t_final:
        print(f"jflex: warning: the tuned shaper's impulse at t = {last:.6g} s is at or beyond simulation.t_final = "
              f"{t_final:g} s: it never acts in the ordinary rollouts or a replay; keep "
              f"tuning.shaper.max_duration below simulation.t_final", file=sys.stderr)


def _sampled_loop(cfg: jflex.Config, spec: TuningSpec, res) -> dict | None:
    """With a digital controller: the sampled loop's least stable eigenvalue of the start and of
    the tuned design (observer-based unless the case is unshaped), printed; None otherwise. A
    tuned design whose sampled loop is unstable is said in one line on stderr."""
    c = cfg.controller
    if float(c.sample_period) == 0 or res.design is None:
        return None
    observer = spec.case != "unshaped"
    out = {}
    for when, d in (("before", jflex.design_from_config(cfg)), ("after", res.design)):
        model = jflex.linearize(d.plant)
        out[when] = jflex.sampled_radius(model.A, model.B, d, c.sample_period, c.delay, observer,
                                         method=c.design)
    print(f"sampled loop (controller.sample_period = {c.sample_period:g} s): largest eigenvalue modulus "
          f"{out['before']['radius']:.6f} before, {out['after']['radius']:.6f} tuned (< 1: stable)")
    if not out["after"]["stable"]:
        diverged = _divergences(res, spec.case)
        print(f"jflex: the tuned design's {jflex.sampling_instability(out['after'], c.sample_period)}"
              + (f"; {', '.join(diverged)}" if diverged else ""), file=sys.stderr)
    return out


def _check_outputs_against_config(args, spec: TuningSpec) -> None:
    """No output names a file the config reads (the shaper's start, the identified distribution)."""
    init = spec.shaper.init
    inputs = [("tuning.shaper.init", init if init not in ("modes", "config") else None),
              ("tuning.robust.identified", spec.robust.identified_file)]
    outputs = [(flag, getattr(args, attr)) for attr, flag in (("json", "--json"), ("plot", "--plot"),
                                                             ("write_config", "--write-config"))]
    check_not_inputs([(f, p) for f, p in outputs if p], [(w, p) for w, p in inputs if isinstance(p, str)])


def run(args) -> int:
    if args.resume and args.checkpoint is None:     # before any design or compilation
        raise ValueError("--resume needs --checkpoint DIR (the folder of the interrupted run)")
    cfg = jflex.resolve_config(args.config, args.set)
    spec = tuning_spec(cfg, running=False)         # (checked by resolve_config; its files are read by the tuner)
    _check_outputs_against_config(args, spec)
    _check_budget(cfg, spec, args)
    res = tune_lqr(cfg, steps=args.steps, seed=args.seed, checkpoint=args.checkpoint,
                   resume=args.resume, progress=not args.no_progress)
    case = spec.case
    if res.grown is not None:
        print(f"the start settles at t_s = {res.grown[0]:.3f} s, at or past tuning.t_final = "
              f"{spec.t_final:g} s, where the smooth settling time is flat: tuned over "
              f"{res.grown[1]:g} s instead (tuning.horizon = \"grow\")")
    sampled = _sampled_loop(cfg, spec, res)
    unstable = sampled is not None and not sampled["after"]["stable"]      # (its line says why)
    _report_divergence(res, case, skip=unstable)
    failed = _report_stop(res, spec)
    if not unstable:
        _report_unsettled(res, cfg)
    _report_late_shaper(res, cfg, spec)
    shaped = "shaper" in spec.tune
    done = f"{res.stopped[0]} of {res.steps}" if res.stopped else f"{res.steps}"
    print(f"tuned {done} steps ({res.wall_s:.1f} s); kept step {res.best_step} "
          f"(best feasible: |u| ≤ {spec.u_max} N, |θ| ≤ {spec.theta_max_deg}°)")
    print(f"{case} before, {'the tuned shaper' if shaped else case} after; ordinary rollouts of "
          f"{cfg.simulation.t_final} s:")
    n_links = jflex.plant_from_config(cfg).n_links
    print(_table(res.before, res.after, n_links))
    sh = res.shaper
    print(f"shaper of the tuned loop: {len(sh['times'])} impulses over {sh['duration']:.4f} s"
          + ("" if shaped else f" (the {case} case of the tuned design)"))
    if res.robust_after is not None:
        print(f"robust batch ({res.robust_after['samples']} plants), worst case:")
        print(_table(res.robust_before["worst"], res.robust_after["worst"], n_links))
    report = jflex.design_report(res.config, res.design)
    out = {
        "Q": res.config.lqr.Q, "R": res.config.lqr.R, "K": report["lqr_gain"],
        "observer_poles": res.config.observer.poles, "shapers": report["shapers"],
        "shaper": res.shaper,
        "case": case, "steps": res.steps, "best_step": res.best_step,
        "stopped": None if res.stopped is None else dict(zip(("step", "non_finite"), res.stopped)),
        "seed": spec.seed if args.seed is None else args.seed,
        "history": res.history, "before": res.before, "after": res.after,
        "robust_before": res.robust_before, "robust_after": res.robust_after,
        "traces": res.traces, "wall_s": res.wall_s, "config": res.config.to_dict(),
        "tuning_horizon": res.horizon, "grown": None if res.grown is None else dict(zip(("t_s", "horizon"), res.grown)),
    }
    if res.design.Ki is not None:
        out["integral"], out["Ki"] = res.config.lqr.integral, float(res.design.Ki)
    if res.config.controller.friction_compensation != "none":
        out["compensation_gain"] = res.config.controller.compensation_gain
    if sampled is not None:
        out["sampled_loop"] = sampled
    if args.write_config:
        path = Path(args.write_config)
        jflex.internal.write_text_atomic(path, jflex.to_toml(res.config))
        print(f"wrote {path} (replay: jflex reproduce --config {path})")
    if args.json:
        save_json(args.json, out, indent="")
    plot = args.plot or (str(Path(args.json).with_suffix(".png")) if args.json else None)
    if plot:
        convergence_plot(res.history, spec.u_max, plot)
        print(f"wrote {plot}")
    return 0 if res.after["settled"] and not res.after["diverged"] and not unstable and not failed else 1


def convergence_plot(history: dict, u_bound: float, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = np.arange(len(history["objective"]))
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot(k, history["objective"], label="objective")
    ax[0].plot(k, history["t_s"], "--", label="t_s (tuning rollout)")
    ax[0].set_xlabel("step")
    ax[0].set_ylabel("s")
    ax[0].legend()
    ax[1].plot(k, history["u_max"], color="C2", label="peak |u|")
    ax[1].axhline(u_bound, color="k", lw=0.8, ls=":", label="bound")
    ax[1].set_xlabel("step")
    ax[1].set_ylabel("N")
    ax[1].legend()
    fig.suptitle("jflex tune: convergence")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


COMMAND = Command("tune", "tune the LQR weights by gradient through design and rollout (optax)", add_arguments, run,
                  order=4)
