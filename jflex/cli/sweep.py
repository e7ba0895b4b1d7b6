"""``jflex sweep``: robustness of a design over ranges of plant parameters."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..runs import _distributed as _distributed_mod
from ..runs import _sweep
from ..io._atomic import atomic_file
from ..io._budget import LONG_RUN_S, check_budget, estimate
from ..configuration._cases import CASES, parse_case
from ..configuration._config import plant_from_config, resolve_config
from ..configuration._sections import Config
from ..identification._identified import check_against, draw_identified, identified_distribution
from ..simulation._metrics import FLAGS, metric_names
from ._io import Command, add_common_arguments, compile_note, count_int, positive_int, save_json, seed_int

# JSON lists of per-sample values up to this many samples; above, they live in the .npz only
JSON_SAMPLE_LIMIT = 100_000
NPZ_FROM = 10_000


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--vary", action="append", default=[], metavar="KEY=LOW:HIGH",
                   help="a plant value and its range, e.g. plant.joint_stiffness[1]=400:600 or "
                        "plant.cart_mass=-20%%:+20%% (repeatable)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--samples", type=positive_int, metavar="N", help="Monte Carlo: N uniform draws")
    g.add_argument("--grid", type=positive_int, metavar="N", help="full grid of N points per --vary")
    p.add_argument("--identified", metavar="FILE.json",
                   help="draw the fitted values from an identification's Gaussian (jflex identify --json), "
                        "in their logarithms, beside any --vary (with --samples)")
    p.add_argument("--seed", type=seed_int, default=0, metavar="S", help="seed of the draws (default 0)")
    p.add_argument("--case", default="two_mode", metavar="CASE",
                   help=f"{', '.join(CASES)}, tuned (the config's [shaper], from jflex tune), or a shaper "
                        "file from jflex shaper (default two_mode)")
    p.add_argument("--redesign", action="store_true",
                   help="redesign K, observer and shapers for every sampled plant")
    p.add_argument("--chunk", type=positive_int, default=1024, metavar="M", help="samples per chunk (default 1024, or the sample count if smaller)")
    p.add_argument("--checkpoint", metavar="DIR", help="save every finished chunk here (atomically)")
    p.add_argument("--resume", action="store_true", help="continue the sweep saved in --checkpoint DIR")
    p.add_argument("--npz", metavar="FILE.npz", help=f"per-sample arrays (default beside --json from {NPZ_FROM} samples)")
    p.add_argument("--plot", metavar="FILE.png", help="heatmap (2-D grid) or histograms + worst-case trajectory")
    p.add_argument("--metric", default="theta1_max_deg", metavar="NAME",
                   help="metric of the heatmap and worst-case trajectory (default theta1_max_deg)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    d = p.add_argument_group("across processes (jax.distributed; see the README)")
    d.add_argument("--processes", type=positive_int, metavar="N",
                   help="run as N worker processes on this machine (a launcher starts and watches them; "
                        "at most one per core without --force)")
    d.add_argument("--coordinator", metavar="HOST:PORT", help="one worker of a run over several machines: "
                   "the address of process 0, which serves it on PORT (1 … 65535; an IPv6 address in "
                   "brackets, [::1]:PORT), with --num-processes and --process-id")
    d.add_argument("--num-processes", type=positive_int, metavar="N", help="the run's number of processes")
    d.add_argument("--process-id", type=count_int, metavar="I", help="this worker's index, 0 … N−1")


def _table(summary: dict) -> str:
    rows = [f"  {'metric':18s}{'p5':>11s}{'p50':>11s}{'p95':>11s}{'worst':>11s}   worst at"]
    for k, s in summary["metrics"].items():
        at = ", ".join(f"{p}={v:.4g}" for p, v in summary["worst"][k]["params"].items())
        rows.append(f"  {k:18s}{s['p5']:11.4g}{s['p50']:11.4g}{s['p95']:11.4g}{s['max']:11.4g}   {at}")
    return "\n".join(rows)


def _json(args, cfg, varies, values, metrics, summary, timing, npz) -> dict:
    import jax

    S = values.shape[0]
    big = S > JSON_SAMPLE_LIMIT
    return {"samples": S, "case": args.case, "redesign": args.redesign,
            "vary": {v.key: [v.low, v.high] for v in varies}, "identified": args.identified,
            "mode": "grid" if args.grid else "monte_carlo", "seed": args.seed,
            "params": (f"in {npz}" if big else {v.key: values[:, j] for j, v in enumerate(varies)}),
            "metrics": (f"in {npz}" if big else dict(metrics)),
            "summary": summary, "wall_s": timing["wall_s"], "compile_s": timing["compile_s"],
            "run_s": timing["run_s"], "devices": jax.device_count(), "processes": jax.process_count(),
            "t_final": cfg.simulation.t_final, "config": cfg.to_dict()}


def _distributed(args) -> int | None:
    """Start the local workers (``--processes``; their exit status), or join a run as one worker
    (``--coordinator``; None: go on). Every address, count and index is checked here, before
    any worker or JAX starts."""
    _distributed_mod.die_with_launcher()        # a launched worker ends with its launcher
    given = [args.coordinator is not None, args.num_processes is not None, args.process_id is not None]
    if args.processes is not None and any(given):
        raise ValueError("--processes starts the workers itself: leave out --coordinator, --num-processes, --process-id")
    if any(given) and not all(given):
        raise ValueError("--coordinator, --num-processes and --process-id go together (one worker of a run)")
    if args.processes is not None:
        _distributed_mod.check_processes(args.processes, args.force)
    if args.processes is not None and args.processes > 1:
        _checked(args)      # bad input is refused here, once, not by each worker (whose refusals would race)
        return _distributed_mod.launch(args.argv, args.processes, args.checkpoint)
    if all(given):
        if not os.environ.get(_distributed_mod.LAUNCHED):     # (a launcher has checked them)
            refused = _checked_in_a_fork(args)
            if refused is not None:
                return refused
        _distributed_mod.initialize(args.coordinator, args.num_processes, args.process_id)
    return None


def _on_grid(varies, values, cfg):
    """The draws with the controller's instants on the integration grid, saying so when that
    moved any."""
    dt = cfg.simulation.dt
    snapped = _sweep.on_grid(varies, values, dt)
    moved = [v.key for j, v in enumerate(varies) if not np.array_equal(snapped[:, j], values[:, j])]
    if moved:
        print(f"sweep: {', '.join(moved)} drawn on whole steps of simulation.dt = {dt:g} s (the controller acts "
              f"on the integration grid); the values reported are those run")
    return snapped


def _identified(args, plant):
    """The ``--identified`` distribution, checked against the plant (None without it)."""
    if args.identified is None:
        return None
    if args.grid is not None:
        raise ValueError("--identified draws Monte Carlo samples from the fitted Gaussian: use --samples, not --grid")
    dist = identified_distribution(args.identified)
    for item in args.set:
        key = item.partition("=")[0].strip()
        drawn = next((k for k in dist.keys if key in (k, k.split("[")[0])), None)
        if drawn is not None:
            raise ValueError(f"--set {item}: {drawn} is drawn from --identified {args.identified}, so the --set would "
                             f"be overridden; drop one of them")
    check_against(dist, plant)
    return dist


def _with_identified(dist, varies, values, seed: int):
    """The varied keys and values with the identified keys drawn beside them (another stream of
    the seed, so the uniform draws stay those of the same sweep without --identified)."""
    clash = next((k for k in dist.keys if k in {v.key for v in varies}), None)
    if clash:
        raise ValueError(f"{clash} is both in --vary and in --identified '{dist.file}': give it once")
    drawn = draw_identified(dist, values.shape[0], seed + 1)
    extra = [_sweep.Vary(k, f, i, float(drawn[:, j].min()), float(drawn[:, j].max()))
             for j, (k, f, i) in enumerate(zip(dist.keys, dist.fields, dist.indices))]
    return varies + extra, np.concatenate([values, drawn], axis=1)


class _Plan(NamedTuple):
    """What a sweep's command line asks for, every part checked."""

    cfg: Config
    plant: object
    ident: object
    varies: list
    samples: int
    budget: object


def _checked(args) -> _Plan:
    """Every input of the sweep checked (config, --identified, --vary, the run's size, --metric,
    --case, --redesign), before any worker starts or anything is designed."""
    if args.resume and args.checkpoint is None:
        raise ValueError("--resume needs --checkpoint DIR (the folder of the interrupted sweep)")
    cfg = resolve_config(args.config, args.set)
    plant = plant_from_config(cfg)
    ident = _identified(args, plant)
    varies = _sweep.parse_varies(args.vary, plant, cfg) if args.vary or ident is None else []
    S = args.samples if args.samples is not None else args.grid ** len(varies)
    # per sample: the drawn values, about 20 metrics, and (batched) the chunk's states
    b = estimate(cfg.simulation.t_final, cfg.simulation.dt, 2 * plant.n_dof, rollouts=S, batched=True, per_sample_floats=len(varies) + 20)
    check_budget(b, args.force, f"sweep of {S:,} samples")
    keys = [v.key for v in varies] + (list(ident.keys) if ident is not None else [])
    digital = cfg.controller.sample_period > 0 or any(k.startswith("controller.") for k in keys)
    names = [k for k in metric_names(plant.n_links) if k not in FLAGS] + (["sampled_radius"] if digital else [])
    if args.metric not in names:
        raise ValueError(f"--metric '{args.metric}' is unknown: one of {', '.join(names)}")
    case = parse_case(args.case, cfg)
    if args.redesign and case.n_modes is None:
        raise ValueError("--redesign needs a named case (the shaper follows each plant's modes), not tuned or a shaper file")
    return _Plan(cfg, plant, ident, varies, S, b)


def _checked_in_a_fork(args) -> int | None:
    """`_checked` in a forked child, for a worker started by hand: its JAX must not start before
    ``jax.distributed.initialize``, and a bad input is refused before it waits for its peers.
    The child's exit status (None: all is well)."""
    if not hasattr(os, "fork"):         # pragma: no cover - not POSIX: the worker checks after joining
        return None
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            _checked(args)
        except (ValueError, OSError) as e:
            sys.stderr.write(f"jflex: error: {' '.join(str(e).split())}\n")
            code = 2
        except BaseException:           # noqa: BLE001 - the worker itself will meet it and say so
            code = 0
        sys.stderr.flush()
        os._exit(code)
    status = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    return None if status == 0 else status


def run(args) -> int:
    launched = _distributed(args)
    if launched is not None:
        return launched
    cfg, plant, ident, varies, S, b = _checked(args)
    if b.wall_s > LONG_RUN_S:
        print(f"jflex: a long run: {b.describe()} (Ctrl-C stops it; --checkpoint DIR makes it resumable)",
              file=sys.stderr)
    values = _on_grid(varies, _sweep.draw(varies, args.samples, args.grid, args.seed), cfg) if varies \
        else np.zeros((S, 0))
    if ident is not None:
        varies, values = _with_identified(ident, varies, values, args.seed)
    # a chunk no larger than the sweep: 64 samples compile and run as 64, not padded to 1024
    setup = _sweep.setup(cfg, varies, args.case, redesign=args.redesign, chunk=min(args.chunk, values.shape[0]))
    import jax

    print(f"sweep: {values.shape[0]} samples of {args.case}, {cfg.simulation.t_final} s each, "
          f"chunks of {setup.chunk} on {jax.device_count()} device(s) ({jax.devices()[0].platform})"
          + (", redesigned per sample" if args.redesign else ""))
    if _distributed_mod.is_main_process():
        compile_note(f"the sweep's chunk of {setup.chunk}")
    try:
        metrics, timing = _sweep.run(setup, values, checkpoint=args.checkpoint, resume=args.resume,
                                     progress=not args.no_progress)
    except Exception as e:
        if jax.process_count() == 1 or not _peer_lost(e):
            raise
        if not os.environ.get(_distributed_mod.LAUNCHED):     # the launcher says which one went
            print("jflex: error: another process of this sweep went away (its collective failed); "
                  "--resume continues from the saved chunks", file=sys.stderr)
        return _distributed_mod.PEER_LOST
    summary = _sweep.summarise(varies, values, metrics)
    if _distributed_mod.is_main_process():        # one report and one set of files for a run over processes
        _report(args, cfg, setup, varies, values, metrics, summary, timing)
    return 0 if summary["diverged"] == 0 else 1


def _peer_lost(e: Exception) -> bool:
    """A collective that failed because another process went away: XLA's runtime error, or any
    error that names Gloo (a peer's death has also reached a worker as another type, once, under
    load: one 'UNKNOWN: Gloo AllGather failed' line beside the launcher's)."""
    import jax

    return isinstance(e, jax.errors.JaxRuntimeError) or "Gloo" in str(e)


def _report(args, cfg, setup, varies, values, metrics, summary, timing) -> None:
    """The table, the one-line divergence note, and the files asked for."""
    if summary["diverged"]:
        rho = metrics.get("sampled_radius")
        unstable = 0 if rho is None else int(np.sum(~(rho < 1)))
        why = (f"; {unstable} of them with an unstable sampled loop (largest eigenvalue modulus ≥ 1, "
               f"metric sampled_radius)" if unstable else "")
        print(f"jflex: {summary['diverged']} of {values.shape[0]} samples diverged (a state left "
              f"±{cfg.simulation.bound:g} or became non-finite{why}); their metrics are left out of the table",
              file=sys.stderr)
    print(_table(summary))
    rate = values.shape[0] * cfg.simulation.t_final / max(timing["run_s"], 1e-9)
    shown = f"{rate:.0f}" if rate >= 10 else f"{rate:.2g}"
    print(f"  {summary['diverged']} diverged, {summary['unsettled']} not settled; "
          f"{timing['run_s']:.2f} s after {timing['compile_s']:.2f} s of compilation "
          f"({shown} simulated s per wall s)")
    npz = args.npz or (str(Path(args.json).with_suffix(".npz")) if args.json and values.shape[0] >= NPZ_FROM else None)
    if npz:
        with atomic_file(npz) as fh:    # to a handle: the exact name given, no ".npz" appended
            np.savez(fh, params=values, param_keys=np.asarray([v.key for v in varies]), **metrics)
        print(f"  wrote {npz}")
    if args.json:
        save_json(args.json, _json(args, cfg, varies, values, metrics, summary, timing, npz))
    if args.plot:
        from ..plots import sweep_figure

        worst = summary["worst"].get(args.metric)
        tr = _sweep.trajectory(setup, values[worst["sample"]], args.redesign, cfg) if worst and not args.grid else None
        sweep_figure(varies, values, metrics, summary, args.metric, args.case, args.plot, grid=args.grid, worst=tr)
        print(f"  wrote {args.plot}")


COMMAND = Command("sweep", "robustness sweep: the design over ranges of plant parameters", add_arguments, run, order=3)
