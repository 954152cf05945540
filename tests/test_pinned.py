"""Pinned returns: a short seeded run of the paper's entry gives exactly these numbers.

Refactors and speed work must not change what the algorithm computes. These values were recorded by the code
before the settings/fast-path reshaping, the lean rollout loop, the thread choice and the C++ update; a change
that moves them is a change of behaviour and needs its own justification. They are exact per machine kind (the
float rounding of the matrix products depends on the CPU's kernels); neither the thread count (one thread, or the C++
update's two) nor the choice of the C++ or the Python update may change them.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

# python -m sb3_cheetah.train --entry HalfCheetah-v5-paper -n 3000 -params learning_starts:1000 --seed 7
#   --eval-freq 1000 --eval-episodes 1 --final-eval-episodes 2   (Monitor rounds returns to 6 significant digits)
# Per machine kind the project's runs and CI have met: the float rounding of the matrix products depends on which
# kernels MKL and oneDNN pick for the CPU (vector width, cache sizes), and a 3,000-step training run turns a last-bit
# difference into a different cheetah. Two Intel Xeon kinds with the same AVX-512 capability round differently,
# so the kind cannot be told from torch's capability string: the run must give exactly one of these records. The
# first AMD record was made by the code before the reshaping, the two Intel ones by the code of 020a296 (after it,
# the first version run on those machines); a second AMD kind (Zen 3) rounds differently again, and the code that
# made the first AMD record (e50ac46) gives its record there too. Every later version gives each on its machine.
PINNED = {
    "AMD EPYC, 2 cores, AVX2": ([-987.26093, -987.697176], [[-0.81918], [-598.785613], [-1120.10589]]),
    "AMD EPYC, 2 cores, AVX2 (family 25 model 1, 1 MiB L2 a core)": (
        [-595.978667, -593.765343],
        [[-0.81918], [-595.573718], [-594.254294]],
    ),
    "Intel Xeon, 2 cores, AVX-512 (the first kind met)": (
        [-553.29794, -558.42296],
        [[-0.81918], [-607.228552], [-547.279468]],
    ),
    "Intel Xeon, 2 cores, AVX-512 with AMX (family 6 model 167, 2 MiB L2 a core)": (
        [-552.055261, -547.01046],
        [[-0.81918], [-595.506488], [-562.854576]],
    ),
}


def cpu_name() -> str:
    """The CPU's model name and torch's kernel family, for the message when no record matches."""
    lines = Path("/proc/cpuinfo").read_text().splitlines()
    names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    return f"{names[0] if names else 'unknown CPU'} ({torch.backends.cpu.get_cpu_capability()})"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("threads", "native"),
    [([], "1"), (["num_threads:1"], "1"), (["num_threads:2"], "1"), ([], "0")],
    ids=["default-threads", "one-thread", "two-threads", "python-update"],
)
def test_paper_entry_returns_are_pinned(tmp_path: Path, threads: list[str], native: str) -> None:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", *shlex.split("--algo ddpg --entry HalfCheetah-v5-paper -n 3000")]
    cmd += ["-params", "learning_starts:1000", *threads, "--seed", "7", "--eval-freq", "1000", "--eval-episodes", "1"]
    cmd += ["--final-eval-episodes", "2", "--verbose", "0", "-f", str(tmp_path)]
    env = {**os.environ, "SB3_CHEETAH_NATIVE": native}  # "0": the Python update instead of the C++ one
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr
    run = tmp_path / "ddpg" / "HalfCheetah-v5_1"
    got = (
        json.loads((run / "final_eval.json").read_text())["returns"],
        np.load(run / "evaluations.npz")["results"].tolist(),
    )
    kinds = [kind for kind, pinned in PINNED.items() if got == pinned]
    assert kinds, f"returns {got} match no pinned machine kind; this machine: {cpu_name()}"
