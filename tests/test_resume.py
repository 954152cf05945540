"""Interrupt and resume as a user does it: one history for the whole run, paired checkpoints, damaged files."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.checkpoints import buffer_path, checkpoint_steps, model_path

# Pendulum: 200-step episodes, so a 3,000-step run has 15 of them; a checkpoint and an evaluation every 500 steps.
RUN_ARGS = [
    "--env",
    "Pendulum-v1",
    "-n",
    "3000",
    "-params",
    "learning_starts:500",
    "num_threads:1",
    "policy_kwargs:{net_arch: [64, 64]}",  # small networks: the test is of the files, not of the updates
    "--save-freq",
    "500",
    "--eval-freq",
    "500",
    "--eval-episodes",
    "1",
    "--final-eval-episodes",
    "2",
    "--seed",
    "3",
    "--verbose",
    "0",
]


def train(tmp: Path, *args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "-f", str(tmp / "logs"), *args]
    return subprocess.Popen(cmd, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def resume(tmp: Path, run: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "--resume", str(run)]
    return subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=600)


def wait_for(path: Path, timeout: float = 300) -> None:
    deadline = time.time() + timeout
    while not path.exists():
        assert time.time() < deadline, f"{path} never appeared"
        time.sleep(0.05)


def interrupted_run(tmp: Path, at: int = 1500, sig: int = signal.SIGTERM) -> Path:
    run = tmp / "logs" / "ddpg" / "Pendulum-v1_1"
    proc = train(tmp, *RUN_ARGS)
    wait_for(model_path(run, at))
    proc.send_signal(sig)
    proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig
    return run


def monitor_rows(run: Path) -> list[str]:
    return (run / "0.monitor.csv").read_text().splitlines()[2:]


@pytest.mark.slow
def test_resume_continues_monitor_evaluations_tensorboard_and_checkpoints(tmp_path: Path) -> None:
    run = interrupted_run(tmp_path)
    before = monitor_rows(run)
    stopped_at = checkpoint_steps(run)[0]
    result = resume(tmp_path, run)  # the run folder alone: env, overrides, frequencies come from it
    assert result.returncode == 0, result.stderr
    rows = monitor_rows(run)
    # One log for the whole run: the episodes before the interrupt, then the resumed ones (a new episode starts
    # at the checkpoint step, so the one cut by the interrupt is not there).
    kept = [r for r in before if sum(int(x.split(",")[1]) for x in before[: before.index(r) + 1]) <= stopped_at]
    assert rows[: len(kept)] == kept and len(rows) > len(kept)
    assert all(int(r.split(",")[1]) == 200 for r in rows)
    lengths_before = 200 * len(kept)
    assert lengths_before <= stopped_at < lengths_before + 200
    # Evaluations on the original grid, before and after the interrupt, none twice.
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [500, 1000, 1500, 2000, 2500, 3000]
    # Periodic checkpoints go on after the resume (--save-freq remembered).
    assert {2000, 2500} <= set(checkpoint_steps(run))
    # TensorBoard: one step axis, increasing, no step twice.
    (folder,) = run.glob("DDPG_*")
    acc = EventAccumulator(str(folder))
    acc.Reload()
    steps = [e.step for e in acc.Scalars("rollout/episode_return")]
    assert steps == sorted(set(steps)) and steps[0] == 200 and steps[-1] > stopped_at


@pytest.mark.slow
def test_checkpoint_is_model_and_buffer_of_one_step(tmp_path: Path) -> None:
    run = interrupted_run(tmp_path, at=1000, sig=signal.SIGINT)
    steps = checkpoint_steps(run)
    assert steps[:3] == sorted(steps[:3], reverse=True) and 1000 in steps
    for n in steps[:2]:  # the two newest keep their buffers
        model = PaperDDPG.load(model_path(run, n), device="cpu")
        model.load_replay_buffer(buffer_path(run, n))
        assert model.num_timesteps == n
        assert model.replay_buffer.size() == n  # the transition of the step that triggered the save is in it
    assert not buffer_path(run, steps[2]).exists()  # older buffers are dropped
    assert not list(run.glob(".*tmp*"))


@pytest.mark.slow
def test_kill_9_never_leaves_a_model_without_its_buffer(tmp_path: Path) -> None:
    # Killed at moments spread over a checkpoint interval, measured on this machine (the last two bracket the
    # 1,500-step checkpoint's write); four intervals are left to run, so every kill lands mid-run.
    for attempt, fraction in enumerate((0.05, 0.5, 0.97, 1.03)):
        tmp = tmp_path / str(attempt)
        tmp.mkdir()
        run = tmp / "logs" / "ddpg" / "Pendulum-v1_1"
        proc = train(tmp, *RUN_ARGS)
        wait_for(model_path(run, 500))
        start = time.monotonic()
        wait_for(model_path(run, 1000))
        interval = time.monotonic() - start
        time.sleep(fraction * interval)
        proc.kill()
        proc.wait()
        assert proc.returncode == -signal.SIGKILL  # killed, not finished
        newest = checkpoint_steps(run)[0]
        model = PaperDDPG.load(model_path(run, newest), device="cpu")
        model.load_replay_buffer(buffer_path(run, newest))
        assert model.num_timesteps == model.replay_buffer.size() == newest
    # The last one resumed (every kill's resume is the same code): it goes on, and cleans the killed writes.
    result = resume(tmp, run)
    assert result.returncode == 0, result.stderr
    assert not list(run.glob(".*tmp*"))  # partial writes of the killed process are cleaned


@pytest.mark.slow
def test_damaged_newest_checkpoint_falls_back_and_none_intact_is_exit_2(tmp_path: Path) -> None:
    run = interrupted_run(tmp_path)
    newest, older = checkpoint_steps(run)[:2]
    model_path(run, newest).write_bytes(model_path(run, newest).read_bytes()[:100])  # a truncated zip
    result = resume(tmp_path, run)
    assert result.returncode == 0, result.stderr
    damaged = [line for line in result.stderr.splitlines() if "damaged" in line]
    assert len(damaged) == 1 and model_path(run, newest).name in damaged[0]
    assert f"at step {older} of 3000" in result.stdout
    # A truncated replay buffer: the same (the run made unfinished again: a finished run is not resumed).
    (run / "Pendulum-v1.zip").unlink()
    (run / "final_eval.json").unlink()
    newest, older = checkpoint_steps(run)[:2]
    buffer_path(run, newest).write_bytes(buffer_path(run, newest).read_bytes()[:1000])
    result = resume(tmp_path, run)
    assert result.returncode == 0, result.stderr
    assert f"checkpoint {buffer_path(run, newest).name} is damaged" in result.stderr  # the file that is damaged
    assert f"at step {older} of 3000" in result.stdout

    # Every checkpoint damaged (the run unfinished again): one line, exit 2, and the run's logs untouched.
    (run / "Pendulum-v1.zip").unlink()
    (run / "final_eval.json").unlink()
    for n in checkpoint_steps(run):
        model_path(run, n).write_bytes(b"")
    monitor = (run / "0.monitor.csv").read_bytes()
    evaluations = (run / "evaluations.npz").read_bytes()
    result = resume(tmp_path, run)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "all checkpoints are damaged" in errors[0]
    assert "Traceback" not in result.stderr
    assert (run / "0.monitor.csv").read_bytes() == monitor
    assert (run / "evaluations.npz").read_bytes() == evaluations
