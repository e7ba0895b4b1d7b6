"""``jflex modes``: natural frequencies and mode shapes of the open-loop plant."""

from __future__ import annotations

import numpy as np

from ..plant._beam import clamped_free_frequencies, natural_modes
from ..configuration._config import plant_from_config, resolve_config
from ._io import Command, add_common_arguments, positive_int, save_json


def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--fixed-base", action="store_true", help="hold the cart still (the pole alone)")
    p.add_argument("--no-gravity", action="store_true", help="set gravity to zero")
    p.add_argument("--plot", metavar="FILE.png", help="plot the mode shapes")
    p.add_argument("--count", type=positive_int, default=6, metavar="K", help="modes to print (default 6)")


def run(args) -> int:
    if args.count < 1:
        raise ValueError(f"--count = {args.count} is invalid: at least 1 mode")
    cfg = resolve_config(args.config, args.set, designs=False)
    plant = plant_from_config(cfg)
    omega, zeta, shapes, n_rigid, n_unstable = natural_modes(plant, args.fixed_base, not args.no_gravity)
    where = "cart held still" if args.fixed_base else "cart free"
    print(f"{plant.n_links}-link pole, {where}, gravity {'off' if args.no_gravity else 'on'}: "
          f"{omega.size} oscillatory modes, {n_rigid} rigid-body, {n_unstable} unstable")
    beam = cfg.plant.beam
    exact = (clamped_free_frequencies(beam["length"], beam["EI"], beam["rho_A"])
             if beam and args.fixed_base and args.no_gravity else None)
    for i, w in enumerate(omega[: args.count]):
        line = f"  mode {i + 1}: ω_n = {w:12.5f} rad/s  ({w / (2 * np.pi):10.4f} Hz)  ζ = {zeta[i]:.3g}"
        if exact is not None and i < exact.size:
            line += f"   Euler–Bernoulli {exact[i]:12.5f} rad/s ({100 * (w - exact[i]) / exact[i]:+.3f} %)"
        print(line)
    out = {"config": cfg.to_dict(), "omega_n": omega.tolist(), "zeta": zeta.tolist(), "n_links": plant.n_links,
           "fixed_base": bool(args.fixed_base), "gravity": not args.no_gravity,
           "rigid_body_modes": n_rigid, "unstable_modes": n_unstable, "mode_shapes": shapes.T.tolist()}
    if exact is not None:
        out["euler_bernoulli_omega_n"] = exact.tolist()
    if args.plot:
        from ..plots import mode_shapes_figure

        mode_shapes_figure(plant, shapes, omega, args.fixed_base, args.plot)
        print(f"  wrote {args.plot}")
    if args.json:
        save_json(args.json, out)
    return 0


COMMAND = Command("modes", "natural frequencies and mode shapes of the open-loop plant", add_arguments, run, order=1)
