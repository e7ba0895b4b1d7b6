"""The identified distribution: read from an identify JSON, drawn in log space, set into plants."""

import json

import numpy as np
import pytest

import jflex
from tuning._problem import identified_plants


def _write(path, values, cov):
    keys = ["plant.joint_stiffness[1]", "plant.cart_coulomb"]
    path.write_text(json.dumps({"keys": keys, "covariance": cov,
                                "parameters": {k: {"value": v} for k, v in zip(keys, values)}}))
    return path


def test_draws_follow_the_fitted_gaussian_in_log_space_and_set_only_the_fitted_values(tmp_path):
    values, std = np.array([440.0, 0.2]), np.array([4.4, 0.004])       # 1 % and 2 %
    cov = np.diag(std**2).tolist()
    dist = jflex.identified_distribution(_write(tmp_path / "id.json", values, cov))
    plant = jflex.plant_from_config(jflex.resolve_config())
    plants = identified_plants(plant, dist, 4000, seed=3)
    k2, fc = np.asarray(plants.joint_stiffness[:, 1]), np.asarray(plants.cart_coulomb)
    np.testing.assert_allclose(np.std(np.log(k2)), 0.01, rtol=0.05)
    np.testing.assert_allclose(np.std(np.log(fc)), 0.02, rtol=0.05)
    np.testing.assert_allclose(np.exp(np.mean(np.log(k2))), 440.0, rtol=1e-3)
    # every other value nominal
    np.testing.assert_array_equal(np.asarray(plants.joint_stiffness[:, 0]), 5.0)
    np.testing.assert_array_equal(np.asarray(plants.link_masses), 0.05)


@pytest.mark.parametrize("cov, why", [([[1.0]], "2×2"), ([[1.0, 0.0], [0.0, float("nan")]], "finite"),
                                       ([[1.0, 2.0], [2.0, 1.0]], "semi-definite")])
def test_a_bad_covariance_is_refused_naming_the_file(tmp_path, cov, why):
    path = _write(tmp_path / "bad.json", [440.0, 0.2], cov)
    with pytest.raises(ValueError, match=why) as e:
        jflex.identified_distribution(path)
    assert "bad.json" in str(e.value)


def test_a_key_listed_twice_an_asymmetric_covariance_and_an_undetermined_value_are_refused(tmp_path):
    keys = ["plant.joint_stiffness[1]", "plant.joint_stiffness[1]"]
    twice = tmp_path / "twice.json"
    twice.write_text(json.dumps({"keys": keys, "covariance": [[1.0, 0.0], [0.0, 1.0]],
                                 "parameters": {keys[0]: {"value": 440.0}}}))
    with pytest.raises(ValueError, match=r"twice.json.*'plant.joint_stiffness\[1\]' is listed twice"):
        jflex.identified_distribution(twice)
    with pytest.raises(ValueError, match=r"asym.json.*not symmetric \(entry \[0\]\[1\] = 0.5, \[1\]\[0\] = 0\)"):
        jflex.identified_distribution(_write(tmp_path / "asym.json", [440.0, 0.2], [[1.0, 0.5], [0.0, 1.0]]))
    null = tmp_path / "null.json"
    keys = ["plant.joint_stiffness[1]", "plant.cart_coulomb"]
    null.write_text(json.dumps({"keys": keys, "covariance": [[1.0, None], [None, None]],
                                "parameters": {keys[0]: {"value": 440.0, "std": 1.0},
                                               keys[1]: {"value": 0.2, "std": None}}}))
    with pytest.raises(ValueError, match=r"null.json.*plant.cart_coulomb was not determined by its fit \(std null\)"):
        jflex.identified_distribution(null)
