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
