"""Pinned returns: a short seeded run of the paper's entry gives exactly these numbers.

Refactors and speed work must not change what the algorithm computes. These values were recorded by the code
before the settings/fast-path reshaping, the lean rollout loop and the thread choice; a change that moves them is
a change of behaviour and needs its own justification. They are exact for this machine kind (the float rounding
of the matrix products depends on the CPU's kernels); the thread count must not change them.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

# python -m sb3_cheetah.train --entry HalfCheetah-v5-paper -n 3000 -params learning_starts:1000 --seed 7
#   --eval-freq 1000 --eval-episodes 1 --final-eval-episodes 2   (Monitor rounds returns to 6 significant digits)
# Per CPU kernel family that torch dispatches to (torch.backends.cpu.get_cpu_capability()): AVX2 (the AMD EPYC
# machines) and AVX-512 (the Intel Xeon ones) round the matrix products differently, so each has its own numbers
# (the AVX-512 ones recorded by the code of 020a296 and given unchanged by every later version).
PINNED = {
    "AVX2": ([-987.26093, -987.697176], [[-0.81918], [-598.785613], [-1120.10589]]),
    "AVX512": ([-553.29794, -558.42296], [[-0.81918], [-607.228552], [-547.279468]]),
}


@pytest.mark.slow
@pytest.mark.parametrize("threads", [[], ["num_threads:1"]], ids=["default-threads", "one-thread"])
def test_paper_entry_returns_are_pinned(tmp_path: Path, threads: list[str]) -> None:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", *shlex.split("--algo ddpg --entry HalfCheetah-v5-paper -n 3000")]
    cmd += ["-params", "learning_starts:1000", *threads, "--seed", "7", "--eval-freq", "1000", "--eval-episodes", "1"]
    cmd += ["--final-eval-episodes", "2", "--verbose", "0", "-f", str(tmp_path)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    run = tmp_path / "ddpg" / "HalfCheetah-v5_1"
    capability = torch.backends.cpu.get_cpu_capability()
    assert capability in PINNED, f"no pinned returns recorded for {capability} kernels"
    final, periodic = PINNED[capability]
    assert json.loads((run / "final_eval.json").read_text())["returns"] == final
    assert np.load(run / "evaluations.npz")["results"].tolist() == periodic
