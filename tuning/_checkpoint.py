"""Atomic checkpoints of an optimisation: the step, the parameters, the optimiser state and the
history, in one ``.npz`` written to a temporary file and renamed into place."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from jflex import atomic_file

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
    with atomic_file(d / FILE) as fh:
        np.savez(fh, meta=np.asarray(meta), **arrays)
    return d / FILE


def load(directory, template, fingerprint: str):
    """``(step, state, history)`` from ``directory``, the state shaped like ``template``;
    ``None`` if there is no checkpoint. A checkpoint of another problem is refused."""
    path = Path(directory) / FILE
    if not path.exists():
        return None
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        if meta["fingerprint"] != fingerprint:
            raise ValueError(f"the checkpoint in '{directory}' belongs to a different tuning run "
                             f"(other config or seed); use another checkpoint folder or do not resume")
        treedef = jax.tree_util.tree_structure(template)
        leaves = [z[f"leaf_{i}"] for i in range(meta["n_leaves"])]
        if len(leaves) != treedef.num_leaves:
            raise ValueError(f"the checkpoint in '{directory}' does not match this optimiser's state")
        state = jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(v) for v in leaves])
        history = {k: z[f"history_{k}"].tolist() for k in meta["history"]}
    return meta["step"], state, history
