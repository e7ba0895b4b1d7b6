"""The config's ``[controller]`` section made into the controller's parts: the digital controller
(`jflex.Sampling`, None for the continuous one) and the friction compensation
(`jflex.Compensation`, None for none), and the section's checks."""

from __future__ import annotations

from ..schema import choice, number
from ..simulation._compensation import MODES, Compensation, compensation
from ..synthesis._sampling import Sampling, check_controller, sampling
from ._sections import Config, as_config


def sampling_from_config(cfg) -> Sampling | None:
    """The config's digital controller, None for the continuous one (``sample_period = 0``)."""
    c = as_config(cfg).controller
    if float(c.sample_period) == 0:
        return None
    return sampling(c.sample_period, c.delay, c.encoder_resolution, c.design)


def compensation_from_config(cfg, plant) -> Compensation | None:
    """The friction compensation of a resolved config's ``[controller]`` on the design's ``plant``
    (its beliefs default to the plant's friction values); ``ValueError`` in one line naming the
    key for an unknown mode, a negative or non-finite gain or belief, or a compensation with no
    friction to compensate."""
    ctrl = as_config(cfg).controller
    mode = choice(ctrl.friction_compensation, "controller.friction_compensation", MODES)
    gain = number(ctrl.compensation_gain, "controller.compensation_gain", "a number ≥ 0", lo=0)
    plant_values = {"viscous": plant.cart_friction, "coulomb": plant.cart_coulomb,
                    "coulomb_velocity": plant.coulomb_velocity}
    belief = {}
    for key, from_plant in plant_values.items():
        given = getattr(ctrl, key)
        if given is None:
            belief[key] = 0.0 if from_plant is None else float(from_plant)
        elif key == "coulomb_velocity":
            belief[key] = number(given, f"controller.{key}", "a positive number (m/s)", lo=0, lo_open=True)
        else:
            belief[key] = number(given, f"controller.{key}", f"a number ≥ 0 ({'N·s/m' if key == 'viscous' else 'N'})",
                                 lo=0)
    if mode == "none":
        return None
    if belief["viscous"] == 0 and belief["coulomb"] == 0:
        raise ValueError(f"controller.friction_compensation = \"{mode}\" has no friction to compensate: the plant's "
                         f"cart_friction and cart_coulomb are 0; set controller.viscous or controller.coulomb")
    return compensation(mode, belief["viscous"], belief["coulomb"], belief["coulomb_velocity"], gain)


def check_controller_section(cfg: Config, plant) -> None:
    """``[controller]`` against ``[simulation]`` and the config's ``plant``: the digital
    controller's settings (`jflex.synthesis._sampling.check_controller`), the compensation's
    values, and a period within the horizon."""
    sim, c = cfg.simulation, cfg.controller
    check_controller({"sample_period": c.sample_period, "delay": c.delay, "encoder_resolution": c.encoder_resolution,
                      "design": c.design}, float(sim.dt))
    compensation_from_config(cfg, plant)
    if c.sample_period > sim.t_final:
        raise ValueError(f"controller.sample_period = {c.sample_period!r} is longer than "
                         f"simulation.t_final = {sim.t_final!r}: the controller would never sample")
