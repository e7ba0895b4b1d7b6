"""The uncertainty of an identification, as a distribution of plants: the fitted values' Gaussian
in their logarithms (the space the fit ran in), read from a ``jflex identify`` JSON.

`identified_distribution` reads and checks the file; `draw_identified` samples it. Robust design
(``[tuning.robust] distribution = "identified"``) and ``jflex sweep --identified`` draw their
plants so, with every other plant value nominal.
"""

from __future__ import annotations

import json
import os
import re
from typing import NamedTuple

import numpy as np

from ..io._input_files import read_text

_KEY = re.compile(r"^plant\.([a-z_]+)(?:\[(\d+)\])?$")


class Identified(NamedTuple):
    """``keys`` (``plant.joint_stiffness[1]``, …), their `Plant` ``fields`` and ``indices`` (None for
    a scalar), ``mean`` (P,) the fitted values' logarithms and ``cov`` (P, P) their covariance."""

    file: str
    keys: list
    fields: list
    indices: list
    mean: np.ndarray
    cov: np.ndarray


def _bad(path, why: str) -> ValueError:
    return ValueError(f"identified distribution '{path}': {why} (expected the JSON that jflex identify --json writes)")


def identified_distribution(path) -> Identified:
    """Read an identify JSON: ``keys``, ``parameters[key].value`` and ``covariance`` (of the values)."""
    if not os.path.lexists(path):
        raise ValueError(f"identified distribution '{path}' does not exist")
    text = read_text(path, f"identified distribution '{path}'")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise _bad(path, f"cannot be read as JSON ({e.__class__.__name__})") from None
    if not isinstance(data, dict) or not isinstance(data.get("keys"), list) or not data["keys"]:
        raise _bad(path, "no list 'keys'")
    keys = data["keys"]
    twice = [k for i, k in enumerate(keys) if k in keys[:i]]
    if twice:
        raise _bad(path, f"key {twice[0]!r} is listed twice")
    fields, indices = [], []
    for k in keys:
        m = _KEY.match(k) if isinstance(k, str) else None
        if m is None:
            raise _bad(path, f"key {k!r} is not a plant key")
        fields.append(m.group(1))
        indices.append(None if m.group(2) is None else int(m.group(2)))
    params = data.get("parameters")
    for k in keys:
        if isinstance(params, dict) and isinstance(params.get(k), dict) and params[k].get("std", 0) is None:
            raise _bad(path, f"{k} was not determined by its fit (std null), so it has no distribution: fit it "
                             f"from a record that determines it, or leave it out")
    try:
        values = np.array([float(data["parameters"][k]["value"]) for k in keys])
        cov = np.array(data["covariance"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise _bad(path, "no 'parameters' value or 'covariance' for every key") from None
    if cov.shape != (len(keys), len(keys)) or not np.all(np.isfinite(cov)) or not np.all(np.isfinite(values)) \
            or np.any(values <= 0):
        raise _bad(path, f"the covariance must be {len(keys)}×{len(keys)} and finite, every value positive")
    if np.any(np.abs(cov - cov.T) > 1e-9 * max(float(np.max(np.abs(cov))), 1e-300)):
        i, j = np.unravel_index(int(np.argmax(np.abs(cov - cov.T))), cov.shape)
        raise _bad(path, f"the covariance is not symmetric (entry [{i}][{j}] = {cov[i, j]:.6g}, "
                         f"[{j}][{i}] = {cov[j, i]:.6g})")
    log_cov = 0.5 * (cov + cov.T) / np.outer(values, values)
    if np.min(np.linalg.eigvalsh(log_cov)) < -1e-12 * max(1.0, float(np.max(np.abs(log_cov)))):
        raise _bad(path, "the covariance is not positive semi-definite")
    return Identified(str(path), list(keys), fields, indices, np.log(values), log_cov)


def draw_identified(dist: Identified, samples: int, seed: int = 0) -> np.ndarray:
    """``samples`` draws (samples, P) of the fitted values: ``exp`` of the Gaussian in their logarithms."""
    if samples < 1:
        raise ValueError(f"samples = {samples} is invalid: expected a positive integer")
    w, V = np.linalg.eigh(dist.cov)
    root = V * np.sqrt(np.maximum(w, 0.0))
    z = np.random.default_rng(seed).standard_normal((samples, dist.mean.size))
    return np.exp(dist.mean + z @ root.T)


def check_against(dist: Identified, plant) -> None:
    """Refuse keys that the configured plant does not have (an unknown field, an index beyond its
    links, an index on a scalar)."""
    for k, f, i in zip(dist.keys, dist.fields, dist.indices):
        value = getattr(plant, f, None) if f in plant._fields else None
        shape = np.shape(plant.joint_stiffness) if f == "joint_damping" else np.shape(value)
        if f not in plant._fields or (i is None) != (len(shape) == 0) or (i is not None and i >= shape[0]):
            raise ValueError(f"identified distribution '{dist.file}': {k} is not a value of the configured "
                             f"{plant.n_links}-link plant")
