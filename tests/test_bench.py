"""The benchmark's contract: its child measurement and its input checks (no timing thresholds here)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sb3_cheetah.bench import child_run


def test_child_run_windows_and_overall_rate_agree() -> None:
    run = child_run("fast", batch_size=32, steps=30, learning_starts=50, warmup=10, chunks=3, threads=1)
    assert len(run["chunks"]) == 3 and all(r > 0 for r in run["chunks"])
    # the overall rate is total steps over total time, i.e. the harmonic mean of the window rates
    assert run["steps_per_s"] == pytest.approx(3 / sum(1 / r for r in run["chunks"]), rel=1e-9)
    assert 100 < run["rss_mib"] < 4096


@pytest.mark.parametrize(("flag", "value"), [("--steps", "0"), ("--warmup", "-1"), ("--threads", "0")])
def test_bad_input_is_one_line_and_exit_2(flag: str, value: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sb3_cheetah.bench", flag, value], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and flag.lstrip("-").replace("-", "_") in lines[0] and value in lines[0]
