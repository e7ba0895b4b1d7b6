"""The config's ``[simulation]`` section as `SimOptions`, and the default options of a pole."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from collections.abc import Mapping

from ._config import DEFAULTS
from ._sections import SimulationSection, section_record
from ..simulation._options import SimOptions

# the options that no config key sets
RESIDUAL_START_MAX = 5.0   # s: the residual vibration is measured from min(this, t_final / 2)
SMOOTH_SETTLING = {"soft_rate": 10.0, "soft_width": 0.1}


def options_from_config(sim: SimulationSection | Mapping, n_links: int) -> SimOptions:
    """The `SimOptions` of a resolved ``[simulation]`` section (``config.simulation``, or its
    table; validated by `resolve_config`)."""
    if isinstance(sim, Mapping):
        sim = section_record("simulation", sim)
    ang = list(sim.initial_angles) or [0.0] * n_links
    return _options(
        saturation=sim.saturation, noise_std=sim.noise_std,
        noise_key=jax.random.PRNGKey(int(sim.noise_seed)), initial_angles=jnp.asarray(ang, dtype=float),
        bound=sim.bound, settle_x_tol=sim.settle_x_tol,
        settle_theta_tol=np.deg2rad(sim.settle_theta_tol_deg),
        residual_start=min(RESIDUAL_START_MAX, 0.5 * sim.t_final), feedforward=1.0, **SMOOTH_SETTLING)


def default_options(n_links: int, **kw) -> SimOptions:
    """The default ``[simulation]`` options of an ``n_links`` pole, with ``kw`` replacing any
    `SimOptions` field (the residual from `RESIDUAL_START_MAX` whatever the horizon)."""
    base = options_from_config(DEFAULTS["simulation"], n_links)._asdict()
    base["residual_start"] = RESIDUAL_START_MAX
    unknown = sorted(set(kw) - set(base))
    if unknown:
        raise ValueError(f"unknown option '{unknown[0]}' (known: {', '.join(base)})")
    base.update(kw)
    return _options(**base)


def _options(**fields) -> SimOptions:
    return SimOptions(**{k: (v if k == "noise_key" else jnp.asarray(v, dtype=float)) for k, v in fields.items()})
