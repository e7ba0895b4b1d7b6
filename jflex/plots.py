"""Figures (matplotlib, Agg backend): Figures 5–9 of the paper from saved trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .simulation._metrics import metric_label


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


def mode_shapes_figure(plant, shapes, omega, fixed_base: bool, path, count: int = 4) -> None:
    """Lateral deflection of the joints (and tip) along the pole for the lowest modes."""
    plt = _plt()
    lengths = np.asarray(plant.link_lengths)
    heights = np.concatenate([[0.0], np.cumsum(lengths)])
    fig, ax = plt.subplots(figsize=(5, 6))
    for j in range(min(count, shapes.shape[1])):
        v = shapes[:, j]
        x0 = 0.0 if fixed_base else v[0]
        th = v if fixed_base else v[1:]
        phi = np.cumsum(th)
        lateral = x0 + np.concatenate([[0.0], np.cumsum(lengths * phi)])   # small-angle deflection
        lateral = lateral / max(np.max(np.abs(lateral)), 1e-300)
        ax.plot(lateral, heights, marker="o", ms=3, label=f"mode {j + 1}: {omega[j]:.3g} rad/s")
    ax.axvline(0, color="k", lw=0.5)
    ax.set(xlabel="lateral deflection (normalised)", ylabel="height along the pole (m)",
           title="Mode shapes" + (" (cart held)" if fixed_base else ""))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sensitivity_figure(shapers: dict, omega_n, zeta, vtol, path, r_max: float = 2.5) -> None:
    """Residual vibration V(ω/ω_n) of several shapers, with the vibration limit."""
    from .shaping import residual_vibration

    plt = _plt()
    r = np.linspace(0.01, r_max, 2000)
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, s in shapers.items():
        ax.plot(r, 100 * np.asarray(residual_vibration(s, r * omega_n, zeta)), label=name)
    ax.axhline(100 * vtol, color="k", ls="--", lw=0.8, label=f"V = {100 * vtol:g} %")
    ax.set(xlabel="ω / ω_n", ylabel="residual vibration (%)", ylim=(0, 100),
           title=f"Sensitivity curves (ζ = {zeta:g})")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sweep_figure(varies, values, metrics, summary, metric: str, title: str, path, *, grid: int | None = None,
                 worst=None) -> None:
    """A heatmap of ``metric`` over a 2-D ``grid`` (points per axis); otherwise histograms of the
    main metrics and ``worst``, the `Trajectory` of the worst sample of ``metric``."""
    plt = _plt()
    if not summary["metrics"]:
        fig = _all_diverged(plt, varies, values, title)
    elif grid and len(varies) == 2:
        fig, ax = plt.subplots(figsize=(6, 4.8))
        z = np.asarray(metrics[metric], dtype=float).reshape(grid, grid)
        im = ax.pcolormesh(values[:, 1].reshape(grid, grid)[0], values[:, 0].reshape(grid, grid)[:, 0], z,
                           shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=metric_label(metric))
        ax.set(xlabel=_key_label(varies[1].key), ylabel=_key_label(varies[0].key),
               title=f"{title}: {metric} over the grid")
    else:
        # histograms, and the worst sample's trajectory when there is one: no empty panels
        fig, axes = plt.subplots(2, 3 if worst is not None else 2, figsize=(13 if worst is not None else 9, 7))
        if len(varies) == 1:        # one key: each metric against it says more than its histogram
            _against_key(axes.ravel()[:4], varies[0], values[:, 0], metrics, metric)
        else:
            _histograms(axes.ravel()[:4], metrics, summary, metric)
        if worst is not None:
            _worst_trajectory(axes.ravel()[4:], worst, summary["worst"][metric], metric)
        fig.suptitle(f"jflex sweep: {values.shape[0]} samples, {title}")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _all_diverged(plt, varies, values, title: str):
    """No sample to make histograms of: where the diverged samples lie (first two varied keys)."""
    fig, ax = plt.subplots(figsize=(6, 4.8))
    y = values[:, 1] if len(varies) > 1 else np.zeros(values.shape[0])
    ax.scatter(values[:, 0], y, marker="x", color="C3", label="diverged")
    ax.set(xlabel=_key_label(varies[0].key), ylabel=_key_label(varies[1].key) if len(varies) > 1 else "",
           title=f"{title}: all {values.shape[0]} samples diverged")
    if len(varies) == 1:
        ax.set_yticks([])
    ax.legend(fontsize=8)
    return fig


_PLANT_UNITS = {"cart_mass": "kg", "link_masses": "kg", "link_lengths": "m", "joint_stiffness": "N·m/rad",
                "gravity": "m/s²", "sample_period": "s", "delay": "s", "encoder_resolution": "m"}


def _key_label(key: str) -> str:
    """``plant.joint_stiffness[1]`` → ``plant.joint_stiffness[1] (N·m/rad)``."""
    field = key.split(".", 1)[-1].split("[", 1)[0]
    return f"{key} ({_PLANT_UNITS[field]})" if field in _PLANT_UNITS else key


def _main_metrics(metrics, metric) -> list[str]:
    """The metric asked for first, then the usual ones: four panels, none empty."""
    return [k for k in dict.fromkeys([metric, "theta1_max_deg", "t_s", "u_max", "x_max", "dx_max"])
            if k in metrics][:4]


def _against_key(axes, vary, x, metrics, metric) -> None:
    ok = ~np.asarray(metrics["diverged"], dtype=bool)
    order = np.argsort(x)
    names = _main_metrics(metrics, metric)
    for ax, k in zip(axes, names):
        y = np.asarray(metrics[k], dtype=float)
        keep = order[ok[order]]
        ax.plot(x[keep], y[keep], ".-", color="C0", ms=4, lw=0.8)
        if (~ok).any():
            ax.plot(x[~ok], np.full((~ok).sum(), np.nanmin(y[ok]) if ok.any() else 0.0), "x", color="C3",
                    label="diverged")
            ax.legend(fontsize=8)
        ax.set(xlabel=_key_label(vary.key), ylabel=metric_label(k))
    for a in axes[len(names):]:
        a.remove()


def _histograms(axes, metrics, summary, metric) -> None:
    names = _main_metrics(metrics, metric)
    ok = ~np.asarray(metrics["diverged"], dtype=bool)
    for ax, k in zip(axes, names):
        ax.hist(np.asarray(metrics[k])[ok], bins=50, color="C0", alpha=0.8)
        ax.axvline(summary["metrics"][k]["p95"], color="k", ls=":", label="95th percentile")
        ax.set(xlabel=metric_label(k), ylabel="samples")
        ax.yaxis.get_major_locator().set_params(integer=True)
        ax.legend(fontsize=8)
    for a in axes[len(names):]:
        a.remove()


def _worst_trajectory(axes, tr, worst: dict, metric: str) -> None:
    t = np.asarray(tr.t)
    ax = axes[0]
    q = np.degrees(np.asarray(tr.q)[:, 1:])
    for i in range(q.shape[1]):
        ax.plot(t, q[:, i], label=f"θ{i + 1}")
    ax.set(xlabel="t (s)", ylabel="θ_i (deg)", title=f"worst {metric}: sample {worst['sample']}")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(t, np.asarray(tr.q)[:, 0], label="x (m)")
    ax.plot(t, np.asarray(tr.u) / 10.0, label="u / 10 (N)")
    ax.set(xlabel="t (s)", ylabel="x (m), u / 10 (N)")
    ax.set_title("\n".join(f"{k} = {v:.4g}" for k, v in worst["params"].items()), fontsize=7)
    ax.legend(fontsize=8)


def margins_figure(design, model, margins: dict, path) -> None:
    """Bode plot of both loops broken at the plant input, phase unwrapped, the gain crossover
    (phase margin) and the phase crossover (gain margin) marked on the curves."""
    from .synthesis._loop_margins import as_loop, response, unwrapped_phase_deg
    from .synthesis._margins import _loop_matrices

    plt = _plt()
    w = np.logspace(-1, 3.5, 4000)
    fig, (mag, ph) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for k, name, color in (("observer", "observer-based", "C0"), ("state_feedback", "full-state LQR", "C1")):
        loop = as_loop(*_loop_matrices(design, model, observer=k == "observer"))
        L = response(loop, w)
        phase = unwrapped_phase_deg(loop, w)
        mag.semilogx(w, 20 * np.log10(np.abs(L)), color=color, lw=0.9, label=name)
        ph.semilogx(w, phase, color=color, lw=0.9)
        m = margins[k]

        def on_curve(wx, value):          # the branch of value (mod 360°) the unwrapped curve has there
            near = np.interp(np.log(wx), np.log(w), phase)
            return value + 360.0 * np.round((near - value) / 360.0)

        if m["crossover_rad_s"]:
            wc = m["crossover_rad_s"]
            mag.plot(wc, 0.0, "o", color=color, ms=4)
            ph.plot(wc, on_curve(wc, m["phase_margin_deg"] - 180.0), "o", color=color, ms=4,
                    label=f"PM {m['phase_margin_deg']:.1f}° at {wc:.3g} rad/s ({name})")
        if m["phase_crossover_rad_s"] and np.isfinite(m["gain_margin_db"]):
            wp = m["phase_crossover_rad_s"]
            mag.plot(wp, -m["gain_margin_db"], "s", color=color, ms=4,
                     label=f"GM {m['gain_margin_db']:.2f} dB at {wp:.3g} rad/s ({name})")
            ph.plot(wp, on_curve(wp, -180.0), "s", color=color, ms=4)
    mag.axhline(0.0, color="k", lw=0.6, ls=":")
    ph.axhline(-180.0, color="k", lw=0.6, ls=":")
    mag.set(ylabel="|L(jω)| (dB)", title="Loop broken at the plant input")
    ph.set(xlabel="ω (rad/s)", ylabel="phase of L(jω) (deg)")
    mag.legend(fontsize=8)
    ph.legend(fontsize=8)
    for ax in (mag, ph):
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
