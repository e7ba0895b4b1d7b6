"""Figures (matplotlib, Agg backend): Figures 5–9 of the paper from saved trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LABELS = {"unshaped": "unshaped (FSFC)", "one_mode": "1-mode shaped", "two_mode": "2-mode shaped",
          "three_mode": "3-mode shaped"}


def figure5(trajs: dict, path: Path) -> None:
    """Reference: unshaped vs 1/2/3-mode shaped cart command."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for case, tr in trajs.items():
        ax.step(np.asarray(tr.t), np.asarray(tr.r), where="post", label=LABELS[case])
    ax.set(xlabel="t (s)", ylabel="x_d (m)", title="Fig. 5 — reference vs shaped input", xlim=(0, 6))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def response_figure(trajs: dict, cases: list[str], path: Path, title: str, velocity: bool = False) -> None:
    """Positions (or velocities) of cart and links, and the control input, for the given cases."""
    plt = _plt()
    any_tr = trajs[cases[0]]
    n = np.asarray(any_tr.q).shape[1]
    fig, axes = plt.subplots(n + 1, 1, figsize=(7, 2.0 * (n + 1)), sharex=True)
    names = ["x (m)"] + [f"θ{i} (deg)" for i in range(1, n)]
    if velocity:
        names = ["dx (m/s)"] + [f"dθ{i} (rad/s)" for i in range(1, n)]
    for case in cases:
        tr = trajs[case]
        t = np.asarray(tr.t)
        y = np.asarray(tr.dq if velocity else tr.q).copy()
        if not velocity:
            y[:, 1:] = np.degrees(y[:, 1:])
        for i in range(n):
            axes[i].plot(t, y[:, i], lw=0.8, label=LABELS[case])
        axes[n].plot(t, np.asarray(tr.u), lw=0.8, label=LABELS[case])
    for ax, name in zip(axes, names + ["u (N)"]):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def paper_figures(trajs: dict, out: Path) -> list[Path]:
    """Figures 5–9 as PNG files in ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"fig{i}.png" for i in range(5, 10)]
    figure5(trajs, paths[0])
    response_figure(trajs, ["unshaped", "one_mode"], paths[1], "Fig. 6 — unshaped vs 1-mode shaped")
    response_figure(trajs, ["unshaped", "two_mode"], paths[2], "Fig. 7 — unshaped vs 2-mode shaped")
    response_figure(trajs, ["unshaped", "two_mode"], paths[3], "Fig. 8 — velocities, unshaped vs 2-mode",
                    velocity=True)
    response_figure(trajs, ["unshaped", "three_mode"], paths[4], "Fig. 9 — unshaped vs 3-mode shaped")
    return paths
