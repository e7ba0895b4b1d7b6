"""The exported C controller compiled with the system compiler, loaded with ctypes, and run in
jflex's own digital loop: `loop_metrics` replaces the controller of `jflex.simulation._sampled_rollout` at
its samples by calls into the compiled code (the plant between samples, the delay and the hold
stay jflex's), so its results compare with `jflex.simulate` of the same config."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import io_callback

import jflex
import jflex.simulation._sampled_rollout as sampled
from jflex.synthesis._sampling import quantise

WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def compilers() -> list[str]:
    return [c for c in ("gcc", "clang", "cc") if shutil.which(c)]


def build(folder, prefix: str, extra=(), compiler: str | None = None):
    """``folder/prefix.c`` compiled into a shared library (warnings are errors): its path."""
    cc = compiler or compilers()[0]
    lib = folder / f"lib{prefix}_{cc}.so"
    subprocess.run([cc, *WARNINGS, *extra, "-O2", "-shared", "-fPIC", "-o", str(lib), str(folder / f"{prefix}.c"),
                    "-lm"], check=True, capture_output=True, text=True)
    return lib


class Controller:
    """One ``NAME_state`` and the three functions, in double or float."""

    def __init__(self, lib_path, prefix: str):
        self.lib = ctypes.CDLL(str(lib_path))
        self.state = ctypes.create_string_buffer(1 << 16)    # larger than any NAME_state
        self._init, self._move, self._step = (getattr(self.lib, f"{prefix}_{f}") for f in ("init", "move", "step"))
        for f in (self._init, self._move, self._step):
            f.argtypes = [ctypes.c_void_p, ctypes.c_double]
        self._step.restype = ctypes.c_double

    def start(self, x0: float, target: float) -> None:
        self._init(self.state, x0)
        self._move(self.state, target)

    def step(self, x_measured: float) -> float:
        return self._step(self.state, float(x_measured))


def forces(ctrl: Controller, x_measured, move: float) -> np.ndarray:
    ctrl.start(0.0, move)
    return np.array([ctrl.step(x) for x in x_measured])


def _act_by(ctrl: Controller, jitter: bool):
    rng = np.random.default_rng(0)

    def call(yy, s):
        if not s:
            return np.float64(0.0)
        y = float(yy)
        if jitter:          # the measurement moved by one unit in its last place
            y += rng.choice([-1.0, 1.0]) * float(np.spacing(y))
        return np.float64(ctrl.step(y))

    def act(self, x, w, pending, u, k, nu):
        sample = (k % self.m) == 0
        ends = (k >= self.d) & (((k - self.d) % self.m) == 0)
        y = quantise(x[0] + nu, self.resolution)
        out = io_callback(call, jax.ShapeDtypeStruct((), jnp.float64), y, sample, ordered=True)
        return w, jnp.where(sample, out, pending), jnp.where(ends, jnp.where(self.d == 0, out, pending), u)

    return act


def loop_metrics(exp, ctrl: Controller, monkeypatch, save_every: int = 1, jitter: bool = False):
    """`jflex.simulate` of ``exp`` with the compiled controller at the samples: ``(Metrics,
    Trajectory)``; with ``jitter``, each measurement moved by one unit in its last place
    (random signs) before the controller reads it."""
    ctrl.start(0.0, float(exp.reference.move))
    with monkeypatch.context() as m:
        m.setattr(sampled.SampledLoop, "act", _act_by(ctrl, jitter))
        return jflex.simulate(exp, save_every=save_every)
