"""``jflex reproduce``: the paper's design chain and closed loop, side by side with its tables."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..report import _paper, _report
from ..runs._step_guard import step_error
from ..io._budget import LONG_RUN_S, check_budget, estimate
from ..configuration._cases import CASES, TUNED
from ..configuration._config import plant_from_config, resolve_config, shaper_from_config
from ..configuration._controller_section import compensation_from_config, sampling_from_config
from ..configuration._sections import Config
from ..configuration._experiment import design_from_config, experiment, simulate_jit
from ..simulation._metrics import summary, table4_names
from ..synthesis._margins import sampled_margins
from ..report._report import margin_line
from ..synthesis._sampling import CONTROLLER_KEYS, instability, sampled_radius
from ._io import Command, add_common_arguments, compile_note, save_json

# plots take every other step (Figures 5–9 need no finer time grid)
PLOT_EVERY = 2


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--out", default="jflex-out", metavar="DIR", help="folder for the figures (default jflex-out/)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--no-step-check", action="store_true",
                   help="skip the accuracy probe (every case rerun at dt/2; a warning when a Table IV "
                        "cell moves by more than 0.5 %%)")


def _print_design(cfg: Config, res: dict, d) -> None:
    print(_report.table1(cfg, d.plant), "\n")
    print(_report.table2(cfg, d.K, d.observer.L, d.Ki), "\n")
    print(_report.eigen_block([complex(*z) for z in res["open_loop_eigs"]],
                              [complex(*z) for z in res["closed_loop_eigs"]],
                              res["ctrb_rank"], res["obsv_rank"], res["n_states"]), "\n")
    print(_report.table3(res["shapers"]), "\n")
    print(_report.margins_block(res["margins"]), "\n")


def _run_cases(cfg: Config, d, cases: list[str], save_every: int, radius: dict | None):
    """``(summaries, trajectories, status)`` of the cases' rollouts; the divergences are one line
    on stderr together and exit status 1. With a sampled controller, ``radius`` holds the sampled
    loop's largest eigenvalue modulus by kind of feedback: a case whose loop has one ≥ 1 is
    diverged (unstable), whether or not its rollout left the bound within the horizon."""
    full, trajs, unstable, left = {}, {}, {}, []
    for case in cases:
        exp = experiment(cfg, case, d)
        m, traj = simulate_jit(exp, save_every=save_every)
        s = full[case] = summary(m)
        worst = None if radius is None else radius["observer" if bool(exp.observer) else "state_feedback"]
        if worst is not None and not worst["stable"]:
            s["diverged"] = True
            unstable.setdefault(id(worst), (worst, []))[1].append(case)
        elif s["diverged"]:
            left.append(case)
        elif traj is not None:
            trajs[case] = traj
    said = [f"the {_names(cs)} {_rollouts(cs)} diverged: the {instability(w, cfg.controller.sample_period)}"
            for w, cs in unstable.values()]
    if left:
        said.append(", ".join(f"the {c} rollout diverged at t = {full[c]['t_diverged']:.4f} s" for c in left)
                    + f" (a state left ±{cfg.simulation.bound:g} or became non-finite)")
    if said:
        print("jflex: " + "; ".join(said), file=sys.stderr)
    return full, trajs, 1 if said else 0


def _names(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _rollouts(items: list[str]) -> str:
    return "rollout" if len(items) == 1 else "rollouts"


def _controller_block(cfg: Config, d, res: dict) -> dict | None:
    """Print and record the controller's implementation (JSON ``controller``); for a sampled
    one, the sampled loop's largest eigenvalue modulus with and without the observer."""
    c = cfg.controller
    res["controller"] = {k: float(getattr(c, k)) for k in CONTROLLER_KEYS}
    comp = compensation_from_config(cfg, d.plant)
    if comp is not None:
        res["controller"]["friction_compensation"] = {"mode": comp.mode, "gain": float(comp.gain),
                                                      "viscous": float(comp.viscous), "coulomb": float(comp.coulomb),
                                                      "coulomb_velocity": float(comp.velocity)}
        print(f"FRICTION COMPENSATION — {comp.mode}: u_c = {float(comp.gain):g}·({float(comp.viscous):g}·v + "
              f"{float(comp.coulomb):g}·tanh(v / {float(comp.velocity):g})), v the "
              f"{'estimated' if comp.mode == 'estimate' else 'design model' + chr(39) + 's nominal'} cart velocity (m/s)")
    if sampling_from_config(cfg) is None:
        print("CONTROLLER — continuous (controller.sample_period = 0)\n")
        return None
    from ..plant._linear import linearize_jit

    model = linearize_jit(d.plant)
    method = c.design
    radius = {kind: sampled_radius(model.A, model.B, d, c.sample_period, c.delay, observer=obs, method=method)
              for kind, obs in (("observer", True), ("state_feedback", False))}
    res["controller"]["design"] = method
    res["controller"]["sampled_loop"] = radius
    sampled = sampled_margins(d, model, c.sample_period, c.delay, method)
    res.setdefault("margins", {})["sampled"] = sampled
    enc = f"{c.encoder_resolution:g} m" if c.encoder_resolution else "none"
    how = ("designed for its rate (dlqr on the sampled plant, sampled observer)" if method == "discrete"
           else "the continuous design emulated")
    print(f"CONTROLLER — sampled every {1e3 * c.sample_period:g} ms, force {1e3 * c.delay:g} ms after its "
          f"sample, encoder resolution {enc}; {how}\n  largest eigenvalue modulus of the sampled loop (< 1: stable): "
          f"observer-based {radius['observer']['radius']:.6f}, full-state {radius['state_feedback']['radius']:.6f}")
    print("  margins of the sampled loop (at the plant input, at the samples):\n"
          + margin_line("sampled", sampled) + "\n")
    return radius


def _check_budget(cfg: Config, args) -> None:
    """Up to five cases, each run again at dt/2 by the step check (three times the steps)."""
    plant = plant_from_config(cfg)
    b = estimate(cfg.simulation.t_final, cfg.simulation.dt, 2 * plant.n_dof, rollouts=5 * (1 if args.no_step_check else 3),
                 saved_every=0 if args.no_plots else PLOT_EVERY)
    check_budget(b, args.force, "reproduce")
    if b.wall_s > LONG_RUN_S:
        print(f"jflex: a long run: {b.describe()} (Ctrl-C stops it)", file=sys.stderr)


def run(args) -> int:
    cfg = resolve_config(args.config, args.set)
    _check_budget(cfg, args)
    d = design_from_config(cfg)
    res = _report.design_report(cfg, d)
    _print_design(cfg, res, d)
    cases = [c for c, k in CASES.items() if k <= len(res["shapers"])]
    if shaper_from_config(cfg) is not None:
        cases.append(TUNED)             # the config's own shaper, from jflex tune --write-config
    plots = not args.no_plots
    t0 = time.perf_counter()
    radius = _controller_block(cfg, d, res)
    compile_note("the rollouts")
    full, trajs, status = _run_cases(cfg, d, cases, PLOT_EVERY if plots else 0, radius)
    names = table4_names(d.plant.n_links)
    rows = {c: (None if s["diverged"] else {k: s[k] for k in names}) for c, s in full.items()}
    print(_report.table4(rows, names))
    sim = cfg.simulation
    print(f"  horizon t_final = {sim.t_final} s, dt = {sim.dt} s, "
          f"{time.perf_counter() - t0:.1f} s of simulation incl. compilation")
    print("  settling time t_s (cart within 1 cm, |θ1| < 0.25°): "
          + ", ".join(f"{c} {full[c]['t_s']:.3f} s{'' if full[c]['settled'] else ' (not settled)'}" for c in cases))
    res["table4"] = full
    if not args.no_step_check:
        est = step_error(cfg, d, cases, full)
        res["accuracy"] = est.as_dict()
        if not est.ok:
            print(f"jflex: warning: {est.message()}", file=sys.stderr)
    res["paper_table4"] = {c: dict(zip(_paper.TABLE4_KEYS, v)) for c, v in _paper.TABLE4.items()}
    if plots and all(c in trajs for c in CASES):
        from ..plant._linear import linearize_jit
        from ..plots import margins_figure, paper_figures

        paths = paper_figures({c: trajs[c] for c in CASES}, Path(args.out))
        paths.append(Path(args.out) / "margins.png")
        margins_figure(d, linearize_jit(d.plant), res["margins"], paths[-1])
        res["figures"] = [str(p) for p in paths]
        print(f"  figures: {', '.join(str(p) for p in paths)}")
    if args.json:
        save_json(args.json, res)
    return status


COMMAND = Command("reproduce", "the paper's Tables I–IV and Figures 5–9", add_arguments, run, order=0)
