"""``jflex validate``: a model (a config, such as ``jflex identify --write-config`` writes) checked
on records it was not fitted to: fit percentages and the residuals' correlations."""

from __future__ import annotations

import sys

import jflex
from jflex.cli import Command, add_common_arguments, save_json

from ._residuals import LAGS, MOST_OUTSIDE
from ._validation import summary, validated


def validation(cfg: jflex.Config | dict, records, initial: str) -> tuple[list, dict]:
    """Every record validated, and the JSON's ``validation`` {file: `summary`}."""
    done = [validated(cfg, r, initial) for r in records]
    return done, {v.record.file: summary(v) for v in done}


def print_validation(results: dict) -> None:
    """A line per record, and a warning line per record with an output the model does not explain."""
    for f, s in results.items():
        print(f"  validate {f} ({s['samples']} samples): " + ", ".join(
            f"{n} fit {s['fit_percent'][n]:.2f} % (lags outside the 99 % band: autocorrelation "
            f"{100 * s['autocorrelation_outside'][n]:.0f} %, cross-correlation with u "
            f"{100 * s['cross_correlation_outside'][n]:.0f} %)" for n in s["fit_percent"]))
        colored = [n for n, w in s["white"].items() if not w]
        if colored:
            print(f"jflex: warning: on '{f}' the model does not explain {', '.join(colored)}: the residuals' "
                  f"autocorrelation leaves the 99 % band of white noise at more than {MOST_OUTSIDE} of {LAGS} lags",
                  file=sys.stderr)


def read_records(files, columns, n_links: int, what: str = "a record") -> list:
    """The records, each file once (a file given twice would count its data twice)."""
    import os

    seen = {}
    for f in files:
        real = os.path.realpath(f)
        if real in seen:
            raise ValueError(f"{what} '{f}' is given twice (as '{seen[real]}'): each record counts once")
        seen[real] = f
    return [jflex.read_record(f, columns, n_links) for f in files]


def add_arguments(p) -> None:
    p.add_argument("records", nargs="+", metavar="DATA.csv", help="records: time, u, x[, theta1, …] (CSV)")
    add_common_arguments(p)
    p.add_argument("--columns", action="append", default=[], metavar="NAME=HEADER",
                   help="read NAME (time, u, x, thetaI) from the column HEADER (repeatable)")
    p.add_argument("--initial", choices=("rest", "estimate"), default="rest",
                   help="each record starts from rest (default) or from a state fitted to it")
    p.add_argument("--plot", metavar="FILE.png", help="measured against model, and the residuals' correlations")


def run(args) -> int:
    cfg = jflex.resolve_config(args.config, args.set, designs=False)
    records = read_records(args.records, jflex.parse_columns(args.columns), jflex.plant_from_config(cfg).n_links)
    done, results = validation(cfg, records, args.initial)
    print(f"validate: {len(records)} record(s), {sum(r.time.size for r in records)} samples")
    print_validation(results)
    if args.plot:
        from ._validation_plot import validation_figure

        validation_figure(done, args.plot)
        print(f"  wrote {args.plot}")
    if args.json:
        save_json(args.json, {"config": cfg.to_dict(), "initial": args.initial, "validation": results})
    return 0


COMMAND = Command("validate", "check a model on records it was not fitted to (fit %%, residual correlations)",
                  add_arguments, run, order=8)
