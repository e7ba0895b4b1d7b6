"""``jflex animate``: the cart and the bending pole of one case, as an animated GIF."""

from __future__ import annotations

import sys

import numpy as np

from ..configuration._cases import parse_case
from ..configuration._config import resolve_config
from ..configuration._experiment import experiment, simulate_jit
from ..configuration._sections import Config
from ..synthesis._sampling import instability, sampled_radius
from ._io import Command, add_common_arguments, compile_note, positive_int, save_json


# a GIF's frame delay counts hundredths of a second, and viewers show delays under 0.02 s slower
MAX_FPS = 50
# frames drawn at about 20 ms each: beyond this an animation takes minutes
MAX_FRAMES = 10_000


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--case", default="two_mode", metavar="CASE",
                   help="unshaped, one_mode, two_mode (default), three_mode, tuned, or a shaper file")
    p.add_argument("--out", dest="out_file", default="move.gif", metavar="FILE.gif",
                   help="the animation (default move.gif)")
    p.add_argument("--fps", type=positive_int, default=25, metavar="N",
                   help=f"frames per second of simulated time, 1 … {MAX_FPS} (default 25)")
    p.add_argument("--exaggerate", type=float, default=1.0, metavar="K",
                   help="scale the link angles by K in the drawing (default 1: true scale)")


def pole_points(x: float, angles: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``(N+1, 2)`` joint positions (m) of the pole on a cart at ``x``: relative link angles
    (rad, from the upright) summed into absolute ones."""
    phi = np.cumsum(angles)
    pts = np.zeros((angles.size + 1, 2))
    pts[0, 0] = x
    pts[1:, 0] = x + np.cumsum(lengths * np.sin(phi))
    pts[1:, 1] = np.cumsum(lengths * np.cos(phi))
    return pts


def run(args) -> int:
    if not (np.isfinite(args.exaggerate) and 0 < args.exaggerate <= 1000):
        raise ValueError(f"--exaggerate {args.exaggerate} is invalid: a scale in (0, 1000] is accepted")
    if not str(args.out_file).lower().endswith(".gif"):
        raise ValueError(f"--out '{args.out_file}' is invalid: the animation is written as a .gif")
    if args.fps > MAX_FPS:
        raise ValueError(f"--fps {args.fps} is invalid: a GIF shows 1 … {MAX_FPS} frames per second")
    cfg = resolve_config(args.config, args.set)
    frames = cfg.simulation.t_final * args.fps
    if frames > MAX_FRAMES:
        raise ValueError(f"--fps {args.fps} over simulation.t_final = {cfg.simulation.t_final:g} s is "
                         f"{frames:.0f} frames, more than {MAX_FRAMES:,}: lower --fps or shorten the horizon")
    case = parse_case(args.case, cfg)         # before the design: a bad case costs no compilation
    exp = experiment(cfg, case)
    every = max(1, int(round(1.0 / (args.fps * exp.dt))))
    compile_note("the rollout")
    m, tr = simulate_jit(exp, save_every=every)
    unstable = _unstable_sampled_loop(cfg, exp)
    if unstable:
        print(f"jflex: the {args.case} rollout diverged: the {unstable}; animating the horizon", file=sys.stderr)
    elif bool(np.asarray(m.diverged)):
        print(f"jflex: the {args.case} rollout diverged at t = {float(m.t_diverged):.4f} s; animating up to there",
              file=sys.stderr)
    write_animation(tr, np.asarray(exp.plant.link_lengths), args.case, args.out_file, args.fps, args.exaggerate)
    print(f"wrote {args.out_file} ({np.asarray(tr.t).size} frames, {args.fps} per simulated second)")
    diverged = bool(unstable) or bool(np.asarray(m.diverged))
    if args.json:
        save_json(args.json, {"config": cfg.to_dict(), "case": args.case, "file": str(args.out_file),
                              "frames": int(np.asarray(tr.t).size), "fps": args.fps, "exaggerate": args.exaggerate,
                              "diverged": diverged, "x_max": float(np.asarray(m.q_max)[0]),
                              "t_settle": float(np.asarray(m.t_settle))}, indent="")
    return 1 if diverged else 0


def _unstable_sampled_loop(cfg: Config, exp) -> str | None:
    """The words for the case's sampled loop when it is unstable (None: continuous, or stable),
    as `jflex reproduce` says them."""
    if exp.sampling is None:
        return None
    from ..plant._linear import linearize_jit

    c, model = cfg.controller, linearize_jit(exp.plant)
    r = sampled_radius(model.A, model.B, exp.design, c.sample_period, c.delay,
                       observer=bool(exp.observer), method=c.design)
    return None if r["stable"] else instability(r, c.sample_period)


def write_animation(tr, lengths, title: str, path, fps: int, exaggerate: float = 1.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    t, q, r = np.asarray(tr.t), np.asarray(tr.q), np.asarray(tr.r)
    ok = np.all(np.isfinite(q), axis=1)
    t, q, r = t[ok], q[ok], r[ok]
    height = float(lengths.sum())
    fig, ax = plt.subplots(figsize=(7, 3.6))
    span = (min(q[:, 0].min(), 0.0) - 0.6 * height, max(q[:, 0].max(), r.max()) + 0.6 * height)
    ax.set(xlim=span, ylim=(-0.25 * height, 1.15 * height), aspect="equal", xlabel="x (m)", ylabel="height (m)")
    ax.axhline(-0.08 * height, color="0.6", lw=1)
    (pole,) = ax.plot([], [], "-o", color="C0", lw=2, ms=3)
    cart = plt.Rectangle((0, -0.08 * height), 0.2 * height, 0.08 * height, color="C1")
    ax.add_patch(cart)
    (target,) = ax.plot([], [], "v", color="C3", ms=6, label="reference r (m)")
    label = ax.text(0.01, 0.95, "", transform=ax.transAxes, va="top", fontsize=8)
    note = "" if exaggerate == 1 else f", angles ×{exaggerate:g}"
    ax.set_title(f"jflex: {title}{note}")
    ax.legend(fontsize=8, loc="upper right")

    def frame(k):
        pts = pole_points(q[k, 0], exaggerate * q[k, 1:], lengths)
        pole.set_data(pts[:, 0], pts[:, 1])
        cart.set_x(q[k, 0] - 0.1 * height)
        target.set_data([r[k]], [-0.12 * height])
        label.set_text(f"t = {t[k]:5.2f} s   x = {q[k, 0]:6.3f} m   θ1 = {np.degrees(q[k, 1]):6.2f}°")
        return pole, cart, target, label

    anim = FuncAnimation(fig, frame, frames=t.size, blit=True)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)


COMMAND = Command("animate", "an animated GIF of the cart and the bending pole for one case", add_arguments, run,
                  order=5)
