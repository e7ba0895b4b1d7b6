"""The co-design results table and the sensitivity figure (docs/results.md "Co-design").

For each design (paper, Q/R-tuned, co-designed, co-designed robust): the nominal settling time
and peak |u| of a 10 s move, and the worst settling time over a Monte Carlo sweep of 1024
plants (±20 % on both joint stiffnesses and both link masses, seed 7: not the tuning batch's
draw, which is jax.random with tuning.seed 0), each run through ``jflex sweep``; beside them
the time-optimal limit (`time_optimal.py`). The figure sets the residual vibration V(ω) of the
robust co-designed shaper beside ZVD ⊗ ZVD and the direct robust shaper, on each of the two
lowest closed-loop modes, with the modes of the tuning plants marked (``--figure-only``
redraws it from the committed configs).

    python benchmarks/codesign.py [--json benchmarks/results-codesign.json]
                                  [--figure docs/figures/codesign_sensitivity.png]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np

import jflex
import tuning
from jflex.cli import main as jflex_main

sys.path.insert(0, str(Path(__file__).parent))
from time_optimal import minimum_time  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DESIGNS = [  # label, config, case
    ("paper (Q, R, ZVD ⊗ ZVD)", None, "two_mode"),
    ("Q, R tuned (ZVD ⊗ ZVD follows)", "docs/tune/tuned.toml", "two_mode"),
    ("Q, R robust-tuned (ZVD ⊗ ZVD follows)", "docs/tune/robust.toml", "two_mode"),
    ("co-designed (Q, R, shaper)", "docs/tune/codesign.toml", "tuned"),
    ("co-designed robust", "docs/tune/codesign_robust.toml", "tuned"),
    ("paper Q, R + direct robust shaper", None, str(ROOT / "docs/shapers/two_mode_direct.json")),
]
VARY = ["plant.joint_stiffness[0]=-20%:+20%", "plant.joint_stiffness[1]=-20%:+20%",
        "plant.link_masses[0]=-20%:+20%", "plant.link_masses[1]=-20%:+20%"]
SEED = 7


def sweep(config: str | None, case: str, out: Path) -> dict:
    argv = ["sweep", "--case", case, "--samples", "1024", "--seed", str(SEED), "--no-progress",
            "--json", str(out), *sum([["--vary", v] for v in VARY], [])]
    if config:
        argv += ["--config", str(ROOT / config)]
    jflex_main(argv)
    return json.loads(out.read_text())


def row(label: str, config: str | None, case: str, tmp: Path) -> dict:
    cfg = jflex.resolve_config(None if config is None else ROOT / config)
    nominal = jflex.summary(jflex.simulate_jit(jflex.experiment(cfg, case))[0])
    sw = sweep(config, case, tmp / f"sweep_{abs(hash(label)) % 10**8}.json")["summary"]
    return {"design": label, "config": config or "defaults", "case": case, "t_s": nominal["t_s"],
            "u_max": nominal["u_max"], "theta1_max_deg": nominal["theta1_max_deg"],
            "worst_t_s": sw["metrics"]["t_s"]["max"], "p95_t_s": sw["metrics"]["t_s"]["p95"],
            "worst_u_max": sw["metrics"]["u_max"]["max"], "unsettled": sw["unsettled"],
            "diverged": sw["diverged"]}


def mode_points(cfg: dict, plants) -> np.ndarray:
    """(samples, 2, 2): ω_n, ζ of the two lowest modes of the linearised loop (plant and
    observer) with the nominal design on each plant."""
    import jax

    d = jflex.design_from_config(cfg)
    out = []
    for i in range(int(plants.link_masses.shape[0])):
        L = jflex.closed_loop_linear(jax.tree_util.tree_map(lambda v, i=i: v[i], plants), d, True)[0]
        lam = np.linalg.eigvals(np.asarray(L))
        lam = sorted((v for v in lam if v.imag > 0), key=abs)[:2]
        out.append([[abs(v), -v.real / abs(v)] for v in lam])
    return np.asarray(out)


def figure(path: Path) -> None:
    """V(ω) of three shapers on the robust co-design's two lowest modes, at each mode's damping
    (what the loop sees), log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robust_cfg = jflex.resolve_config(ROOT / "docs/tune/codesign_robust.toml")
    d = jflex.design_from_config(robust_cfg)
    shapers = {
        "co-designed robust (tuned through the rollout)": jflex.experiment(robust_cfg, "tuned", d).reference.shaper,
        "ZVD ⊗ ZVD on these modes": jflex.mode_shaper(d, 2),
        "direct robust shaper (designed on V, paper's modes)":
            jflex.shaper_from_file(ROOT / "docs/shapers/two_mode_direct.json"),
    }
    wn, zeta = (np.asarray(v) for v in jflex.closed_loop_modes(d, 2))
    rb = robust_cfg["tuning"]["robust"]
    plants = tuning.perturbed_plants(jflex.plant_from_config(robust_cfg), rb["samples"], rb["stiffness_error"],
                                     rb["mass_error"], robust_cfg["tuning"]["seed"], rb["vertices"])
    pts = mode_points(robust_cfg, plants)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.0))
    for j, ax in enumerate(axes):
        w = np.linspace(0.5 * wn[j], 1.5 * wn[j], 600)
        for k, (name, sh) in enumerate(shapers.items()):
            v = np.maximum(np.asarray(jflex.residual_vibration(sh, w, zeta[j])), 1e-7)
            ax.semilogy(w / (2 * np.pi), 100 * v, color=f"C{k}", label=name)
        for p in pts[:, j, 0]:
            ax.axvline(p / (2 * np.pi), color="k", lw=0.5, alpha=0.4)
        ax.set_ylim(1e-3, 100)
        ax.set_ylabel("residual vibration V (%)")
        ax.set_title(f"mode {j + 1}: nominal {wn[j] / (2 * np.pi):.3f} Hz, ζ = {zeta[j]:.3f}", fontsize=9)
        ax.set_xlabel(f"frequency of mode {j + 1} (Hz); grey: the {len(pts)} tuning plants")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Residual vibration of the robust co-design's shaper beside ZVD ⊗ ZVD and the direct robust shaper")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default="benchmarks/results-codesign.json")
    ap.add_argument("--figure", default="docs/figures/codesign_sensitivity.png")
    ap.add_argument("--tmp", default="jflex-out/codesign", help="folder for the sweeps' JSON")
    ap.add_argument("--figure-only", action="store_true", help="only the figure")
    args = ap.parse_args()
    if args.figure_only:
        figure(Path(args.figure))
        return
    tmp = Path(args.tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    rows = [row(*d, tmp) for d in DESIGNS]
    model = jflex.linearize(jflex.plant_from_config(jflex.resolve_config()))
    t_min, _ = minimum_time(np.asarray(model.A), np.asarray(model.B), 1.0, 10.0, 0.001)
    out = {"rows": rows, "limit": {"t_min": t_min, "u_max": 10.0, "hold_s": 0.001},
           "sweep": {"samples": 1024, "seed": SEED, "vary": VARY},
           "machine": f"{platform.processor() or platform.machine()}, Python {platform.python_version()}"}
    for r in rows:
        print(f"{r['design']:34s} t_s {r['t_s']:.3f} s  |u| {r['u_max']:.2f} N  worst t_s {r['worst_t_s']:.3f} s "
              f"(p95 {r['p95_t_s']:.3f}, {r['unsettled']} unsettled)")
    print(f"limit: {t_min:.3f} s at |u| ≤ 10 N")
    jflex.internal.write_json(args.json, out)
    figure(Path(args.figure))
    print(f"wrote {args.json}, {args.figure}")


if __name__ == "__main__":
    main()
