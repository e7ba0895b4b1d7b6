"""The comparison of `benchmarks/bit_identity.py` (the check that a redesign changes no result):
a leaf moved by one ulp, a leaf gone, an array of a checkpoint file are all seen; the run's
timings are not compared."""

import json
from pathlib import Path

import numpy as np

from _benchmarks import benchmark

bit_identity = benchmark("bit_identity")


def _tree(folder: Path, t_s: float, wall_s: float, z: np.ndarray, extra: bool = False) -> dict:
    (folder / "cmd").mkdir(parents=True)
    out = {"metrics": {"t_s": [t_s, 2.0], "settled": [True, True]}, "wall_s": wall_s, "case": "two_mode"}
    if extra:
        out["metrics"]["u_max"] = 3.0
    (folder / "cmd" / "out.json").write_text(json.dumps(out))
    with open(folder / "cmd" / "step-000003", "wb") as fh:      # a checkpoint file: no suffix
        np.savez(fh, z=z)
    return bit_identity.outputs(folder)


def test_equal_trees_compare_equal_and_timings_are_left_out(tmp_path):
    old = _tree(tmp_path / "a", 1.5, 10.0, np.arange(3.0))
    new = _tree(tmp_path / "b", 1.5, 99.0, np.arange(3.0))
    assert set(new) == {"cmd/out.json/metrics/t_s", "cmd/step-000003:z"}
    assert bit_identity.differences(old, new) == []


def test_one_ulp_a_missing_leaf_and_a_checkpoint_array_are_differences(tmp_path):
    old = _tree(tmp_path / "a", 1.5, 10.0, np.arange(3.0), extra=True)
    new = _tree(tmp_path / "b", float(np.nextafter(1.5, 2.0)), 10.0, np.array([0.0, 1.0, 2.0 + 1e-15]))
    diff = bit_identity.differences(old, new)
    assert [d.split(":")[0] for d in diff] == ["cmd/out.json/metrics/u_max", "cmd/out.json/metrics/t_s", "cmd/step-000003"]
    assert "only in the earlier revision" in diff[0]
