"""Did a change move a number? Seeded short runs of this tree and of an earlier commit, on this machine, to the bit.

    python tools/compare_numbers.py REF [--entries HalfCheetah-v5-paper HalfCheetah-v5] [--steps 3000] [--seed 7]
    python tools/compare_numbers.py REF --entries NEW=OLD   # an entry renamed: this tree's NEW against REF's OLD

REF is any git revision (``main``, ``HEAD~1``, a hash). The earlier commit is checked out in a temporary git
worktree and run from there; both versions train each entry with the same seed and command on this machine, and
the final model's every parameter, the periodic evaluations and the final evaluation are compared exactly. Exit 0
when all are equal, 1 when any differs (a behaviour change: say so in the commit), 2 on bad input.

Numbers are compared on one machine only: the float rounding of the matrix products depends on the CPU's kernels,
so two machines may give two different (each reproducible) sets of numbers for the same code.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import torch as th

ROOT = Path(__file__).resolve().parents[1]


def train(code: Path, entry: str, steps: int, seed: int, folder: Path) -> Path:
    """Train ``entry`` with the package found in ``code``; return the run folder."""
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "--algo", "ddpg", "--entry", entry, "-n", str(steps)]
    cmd += ["-params", f"learning_starts:{steps // 3}", "--seed", str(seed), "--eval-freq", str(steps // 3)]
    cmd += ["--eval-episodes", "1", "--final-eval-episodes", "2", "--verbose", "0", "-f", str(folder)]
    env = {**os.environ, "PYTHONPATH": str(code)}
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=folder)
    if result.returncode != 0:
        sys.exit(f"training {entry} with {code} failed:\n{result.stderr[-2000:]}")
    (run,) = (folder / "ddpg").iterdir()
    return run


def numbers(run: Path) -> dict[str, object]:
    """The run's final evaluation, periodic evaluations and final model parameters."""
    (model,) = (p for p in run.glob("*.zip") if p.name != "best_model.zip")  # the zoo's <env id>.zip
    with zipfile.ZipFile(model) as z:
        params = th.load(io.BytesIO(z.read("policy.pth")), map_location="cpu", weights_only=True)
    return {
        "final returns": json.loads((run / "final_eval.json").read_text())["returns"],
        "evaluations": np.load(run / "evaluations.npz")["results"].tolist(),
        "parameters": {k: v.contiguous().numpy() for k, v in params.items()},
    }


def same(a: object, b: object) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and a.tobytes() == b.tobytes()
    return a == b


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ref", help="the earlier git revision to compare with")
    parser.add_argument(
        "--entries", nargs="+", default=["HalfCheetah-v5-paper", "HalfCheetah-v5"], help="NAME or NEW=OLD"
    )
    parser.add_argument("--steps", type=int, default=3000, help="environment steps per run (a third random)")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)
    if args.steps < 3:
        parser.exit(2, f"--steps {args.steps}: must be at least 3\n")
    resolved = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", f"{args.ref}^{{commit}}"],
        capture_output=True,
        text=True,
    )
    if resolved.returncode != 0:
        parser.exit(2, f"ref {args.ref!r}: not a commit of this repository\n")
    with tempfile.TemporaryDirectory(prefix="compare-numbers-") as tmp:
        worktree = Path(tmp) / "ref"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(worktree), resolved.stdout.strip()],
            check=True,
        )
        try:
            differ = False
            for i, entry in enumerate(args.entries):
                runs = {}
                new, _, old = entry.partition("=")
                for name, code, named in (("ref", worktree, old or new), ("tree", ROOT, new)):
                    folder = Path(tmp) / f"{name}-{i}"
                    folder.mkdir()
                    runs[name] = numbers(train(code, named, args.steps, args.seed, folder))
                for key in runs["ref"]:
                    equal = same(runs["ref"][key], runs["tree"][key])
                    differ |= not equal
                    shown = "" if key == "parameters" else f": {runs['ref'][key]} -> {runs['tree'][key]}"
                    print(f"{entry} {key}: {'same' if equal else 'DIFFERENT'}{shown if not equal else ''}")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(worktree)], check=False)
    print(f"{args.ref} and this tree: {'numbers differ' if differ else 'the same numbers'} on this machine")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
