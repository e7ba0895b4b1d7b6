"""The validation's figure: for every record and output, measured against model, and the
residuals' autocorrelation and cross-correlation with the input inside their 99 % bands."""

from __future__ import annotations

import os

import numpy as np

from ._identify_plot import UNITS
from ._identify_report import fit_percent


def validation_figure(validated: list, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(v, name) for v in validated for name in v.model]
    fig, axes = plt.subplots(3, len(panels), figsize=(4.2 * len(panels), 7.8), squeeze=False)
    for j, (v, name) in enumerate(panels):
        r, c = v.record, v.correlations[name]
        top, auto, cross = axes[:, j]
        top.plot(r.time, r.outputs[name], lw=0.8, label="measured")
        top.plot(r.time, v.model[name], lw=0.8, ls="--", label="model")
        fit = fit_percent(r.outputs[name], v.model[name])
        top.set_title(f"{os.path.basename(r.file)}: {name} (fit {fit:.1f} %)", fontsize=9)
        top.set(xlabel="time (s)", ylabel=f"{name} ({UNITS.get(name, 'rad')})")
        top.legend(fontsize=8)
        for ax, values, lags, what in ((auto, c.auto[1:], np.arange(1, c.auto.size), "autocorrelation"),
                                       (cross, c.cross, np.arange(c.cross.size), "cross-correlation with u")):
            ax.vlines(lags, 0, values, color="k", lw=1.2)
            ax.axhspan(-c.band, c.band, color="tab:blue", alpha=0.2, label="99 % band of white noise")
            ax.axhline(0, color="k", lw=0.5)
            ax.set(xlabel=f"lag (samples of {r.sample_period:g} s)", ylabel=f"{what} (1)")
            ax.set_title(f"residuals of {name}: {what}", fontsize=9)
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
