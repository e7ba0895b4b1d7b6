"""The closed-loop cases: the paper's four of Table IV, the config's own shaper, or a file's.

``unshaped`` is full-state feedback to the unit step; ``k``-mode shaping runs the observer with
the step convolved with ZVD shapers on the ``k`` lowest closed-loop modes (docs/paper-notes.md).
``tuned`` runs the observer with the config's ``[shaper]`` (as ``jflex tune`` writes it), and a
shaper file (from ``jflex shaper``) with that shaper, whatever the design.
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import NamedTuple

import numpy as np

from ._config import shaper_from_config
from ._sections import as_config
from ..synthesis._design import Design, mode_shapers
from ..io._input_files import read_text
from ..plant._linear import LinearModel
from ..simulation._reference import Reference, step_reference
from ..shaping import Shaper, checked_shaper, convolve, pad_shaper, zvd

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


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(data, where: str) -> tuple[list, list]:
    """``(amplitudes, times)`` of a shaper file's JSON, refused unless both are lists of JSON
    numbers (a string ``"0.5"`` or a boolean ``true`` is not one)."""
    if not isinstance(data, dict) or "amplitudes" not in data or "times" not in data:
        raise ValueError(f"{where} is not a shaper file: JSON with 'amplitudes' and 'times' is expected")
    for key in ("amplitudes", "times"):
        v = data[key]
        if not isinstance(v, list) or not all(map(_is_number, v)):
            bad = next(x for x in v if not _is_number(x)) if isinstance(v, list) else v
            raise ValueError(f"{where}: '{key}' holds {json.dumps(bad)}: a list of JSON numbers is expected "
                             f"(not strings or booleans)")
    return data["amplitudes"], data["times"]


def shaper_from_file(path, where: str | None = None, horizon: float | None = None,
                     horizon_key: str = "simulation.t_final") -> Shaper:
    """A shaper from a ``jflex shaper`` JSON file (``amplitudes``, ``times``: JSON numbers);
    ``where`` names it in errors (default: as a case). With ``horizon`` (s, the run's, named
    ``horizon_key``), an impulse at or beyond it is refused: it would never act."""
    where = where or f"case '{path}'"
    if not os.path.lexists(path):
        known = f" (or one of {', '.join(CASES)})" if where.startswith("case") else ""
        raise ValueError(f"{where}: no such shaper file{known}")
    text = read_text(path, where)       # a regular UTF-8 file (a FIFO is refused, not read)
    try:
        data = json.loads(text)
    except ValueError:        # json.JSONDecodeError
        raise ValueError(f"{where} is not a shaper file: JSON with 'amplitudes' and 'times' is expected") from None
    shaper = checked_shaper(*_numbers(data, where), where)
    if horizon is not None:
        check_horizon(shaper, horizon, where, horizon_key)
    return shaper


def check_horizon(shaper: Shaper, horizon: float, where: str, key: str) -> None:
    """Refuse a shaper with an impulse (of non-zero amplitude) at or beyond the run's horizon
    ``horizon`` (s, the config key ``key``): the rollout ends before it acts."""
    A, t = np.asarray(shaper.amplitudes), np.asarray(shaper.times)
    last = float(t[A > 0].max())
    if last >= horizon:
        raise ValueError(f"{where}: an impulse at t = {last:.6g} s is at or beyond the horizon {key} = "
                         f"{horizon:g} s, so it never acts; shorten the shaper or raise {key}")


def parse_case(case: str | Case, cfg=None) -> Case:
    """A `Case` from a name of `CASES`, ``tuned`` (the ``[shaper]`` of ``cfg``) or the path of a
    shaper ``.json`` file (read once here; with ``cfg``, an impulse at or beyond its
    ``simulation.t_final`` is refused, as `jflex.resolve_config` refuses one of ``[shaper]``)."""
    if isinstance(case, Case):
        return case
    if case in CASES:
        return Case(case, CASES[case], None)
    if case == TUNED:
        # checked against the horizon when the config was resolved: an experiment may run another
        shaper = None if cfg is None else shaper_from_config(cfg, horizon=False)
        if shaper is None:
            raise ValueError("case 'tuned' needs a config with a [shaper] section (amplitudes, times), "
                             "as jflex tune --write-config FILE.toml writes it")
        return Case(TUNED, None, shaper)
    if str(case).endswith(".json"):
        horizon = None if cfg is None else float(as_config(cfg).simulation.t_final)
        return Case(str(case), None, shaper_from_file(case, horizon=horizon))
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
