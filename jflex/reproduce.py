"""``jflex reproduce``: the paper's design chain and closed loop, side by side with its tables."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from . import _paper, _report
from ._closed_loop import CASES, run_case
from ._config import resolve_config
from ._design import closed_loop_matrix, closed_loop_modes, design_from_config, mode_shapers
from ._linear import ctrb, matrix_rank, obsv
from ._metrics import summary


def _eigs(A):
    e = np.linalg.eigvals(np.asarray(A))
    return e[np.lexsort((e.imag, np.abs(e)))]


def design_report(cfg: dict) -> tuple[dict, tuple]:
    plant, model, d = design_from_config(cfg)
    n = model.A.shape[0]
    ol, cl = _eigs(model.A), _eigs(closed_loop_matrix(model, d))
    wn, zeta = closed_loop_modes(model, d)
    shapers = [{"omega_n": float(w), "zeta": float(z), "amplitudes": np.asarray(s.amplitudes).tolist(),
                "times": np.asarray(s.times).tolist()}
               for w, z, s in zip(wn, zeta, mode_shapers(model, d))]
    out = {"config": cfg,
           "open_loop_eigs": [[float(z.real), float(z.imag)] for z in ol],
           "closed_loop_eigs": [[float(z.real), float(z.imag)] for z in cl],
           "ctrb_rank": matrix_rank(ctrb(model.A, model.B)),
           "obsv_rank": matrix_rank(obsv(model.A, model.C)),
           "lqr_gain": np.asarray(d.K).tolist(),
           "observer_gain": np.asarray(d.observer.L).tolist(),
           "observer_error_eigs": [[float(z.real), float(z.imag)] for z in _eigs(d.observer.F)],
           "shapers": shapers, "n_states": n}
    return out, (plant, model, d)


def reproduce(args) -> int:
    cfg = resolve_config(args.config, args.set)
    res, (plant, model, d) = design_report(cfg)
    print(_report.table1(cfg), "\n")
    print(_report.table2(cfg, d.K, d.observer.L), "\n")
    print(_report.eigen_block([complex(*z) for z in res["open_loop_eigs"]],
                              [complex(*z) for z in res["closed_loop_eigs"]],
                              res["ctrb_rank"], res["obsv_rank"], res["n_states"]), "\n")
    print(_report.table3(res["shapers"]), "\n")

    n_modes = len(res["shapers"])
    cases = [c for c, k in CASES.items() if k <= n_modes]
    plots = not args.no_plots
    t0 = time.perf_counter()
    rows, trajs, full, status = {}, {}, {}, 0
    n_steps = int(round(cfg["simulation"]["t_final"] / cfg["simulation"]["dt"]))
    save_every = (2 if n_steps % 2 == 0 else 1) if plots else 0
    for case in cases:
        m, traj = run_case(plant, model, d, cfg, case, save_every=save_every)
        s = summary(m)
        full[case] = s
        if s["diverged"]:
            print(f"jflex: the {case} rollout diverged at t = {s['t_diverged']:.4f} s "
                  f"(a state left ±{cfg['simulation']['bound']:g} or became non-finite)", file=sys.stderr)
            rows[case] = None
            status = 1
        else:
            rows[case] = {k: s[k] for k in s if k not in ("residual_deg", "settled", "diverged", "t_diverged", "t_s", "t_s_soft")}
            if traj is not None:
                trajs[case] = traj
    names = [k for k in next((r for r in rows.values() if r), {}) if k != "t_s"]
    print(_report.table4(rows, names))
    print(f"  horizon t_final = {cfg['simulation']['t_final']} s, dt = {cfg['simulation']['dt']} s, "
          f"{time.perf_counter() - t0:.1f} s of simulation incl. compilation")
    print("  settling time t_s (cart within 1 cm, |θ1| < 0.25°): "
          + ", ".join(f"{c} {full[c]['t_s']:.3f} s{'' if full[c]['settled'] else ' (not settled)'}"
                      for c in cases))
    res["table4"] = {c: dict(full[c]) for c in cases}
    res["paper_table4"] = {c: dict(zip(_paper.TABLE4_KEYS, v)) for c, v in _paper.TABLE4.items()}
    if plots and len(trajs) == len(cases) == 4:
        from .plots import paper_figures

        paths = paper_figures(trajs, Path(args.out))
        res["figures"] = [str(p) for p in paths]
        print(f"  figures: {', '.join(str(p) for p in paths)}")
    if args.json:
        from .cli import write_json

        write_json(args.json, res)
        print(f"  wrote {args.json}")
    return status
