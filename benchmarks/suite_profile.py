"""Where the suite's time goes, by test file: wall time, XLA's compilation, JAX's tracing and
lowering, and the persistent cache's misses and hits, summed over the rows that
``JFLEX_COMPILE_PROFILE=PREFIX python -m pytest`` writes (``tests/_compile_profile.py``).

    JFLEX_COMPILE_PROFILE=/tmp/prof python -m pytest -q
    python benchmarks/suite_profile.py /tmp/prof.*.json [--top 30] [--json FILE]

The compilation of a program a test shares with an earlier one is counted once where the
suite's jit caches (or a shared persistent cache: ``JFLEX_TEST_XLA_CACHE``) give it back, so
with a cache shared by the run the total compile time is the suite's distinct programs'.
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

COMPILE = "/jax/core/compile/backend_compile_duration"
TRACE = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/jaxpr_to_mlir_module_duration")
MISS, HIT = "count:/jax/compilation_cache/cache_misses", "count:/jax/compilation_cache/cache_hits"


def by_file(rows: list[dict]) -> dict[str, dict[str, float]]:
    """The rows' wall, compile, trace (tracing and lowering) seconds, misses, hits and tests,
    summed by test file."""
    out: dict[str, dict[str, float]] = collections.defaultdict(lambda: collections.defaultdict(float))
    for r in rows:
        f = out[r["id"].split("::")[0]]
        f["wall"] += r["wall"]
        f["compile"] += r.get(COMPILE, 0.0)
        f["trace"] += sum(r.get(k, 0.0) for k in TRACE)
        f["misses"] += r.get(MISS, 0)
        f["hits"] += r.get(HIT, 0)
        f["tests"] += not r["id"].endswith("::setup")
    return {k: dict(v) for k, v in out.items()}


def total(files: dict[str, dict[str, float]]) -> dict[str, float]:
    keys = ("wall", "compile", "trace", "misses", "hits", "tests")
    return {k: sum(f.get(k, 0.0) for f in files.values()) for k in keys}


def table(files: dict[str, dict[str, float]], top: int) -> str:
    head = f"{'file':44s} {'tests':>5s} {'wall s':>8s} {'compile s':>9s} {'trace s':>8s} {'misses':>6s} {'hits':>6s}"
    rows = sorted(files.items(), key=lambda kv: -kv[1]["wall"])[:top] + [("all", total(files))]
    return "\n".join([head] + [f"{name[-44:]:44s} {f['tests']:5.0f} {f['wall']:8.1f} {f['compile']:9.1f} "
                               f"{f['trace']:8.1f} {f['misses']:6.0f} {f['hits']:6.0f}" for name, f in rows])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path, help="the PREFIX.PID.json files of one run")
    ap.add_argument("--top", type=int, default=30, help="files to list, slowest first (default 30)")
    ap.add_argument("--json", type=Path, help="write the sums by file and in all here")
    args = ap.parse_args(argv)
    rows = [r for p in args.files for r in json.loads(p.read_text())]
    files = by_file(rows)
    print(table(files, args.top))
    if args.json:
        args.json.write_text(json.dumps({"files": files, "all": total(files)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
