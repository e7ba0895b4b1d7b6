"""The resolved config, parsed once: `jflex.Config`'s typed sections, its immutability, and
`jflex.config_with`, which changes it only through the validation `resolve_config` runs."""

import dataclasses
import pickle

import numpy as np
import pytest

import jflex


def test_the_sections_hold_the_values_as_resolved():
    cfg = jflex.resolve_config(sets=["simulation.t_final=4", "plant.joint_stiffness=[6, 450.5]",
                                     'controller.friction_compensation="estimate"', "plant.cart_friction=0.3"])
    assert cfg.simulation.t_final == 4 and isinstance(cfg.simulation.t_final, int)    # as written: 4, not 4.0
    assert cfg.plant.joint_stiffness == (6, 450.5) and cfg.plant.beam is None
    assert cfg.controller.friction_compensation == "estimate" and cfg.controller.viscous is None
    assert cfg.lqr.Q == tuple(jflex.DEFAULTS["lqr"]["Q"])
    assert cfg.table("tuning")["steps"] == 150          # a plug-in's table, as resolved
    assert cfg["simulation"]["t_final"] == 4            # read like the dict it came from
    assert jflex.to_toml(cfg) == jflex.to_toml(cfg.to_dict())


def test_a_config_cannot_be_changed_in_place():
    cfg = jflex.resolve_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.simulation.dt = 0.002
    with pytest.raises(AttributeError, match="immutable"):
        cfg.simulation = None
    cfg["lqr"]["R"] = 1.0               # a copy: the config keeps its own
    cfg.to_dict()["lqr"]["R"] = 1.0
    assert cfg.lqr.R == 50.0 and cfg["lqr"]["R"] == 50.0
    assert pickle.loads(pickle.dumps(cfg)) == cfg


def test_config_with_validates_what_it_changes():
    cfg = jflex.resolve_config()
    half = jflex.config_with(cfg, {"simulation": {"dt": 0.0005}})
    assert half.simulation.dt == 0.0005 and cfg.simulation.dt == 0.001
    assert half.to_dict() == jflex.resolve_config(sets=["simulation.dt=0.0005"]).to_dict()
    with pytest.raises(ValueError, match="unknown config key 'simulation.dtt'"):
        jflex.config_with(cfg, {"simulation": {"dtt": 0.1}})
    with pytest.raises(ValueError, match="simulation.dt = -1 is invalid"):
        jflex.config_with(cfg, {"simulation": {"dt": -1}})
    unchecked = jflex.config_with(cfg, {"simulation": {"dt": -1}}, validate=False)
    assert unchecked.simulation.dt == -1


def test_a_hand_made_dict_is_read_as_a_config():
    raw = jflex.config_defaults()
    raw["lqr"]["R"] = 10.0
    K = np.asarray(jflex.design_from_config(raw).K)
    np.testing.assert_array_equal(K, jflex.design_from_config(jflex.resolve_config(sets=["lqr.R=10.0"])).K)
    assert not np.array_equal(K, jflex.design_from_config(jflex.resolve_config()).K)
    assert jflex.as_config(raw).lqr.R == 10.0
