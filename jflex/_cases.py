"""The closed-loop cases: the paper's four of Table IV, the config's own shaper, or a file's.

``unshaped`` is full-state feedback to the unit step; ``k``-mode shaping runs the observer with
the step convolved with ZVD shapers on the ``k`` lowest closed-loop modes (docs/paper-notes.md).
``tuned`` runs the observer with the config's ``[shaper]`` (as ``jflex tune`` writes it), and a
shaper file (from ``jflex shaper``) with that shaper, whatever the design.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._config import shaper_from_config
from ._design import Design, mode_shapers
from ._linear import LinearModel
from ._reference import Reference, step_reference
from .shaping import Shaper, checked_shaper, convolve, pad_shaper, zvd

CASES = {"unshaped": 0, "one_mode": 1, "two_mode": 2, "three_mode": 3}
"""The named cases and how many closed-loop modes each shapes."""

TUNED = "tuned"
"""The case of the config's ``[shaper]`` section."""

# every named case is padded to the 3³ impulses of the three-mode convolution, so that all of
# them share one compilation
PAD_IMPULSES = 3 ** 3


class Case(NamedTuple):
    """A parsed case: its ``name`` (a `CASES` key or the shaper file's path), ``n_modes``
    (None for a file: its shaper does not follow the design) and the file's ``shaper``."""

    name: str
    n_modes: int | None
    shaper: Shaper | None

    @property
    def observer(self) -> bool:
        """The observer runs in every case but the unshaped one (full-state feedback)."""
        return self.n_modes != 0


def shaper_from_file(path, where: str | None = None) -> Shaper:
    """A shaper from a ``jflex shaper`` JSON file (``amplitudes``, ``times``); ``where`` names
    it in errors (default: as a case)."""
    where = where or f"case '{path}'"
    try:
        data = json.loads(Path(path).read_text())
        A, t = np.asarray(data["amplitudes"], dtype=float), np.asarray(data["times"], dtype=float)
    except FileNotFoundError:
        known = f" (or one of {', '.join(CASES)})" if where.startswith("case") else ""
        raise ValueError(f"{where}: no such shaper file{known}") from None
    except (OSError, UnicodeDecodeError):
        raise ValueError(f"{where}: the shaper file cannot be read") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise ValueError(f"{where} is not a shaper file: JSON with 'amplitudes' and 'times' is expected") from None
    return checked_shaper(A, t, where)


def parse_case(case: str | Case, cfg: dict | None = None) -> Case:
    """A `Case` from a name of `CASES`, ``tuned`` (the ``[shaper]`` of ``cfg``) or the path of a
    shaper ``.json`` file (read once here)."""
    if isinstance(case, Case):
        return case
    if case in CASES:
        return Case(case, CASES[case], None)
    if case == TUNED:
        shaper = None if cfg is None else shaper_from_config(cfg)
        if shaper is None:
            raise ValueError("case 'tuned' needs a config with a [shaper] section (amplitudes, times), "
                             "as jflex tune --write-config FILE.toml writes it")
        return Case(TUNED, None, shaper)
    if str(case).endswith(".json"):
        return Case(str(case), None, shaper_from_file(case))
    raise ValueError(f"case '{case}' is unknown: one of {', '.join(CASES)}, {TUNED} or a shaper .json file "
                     f"is accepted")


def padded(ref: Reference, size: int = PAD_IMPULSES) -> Reference:
    """The reference with its shaper padded to at least ``size`` impulses."""
    return dataclasses.replace(ref, shaper=pad_shaper(ref.shaper, max(size, ref.shaper.amplitudes.shape[0])))


def case_inputs(design: Design, case: str | Case, move=1.0, model: LinearModel | None = None, modes=None):
    """``(reference, observer)`` of a case for ``design``: the shaped step of ``move`` (m), padded
    to `PAD_IMPULSES`, and whether the observer runs. ``modes`` ``(ω_n, ζ)``: the closed-loop
    modes to shape (default: those of ``design``'s continuous loop)."""
    c = parse_case(case)
    if c.shaper is not None:
        return padded(step_reference(c.shaper, move)), c.observer
    if not c.n_modes:
        return padded(step_reference(None, move)), c.observer
    if modes is None:
        shapers = mode_shapers(design, None, model)      # every mode, eagerly
    else:
        shapers = [zvd(w, z) for w, z in zip(*modes)]
    if c.n_modes > len(shapers):
        raise ValueError(f"{c.n_modes}-mode shaping asked, but the closed loop has only {len(shapers)} "
                         f"oscillatory modes")
    return padded(step_reference(convolve(*shapers[:c.n_modes]), move)), c.observer
