"""``jflex identify``: plant values fitted to measured records (output error through the rollout)."""

from __future__ import annotations

import os
import sys

import numpy as np

import jflex
from jflex.cli import Command, add_common_arguments, save_json, validation_plot_path

from ._identification import identify_plant
from .validate_cli import print_validation, read_records, validation


def add_arguments(p) -> None:
    p.add_argument("records", nargs="+", metavar="DATA.csv", help="records: time, u, x[, theta1, …] (CSV)")
    p.add_argument("--fit", action="append", default=[], metavar="KEY[=START]",
                   help="a plant value to fit (repeatable), e.g. plant.joint_stiffness[1] or plant.cart_coulomb=0.1")
    add_common_arguments(p)
    p.add_argument("--columns", action="append", default=[], metavar="NAME=HEADER",
                   help="read NAME (time, u, x, thetaI) from the column HEADER (repeatable)")
    p.add_argument("--initial", choices=("rest", "estimate"), default="rest",
                   help="each record starts from rest (default) or from an estimated state")
    p.add_argument("--noise", action="append", default=[], metavar="NAME=STD",
                   help="an output's noise level (m or rad; default: estimated from the residuals)")
    p.add_argument("--segment", type=float, default=0.5, metavar="S",
                   help="length of the shooting segments, s (default 0.5; 0: one per record)")
    p.add_argument("--validate", action="append", default=[], metavar="DATA.csv",
                   help="a held-out record to check the identified model on (repeatable)")
    p.add_argument("--write-config", metavar="FILE.toml", help="write the config with the fitted values in place")
    p.add_argument("--plot", metavar="FILE.png", help="measured against model, and the residuals")
    p.add_argument("--no-progress", action="store_true", help="no progress line")


def _print(res: dict) -> None:
    print(f"identify: {len(res['records'])} record(s), {sum(r['samples'] for r in res['records'])} samples; "
          f"{res['iterations']} iterations, {'converged' if res['converged'] else 'NOT converged'}, "
          f"{res['wall_s']:.1f} s")
    print(f"  {'key':28s}{'value':>14s}{'std':>12s}{'95 % interval':>34s}{'start':>12s}")
    for k, p in res["parameters"].items():
        if p["std"] is None:
            print(f"  {k:28s}{p['value']:14.6g}{'—':>12s}{'not determined':>34s}{p['start']:12.5g}")
            continue
        # enough digits that the interval's ends differ
        digits = int(min(15, max(5, 2 + np.ceil(np.log10(abs(p["value"]) / max(p["std"], 1e-300))))))
        ci = f"{p['ci95'][0]:.{digits}g} … {p['ci95'][1]:.{digits}g}"
        print(f"  {k:28s}{p['value']:14.{max(6, digits)}g}{p['std']:12.3g}{ci:>34s}{p['start']:12.5g}")
    for f, outs in res["fit_percent"].items():
        print(f"  fit {f}: " + ", ".join(f"{n} {v:.2f} %" for n, v in outs.items()))
    print("  noise std: " + ", ".join(f"{n} {v:.3g}" for n, v in res["noise_std"].items()))
    m = res["modes"]
    print("  modes: " + ", ".join(f"{w:.4f} ± {_std(ws)} rad/s (ζ {z:.4g} ± {_std(zs)})"
                                  for w, ws, z, zs in zip(m["omega_n"], m["omega_n_std"], m["zeta"], m["zeta_std"])))


def _std(v) -> str:
    return "—" if v is None else f"{v:.2g}"


def run(args) -> int:
    cfg = jflex.resolve_config(args.config, args.set, designs=False)
    n_links = jflex.plant_from_config(cfg).n_links
    columns = jflex.parse_columns(args.columns)
    records = read_records(args.records, columns, n_links)
    held_out = read_records(args.validate, columns, n_links, "a --validate record")
    fitted = {os.path.realpath(f) for f in args.records}
    for f in args.validate:
        if os.path.realpath(f) in fitted:
            raise ValueError(f"--validate '{f}' is also a record the fit uses: validate on a held-out record")

    def progress(k, cost):
        if not args.no_progress and sys.stderr.isatty():
            sys.stderr.write(f"\r  iteration {k}: cost {cost:.6g}   ")

    out = identify_plant(cfg, records, args.fit, initial=args.initial, noise=args.noise, segment=args.segment,
                         callback=progress)
    if not args.no_progress and sys.stderr.isatty():
        sys.stderr.write("\n")
    res = {"config": cfg.to_dict(), **out.results}
    _print(res)
    if held_out:
        done, res["validation"] = validation(out.config, held_out, args.initial)
        print_validation(res["validation"])
    for line in res["warnings"]:
        print(f"jflex: warning: {line}", file=sys.stderr)
    if args.write_config:
        jflex.internal.write_text_atomic(args.write_config, jflex.to_toml(out.config))
        print(f"  wrote {args.write_config}")
    if args.plot:
        from ._identify_plot import identification_figure

        identification_figure(out, args.plot)
        print(f"  wrote {args.plot}")
        if held_out:
            from ._validation_plot import validation_figure

            validation_figure(done, validation_plot_path(args.plot))
            print(f"  wrote {validation_plot_path(args.plot)}")
    if args.json:
        save_json(args.json, res)
    if not res["converged"]:
        print(f"jflex: the fit failed after {res['iterations']} iterations (cost {res['cost']:.6g}): "
              f"{res['failure']}", file=sys.stderr)
        return 1
    return 0


COMMAND = Command("identify", "fit plant values to measured records (output error, with covariances)",
                  add_arguments, run, order=7)
