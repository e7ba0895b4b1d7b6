"""The time-optimal limit of benchmarks/time_optimal.py against the closed form of the
bang-bang rest-to-rest move of a double integrator."""

import numpy as np
import pytest

from _benchmarks import benchmark

time_optimal = benchmark("time_optimal")


@pytest.mark.parametrize("h", [0.01, 0.002])
def test_double_integrator_is_bang_bang(h):
    # m ẍ = u, |u| ≤ u_max, d metres: T = 2 √(d m / u_max) (accelerate half way, brake)
    m, d, u_max = 2.0, 1.5, 3.0
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0 / m]])
    T, u = time_optimal.minimum_time(A, B, d, u_max, h)
    exact = 2 * np.sqrt(d * m / u_max)
    assert exact <= T + 1e-12 and T <= exact + 2 * h
    x = time_optimal.end_state(A, B, u, h)
    assert abs(x[0] - d) < 1e-9 and abs(x[1]) < 1e-9
    assert np.all(np.abs(u) <= u_max * (1 + 1e-9))


def test_horizon_shorter_than_the_limit_is_infeasible():
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Ad, Bd = time_optimal.zoh(A, B, 0.01)
    target = np.array([1.0, 0.0])
    assert time_optimal.feasible(Ad, Bd, target, 190, 1.0) is None       # 1.9 s < 2 s
    assert time_optimal.feasible(Ad, Bd, target, 200, 1.0) is not None
