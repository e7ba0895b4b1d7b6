"""Robustness sweeps: plants drawn over ranges of plant keys, rolled out in chunks, sharded.

The controller is designed once on the nominal config (or, with ``redesign``, for every sampled
plant by a vectorised Riccati solve). Samples run in fixed-size chunks — one compilation, memory
bounded by the chunk — each chunk's batch sharded over every device JAX sees, and each finished
chunk written atomically to the checkpoint folder so that an interrupted sweep resumes from its
completed chunks without losing or repeating a sample.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import time
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._atomic import atomic_file
from ._closed_loop import CASES, case_inputs, options_from_config, padded
from ._config import observer_poles
from ._design import design, design_from_config, traced_mode_shaper
from ._plant import Plant
from ._reference import step_reference
from ._shaping import Shaper
from ._simulate import rollout

ARRAY_KEYS = ("link_masses", "link_lengths", "joint_stiffness")
SCALAR_KEYS = ("cart_mass", "gravity")
_POSITIVE = ("cart_mass", "link_masses", "link_lengths")
_VARY = re.compile(r"^plant\.([a-z_]+)(?:\[(-?\d+)\])?=([^:]+):([^:]+)$")


class Vary(NamedTuple):
    """One varied plant value: ``key`` as given (``plant.joint_stiffness[1]``), the `Plant`
    ``field`` and element ``index`` (None for a scalar), and the range ``[low, high]``."""

    key: str
    field: str
    index: int | None
    low: float
    high: float


def _bound(text: str, nominal: float, item: str) -> float:
    text = text.strip()
    try:
        if text.endswith("%"):
            return nominal * (1.0 + float(text[:-1]) / 100.0)
        return float(text)
    except ValueError:
        raise ValueError(f"--vary '{item}': '{text}' is not a number (or a percentage like -20%)") from None


def parse_vary(item: str, plant: Plant) -> Vary:
    """Parse ``plant.KEY[i]=LOW:HIGH`` (absolute values, or ``-20%:+20%`` of the nominal value)."""
    m = _VARY.match(item.replace(" ", ""))
    if not m:
        raise ValueError(f"--vary '{item}' is malformed: expected plant.KEY=LOW:HIGH or "
                         f"plant.KEY[i]=LOW:HIGH, e.g. plant.joint_stiffness[1]=400:600")
    field, idx, lo, hi = m.group(1), m.group(2), m.group(3), m.group(4)
    known = SCALAR_KEYS + ARRAY_KEYS
    if field not in known:
        raise ValueError(f"--vary '{item}': unknown plant key '{field}' (one of {', '.join(known)})")
    n = plant.n_links
    if field in ARRAY_KEYS:
        if idx is None:
            raise ValueError(f"--vary '{item}': plant.{field} has {n} elements; address one as plant.{field}[0]")
        index = int(idx)
        if not 0 <= index < n:
            raise ValueError(f"--vary '{item}': index {index} is out of range for plant.{field} "
                             f"(0 … {n - 1} for {n} links)")
        nominal = float(np.asarray(getattr(plant, field))[index])
    else:
        if idx is not None:
            raise ValueError(f"--vary '{item}': plant.{field} is a scalar and takes no index")
        index, nominal = None, float(np.asarray(getattr(plant, field)))
    low, high = _bound(lo, nominal, item), _bound(hi, nominal, item)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise ValueError(f"--vary '{item}': the range must be finite")
    if low > high:
        raise ValueError(f"--vary '{item}': LOW = {low:g} is above HIGH = {high:g}")
    if field in _POSITIVE and low <= 0:
        raise ValueError(f"--vary '{item}': the range reaches {low:g}, but plant.{field} must stay positive")
    if field == "joint_stiffness" and low < 0:
        raise ValueError(f"--vary '{item}': the range reaches {low:g}, but a joint stiffness must be ≥ 0")
    return Vary(item.split("=", 1)[0].strip(), field, index, low, high)


def parse_varies(items, plant: Plant) -> list[Vary]:
    if not items:
        raise ValueError("a sweep needs at least one --vary plant.KEY=LOW:HIGH")
    varies = [parse_vary(it, plant) for it in items]
    seen = [v.key for v in varies]
    dup = next((k for k in seen if seen.count(k) > 1), None)
    if dup:
        raise ValueError(f"--vary {dup} is given twice")
    return varies


def draw(varies: list[Vary], samples: int | None = None, grid: int | None = None, seed: int = 0) -> np.ndarray:
    """``(S, d)`` parameter values: ``samples`` uniform draws (seeded) or a full ``grid`` of
    ``grid`` points per key (``grid^d`` samples, the first key slowest)."""
    lo = np.array([v.low for v in varies])
    hi = np.array([v.high for v in varies])
    if (samples is None) == (grid is None):
        raise ValueError("give exactly one of --samples N or --grid N")
    if samples is not None:
        if samples < 1:
            raise ValueError(f"--samples {samples} is invalid: expected a positive integer")
        return lo + np.random.default_rng(seed).random((samples, len(varies))) * (hi - lo)
    if grid < 1:
        raise ValueError(f"--grid {grid} is invalid: expected a positive integer")
    axes = [np.linspace(a, b, grid) if grid > 1 else np.array([0.5 * (a + b)]) for a, b in zip(lo, hi)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def plants_of(plant: Plant, varies: list[Vary], values) -> Plant:
    """The batched `Plant` of ``values`` (B, d): the nominal plant with the varied entries set."""
    values = jnp.asarray(values)
    B = values.shape[0]
    leaves = {f: jnp.broadcast_to(jnp.asarray(getattr(plant, f)), (B,) + jnp.shape(getattr(plant, f)))
              for f in SCALAR_KEYS + ARRAY_KEYS}
    for j, v in enumerate(varies):
        leaves[v.field] = (leaves[v.field].at[:, v.index].set(values[:, j]) if v.index is not None
                           else values[:, j])
    return plant._replace(**leaves)


def shaper_from_file(path) -> Shaper:
    """A shaper from a ``jflex shaper`` JSON file (``amplitudes``, ``times``)."""
    try:
        data = json.loads(Path(path).read_text())
        A, t = np.asarray(data["amplitudes"], dtype=float), np.asarray(data["times"], dtype=float)
    except FileNotFoundError:
        raise ValueError(f"--case '{path}': no such shaper file (or one of unshaped, one_mode, two_mode, three_mode)") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise ValueError(f"--case '{path}' is not a shaper file: JSON with 'amplitudes' and 'times' is expected") from None
    if A.ndim != 1 or A.shape != t.shape or A.size == 0 or not np.all(np.isfinite(A)) or np.any(t < 0):
        raise ValueError(f"--case '{path}': amplitudes and times must be equal-length lists, times ≥ 0")
    if abs(A.sum() - 1.0) > 1e-6:
        raise ValueError(f"--case '{path}': the amplitudes sum to {A.sum():.6g}, a shaper's sum to 1")
    return Shaper(jnp.asarray(A), jnp.asarray(t))


def metric_names(n_links: int) -> list[str]:
    """The per-sample metric names of a sweep, in `jflex.table4` order."""
    r = range(1, n_links + 1)
    return (["x_max", *[f"theta{i}_max_deg" for i in r], "dx_max", *[f"dtheta{i}_max" for i in r],
             "u_max", "t_s", *[f"residual{i}_deg" for i in r], "settled", "diverged"])


def metric_arrays(m, n_links: int) -> dict:
    """Per-sample metrics under the names of ``jflex reproduce``'s ``table4`` (plus ``t_s``,
    ``residual{i}_deg``, ``settled``, ``diverged``), as jnp arrays of shape (B,)."""
    out = {"x_max": m.q_max[:, 0]}
    out.update({f"theta{i}_max_deg": jnp.degrees(m.q_max[:, i]) for i in range(1, n_links + 1)})
    out["dx_max"] = m.dq_max[:, 0]
    out.update({f"dtheta{i}_max": m.dq_max[:, i] for i in range(1, n_links + 1)})
    out["u_max"] = m.u_max
    out["t_s"] = m.t_settle
    out.update({f"residual{i}_deg": jnp.degrees(m.residual[:, i - 1]) for i in range(1, n_links + 1)})
    out["settled"] = m.settled
    out["diverged"] = m.diverged
    return out


class SweepSetup(NamedTuple):
    plant: Plant
    varies: list
    case: str
    run_chunk: Callable        # values (chunk, d) → dict of (chunk,) arrays
    chunk: int
    fingerprint: str
    compile: Callable          # () → run_chunk bound to the ahead-of-time compiled executable


def _case_reference(cfg: dict, model, d, case: str):
    """``(reference padded to ≥ 27 impulses, observer, n_modes)`` of a named case or a shaper
    file (``n_modes`` None: the shaper does not follow the design)."""
    if case.endswith(".json"):
        ref, observer, n_modes = step_reference(shaper_from_file(case), cfg["simulation"]["move"]), True, None
    else:
        (ref, observer), n_modes = case_inputs(model, d, cfg, case), CASES[case]
    return padded(ref, max(27, ref.shaper.amplitudes.shape[0])), observer, n_modes


def _redesigned(p: Plant, nominal, poles, ref, n_modes: int, move: float):
    """``(design, reference)`` for plant ``p``: the nominal Q, R and observer poles, and the
    ZVD shapers on ``p``'s own closed-loop modes (traceable: vmapped over a chunk)."""
    dp = design(p, nominal.Q, nominal.R, poles)
    if n_modes == 0:
        return dp, ref
    return dp, padded(step_reference(traced_mode_shaper(dp, n_modes), move), ref.shaper.amplitudes.shape[0])


def setup(cfg: dict, varies: list[Vary], case: str, *, redesign: bool = False, chunk: int = 1024) -> SweepSetup:
    """Design on the nominal config and compile-ready chunk function (sharded over devices)."""
    plant, model, d = design_from_config(cfg)
    sim = cfg["simulation"]
    ref, observer, n_modes = _case_reference(cfg, model, d, case)
    opts = options_from_config(cfg, plant.n_links)
    t_final, dt = float(sim["t_final"]), float(sim["dt"])
    poles = jnp.asarray(observer_poles(cfg, 2 * plant.n_dof - 1))
    if redesign and n_modes is None:
        raise ValueError("--redesign needs a named case (the shaper follows each plant's modes), not a shaper file")
    n_dev = jax.device_count()
    chunk = int(-(-max(1, chunk) // n_dev) * n_dev)
    mesh = Mesh(np.array(jax.devices()), ("batch",))
    batch = NamedSharding(mesh, PartitionSpec("batch"))

    def one(p):
        dp, rp = _redesigned(p, d, poles, ref, n_modes, sim["move"]) if redesign else (d, ref)
        return rollout(p, dp, rp, opts, t_final=t_final, dt=dt, observer=observer)[0]

    @jax.jit
    def run_values(values):
        return metric_arrays(jax.vmap(one)(plants_of(plant, varies, values)), plant.n_links)

    def run_chunk(values, fn=run_values):
        values = np.asarray(values, dtype=float)
        arr = jax.make_array_from_callback(values.shape, batch, lambda idx: values[idx])
        out = fn(arr)
        if jax.process_count() > 1:  # pragma: no cover - multi-host
            from jax.experimental import multihost_utils

            out = multihost_utils.process_allgather(out, tiled=True)
        return out

    def compile_chunk():
        spec = jax.ShapeDtypeStruct((chunk, len(varies)), jnp.float64, sharding=batch)
        return functools.partial(run_chunk, fn=run_values.lower(spec).compile())

    key = json.dumps([cfg, [tuple(v) for v in varies], case, redesign, chunk], sort_keys=True, default=str)
    return SweepSetup(plant, varies, case, run_chunk, chunk, hashlib.sha256(key.encode()).hexdigest()[:16],
                      compile_chunk)


def _chunk_path(directory, i: int) -> Path:
    return Path(directory) / f"chunk_{i:06d}.npz"


def _save_chunk(directory, i: int, values: np.ndarray, metrics: dict, fingerprint: str) -> None:
    with atomic_file(_chunk_path(directory, i)) as fh:
        np.savez(fh, fingerprint=np.asarray(fingerprint), values=values, **metrics)


def _load_chunk(directory, i: int, values: np.ndarray, fingerprint: str) -> dict | None:
    path = _chunk_path(directory, i)
    if not path.exists():
        return None
    with np.load(path) as z:
        if str(z["fingerprint"]) != fingerprint or not np.array_equal(z["values"], values):
            raise ValueError(f"the chunks in '{directory}' belong to a different sweep "
                             f"(other config, ranges, seed or chunk size); use another --checkpoint folder")
        return {k: z[k] for k in z.files if k not in ("fingerprint", "values")}


def run(s: SweepSetup, values: np.ndarray, *, checkpoint=None, resume: bool = False,
        progress: bool = True, on_chunk: Callable[[int], None] | None = None) -> tuple[dict, dict]:
    """All samples, chunk by chunk: ``(metrics, timing)``, metrics a dict of (S,) numpy arrays,
    timing ``{"wall_s", "compile_s", "run_s"}`` (s): the chunk function is compiled ahead of
    time, so ``run_s`` is the sweep after compilation (``wall_s`` = both).

    The last chunk is padded (repeating its last sample) to the fixed size and trimmed after.
    With ``checkpoint``, each finished chunk is saved; with ``resume``, saved chunks are loaded
    instead of computed. ``on_chunk(i)`` is called after chunk ``i`` is computed (not loaded).
    """
    if resume and checkpoint is None:
        raise ValueError("--resume needs --checkpoint DIR (the folder of the interrupted sweep)")
    if checkpoint is not None:
        Path(checkpoint).mkdir(parents=True, exist_ok=True)
        if not resume and any(Path(checkpoint).glob("chunk_*.npz")):
            raise ValueError(f"'{checkpoint}' already holds chunks of a sweep: add --resume to continue "
                             f"it, or choose an empty folder")
    S = values.shape[0]
    n_chunks = -(-S // s.chunk)
    parts: list[dict] = []
    t0 = time.perf_counter()
    compiled, compile_s = None, 0.0      # compiled at the first chunk that is not on disk
    bar = _progress(S, progress)
    for i in range(n_chunks):
        v = values[i * s.chunk:(i + 1) * s.chunk]
        size = v.shape[0]
        full = np.concatenate([v, np.repeat(v[-1:], s.chunk - size, axis=0)]) if size < s.chunk else v
        got = _load_chunk(checkpoint, i, full, s.fingerprint) if (checkpoint is not None and resume) else None
        if got is None:
            if compiled is None:
                tc = time.perf_counter()
                compiled = s.compile()
                compile_s = time.perf_counter() - tc
            got = {k: np.asarray(a) for k, a in compiled(full).items()}
            if checkpoint is not None:
                _save_chunk(checkpoint, i, full, got, s.fingerprint)
            if on_chunk is not None:
                on_chunk(i)
        parts.append({k: a[:size] for k, a in got.items()})
        if bar is not None:
            bar.update(size)
    if bar is not None:
        bar.close()
    names = metric_names(s.plant.n_links)
    metrics = {k: np.concatenate([p[k] for p in parts]) for k in names}
    wall = time.perf_counter() - t0
    return metrics, {"wall_s": wall, "compile_s": compile_s, "run_s": wall - compile_s}


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sweep", unit="sample", unit_scale=True, dynamic_ncols=True)


def summarise(varies: list[Vary], values: np.ndarray, metrics: dict) -> dict:
    """Percentiles (over the samples that did not diverge), the worst case of each metric with
    its parameters, and the counts of diverged and unsettled samples."""
    ok = ~metrics["diverged"].astype(bool)
    out: dict = {"samples": int(values.shape[0]), "diverged": int((~ok).sum()),
                 "unsettled": int((~metrics["settled"].astype(bool)).sum()), "metrics": {}, "worst": {}}
    for k, a in metrics.items():
        if k in ("settled", "diverged") or not ok.any():
            continue
        a_ok = a[ok].astype(float)
        p = np.percentile(a_ok, [5, 50, 95])
        out["metrics"][k] = {"min": float(a_ok.min()), "p5": float(p[0]), "p50": float(p[1]),
                             "p95": float(p[2]), "max": float(a_ok.max()), "mean": float(a_ok.mean())}
        i = int(np.flatnonzero(ok)[np.argmax(a_ok)])
        out["worst"][k] = {"value": float(a[i]), "sample": i,
                           "params": {v.key: float(values[i, j]) for j, v in enumerate(varies)}}
    return out


def trajectory(cfg: dict, varies: list[Vary], row, case: str, redesign: bool = False, save_every: int = 10):
    """The saved `Trajectory` of one sample (for the worst-case plot)."""
    from ._simulate import rollout_jit

    plant, model, d = design_from_config(cfg)
    p = jax.tree_util.tree_map(lambda a: a[0], plants_of(plant, varies, np.asarray(row)[None, :]))
    sim = cfg["simulation"]
    ref, observer, n_modes = _case_reference(cfg, model, d, case)
    if redesign:
        d, ref = _redesigned(p, d, observer_poles(cfg, 2 * plant.n_dof - 1), ref, n_modes, sim["move"])
    steps = int(round(sim["t_final"] / sim["dt"]))
    every = max(k for k in range(1, save_every + 1) if steps % k == 0)
    _, tr = rollout_jit(p, d, ref, options_from_config(cfg, plant.n_links), t_final=float(sim["t_final"]),
                        dt=float(sim["dt"]), observer=jnp.asarray(observer), save_every=every)
    return tr
