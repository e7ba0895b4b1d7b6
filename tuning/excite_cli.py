"""``jflex excite``: an identification experiment written as a rig records it, its excitation a
plain signal (`jflex.cli.excite`) or designed by gradient for the values to be fitted
(``--design d-optimal --fit KEY …``, `tuning._experiment_design`)."""

from __future__ import annotations

import math

import numpy as np

import jflex
from jflex.cli import Command, count_int
from jflex.cli import excite

from ._experiment_design import CRITERIA, Setting, design_experiment, noise_levels

DESIGN_STEPS = 100


def add_arguments(p) -> None:
    excite.add_arguments(p)
    p.add_argument("--design", choices=CRITERIA,
                   help="design the excitation by gradient for the --fit values: d-optimal (log det of their "
                        "Fisher information) or a-optimal (the sum of their relative variances)")
    p.add_argument("--fit", action="append", default=[], metavar="KEY[=VALUE]",
                   help="a value the experiment is designed for (repeatable; at the config's value or VALUE)")
    p.add_argument("--track", type=float, metavar="M",
                   help="with --design: the track's length, m (|x| ≤ M/2 in the design model)")
    p.add_argument("--design-steps", type=count_int, default=DESIGN_STEPS, metavar="N",
                   help=f"with --design: the optimiser's steps (default {DESIGN_STEPS})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar while designing")


def _check(args) -> None:
    """The design flags, before anything is computed."""
    if args.design is None:
        for flag, given in (("--fit", args.fit), ("--track", args.track is not None),
                            ("--design-steps", args.design_steps != DESIGN_STEPS)):
            if given:
                raise ValueError(f"{flag} is a flag of a designed experiment: add --design d-optimal (or a-optimal)")
        return
    if args.signal is not None:
        raise ValueError(f"--signal {args.signal} and --design {args.design} both choose the excitation: give one")
    if not args.fit:
        raise ValueError(f"--design {args.design} needs the values to design for: --fit plant.KEY (repeatable)")
    if args.track is not None and not (math.isfinite(args.track) and args.track > 0):
        raise ValueError(f"--track {args.track:g} is invalid: expected the track's length, a positive finite "
                         f"number of metres")


def _setting(args, cfg: jflex.Config | dict, names) -> Setting:
    pd = excite.pd_gains(args.pd)
    return Setting(float(args.duration), float(args.sample_rate), float(args.amplitude), jflex.parse_band(args.band),
                   args.loop, (float(pd.kp), float(pd.kd)), float(args.track or 0.0), tuple(names),
                   noise_levels(jflex.sensors_from_config(cfg), names),
                   jflex.hold_substeps(1.0 / args.sample_rate, args.dt))


def _print(d) -> None:
    print("  predicted std of each value (the design model's information; the PRBS of the same amplitude and band "
          "beside it):")
    print(f"  {'':28s}{'value':>12s}{'designed':>12s}{'PRBS':>12s}")
    for key, v, s, p in zip(d.keys, d.values, d.std, d.prbs_std):
        print(f"  {key:28s}{v:12.5g}{s:12.3g}{p:12.3g}")
    if d.scale < 1:
        print(f"  scaled by {d.scale:.3f} to keep the design model's cart within the track")


def _designed(args, cfg: jflex.Config | dict, names) -> excite.Signal:
    st = _setting(args, cfg, names)
    bar = jflex.internal.progress(args.design_steps + 1, f"design ({args.design})", "step", not args.no_progress)
    d = design_experiment(cfg, args.fit, st, criterion=args.design, steps=args.design_steps, seed=args.seed,
                          callback=None if bar is None else (lambda k, value: bar.update(1)))
    if bar is not None:
        bar.close()
    _print(d)
    design = {"criterion": args.design, "steps": d.steps, "objective": d.objective, "track": args.track,
              "scale": d.scale, "x_max_model": float(np.max(np.abs(d.x))),
              "values": dict(zip(d.keys, d.values.tolist())), "predicted_std": dict(zip(d.keys, d.std.tolist())),
              "prbs_predicted_std": dict(zip(d.keys, d.prbs_std.tolist()))}
    what = f"{args.design} design for {len(d.keys)} value(s), |excitation| ≤ {args.amplitude:g} N in {args.band} Hz"
    return excite.Signal(d.t, d.excitation, what, {"signal": "designed", "amplitude": args.amplitude,
                                                   "band": list(st.band), "design": design})


def run(args) -> int:
    _check(args)
    return excite.run(args, design=_designed if args.design else None)


COMMAND = Command("excite", "simulate an identification experiment (a plain signal or one designed by gradient) "
                  "and write it as a rig's record (CSV)", add_arguments, run, order=6)
