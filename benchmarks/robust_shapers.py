"""Robust shapers designed by gradient (issue 5): single-mode durations at widths 0.2…1.0 and
at the EI family's widths, the dual, and the direct two-mode design for the paper's closed loop
against the convolved ZVD shapers, in the closed loop across ±20 % of both joint stiffnesses.

    python benchmarks/robust_shapers.py --json benchmarks/results-robust-shapers.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import jflex
from jflex.internal import sweep as _sweep
from jflex.shaping import shortest_shaper, widest_band

TARGETS = {0.2: 0.888, 0.4: 1.002, 0.6: 1.367, 0.8: 1.701, 1.0: 2.124}
EI_WIDTHS = {0.3995: 1.0, 0.7245: 1.5, 0.964: 2.0}
# bands of the two-mode design: they cover the closed-loop mode frequencies of the ±20 %
# stiffness sweep (mode 1 moves by ±0.3 %, mode 2 from 0.864 to 1.119 of nominal), at 1 %
BANDS = [(0.9, 1.1), (0.85, 1.15)]
VTOL_2 = 0.01


def single_mode(out):
    w0 = 2 * np.pi   # ω_n = 2π rad/s: one period = 1 s, durations read in periods
    rows = {}
    for width, target in {**TARGETS, **EI_WIDTHS}.items():
        t = time.perf_counter()
        r = shortest_shaper([(w0, 0.0)], [(1 - width / 2, 1 + width / 2)], 0.05)
        rows[str(width)] = {"periods": r.duration, "target": target, "impulses": len(r.shaper.amplitudes),
                            "max_vibration_in_band": r.max_vibration_in_band, "seconds": time.perf_counter() - t}
        print(f"width {width}: {r.duration:.5f} periods (target {target}), max V {r.max_vibration_in_band:.6f}")
    out["single_mode"] = rows
    dual = {}
    for T in (1.0, 1.5, 2.0):
        w, r = widest_band((w0, 0.0), T, 0.05)
        dual[str(T)] = {"width": w, "max_vibration_in_band": r.max_vibration_in_band}
        print(f"dual: {T} periods → width {w:.5f}")
    out["dual"] = dual


def two_mode(out):
    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    wn, zeta = jflex.closed_loop_modes(d, None, model)
    modes = [(float(wn[i]), float(zeta[i])) for i in range(2)]
    direct = shortest_shaper(modes, BANDS, VTOL_2)
    singles = [shortest_shaper([m], [b], VTOL_2) for m, b in zip(modes, BANDS)]
    conv_single = jflex.convolve(*[s.shaper for s in singles])
    zvd_conv = jflex.mode_shaper(d, 2, model)
    with open("docs/shapers/two_mode_direct.json", "w") as fh:
        json.dump({"name": "robust", "modes": modes, "bands": BANDS, "vtol": VTOL_2,
                   "amplitudes": np.asarray(direct.shaper.amplitudes).tolist(),
                   "times": np.asarray(direct.shaper.times).tolist(), "duration": direct.duration,
                   "max_vibration_in_band": direct.max_vibration_in_band}, fh, indent=2)
    varies = _sweep.parse_varies(["plant.joint_stiffness[0]=-20%:+20%", "plant.joint_stiffness[1]=-20%:+20%"], plant)
    vals = _sweep.draw(varies, grid=9)
    opts = jflex.options_from_config(cfg["simulation"], 2)
    plants = _sweep.plants_of(plant, varies, vals)

    @jax.jit
    def sweep(s):
        ref = jflex.padded(jflex.step_reference(s, 1.0))
        m = jax.vmap(lambda p: jflex.rollout(p, d, ref, opts, t_final=10.0, dt=0.001, observer=True)[0])(plants)
        return {"theta1_max_deg": jnp.degrees(m.q_max[:, 1]).max(), "theta2_max_deg": jnp.degrees(m.q_max[:, 2]).max(),
                "t_s_worst": m.t_settle.max(), "t_s_nominal": m.t_settle[vals.shape[0] // 2],
                "u_max": m.u_max.max(), "diverged": m.diverged.sum()}

    res = {}
    for name, s in [("zvd_convolution", zvd_conv), ("single_mode_convolution", conv_single.__class__(
            *[jnp.asarray(v) for v in conv_single])), ("direct", direct.shaper)]:
        r = {k: float(v) for k, v in sweep(s).items()}
        r["duration"] = float(jnp.max(s.times))
        res[name] = r
        print(name, r)
    out["two_mode"] = {"modes": modes, "bands": BANDS, "vtol": VTOL_2, "grid": "9 x 9, ±20 % of both stiffnesses",
                       "closed_loop": res,
                       "shorter_than_zvd_convolution": 1 - direct.duration / res["zvd_convolution"]["duration"],
                       "shorter_than_single_mode_convolution": 1 - direct.duration / res["single_mode_convolution"]["duration"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="benchmarks/results-robust-shapers.json")
    args = ap.parse_args()
    out = {"machine": f"{platform.processor() or platform.machine()}, {jax.device_count()} {jax.devices()[0].platform} device(s), "
                      f"python {platform.python_version()}, jax {jax.__version__}"}
    t = time.perf_counter()
    two_mode(out)
    single_mode(out)
    out["wall_s"] = time.perf_counter() - t
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
