"""``jflex excite``: an identification experiment simulated on the configured plant and written as
a rig would record it (a CSV of time, the applied force, the measured outputs and the excitation).

The command itself is `tuning.excite_cli` (it adds the experiments designed by gradient, which
need the fit keys); this module holds the experiment's flags, its checks and its run."""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..io._budget import PAPER_STATES, SINGLE_STEPS_PER_S, Budget, check_budget
from ..configuration._config import plant_from_config, resolve_config, sensors_from_config
from ..configuration._sections import Config
from ..identification._excitation import SIGNALS, excitation, parse_band
from ..identification._forced import PD, forced_rollout_jit, hold_substeps, pd_rollout_jit
from ..identification._records import output_names, write_record
from ._io import add_common_arguments, save_json, seed_int

def add_arguments(p) -> None:
    add_common_arguments(p)
    p.add_argument("--signal", choices=SIGNALS, help="the excitation (default prbs)")
    p.add_argument("--amplitude", type=float, default=2.0, metavar="N", help="its amplitude, N (default 2)")
    p.add_argument("--band", default="0.1:200", metavar="LOW:HIGH", help="its band, Hz (default 0.1:200)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S", help="s (default 20)")
    p.add_argument("--sample-rate", type=float, default=1000.0, metavar="HZ", help="Hz (default 1000)")
    p.add_argument("--loop", choices=("open", "pd"), default="pd",
                   help="open: the force alone; pd (default): a cart-position PD loop keeps the cart on its track")
    p.add_argument("--pd", default="20,4", metavar="KP,KD", help="the PD gains, N/m and N·s/m (default 20,4)")
    p.add_argument("--outputs", default="x", metavar="x[,theta1,…]", help="the recorded outputs (default x)")
    p.add_argument("--seed", type=seed_int, default=0, help="the excitation's and the noise's seed")
    p.add_argument("--out", dest="out_file", required=True, metavar="FILE.csv", help="the record to write")


def pd_gains(text: str) -> PD:
    parts = text.replace(" ", "").split(",")
    try:
        kp, kd = (float(v) for v in parts)
    except ValueError:
        raise ValueError(f"--pd '{text}' is malformed: expected KP,KD (N/m, N·s/m), e.g. --pd 20,4") from None
    if not (math.isfinite(kp) and math.isfinite(kd)) or kp <= 0 or kd < 0:
        raise ValueError(f"--pd '{text}' is invalid: KP must be > 0 and KD ≥ 0 (finite)")
    return PD(jnp.asarray(kp), jnp.asarray(kd))


def _outputs(text: str, n_links: int) -> list[str]:
    names = [v for v in text.replace(" ", "").split(",") if v]
    known = output_names(n_links)
    bad = next((v for v in names if v not in known), None)
    if bad is not None or "x" not in names or len(set(names)) != len(names):
        raise ValueError(f"--outputs '{text}' is invalid: x and any of {', '.join(known[1:])}, each once "
                         f"(the cart position x is always recorded)")
    return [n for n in known if n in names]


def _simulate(plant, u, T, args, sensors, rng):
    """States (K + 1, 2n), the applied force (K,) and the measured position (K,)."""
    substeps = hold_substeps(T, args.dt)
    nu = rng.normal(size=u.size) * sensors["x_noise"]
    if args.loop == "pd":
        xs, us, ys = pd_rollout_jit(plant, u, T, pd_gains(args.pd), jnp.asarray(nu), sensors["encoder"],
                                    substeps=substeps)
        return np.asarray(xs), np.asarray(us), np.asarray(ys)
    xs = np.asarray(forced_rollout_jit(plant, u, T, substeps=substeps))
    y = xs[:-1, 0] + nu
    if sensors["encoder"] > 0:
        y = np.round(y / sensors["encoder"]) * sensors["encoder"]
    return xs, u, y


# bytes an experiment holds per sample and state: the states, the force, the outputs and XLA's
# copies of the scan's stacked results (measured: 1e6 samples of the 6-state plant peak at about
# 0.4 GB)
BYTES_PER_SAMPLE_STATE = 64.0


def _check_size(args, plant, dt: float) -> None:
    """The experiment's estimated time and memory, refused beyond the machine (`jflex.io._budget`)
    unless ``--force``."""
    samples = args.duration * args.sample_rate
    if not (math.isfinite(samples) and samples > 0):
        return                                  # `excitation` refuses it, naming the flag
    substeps = hold_substeps(1.0 / args.sample_rate, dt)
    states = 2 * plant.n_dof
    scale = (max(states, PAPER_STATES) / PAPER_STATES) ** 2
    b = Budget(int(samples * substeps), states, 1, samples * substeps * scale / SINGLE_STEPS_PER_S,
               samples * states * BYTES_PER_SAMPLE_STATE)
    check_budget(b, args.force, f"--duration {args.duration:g} at --sample-rate {args.sample_rate:g}")


class Signal(NamedTuple):
    """An excitation to run: the sample times ``t`` (K,) s, the excitation ``u`` (K,) N before the
    loop adds its feedback, the words ``what`` for the record's comment and the printed line, and
    ``extra`` keys for the JSON."""

    t: np.ndarray
    u: np.ndarray
    what: str
    extra: dict


def plain_signal(args) -> Signal:
    """The ``--signal`` (default prbs) of ``--amplitude`` in ``--band`` (`jflex.excitation`)."""
    args.signal = args.signal or "prbs"
    t, u = excitation(args.signal, args.duration, args.sample_rate, args.amplitude, parse_band(args.band), args.seed)
    return Signal(t, u, f"{args.signal} ±{args.amplitude:g} N in {args.band} Hz",
                  {"signal": args.signal, "amplitude": args.amplitude, "band": list(parse_band(args.band))})


def prepared(args) -> tuple[Config, object, dict, list[str]]:
    """The resolved config, its plant and sensors, and the recorded outputs, every flag checked
    (the size too) before anything is computed."""
    cfg = resolve_config(args.config, args.set, designs=False)
    plant, sensors = plant_from_config(cfg), sensors_from_config(cfg)
    names = _outputs(args.outputs, plant.n_links)
    if args.loop == "pd":
        pd_gains(args.pd)
    _check_size(args, plant, float(cfg.simulation.dt))
    args.dt = float(cfg.simulation.dt)
    return cfg, plant, sensors, names


def run(args, design=None) -> int:
    """The experiment run and written; ``design(args, cfg, names) -> Signal`` (None: the plain
    ``--signal``) gives its excitation."""
    start = time.perf_counter()
    cfg, plant, sensors, names = prepared(args)
    signal = plain_signal(args) if design is None else design(args, cfg, names)
    T = 1.0 / args.sample_rate
    rng = np.random.default_rng(args.seed)
    xs, us, y = _simulate(plant, signal.u, T, args, sensors, rng)
    bound = float(cfg.simulation.bound)
    if not np.all(np.isfinite(xs)) or np.max(np.abs(xs)) > bound:
        raise ValueError(f"the experiment diverged (a state beyond simulation.bound = {bound:g}): lower "
                         f"--amplitude, or use --loop pd")
    outputs = {"x": y}
    for name in names[1:]:
        outputs[name] = xs[:-1, int(name[5:])] + rng.normal(size=signal.u.size) * sensors["theta_noise"]
    loop = f"loop {args.loop}" + (f" (KP,KD = {args.pd})" if args.loop == "pd" else "")
    comments = [f"jflex excite {' '.join(args.argv[1:])}", f"{signal.what}, {loop}",
                f"sensors: x noise {sensors['x_noise']:g} m, encoder {sensors['encoder']:g} m, "
                f"theta noise {sensors['theta_noise']:g} rad",
                "excitation: the signal before the loop adds its feedback (u is the force applied)"]
    write_record(args.out_file, signal.t, us, outputs, comments, extra={"excitation": signal.u})
    print(f"excite: {signal.t.size} samples at {args.sample_rate:g} Hz ({args.duration:g} s), {signal.what}, "
          f"loop {args.loop}; x spans {np.ptp(y):.4g} m, |u| ≤ {np.max(np.abs(us)):.4g} N")
    print(f"  wrote {args.out_file}")
    if args.json:
        save_json(args.json, {"config": cfg.to_dict(), "file": str(args.out_file), "samples": int(signal.t.size),
                              "sample_period": T, **signal.extra, "loop": args.loop, "outputs": names,
                              "x_span": float(np.ptp(y)), "u_max": float(np.max(np.abs(us))),
                              "wall_s": time.perf_counter() - start})
    return 0
