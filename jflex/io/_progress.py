"""The progress bar of long runs (sweeps, tuning, robust shaper searches)."""

from __future__ import annotations


def progress(total: int, desc: str, unit: str, enabled: bool = True, initial: int = 0):
    """A tqdm progress bar (None when disabled; drawn only when stderr is a terminal); ``update(k)``
    it as work completes."""
    if not enabled:
        return None
    from tqdm.auto import tqdm

    # disable=None: drawn on a terminal only, so a log or a pipe gets the results, not the bar
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, unit_scale=unit == "sample",
                dynamic_ncols=True, disable=None)
