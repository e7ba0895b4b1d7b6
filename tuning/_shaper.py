"""The input shaper as tuned parameters, parametrised so that every iterate is a valid shaper.

**Amplitudes** ``A = softmax(logits)``: non-negative and summing to 1 whatever the logits.
**Times** ``t_0 = 0`` and ``t_{i+1} = t_i + g_i``: increasing from 0, with gaps ``g = D ·
softmax([log_gaps, slack])[:-1]``, so that their sum, the duration, stays below the bound D
(``tuning.shaper.max_duration``; absent, the tuning horizon: an impulse beyond the horizon
would be invisible to the objective, its gradient zero).

The start (`initial_shaper`) is a closed-form shaper of the design's lowest modes (ZVD where the
impulse count and the bound allow, ZV elsewhere) or a shaper file, padded to the number of
impulses with impulses of `PAD_AMPLITUDE` at the midpoints of the longest gaps: a zero
amplitude would be out of the softmax's reach (its logit is −∞).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import jflex

PAD_AMPLITUDE = 1e-3
"""A padded impulse's share of the start (the others are scaled by 1 − the pads' sum)."""

MERGE_TOL = 1e-9  # s: impulses of a convolution closer than this are one impulse


def _modes_shapers(design: jflex.Design, n_modes: int, impulses: int, max_duration: float, model):
    """ZVD on as many of the lowest modes as the impulse count and the duration bound allow, ZV
    on the rest."""
    wn, zeta = jflex.closed_loop_modes(design, None, model)
    if n_modes > wn.shape[0]:
        raise ValueError(f"tuning.case shapes {n_modes} modes, but the closed loop has only {wn.shape[0]}")
    if 2 ** n_modes > impulses:
        raise ValueError(f"tuning.shaper.impulses = {impulses} is too few for ZV shapers on {n_modes} modes "
                         f"(2^{n_modes} = {2 ** n_modes} impulses); raise it or shape fewer modes")

    def shapers(n_zvd):
        return [(jflex.zvd if i < n_zvd else jflex.zv)(wn[i], zeta[i]) for i in range(n_modes)]

    fits = [j for j in range(n_modes + 1) if 3 ** j * 2 ** (n_modes - j) <= impulses
            and float(jflex.convolve(*shapers(j)).duration) < max_duration]
    return shapers(max(fits) if fits else 0)


def merged(shaper: jflex.Shaper) -> tuple[np.ndarray, np.ndarray]:
    """``(amplitudes, times)`` sorted by time, with coincident impulses summed and zero ones dropped."""
    A, t = np.asarray(shaper.amplitudes, dtype=float), np.asarray(shaper.times, dtype=float)
    order = np.argsort(t, kind="stable")
    A, t = A[order], t[order]
    out_A, out_t = [], []
    for a, s in zip(A, t):
        if out_t and s - out_t[-1] <= MERGE_TOL:
            out_A[-1] += a
        elif a != 0.0:
            out_A.append(a)
            out_t.append(s)
    return np.asarray(out_A), np.asarray(out_t) - out_t[0]


def pad_to(A: np.ndarray, t: np.ndarray, impulses: int) -> jflex.Shaper:
    """``impulses`` impulses: the shaper's own, and pads at the midpoints of the longest gaps."""
    if A.size > impulses:
        raise ValueError(f"tuning.shaper.impulses = {impulses} is fewer than the start shaper's {A.size} impulses")
    pads = impulses - A.size
    A = list(A * (1.0 - PAD_AMPLITUDE * pads))
    t = list(t)
    for _ in range(pads):
        if len(t) == 1:
            A.append(PAD_AMPLITUDE)
            t.append(t[0] + 0.01)  # a lone impulse: the pad 10 ms after it
            continue
        i = int(np.argmax(np.diff(t)))
        A.insert(i + 1, PAD_AMPLITUDE)
        t.insert(i + 1, 0.5 * (t[i] + t[i + 1]))
    return jflex.Shaper(jnp.asarray(A), jnp.asarray(t))


def initial_shaper(init: str, design: jflex.Design, n_modes: int, impulses: int, max_duration: float,
                   model=None, cfg: jflex.Config | dict | None = None) -> jflex.Shaper:
    """The start of the tuned shaper: ``init = "modes"`` (ZVD/ZV on the ``n_modes`` lowest
    closed-loop modes of ``design``, convolved), ``"config"`` (the config ``cfg``'s ``[shaper]``)
    or a shaper file's path, padded to ``impulses``."""
    if init == "modes":
        shaper = jflex.convolve(*_modes_shapers(design, n_modes, impulses, max_duration, model))
    elif init == "config":
        shaper = jflex.shaper_from_config(cfg, horizon=False)
    else:
        shaper = jflex.shaper_from_file(init, f"tuning.shaper.init = '{init}'")
    return pad_to(*merged(shaper), impulses)


def shaper_params(shaper: jflex.Shaper, max_duration: float) -> dict:
    """The parameters ``{"shaper_logits", "shaper_gaps"}`` of a shaper with increasing times
    shorter than ``max_duration`` (s): the inverse of `params_shaper`."""
    A, t = np.asarray(shaper.amplitudes, dtype=float), np.asarray(shaper.times, dtype=float)
    gaps = np.diff(t)
    if np.any(A <= 0) or np.any(gaps <= 0):
        raise ValueError("the start shaper needs positive amplitudes and strictly increasing times")
    slack = max_duration - t[-1]
    if slack <= 0:
        raise ValueError(f"tuning.shaper.max_duration = {max_duration} s (absent: tuning.t_final) is not longer "
                         f"than the start shaper ({t[-1]:.6g} s)")
    return {"shaper_logits": jnp.asarray(np.log(A)), "shaper_gaps": jnp.asarray(np.log(np.append(gaps, slack)))}


def params_shaper(params: dict, max_duration: float) -> jflex.Shaper:
    """The `jflex.Shaper` of the parameters (traceable; every value of them a valid shaper
    shorter than ``max_duration``)."""
    A = jnp.exp(params["shaper_logits"] - jnp.max(params["shaper_logits"]))
    w = jnp.exp(params["shaper_gaps"] - jnp.max(params["shaper_gaps"]))
    gaps = max_duration * (w / jnp.sum(w))[:-1]
    return jflex.Shaper(A / jnp.sum(A), jnp.concatenate([jnp.zeros(1), jnp.cumsum(gaps)]))
