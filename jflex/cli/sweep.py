"""``jflex sweep``: robustness of a design over ranges of plant parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _sweep
from .._atomic import atomic_file
from .._cases import CASES
from .._config import plant_from_config, resolve_config
from .._metrics import FLAGS, metric_names
from ._io import Command, add_common_arguments, save_json

# JSON lists of per-sample values up to this many samples; above, they live in the .npz only
JSON_SAMPLE_LIMIT = 100_000
NPZ_FROM = 10_000


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--vary", action="append", default=[], metavar="KEY=LOW:HIGH",
                   help="a plant value and its range, e.g. plant.joint_stiffness[1]=400:600 or "
                        "plant.cart_mass=-20%%:+20%% (repeatable)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--samples", type=int, metavar="N", help="Monte Carlo: N uniform draws")
    g.add_argument("--grid", type=int, metavar="N", help="full grid of N points per --vary")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws (default 0)")
    p.add_argument("--case", default="two_mode", metavar="CASE",
                   help=f"{', '.join(CASES)}, tuned (the config's [shaper], from jflex tune), or a shaper "
                        "file from jflex shaper (default two_mode)")
    p.add_argument("--redesign", action="store_true",
                   help="redesign K, observer and shapers for every sampled plant")
    p.add_argument("--chunk", type=int, default=1024, metavar="M", help="samples per chunk (default 1024)")
    p.add_argument("--checkpoint", metavar="DIR", help="save every finished chunk here (atomically)")
    p.add_argument("--resume", action="store_true", help="continue the sweep saved in --checkpoint DIR")
    p.add_argument("--npz", metavar="FILE.npz", help=f"per-sample arrays (default beside --json from {NPZ_FROM} samples)")
    p.add_argument("--plot", metavar="FILE.png", help="heatmap (2-D grid) or histograms + worst-case trajectory")
    p.add_argument("--metric", default="theta1_max_deg", metavar="NAME",
                   help="metric of the heatmap and worst-case trajectory (default theta1_max_deg)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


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
            "vary": {v.key: [v.low, v.high] for v in varies},
            "mode": "grid" if args.grid else "monte_carlo", "seed": args.seed,
            "params": (f"in {npz}" if big else {v.key: values[:, j] for j, v in enumerate(varies)}),
            "metrics": (f"in {npz}" if big else dict(metrics)),
            "summary": summary, "wall_s": timing["wall_s"], "compile_s": timing["compile_s"],
            "run_s": timing["run_s"], "devices": jax.device_count(),
            "t_final": cfg["simulation"]["t_final"], "config": cfg}


def run(args) -> int:
    cfg = resolve_config(args.config, args.set)
    varies = _sweep.parse_varies(args.vary, plant_from_config(cfg))
    values = _sweep.draw(varies, args.samples, args.grid, args.seed)
    names = [k for k in metric_names(plant_from_config(cfg).n_links) if k not in FLAGS]
    if args.metric not in names:
        raise ValueError(f"--metric '{args.metric}' is unknown: one of {', '.join(names)}")
    setup = _sweep.setup(cfg, varies, args.case, redesign=args.redesign, chunk=args.chunk)
    import jax

    print(f"sweep: {values.shape[0]} samples of {args.case}, {cfg['simulation']['t_final']} s each, "
          f"chunks of {setup.chunk} on {jax.device_count()} device(s) ({jax.devices()[0].platform})"
          + (", redesigned per sample" if args.redesign else ""))
    metrics, timing = _sweep.run(setup, values, checkpoint=args.checkpoint, resume=args.resume,
                                 progress=not args.no_progress)
    summary = _sweep.summarise(varies, values, metrics)
    print(_table(summary))
    run_s = max(timing["run_s"], 1e-9)
    print(f"  {summary['diverged']} diverged, {summary['unsettled']} not settled; "
          f"{timing['run_s']:.2f} s after {timing['compile_s']:.2f} s of compilation "
          f"({values.shape[0] * cfg['simulation']['t_final'] / run_s:.0f} simulated s per wall s)")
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
    return 0 if summary["diverged"] == 0 else 1


COMMAND = Command("sweep", "robustness sweep: the design over ranges of plant parameters", add_arguments, run, order=3)
