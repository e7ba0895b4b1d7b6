"""Checkpoints of an optimisation: the step, the parameters, the optimiser state and the
history, in one checksummed ``.npz`` written atomically (`jflex.internal.save_checked`)."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from jflex.internal import load_checked, save_checked

FILE = "state.npz"


def save(directory, step: int, state, history: dict, fingerprint: str) -> Path:
    """Write ``(params, opt_state)`` leaves, ``history`` (name → list) and a fingerprint of the
    problem (so that `load` refuses a checkpoint of a different run)."""
    d = Path(directory)
    leaves = jax.tree_util.tree_leaves(state)
    arrays = {f"leaf_{i}": np.asarray(v) for i, v in enumerate(leaves)}
    arrays.update({f"history_{k}": np.asarray(v, dtype=float) for k, v in history.items()})
    meta = json.dumps({"step": step, "fingerprint": fingerprint, "n_leaves": len(leaves),
                       "history": list(history)})
    save_checked(d / FILE, meta=np.asarray(meta), **arrays)
    return d / FILE


def exists(directory) -> bool:
    return (Path(directory) / FILE).exists()


def load(directory, template, fingerprint: str):
    """``(step, state, history)`` from ``directory``, the state shaped like ``template``;
    ``None`` if there is no checkpoint. A checkpoint of another problem, a corrupt or edited
    file, or one whose arrays do not fit this optimiser's state is refused in one line."""
    path = Path(directory) / FILE
    if not path.exists():
        return None
    z = load_checked(path, "tuning checkpoint")
    try:
        meta = json.loads(str(z["meta"]))
        if meta["fingerprint"] != fingerprint:
            raise ValueError(f"tuning checkpoint '{path}' belongs to a different tuning run (other config, "
                             f"seed, start, jflex version or device count); use another folder or do not resume")
        want = jax.tree_util.tree_leaves(template)
        leaves = [z[f"leaf_{i}"] for i in range(meta["n_leaves"])]
        history = {k: z[f"history_{k}"].tolist() for k in meta["history"]}
        step = int(meta["step"])
    except (KeyError, TypeError, json.JSONDecodeError):
        raise ValueError(f"tuning checkpoint '{path}' is incomplete (a key is missing); delete it "
                         f"or use another folder") from None
    if len(leaves) != len(want) or any(np.shape(a) != np.shape(b) for a, b in zip(leaves, want)) or not all(
            len(v) == step for v in history.values()):
        raise ValueError(f"tuning checkpoint '{path}' does not match this optimiser's state; delete it "
                         f"or use another folder")
    treedef = jax.tree_util.tree_structure(template)
    state = jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(v, dtype=np.asarray(w).dtype)
                                                   for v, w in zip(leaves, want)])
    return step, state, history
