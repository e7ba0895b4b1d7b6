"""``jflex export``: the config's digital controller written as C99 (``NAME.h``, ``NAME.c``), with
its numbers (``NAME.json``) and the nominal move's samples to test a port against
(``NAME_check.csv``)."""

from __future__ import annotations

import os

import numpy as np

from ..firmware._c_code import check_prefix, header, source
from ..configuration._config import resolve_config
from ..configuration._experiment import experiment
from ..firmware._export import check_record, exportable, tables
from ..identification._records import _NUMBER
from .._version import __version__
from ..io._atomic import write_json, write_text_atomic
from ._io import Command, add_common_arguments, save_json


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--case", default="two_mode", help="the shaper: one_mode, two_mode (default), three_mode, "
                   "tuned (the config's [shaper]) or a shaper .json file")
    p.add_argument("--out", required=True, metavar="DIR", help="the folder to write NAME.h, NAME.c, NAME.json "
                   "and NAME_check.csv into")
    p.add_argument("--prefix", default="jflex_controller", metavar="NAME",
                   help="the files' name and every C symbol's prefix (default jflex_controller)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="the C code's numbers and arithmetic (default double)")


def _numbers(t, prefix: str, precision: str, config: str) -> dict:
    """NAME.json: every number the code holds, named, with units."""
    return {"jflex_version": __version__, "config": config, "prefix": prefix, "precision": precision,
            "design": t.design,
            "period_s": t.period, "delay_s": t.delay,
            "K": {"value": t.K.tolist(), "unit": "N/m on x, then the observer's estimate of the rest of the state"},
            "L": {"value": t.L.tolist(), "unit": "observer gain (the estimate is (y, L y + w))"},
            "Phi": {"value": t.Phi.tolist(), "unit": "1 (w+ = Phi w + Gy y + Gu u_obs + H1 held)"},
            "Gy": {"value": t.Gy.tolist(), "unit": "per m"}, "Gu": {"value": t.Gu.tolist(), "unit": "per N"},
            "H1": {"value": t.H1.tolist(), "unit": "per N"}, "Ku": {"value": t.Ku, "unit": "1 (N per N still applied)"},
            "ki": {"value": t.ki, "unit": "N/(m s)"}, "integral_band": {"value": t.band, "unit": "m (0: ungated)"},
            "saturation": {"value": t.saturation, "unit": "N (0: none)"},
            "compensation_gain": {"value": t.gain, "unit": "1"},
            "viscous": {"value": t.viscous, "unit": "N s/m"}, "coulomb": {"value": t.coulomb, "unit": "N"},
            "coulomb_velocity": {"value": t.velocity, "unit": "m/s"},
            "shaper": {"sample": t.samples.tolist(), "amplitude": t.amplitudes.tolist(),
                       "unit": "samples from the move's start; share of the move"},
            "check_move_m": t.move}


def _write_check(path, rec: dict, header_lines) -> None:
    lines = [f"# {line}" for line in header_lines] + ["time,x_measured,u"]
    lines += [",".join(_NUMBER % v for v in row) for row in zip(rec["time"], rec["x_measured"], rec["u"])]
    write_text_atomic(path, "\n".join(lines) + "\n")


def run(args) -> int:
    prefix = check_prefix(args.prefix)
    cfg = resolve_config(args.config, args.set)
    exp = experiment(cfg, args.case)        # (an unknown case is refused by parse_case, naming it)
    exportable(exp, args.case)
    t = tables(exp)
    rec = check_record(exp, t)
    if not np.all(np.isfinite(rec["u"])):
        raise ValueError("the nominal move diverged: nothing to export")
    config = args.config or "the paper's defaults"
    if args.set:
        config += " with " + " ".join(f"--set {s}" for s in args.set)
    os.makedirs(args.out, exist_ok=True)
    base = os.path.join(args.out, prefix)
    write_text_atomic(base + ".h", header(t, prefix, args.precision, __version__, config))
    write_text_atomic(base + ".c", source(t, prefix, args.precision, __version__, config))
    write_json(base + ".json", _numbers(t, prefix, args.precision, config))
    _write_check(base + "_check.csv", rec, [f"jflex {__version__} export: the nominal move of {t.move:g} m, case "
                                            f"{args.case}, from {prefix}_init(s, 0) and {prefix}_move(s, {t.move:g})",
                                            "time (s), x_measured (m, what the controller received), "
                                            "u (N, the force it returned)"])
    print(f"export: case {args.case}, {t.design} design sampled every {t.period:g} s (delay {t.delay:g} s), "
          f"{t.L.size} observer states, {t.samples.size} shaper impulses, {args.precision} precision")
    for suffix in (".h", ".c", ".json", "_check.csv"):
        print(f"  wrote {base}{suffix}")
    if args.json:
        save_json(args.json, {"config": cfg.to_dict(), "case": args.case, "prefix": prefix, "precision": args.precision,
                              "files": [base + s for s in (".h", ".c", ".json", "_check.csv")],
                              "samples": int(rec["time"].size), "period_s": t.period, "delay_s": t.delay})
    return 0


COMMAND = Command("export", "write the digital controller as C99, with its numbers and a check record",
                  add_arguments, run, order=9)
