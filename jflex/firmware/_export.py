"""The digital controller as numbers a microcontroller runs: every constant of the law that
`jflex.simulation._sampled_rollout` applies at its samples, taken from the very `SampledLoop` the rollout
builds (so the exported law is the simulated one), and the check record of the nominal move.

At each sample the law reads the measured cart position ``y`` (m, already on the encoder's
grid) and, with ``x̂ = (y, L y + w)`` from the observer's state ``w``:

    r      = r₀ + (target − r₀) Σ_{sample_i ≤ j} a_i          (the shaped reference, m)
    u_s    = K₀ r
    v      = x̂[n]                                             (the estimated cart velocity)
    held   = u₋ − F̂_c tanh(v / v̂_s)                           (u₋ the last force; F̂_c = 0 without compensation)
    u_cmd  = u_s − K x̂ − k_i ξ − K_u held + g (ĉ_v v + F̂_c tanh(v / v̂_s))
    u      = clip(u_cmd, ±saturation)                           (none at saturation 0)
    w⁺     = Φ w + Γ_y y + Γ_u (u − F̂_c tanh(v / v̂_s)) + H₁ held
    ξ⁺     = ξ + T gate(y − r)                                  (0 while saturated; gate: e·exp(−(e/b)²) with a band)

``K_u``, ``H₁`` are 0 for the emulated design (its observer the zero-order hold of the
continuous one). Each shaper impulse at ``t = (k + f) T`` is the pair ``(1 − f) A`` at sample
``k`` and ``f A`` at ``k + 1`` (`jflex.simulation._sampled_rollout.on_samples`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..configuration._experiment import Experiment
from ..simulation._reference import STEP
from ..simulation._sampled_rollout import on_samples, sampled_loop
from ..synthesis._sampling import quantise


class ControllerTables(NamedTuple):
    """The exported law (see the module's docstring): ``period`` and ``delay`` (s), ``K`` (n_x,)
    on ``x̂``, ``L`` (n_w,), ``Phi`` (n_w, n_w), ``Gy``, ``Gu``, ``H1`` (n_w,), ``Ku``, ``ki`` (0:
    no integral), ``band`` (m, 0: ungated), ``saturation`` (N, 0: none), the compensation's
    ``gain``, ``viscous``, ``coulomb``, ``velocity`` (gain 0: none), ``velocity_index`` (the entry
    of x̂ that is the cart's velocity), the shaper's ``samples`` (int) and ``amplitudes``, and the
    nominal ``move`` (m) the check record makes."""

    period: float
    delay: float
    K: np.ndarray
    L: np.ndarray
    Phi: np.ndarray
    Gy: np.ndarray
    Gu: np.ndarray
    H1: np.ndarray
    Ku: float
    ki: float
    band: float
    saturation: float
    gain: float
    viscous: float
    coulomb: float
    velocity: float
    velocity_index: int
    samples: np.ndarray
    amplitudes: np.ndarray
    move: float
    design: str


def exportable(exp: Experiment, case: str) -> None:
    """Refuse, in one line, what the exported law cannot run: a continuous controller, a full-state
    case, a smooth reference, the nominal-velocity compensation."""
    if exp.sampling is None:
        raise ValueError("the config's controller is continuous (controller.sample_period = 0): export writes a "
                         "digital controller; set controller.sample_period (s), e.g. --set controller.sample_period=0.001")
    if not bool(exp.observer):
        raise ValueError(f"case '{case}' is full-state feedback: the exported controller measures the cart position "
                         f"alone; export a shaped case (one_mode, two_mode, three_mode, tuned)")
    if exp.reference.kind != STEP:
        raise ValueError("the reference is not a shaped step: export writes the shaped step's law")
    if exp.compensation is not None and exp.compensation.mode == "nominal":
        raise ValueError("controller.friction_compensation = \"nominal\" replays a velocity table of the whole "
                         "move, which export does not write; use \"estimate\" or \"none\"")


def _f(v) -> float:
    return float(np.asarray(v))


def tables(exp: Experiment) -> ControllerTables:
    """The `ControllerTables` of a digital `Experiment` (checked by `exportable`)."""
    loop = sampled_loop(exp.plant, exp.design, exp.reference, exp.options, exp.sampling, exp.observer, exp.dt,
                        exp.compensation)
    ctrl, comp = loop.ctrl, loop.ctrl.compensation
    period = float(loop.m) * exp.dt
    ref = on_samples(exp.reference, period)
    amp, at = np.asarray(ref.shaper.amplitudes, float), np.asarray(loop.impulse_at).astype(int)
    keep = amp != 0.0
    z = np.zeros(np.asarray(loop.Gy).shape)
    return ControllerTables(
        period, float(loop.d) * exp.dt, np.asarray(ctrl.K, float), np.asarray(ctrl.obs.L, float),
        np.asarray(loop.Phi, float), np.asarray(loop.Gy, float), np.asarray(loop.Gu, float),
        z if loop.H1 is None else np.asarray(loop.H1, float), 0.0 if loop.Ku is None else _f(loop.Ku),
        0.0 if ctrl.ki is None else _f(ctrl.ki), 0.0 if ctrl.integral_band is None else _f(ctrl.integral_band),
        _f(ctrl.saturation), 0.0 if comp is None else _f(comp.gain), 0.0 if comp is None else _f(comp.viscous),
        0.0 if comp is None else _f(comp.coulomb), 1.0 if comp is None else _f(comp.velocity),
        int(ctrl.design_plant.n_dof), at[keep], amp[keep], _f(exp.reference.move), exp.sampling.design)


def check_record(exp: Experiment, t: ControllerTables) -> dict:
    """The nominal move as jflex simulates it, at every sample whose force is applied within
    the horizon: ``time`` (s), ``x_measured`` (m, what the controller received) and ``u`` (N, the
    force it returned)."""
    from ..configuration._experiment import simulate_jit
    from ..simulation._scan_parts import noise

    h = exp.dt
    m, d = int(round(t.period / h)), int(round(t.delay / h))
    n_steps = int(round(exp.t_final / h))
    _, tr = simulate_jit(exp, save_every=1)
    x, u = np.asarray(tr.q[:, 0]), np.asarray(tr.u)
    nus = np.asarray(noise(exp.options, n_steps))
    ks = np.arange(0, n_steps + 1 - d, m)
    y = np.asarray(quantise(x[ks] + nus[ks], exp.sampling.resolution))
    return {"time": ks * h, "x_measured": y, "u": u[ks + d]}

