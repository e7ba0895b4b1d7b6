"""Experiments designed by gradient: the excitation under which the values to be fitted are best
determined (`jflex excite --design d-optimal --fit KEY …`).

The design model is the config's plant with the fitted values at their starts. The excitation
is ``u_exc(t) = A · tanh(s(t))`` with ``s(t) = Σ_j e^{α_j} cos(2π f_j t + φ_j)`` on `LINES`
lines ``f_j`` spread logarithmically over the band and on the design model's resonances (`lines`):
``|u_exc| < A`` by construction, and as the amplitudes grow the tanh turns ``s`` into a binary
signal of the largest power ``A`` allows. The rig applies ``u_exc`` itself (open loop) or
``u_exc`` less the PD loop's feedback on the cart position (`jflex.pd_rollout`, noise-free).

Identification fits the values to the recorded applied force and outputs (output error), so
the information an experiment holds is that of the plant driven by its applied force: the
Fisher matrix ``F = Σ_k Σ_o J_okᵀ J_ok / σ_o²`` of the outputs' sensitivities ``J`` in the
values' logarithms and the cart's initial position, by forward-mode differentiation through
the same rollout identification runs (`jax.jacfwd` of `jflex.forced_rollout`). Identification
fits the initial position too, so its information is taken out (the Schur complement). The
noise levels ``σ`` are the config's: ``simulation.noise_std`` and the encoder's quantum
(``q/√12``) on x, ``sensors.theta_noise`` on each angle.

``d-optimal`` maximises ``log det F`` (the values in their logarithms: the volume of the
relative confidence ellipsoid), ``a-optimal`` minimises ``tr F⁻¹`` (the sum of the relative
variances). Adam runs over ``(α, φ)``. A track bound (``|x| ≤ track/2`` in the design model)
adds a quadratic penalty on the excess and, after the design, the excitation is scaled down
until the design model's cart holds it. The predicted std of each value is ``value · √(F⁻¹)_ii``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

import jflex

from ._fit_keys import parse_fits, plant_at

CRITERIA = ("d-optimal", "a-optimal")
LINES = 32
LEARNING_RATE = 0.05
TRACK_WEIGHT = 1e3       # the penalty per mean squared excess, in units of the track's half
START_RMS = 1.5          # rms of s(t) at the start: the tanh already mostly saturated


class Setting(NamedTuple):
    """What the experiment is held to: ``duration`` (s), ``sample_rate`` (Hz), ``amplitude``
    (N, a bound on |u_exc|), ``band`` (Hz), the ``loop`` ("open" or "pd", with its gains
    ``pd`` = (K_P, K_D), N/m and N·s/m), ``track`` (m; 0 = no bound), the recorded ``outputs`` and their noise levels
    ``sigma`` (m, rad), and the design model's ``substeps`` per sample."""

    duration: float
    sample_rate: float
    amplitude: float
    band: tuple
    loop: str
    pd: object
    track: float
    outputs: tuple
    sigma: tuple
    substeps: int


class Designed(NamedTuple):
    """The designed experiment: ``t`` (K,) s, the ``excitation`` u_exc (K,) N, the ``applied``
    force and the design model's cart position ``x`` (K,), the fitted ``keys`` at their design
    ``values``, the predicted ``std`` of each (its units) and that of the PRBS of the same
    amplitude and band in the same loop (``prbs_std``), the criterion's final ``objective``,
    the Adam ``steps`` run and the ``scale`` the track check left on the excitation (1: none)."""

    t: np.ndarray
    excitation: np.ndarray
    applied: np.ndarray
    x: np.ndarray
    keys: tuple
    values: np.ndarray
    std: np.ndarray
    prbs_std: np.ndarray
    objective: float
    steps: int
    scale: float


class _Drive(NamedTuple):
    """The experiment as the fit keys' start heuristics see a record: its largest force."""

    u: np.ndarray


def lines(plant, duration: float, band: tuple, sample_rate: float, count: int = LINES) -> np.ndarray:
    """The excitation's frequencies (Hz): ``count`` spread logarithmically over ``band``, each a
    whole number of cycles in ``duration`` (duplicates merged), and the design model's own
    resonances in the band (the damped frequencies of its linearisation at rest), where the
    information on its stiffnesses and dampers lies; all below half the sample rate."""
    low = max(band[0], 1.0 / duration)
    cycles = np.unique(np.round(np.geomspace(low, band[1], count) * duration))
    poles = np.linalg.eigvals(np.asarray(jflex.linearize(plant).A))
    modes = np.unique(np.imag(poles[np.imag(poles) > 0])) / (2 * np.pi)
    f = np.unique(np.concatenate([cycles / duration, modes]))
    f = f[(f > 0) & (f >= band[0]) & (f <= band[1]) & (f < sample_rate / 2)]
    if f.size == 0:
        raise ValueError(f"--band {band[0]:g}:{band[1]:g} is invalid for a design: it holds no whole number of "
                         f"cycles of --duration {duration:g} s and no resonance of the plant; widen it")
    return f


def noise_levels(sensors: dict, outputs) -> tuple:
    """Each output's noise level: x its noise and the encoder's quantum (``q/√12``), an angle
    ``sensors.theta_noise``; a level of 0 is refused (the information would be unbounded)."""
    out = []
    for name in outputs:
        if name == "x":
            s = math.hypot(sensors["x_noise"], sensors["encoder"] / math.sqrt(12.0))
            what = "simulation.noise_std or controller.encoder_resolution"
        else:
            s, what = sensors["theta_noise"], "sensors.theta_noise"
        if s <= 0:
            raise ValueError(f"--design weighs each output by its noise, and {name} has none: set {what} > 0 "
                             f"to the rig's")
        out.append(s)
    return tuple(out)


def _excitation(params, t, amplitude, freqs):
    s = jnp.exp(params["alpha"]) @ jnp.cos(2 * jnp.pi * freqs[:, None] * t[None, :] + params["phase"][:, None])
    return amplitude * jnp.tanh(s)


@functools.partial(jax.jit, static_argnames=("st",))
def _run(plant, u_exc, st: Setting):
    """The applied force (K,) and the states (K + 1, 2n) of the design model under ``u_exc``."""
    T = 1.0 / st.sample_rate
    if st.loop == "pd":
        gains = jflex.PD(jnp.asarray(st.pd[0]), jnp.asarray(st.pd[1]))
        xs, us, _ = jflex.pd_rollout(plant, u_exc, T, gains, jnp.zeros(u_exc.shape[0]), 0.0, substeps=st.substeps)
        return us, xs
    return u_exc, jflex.forced_rollout(plant, u_exc, T, substeps=st.substeps)


@functools.partial(jax.jit, static_argnames=("fits", "st"))
def information(plant, fits, values, applied, st: Setting):
    """The Fisher matrix (P, P) of the log values under the ``applied`` force, the cart's initial
    position taken out (Schur complement)."""
    P, nx = len(fits), 2 * plant.n_dof
    index = jnp.array([0 if n == "x" else int(n[5:]) for n in st.outputs])
    sigma = jnp.asarray(st.sigma)

    def outputs(z):
        x0 = jnp.zeros(nx).at[0].set(z[P])
        xs = jflex.forced_rollout(plant_at(plant, fits, jnp.exp(z[:P])), applied, 1.0 / st.sample_rate, x0=x0,
                                  substeps=st.substeps)
        return xs[:-1][:, index] / sigma[None, :]

    J = jax.jacfwd(outputs)(jnp.concatenate([jnp.log(values), jnp.zeros(1)]))
    F = jnp.einsum("koi,koj->ij", J, J)
    return F[:P, :P] - jnp.outer(F[:P, P], F[P, :P]) / F[P, P]


def _criterion(F, criterion: str):
    if criterion == "d-optimal":
        return -jnp.linalg.slogdet(F)[1]
    return jnp.trace(jnp.linalg.inv(F))


def _objective(params, t, plant, fits, values, st: Setting, criterion: str, freqs):
    u_exc = _excitation(params, t, st.amplitude, freqs)
    applied, xs = _run(plant, u_exc, st)
    value = _criterion(information(plant, fits, values, applied, st), criterion)
    if st.track > 0:
        excess = jax.nn.relu(jnp.abs(xs[:, 0]) - st.track / 2) / (st.track / 2)
        value = value + TRACK_WEIGHT * jnp.mean(excess**2)
    return value


# (params, t, plant, fits, values, st, criterion, freqs): one compiled program per setting, shared
# by every design in a process
_value = jax.jit(_objective, static_argnums=(3, 5, 6))
_value_and_grad = jax.jit(jax.value_and_grad(_objective), static_argnums=(3, 5, 6))


def _start(freqs: np.ndarray) -> dict:
    """Equal amplitudes with Schroeder's phases, scaled to an rms of `START_RMS`."""
    m = np.arange(1, freqs.size + 1)
    # strongly typed (NumPy arrays), as Adam's updates are: one compilation serves every step
    return {"alpha": jnp.asarray(np.full(freqs.size, math.log(START_RMS * math.sqrt(2.0 / freqs.size)))),
            "phase": jnp.asarray(-np.pi * m * (m - 1) / freqs.size)}


def _held(plant, u_exc, st: Setting) -> tuple[np.ndarray, float]:
    """``u_exc`` scaled down (bisection, 20 halvings) until the design model's cart stays within
    ``track/2``: the scaled excitation and the scale."""
    def peak(g):
        return float(jnp.max(jnp.abs(_run(plant, g * u_exc, st=st)[1][:, 0])))

    if st.track <= 0 or peak(1.0) <= st.track / 2:
        return u_exc, 1.0
    lo, hi = 0.0, 1.0
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) <= st.track / 2 else (lo, mid)
    return lo * u_exc, lo


def _std(plant, fits, values, u_exc, st: Setting) -> np.ndarray:
    applied, _ = _run(plant, jnp.asarray(u_exc), st=st)
    F = np.asarray(information(plant, fits, values, applied, st=st))
    return values * np.sqrt(np.diag(np.linalg.inv(F)))


def design_experiment(cfg: jflex.Config | dict, fit_items, st: Setting, *, criterion: str = "d-optimal", steps: int = 100,
                      seed: int = 0, callback=None) -> Designed:
    """The experiment of ``st`` whose excitation optimises ``criterion`` for the values
    ``fit_items`` (``--fit`` items) at their starts; ``callback(step, objective)`` after each
    step. The best step's excitation is kept (``steps = 0``: the start, the multisine of equal
    amplitudes, evaluated)."""
    if criterion not in CRITERIA:
        raise ValueError(f"--design {criterion!r} is invalid: one of {', '.join(CRITERIA)} is accepted")
    t, prbs = jflex.excitation("prbs", st.duration, st.sample_rate, st.amplitude, st.band, seed)
    plant = jflex.with_terms(jflex.plant_from_config(cfg))
    fits = tuple(parse_fits(fit_items, plant, [_Drive(np.array([st.amplitude]))]))
    values = np.array([f.start for f in fits])
    freqs = jnp.asarray(lines(plant, st.duration, st.band, st.sample_rate))
    args = (jnp.asarray(t), plant, fits, jnp.asarray(values), st, criterion, freqs)
    opt = optax.adam(LEARNING_RATE)
    params = _start(np.asarray(freqs))
    state, best = opt.init(params), (math.inf, params)
    for k in range(steps + 1):
        value, grad = _value_and_grad(params, *args) if steps else (_value(params, *args), None)
        if not math.isfinite(float(value)):
            break
        best = min(best, (float(value), params), key=lambda b: b[0])
        if callback is not None:
            callback(k, float(value))
        if k < steps:
            update, state = opt.update(grad, state)
            params = optax.apply_updates(params, update)
    if not math.isfinite(best[0]):
        raise ValueError("--design: the Fisher information of these values is singular in this experiment "
                         "(a value the outputs do not see): fit fewer values, or record more outputs")
    u_exc, scale = _held(plant, _excitation(best[1], jnp.asarray(t), st.amplitude, freqs), st)
    applied, xs = _run(plant, u_exc, st=st)
    return Designed(t, np.asarray(u_exc), np.asarray(applied), np.asarray(xs[:-1, 0]), tuple(f.key for f in fits),
                    values, _std(plant, fits, values, u_exc, st), _std(plant, fits, values, prbs, st), best[0],
                    steps, scale)
