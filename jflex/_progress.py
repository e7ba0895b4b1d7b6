"""What long runs share: a progress bar and the fingerprint that ties a checkpoint to its run."""

from __future__ import annotations

import hashlib
import json


def fingerprint(*parts) -> str:
    """A short hash of JSON-able ``parts`` (a config, the run's settings): a checkpoint saved
    under one fingerprint is refused by a run with another."""
    key = json.dumps(list(parts), sort_keys=True, default=str)
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def progress(total: int, desc: str, unit: str, enabled: bool = True, initial: int = 0):
    """A tqdm progress bar (None when disabled; drawn only when stderr is a terminal); ``update(k)``
    it as work completes."""
    if not enabled:
        return None
    from tqdm.auto import tqdm

    # disable=None: drawn on a terminal only, so a log or a pipe gets the results, not the bar
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, unit_scale=unit == "sample",
                dynamic_ncols=True, disable=None)
