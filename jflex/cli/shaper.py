"""``jflex shaper NAME``: a named shaper for one mode, its insensitivity band and sensitivity curve;
``robust``: the shortest shaper for bands of frequency error, by gradient."""

from __future__ import annotations

import numpy as np

from ..shaping import (BAND_SEARCH_MAX, NAMED, convolve, ei, insensitivity_band, named_shaper,
                       residual_vibration, shortest_shaper, zvd)
from ._io import Command, positive_int, save_json, seed_int


# random starts of `shortest_shaper`, all held at once (their impulses and vibration on the bands)
MAX_STARTS = 100_000


def add_arguments(sh) -> None:
    sh.add_argument("name", choices=[*NAMED, "robust"])
    sh.add_argument("--omega-n", type=float, metavar="W", help="natural frequency, rad/s (named shapers)")
    sh.add_argument("--mode", action="append", default=[], metavar="W,Z",
                    help="robust: a mode, ω_n rad/s and ζ (repeatable, one --band each)")
    sh.add_argument("--band", action="append", default=[], metavar="LOW:HIGH",
                    help="robust: the band of ω/ω_n of the matching --mode where V ≤ vtol")
    sh.add_argument("--starts", type=positive_int, default=64, metavar="N", help=f"robust: random starts, 1 … {MAX_STARTS:,} (default 64)")
    sh.add_argument("--seed", type=seed_int, default=0, metavar="S", help="robust: seed of the starts")
    sh.add_argument("--zeta", type=float, default=0.0, metavar="Z", help="damping ratio in [0, 1)")
    sh.add_argument("--vtol", type=float, default=0.05, metavar="V", help="vibration limit (default 0.05)")
    sh.add_argument("--json", metavar="FILE")
    sh.add_argument("--plot", metavar="FILE.png", help="sensitivity curve against ZVD and EI")
    sh.add_argument("--no-progress", action="store_true", help="robust: no progress bar (drawn on a terminal only)")


def _pair(text: str, sep: str, what: str) -> tuple[float, float]:
    parts = text.split(sep)
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"{what} '{text}' is malformed: expected two numbers separated by '{sep}'") from None


def robust(args) -> int:
    modes = [_pair(m, ",", "--mode") for m in args.mode]
    bands = [_pair(b, ":", "--band") for b in args.band]
    if not modes:
        raise ValueError("shaper robust needs at least one --mode W,Z")
    for (w, z), text in zip(modes, args.mode):
        if not (np.isfinite(w) and 0 < w <= OMEGA_MAX and np.isfinite(z) and 0 <= z < 1):
            raise ValueError(f"--mode '{text}' is invalid: W a positive frequency (rad/s), Z a damping ratio in [0, 1)")
    for (lo, hi), text in zip(bands, args.band):
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"--band '{text}' is invalid: 0 < LOW < HIGH, ratios of ω_n, is required")
    if len(bands) != len(modes):
        raise ValueError(f"{len(modes)} --mode but {len(bands)} --band: give one --band LOW:HIGH per --mode")
    if args.starts > MAX_STARTS:
        raise ValueError(f"--starts {args.starts} is invalid: 1 … {MAX_STARTS:,} random starts (each holds its "
                         f"impulses and a grid of the band in memory)")
    res = shortest_shaper(modes, bands, args.vtol, starts=args.starts, seed=args.seed,
                          progress=not args.no_progress)
    s = res.shaper
    A, t = np.asarray(s.amplitudes), np.asarray(s.times)
    zvd_conv = convolve(*[zvd(w, z) for w, z in res.modes])
    print(f"robust shaper for {len(res.modes)} mode(s), V ≤ {res.vtol:g} over "
          + "; ".join(f"ω/ω_n ∈ [{lo:g}, {hi:g}] of ω_n = {w:g} rad/s (ζ = {z:g})"
                      for (w, z), (lo, hi) in zip(res.modes, res.bands)))
    for i, (a, ti) in enumerate(zip(A, t)):
        print(f"  A{i + 1} = {a:.6f} at t = {ti:.7g} s")
    Td = [2 * np.pi / (w * np.sqrt(1 - z**2)) for w, z in res.modes]
    print(f"  duration {res.duration:.6g} s ({res.duration / Td[0]:.4f} damped periods of the first mode); "
          f"max V in the bands (dense check) {res.max_vibration_in_band:.4g}; "
          f"ZVD{'s convolved' if len(res.modes) > 1 else ''}: {float(zvd_conv.duration):.6g} s")
    out = {"name": "robust", "modes": [list(m) for m in res.modes], "bands": [list(b) for b in res.bands],
           "vtol": res.vtol, "amplitudes": A.tolist(), "times": t.tolist(), "duration": res.duration,
           "duration_periods": [res.duration / T for T in Td],
           "max_vibration_in_band": res.max_vibration_in_band,
           "zvd_duration": float(zvd_conv.duration)}
    if args.plot:
        from ..plots import sensitivity_figure

        w, z = res.modes[0]
        others = {"zvd": zvd(w, z), "ei": ei(w, z, res.vtol)} if len(res.modes) == 1 else {"zvd ⊗ zvd": zvd_conv}
        sensitivity_figure({"robust": s, **others}, w, z, res.vtol, args.plot)
        print(f"  wrote {args.plot}")
    if args.json:
        save_json(args.json, out)
    return 0


# beyond this a shaper's times are below a nanosecond: no actuator or integrator resolves them
OMEGA_MAX = 1e9


def _check_flags(args) -> None:
    """The numbers of the command line, named by their flags (before anything is designed)."""
    import math

    if not (math.isfinite(args.vtol) and 0 < args.vtol < 1):
        raise ValueError(f"--vtol {args.vtol} is invalid: a vibration limit in (0, 1) is accepted (0.05 = 5 %)")
    if args.name == "robust":
        return
    if args.omega_n is None:
        raise ValueError(f"shaper {args.name} needs --omega-n W (rad/s)")
    if not (math.isfinite(args.omega_n) and 0 < args.omega_n <= OMEGA_MAX):
        raise ValueError(f"--omega-n {args.omega_n} is invalid: a frequency in (0, {OMEGA_MAX:g}] rad/s is accepted")
    if not (math.isfinite(args.zeta) and 0 <= args.zeta < 1):
        raise ValueError(f"--zeta {args.zeta} is invalid: a damping ratio in [0, 1) is accepted")


def run(args) -> int:
    _check_flags(args)
    if args.name == "robust":
        return robust(args)
    s = named_shaper(args.name, args.omega_n, args.zeta, args.vtol)
    A, t = np.asarray(s.amplitudes), np.asarray(s.times)
    lo, hi = insensitivity_band(s, args.omega_n, args.zeta, args.vtol, r_max=BAND_SEARCH_MAX)
    r = np.linspace(lo, hi, 2001) if np.isfinite(lo) else np.array([1.0])
    vmax = float(np.max(np.asarray(residual_vibration(s, r * args.omega_n, args.zeta))))
    Td = 2 * np.pi / (args.omega_n * np.sqrt(1 - args.zeta**2))
    print(f"{args.name} shaper for ω_n = {args.omega_n:g} rad/s, ζ = {args.zeta:g} "
          f"(duration {t[-1]:.6g} s = {t[-1] / Td:.4f} damped periods)")
    for i, (a, ti) in enumerate(zip(A, t)):
        print(f"  A{i + 1} = {a:.6f} at t = {ti:.7g} s")
    # a damped shaper's V can stay below vtol above its last hump (three-hump EI, ζ ≳ 0.2):
    # then the band is open above, up to the end of the search
    open_above = bool(np.isfinite(hi) and hi >= BAND_SEARCH_MAX - 1e-9)
    top = f"≥ {hi:.4f}" if open_above else f"{hi:.4f}"
    print(f"  band with V ≤ {args.vtol:g}: ω/ω_n ∈ [{lo:.4f}, {top}] (width {'≥ ' if open_above else ''}"
          f"{hi - lo:.4f}{', V stays below vtol to the end of the search' if open_above else ''}); "
          f"V at the design point {float(residual_vibration(s, args.omega_n, args.zeta)):.3g}")
    out = {"name": args.name, "omega_n": args.omega_n, "zeta": args.zeta, "vtol": args.vtol,
           "amplitudes": A.tolist(), "times": t.tolist(), "duration": float(t[-1]),
           "duration_periods": float(t[-1] / Td), "band": [lo, hi], "band_open_above": open_above,
           "max_vibration_in_band": vmax}
    if args.plot:
        from ..plots import sensitivity_figure

        others = {n: named_shaper(n, args.omega_n, args.zeta, args.vtol) for n in ("zvd", "ei") if n != args.name}
        sensitivity_figure({args.name: s, **others}, args.omega_n, args.zeta, args.vtol, args.plot)
        print(f"  wrote {args.plot}")
    if args.json:
        save_json(args.json, out)
    return 0


COMMAND = Command("shaper", f"an input shaper: {', '.join(NAMED)} for a mode, or robust "
                  "(the shortest shaper for bands of frequency error, by gradient)", add_arguments, run, order=2)
