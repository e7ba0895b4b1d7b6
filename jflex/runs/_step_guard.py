"""The step-size guard: the rollout's error estimated by a probe at half the step.

The exponential integrator is exact on the linear part, but the remainder, the shaper's impulses
between grid points and the peak search set an error that no closed form bounds. `step_error`
runs each case again at ``dt/2`` and takes the largest relative change of a Table IV cell as the
estimated error of the run at ``dt`` (on the paper's loop it is within 25 % of the error against
a 0.1 ms run up to dt = 5 ms, and an underestimate but still far above `STEP_TOL` beyond).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..configuration._config import config_with
from ..configuration._experiment import experiment, simulate_jit
from ..configuration._sections import Config, as_config
from ..simulation._metrics import summary, table4_names

# the Table IV cells are printed to four figures; the guard speaks above half a percent
STEP_TOL = 5e-3


class StepEstimate(NamedTuple):
    """``error`` the estimated relative error of the worst Table IV cell at ``dt`` (s), found by
    the probe at ``probe_dt``, in ``case``/``cell``; ``suggested_dt`` a step expected to meet
    `STEP_TOL` (None when ``dt`` does)."""

    dt: float
    probe_dt: float
    error: float
    case: str
    cell: str
    suggested_dt: float | None

    @property
    def ok(self) -> bool:
        return self.error <= STEP_TOL

    @property
    def probe_diverged(self) -> bool:
        return not math.isfinite(self.error)

    def message(self) -> str:
        if self.probe_diverged:
            return (f"the {self.case} rollout diverges at dt/2 = {self.probe_dt:g} s: the step simulation.dt = "
                    f"{self.dt:g} s is far too coarse; try simulation.dt = {self.suggested_dt:g} (or --no-step-check)")
        return (f"simulation.dt = {self.dt:g} s is too coarse: the {self.case} rollout's {self.cell} changes by "
                f"{100 * self.error:.2g} % at dt = {self.probe_dt:g} s (the guard allows {100 * STEP_TOL:g} %); "
                f"try simulation.dt = {self.suggested_dt:g} (or --no-step-check)")

    def as_dict(self) -> dict:
        err = self.error if math.isfinite(self.error) else None     # JSON has no inf
        return {"dt": self.dt, "probe_dt": self.probe_dt, "estimated_error": err, "case": self.case,
                "cell": self.cell, "tolerance": STEP_TOL, "ok": self.ok, "suggested_dt": self.suggested_dt,
                "probe_diverged": self.probe_diverged}


def suggested_step(dt: float, error: float, t_final: float) -> float:
    """The largest 1, 2, 2.5 or 5 × 10^k below ``dt·√(STEP_TOL/error)`` (the integrator's second
    order) and at most ``dt/2``, dividing ``t_final`` into whole steps; ``dt/10`` when the probe
    diverged (``error`` infinite: no rate to extrapolate). (At 50 ms on the paper's loop this says
    1 ms, where the probe measures 3e-5.)"""
    ratio = math.sqrt(STEP_TOL / max(error, 1e-300)) if math.isfinite(error) else 0.1
    target = min(dt / 2, dt * ratio)
    k = math.floor(math.log10(target))
    for exp in range(k, k - 6, -1):
        for m in (5.0, 2.5, 2.0, 1.0):
            h = m * 10.0 ** exp
            steps = t_final / h
            if h <= target * (1 + 1e-12) and abs(steps - round(steps)) < 1e-9 * steps:
                return h
    return target


def step_error(cfg: Config, design, cases, full: dict[str, dict]) -> StepEstimate:
    """Rerun ``cases`` (names) at half of ``cfg``'s step and compare their Table IV cells with
    ``full`` (the `jflex.summary` of each case at the step); diverged cases are left out."""
    sim = as_config(cfg).simulation
    half = config_with(cfg, {"simulation": {"dt": sim.dt / 2}}, validate=False)
    names = table4_names(design.plant.n_links)
    worst = (0.0, "", "")
    for case in cases:
        if full[case]["diverged"]:
            continue
        probe = summary(simulate_jit(experiment(half, case, design))[0])
        if probe["diverged"]:
            worst = max(worst, (math.inf, case, ""))
            continue
        for k in names:
            err = abs(full[case][k] - probe[k]) / max(abs(probe[k]), 1e-12)
            worst = max(worst, (float(err), case, k))
    err, case, cell = worst
    dt = float(sim.dt)
    sugg = None if err <= STEP_TOL else suggested_step(dt, err, float(sim.t_final))
    return StepEstimate(dt, dt / 2, err, case, cell, sugg)
