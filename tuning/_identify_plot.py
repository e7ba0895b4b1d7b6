"""The identification's figure: for every record and output, measured against model, and the
residual below it."""

from __future__ import annotations

import os

import numpy as np

UNITS = {"x": "m"}


def identification_figure(out, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(r, m, name) for r, m in zip(out.records, out.model) for name in m]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 5.6), squeeze=False, sharex="col")
    for j, (r, m, name) in enumerate(panels):
        unit = UNITS.get(name, "rad")
        top, bottom = axes[0, j], axes[1, j]
        top.plot(r.time, r.outputs[name], lw=0.8, label="measured")
        top.plot(r.time, m[name], lw=0.8, ls="--", label="model")
        fit = out.results["fit_percent"][r.file][name]
        top.set_title(f"{os.path.basename(r.file)}: {name} (fit {fit:.1f} %)", fontsize=9)
        top.set_ylabel(f"{name} ({unit})")
        top.legend(fontsize=8)
        bottom.plot(r.time, np.asarray(r.outputs[name]) - m[name], lw=0.6, color="k")
        bottom.set_ylabel(f"residual ({unit})")
        bottom.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
