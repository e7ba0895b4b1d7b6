"""Where the suite's time goes: each test's wall time beside the time JAX spent tracing,
lowering and compiling for it, and its persistent-cache hits and misses (JAX's monitoring
events). ``JFLEX_COMPILE_PROFILE=PREFIX python -m pytest`` writes ``PREFIX.PID.json`` from each
worker; ``python benchmarks/suite_profile.py PREFIX.*.json`` sums them by file."""

from __future__ import annotations

import collections
import json
import os
import time

import jax.monitoring
import pytest

ENV = "JFLEX_COMPILE_PROFILE"


class CompileProfile:
    """A pytest plug-in: one row per test phase (setup, call), written at the session's end."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.rows: list[dict] = []
        self.now: collections.defaultdict = collections.defaultdict(float)
        jax.monitoring.register_event_duration_secs_listener(self._duration)
        jax.monitoring.register_event_listener(self._event)

    def _duration(self, event: str, seconds: float, **_):
        self.now[event] += seconds

    def _event(self, event: str, **_):
        self.now["count:" + event] += 1

    def _phase(self, nodeid: str):
        self.now.clear()
        t = time.perf_counter()
        yield
        self.rows.append({"id": nodeid, "wall": time.perf_counter() - t, **self.now})

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_setup(self, item):
        yield from self._phase(item.nodeid + "::setup")

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_call(self, item):
        yield from self._phase(item.nodeid)

    def pytest_sessionfinish(self, session):
        with open(f"{self.prefix}.{os.getpid()}.json", "w") as f:
            json.dump(self.rows, f)
