"""The paper's four closed-loop cases (Table IV) from a resolved config."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._design import mode_shapers, multi_mode_shaper
from ._reference import step_reference
from ._reference import Reference
from ._simulate import SimOptions, default_options, pad_shaper, rollout_jit

CASES = {"unshaped": 0, "one_mode": 1, "two_mode": 2, "three_mode": 3}


def options_from_config(cfg: dict, n_links: int) -> SimOptions:
    sim = cfg["simulation"]
    ang = sim["initial_angles"] or [0.0] * n_links
    return default_options(
        n_links, saturation=sim["saturation"], noise_std=sim["noise_std"],
        noise_key=jax.random.PRNGKey(int(sim["noise_seed"])), initial_angles=jnp.asarray(ang, dtype=float),
        bound=sim["bound"], settle_x_tol=sim["settle_x_tol"],
        settle_theta_tol=np.deg2rad(sim["settle_theta_tol_deg"]),
        residual_start=min(5.0, 0.5 * sim["t_final"]))


def case_inputs(model, design, cfg: dict, case: str):
    """``(reference, observer)`` of a Table IV case: unshaped = full-state feedback to the
    unit step; k-mode = the observer with the step convolved with ZVD shapers on the k lowest
    closed-loop modes (NOTES.md)."""
    if case not in CASES:
        raise ValueError(f"case '{case}' is unknown: one of {', '.join(CASES)} is accepted")
    k = CASES[case]
    shaper = multi_mode_shaper(mode_shapers(model, design), k) if k else None
    return step_reference(shaper, cfg["simulation"]["move"]), k > 0


def padded(ref: Reference, size: int) -> Reference:
    """The reference with its shaper padded to ``size`` impulses (one compilation for all cases)."""
    return dataclasses.replace(ref, shaper=pad_shaper(ref.shaper, size))


def run_case(plant, model, design, cfg: dict, case: str, save_every: int = 0, pad_to: int = 27):
    ref, obs = case_inputs(model, design, cfg, case)
    ref = padded(ref, max(pad_to, ref.shaper.amplitudes.shape[0]))
    sim = cfg["simulation"]
    opts = options_from_config(cfg, plant.n_links)
    return rollout_jit(plant, design, ref, opts, t_final=float(sim["t_final"]), dt=float(sim["dt"]),
                       observer=jnp.asarray(obs), save_every=save_every)
