"""Bit-identical behaviour against an earlier commit: the same commands run by this tree and by
``--rev``'s (its jflex and tuning packages, from git), every numeric leaf of their outputs
compared for exact equality (NaN equal to NaN).

The commands: `jflex reproduce --json` for the paper's config, a damped frictional config and a
5 ms digital config (``design = "discrete"``); the metrics of a 1024-sample sweep; a 20-step
`jflex tune` with its checkpoint (the JSON and every array of the checkpoint's files, .npz
whatever their names). Leaves
that time the run (``wall_s`` …) and the version are left out. Exit 0 when every leaf is equal,
1 with the differing leaves listed.

    python benchmarks/bit_identity.py --rev HEAD~1 [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TIMING = {"wall_s", "compile_s", "run_s", "jflex_version"}
RIG = ["--set", "plant.joint_damping=[0.01, 0.006]", "--set", "plant.cart_friction=0.3",
       "--set", "plant.cart_coulomb=0.2", "--set", "plant.coulomb_velocity=0.01"]
DIGITAL = ["--set", "controller.sample_period=0.005", "--set", 'controller.design="discrete"']
VARY = ["--vary", "plant.joint_stiffness[0]=-20%:+20%", "--vary", "plant.joint_stiffness[1]=-20%:+20%",
        "--vary", "plant.link_masses[0]=-20%:+20%"]


def commands(out: Path) -> dict[str, list[str]]:
    """Name -> the jflex command line whose outputs land under ``out/name``."""
    return {
        "reproduce_paper": ["reproduce", "--json", f"{out}/reproduce_paper/out.json"],
        "reproduce_rig": ["reproduce", *RIG, "--json", f"{out}/reproduce_rig/out.json"],
        "reproduce_digital": ["reproduce", *DIGITAL, "--json", f"{out}/reproduce_digital/out.json"],
        "sweep": ["sweep", *VARY, "--samples", "1024", "--no-progress", "--json", f"{out}/sweep/out.json"],
        "tune": ["tune", "--steps", "20", "--no-progress", "--checkpoint", f"{out}/tune/checkpoint",
                 "--json", f"{out}/tune/out.json"],
    }


def run_tree(packages: Path, out: Path) -> None:
    """Every command of `commands` with ``packages`` (a folder holding jflex/ and tuning/) first
    on the path, run from ``out`` (so that no other tree's packages are found first)."""
    env = dict(os.environ, PYTHONPATH=f"{packages}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    for name, argv in commands(out).items():
        (out / name).mkdir(parents=True, exist_ok=True)
        proc = subprocess.run([sys.executable, "-m", "jflex.cli", *argv], env=env, cwd=out,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"{name} failed under {packages}: {proc.stderr.strip()[-400:]}")


def leaves(tree, path: str = "") -> dict[str, object]:
    """Path -> numeric leaf of a JSON tree (lists of numbers as arrays), timing keys left out."""
    if isinstance(tree, dict):
        return {k: v for key, sub in tree.items() if key not in TIMING for k, v in leaves(sub, f"{path}/{key}").items()}
    if isinstance(tree, list):
        if tree and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in tree):
            return {path: np.asarray(tree, dtype=float)}
        return {k: v for i, sub in enumerate(tree) for k, v in leaves(sub, f"{path}[{i}]").items()}
    if isinstance(tree, (int, float)) and not isinstance(tree, bool):
        return {path: np.asarray(tree, dtype=float)}
    return {}


def outputs(out: Path) -> dict[str, object]:
    """Every numeric leaf under ``out``: the JSON files' and the arrays of the .npz files."""
    found = {}
    for f in sorted(out.rglob("*")):
        rel = str(f.relative_to(out))
        if f.suffix == ".json":
            found.update({rel + k: v for k, v in leaves(json.loads(f.read_text())).items()})
        elif f.is_file() and f.read_bytes()[:2] == b"PK":      # an .npz (checkpoint files too)
            with np.load(f, allow_pickle=False) as z:
                found.update({f"{rel}:{k}": np.asarray(z[k]) for k in z.files})
    return found


def differences(old: dict, new: dict) -> list[str]:
    """The leaves that differ, are missing from ``new`` or are new (NaN equals NaN)."""
    diff = [f"{k}: only in the earlier revision" for k in sorted(set(old) - set(new))]
    for k in sorted(set(old) & set(new)):
        a, b = old[k], new[k]
        if a.shape != b.shape or not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
            diff.append(f"{k}: {np.ravel(a)[:4]} against {np.ravel(b)[:4]}")
    return diff


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD~1", help="the earlier commit (default HEAD~1)")
    ap.add_argument("--json", help="write the comparison here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "tree").mkdir()
        subprocess.run(f"git -C {ROOT} archive {args.rev} jflex tuning | tar -x -C {tmp / 'tree'}",
                       shell=True, check=True)
        run_tree(tmp / "tree", tmp / "old")
        run_tree(ROOT, tmp / "new")
        old, new = outputs(tmp / "old"), outputs(tmp / "new")
    diff = differences(old, new)
    per_command = {name: sum(k.startswith(name + "/") for k in new) for name in commands(Path("."))}
    summary = {"rev": args.rev, "leaves": len(new), "per_command": per_command, "compared": len(set(old) & set(new)),
               "new_leaves": sorted(set(new) - set(old)), "differences": diff}
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
    print(f"{summary['compared']} leaves compared against {args.rev}: {len(diff)} differ"
          + (f", {len(summary['new_leaves'])} new" if summary["new_leaves"] else ""))
    for line in diff[:40]:
        print("  " + line)
    return 1 if diff else 0


if __name__ == "__main__":
    raise SystemExit(main())
