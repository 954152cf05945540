"""Replay, video and plots on a freshly trained tiny run."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.enjoy import main as enjoy_main
from sb3_cheetah.plot import main as plot_main
from sb3_cheetah.plot import smooth


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("enjoy")
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "--algo", "ddpg", "-f", str(tmp / "logs"), "-n", "2000"]
    cmd += ["--entry", "HalfCheetah-v5-paper"]  # one update a step: what is replayed does not depend on the setting
    cmd += shlex.split("-params learning_starts:500 --eval-freq 1000 --eval-episodes 1 --save-freq 1000")
    cmd += shlex.split("--final-eval-episodes 1 --seed 0 --verbose 0")
    subprocess.run(cmd, check=True, capture_output=True, cwd=tmp)
    return tmp / "logs" / "ddpg" / "HalfCheetah-v5_1"


def enjoy(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sb3_cheetah.enjoy", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, **(env or {})})


@pytest.mark.slow
def test_enjoy_returns_equal_independent_evaluation(run: Path, capsys) -> None:
    folder = str(run.parent.parent)
    assert (
        enjoy_main(
            [
                "--algo",
                "ddpg",
                "--env",
                "HalfCheetah-v5",
                "-f",
                folder,
                "--exp-id",
                "1",
                "--no-render",
                "-n",
                "2000",
                "--seed",
                "3",
            ]
        )
        == 0
    )
    printed = [float(x) for x in re.findall(r"Episode \d+: return (-?[\d.]+), length 1000", capsys.readouterr().out)]
    model = PaperDDPG.load(run / "HalfCheetah-v5.zip", device="cpu")
    env = make_vec_env("HalfCheetah-v5", n_envs=1, seed=3)
    returns, _ = evaluate_policy(model, env, n_eval_episodes=2, deterministic=True, return_episode_rewards=True)
    assert len(printed) == 2
    np.testing.assert_allclose(printed, returns, rtol=1e-6, atol=0.05)  # printed with one decimal


@pytest.mark.slow
def test_enjoy_checkpoint_and_best(run: Path) -> None:
    folder = str(run.parent.parent)
    for extra in (["--load-best"], ["--load-checkpoint", "1000"]):
        result = enjoy("-f", folder, "--no-render", "-n", "1000", *extra)
        assert result.returncode == 0, result.stderr
        assert "Mean return" in result.stdout
    result = enjoy("-f", folder, "--no-render", "--load-checkpoint", "1234")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "rl_model_1234_steps.zip" in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize(("name", "frames"), [("cheetah.mp4", 60), ("cheetah.gif", 30)])
def test_record_video_decodes_to_frames(run: Path, tmp_path: Path, name: str, frames: int) -> None:
    video = tmp_path / name
    result = enjoy("-f", str(run.parent.parent), "-n", "60", "--record", str(video), env={"MUJOCO_GL": "egl"})
    assert result.returncode == 0, result.stderr
    decoded = iio.imread(video, index=None) if name.endswith(".gif") else np.stack(list(iio.imiter(video)))
    # MP4 keeps every frame; Pillow's GIF writer merges identical consecutive frames, so a GIF may hold fewer
    assert decoded.shape[1:3] == (480, 480)
    assert decoded.shape[0] == frames if name.endswith(".mp4") else 0.95 * frames <= decoded.shape[0] <= frames
    for frame in decoded[:: max(1, frames // 5)]:
        assert frame[..., :3].std() > 10  # a rendered scene, not a blank frame
    assert not list(tmp_path.glob(".*tmp*"))
    # HalfCheetah renders at 20 fps (dt = 0.05 s): the video plays in real time; the message counts what was written
    assert f"({frames} frames at" in result.stdout
    if name.endswith(".mp4"):
        assert iio.immeta(video, plugin="FFMPEG")["fps"] == 20
    else:
        assert iio.immeta(video, index=0)["duration"] == 100  # ms per frame: every second step, 10 fps


@pytest.mark.slow  # it needs the trained run
def test_bad_gl_backend_is_one_line_exit_2(run: Path, tmp_path: Path) -> None:
    result = enjoy(
        "-f", str(run.parent.parent), "-n", "10", "--record", str(tmp_path / "x.mp4"), env={"MUJOCO_GL": "nonsense"}
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL='nonsense'" in lines[0] and "libegl1" in lines[0]
    assert not (tmp_path / "x.mp4").exists()


def test_enjoy_without_runs_is_one_line_exit_2(tmp_path: Path) -> None:
    result = enjoy("-f", str(tmp_path / "empty"), "--no-render", "--env", "Pendulum-v1")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"error: folder='{tmp_path / 'empty'}' is invalid: no ddpg/Pendulum-v1_<n> run in it (train one first)"
    ]


def test_an_unknown_entry_is_named_with_the_shipped_ones(tmp_path: Path) -> None:
    result = enjoy("-f", str(tmp_path / "empty"), "--no-render", "--entry", "HalfCheetah-v5-1m")  # a typo of -1M
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: entry='HalfCheetah-v5-1m' is invalid: no shipped model of that name (shipped: HalfCheetah-v5, "
        "HalfCheetah-v5-1M, HalfCheetah-v5-crossq, HalfCheetah-v5-crossq-delay3, HalfCheetah-v5-crossq-delay3-wide, "
        "HalfCheetah-v5-layernorm, HalfCheetah-v5-paper)"
    ]


@pytest.mark.slow
def test_plot_data_match_event_files(run: Path, tmp_path: Path) -> None:
    assert plot_main([str(run.parent / "HalfCheetah-v5_*"), "-o", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "curves.json").read_text())
    acc = EventAccumulator(str(next(run.glob("DDPG_*"))))
    acc.Reload()
    for panel, tag in (("reward", "rollout/episode_return"), ("critic_loss", "train/critic_loss")):
        (curve,) = data[panel].values()
        events = acc.Scalars(tag)
        assert curve["steps"] == [float(e.step) for e in events]
        np.testing.assert_allclose(curve["mean"], [e.value for e in events], rtol=1e-6)
        assert (tmp_path / f"{panel}.png").stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize(
    ("entry", "what"),
    [
        ([], "the default (HalfCheetah-v5"),  # the model of HalfCheetah-v5-crossq-delay3-wide (the same file)
        (["--entry", "HalfCheetah-v5-paper"], "the paper's best"),
        (["--entry", "HalfCheetah-v5-crossq"], "the entry HalfCheetah-v5-crossq"),
        (["--entry", "HalfCheetah-v5-crossq-delay3"], "the entry HalfCheetah-v5-crossq-delay3"),
        (["--entry", "HalfCheetah-v5-layernorm"], "the earlier tuned default"),
    ],
)
def test_shipped_model_plays_a_trained_cheetah(tmp_path: Path, entry: list[str], what: str) -> None:
    result = enjoy("-f", str(tmp_path / "no_runs"), "--no-render", "-n", "5000", *entry)
    assert result.returncode == 0, result.stderr
    assert "playing the shipped model" in result.stdout and what in result.stdout  # says which model it plays
    returns = [float(x) for x in re.findall(r"Episode \d: return (-?[\d.]+)", result.stdout)]
    # A trained agent (an untrained one scores about -300 an episode). Over five episodes: one episode alone may
    # go badly (the tuned model's first episode from seed 0 scores 1,043 on one CPU kind, over 2,000 on another).
    assert len(returns) == 5 and np.mean(returns) > 2000


@pytest.mark.slow
@pytest.mark.parametrize(
    ("plug_in", "model_class"),
    [([], "stable_baselines3.DDPG"), (["--gym-packages", "sb3_cheetah.zoo"], "sb3_cheetah.PaperDDPG")],
    ids=["plain-zoo", "plug-in"],
)
def test_the_zoos_enjoy_replays_our_run(run: Path, plug_in: list[str], model_class: str) -> None:
    """The zoo's own ``enjoy``, as the README gives it (no display: ``--no-render``), replays our run folder: with
    SB3's plain DDPG (our zips are in SB3's format) or, with the plug-in, ``PaperDDPG``."""
    cmd = [sys.executable, "-m", "rl_zoo3.enjoy", *shlex.split("--algo ddpg --env HalfCheetah-v5 -f")]
    cmd += [str(run.parent.parent), *plug_in, *shlex.split("--no-render -n 1000 --seed 3")]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "DISPLAY": ""})
    assert result.returncode == 0, result.stderr[-2000:]
    (zoo_return,) = (float(x) for x in re.findall(r"Episode Reward: (-?[\d.]+)", result.stdout))
    # Independently: the same model with the same class, one deterministic episode from the env seeded as the zoo
    # seeds it, in a fresh process as the zoo's is (this test process has trained and played other models: its
    # torch threads and FPU modes differ, and a last-bit difference in one action changes the episode's return).
    module, name = model_class.rsplit(".", 1)
    script = f"""
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from {module} import {name} as Model
model = Model.load({str(run / "HalfCheetah-v5.zip")!r}, device="cpu")
env = make_vec_env("HalfCheetah-v5", n_envs=1, seed=3)
returns, _ = evaluate_policy(model, env, n_eval_episodes=1, deterministic=True, return_episode_rewards=True)
print(type(model).__name__, returns[0])
"""
    independent = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert independent.returncode == 0, independent.stderr[-2000:]
    loaded_as, independent_return = independent.stdout.split()[-2:]
    assert loaded_as == name
    # The zoo prints 2 decimals (0.005) of a sum it accumulates in float32 (a Python float plus the VecEnv's float32
    # reward stays float32 under NumPy 2): 1,000 additions of at most 2**-24 x |sum| (< 1,000) each, < 0.06 in all.
    assert zoo_return == pytest.approx(float(independent_return), abs=0.065)


@pytest.mark.slow
def test_the_zoos_plot_train_draws_our_run(run: Path, tmp_path: Path) -> None:
    """The zoo's ``plot_train`` with the README's flags draws the run's training curve: every training episode's
    step and return (monitor.csv), here over a window of ``-w 1`` episode (its default window of 100 episodes draws
    nothing for a default run's 50; the README gives ``-w 10``). It only shows a window: the figure is read back
    where it would show it."""
    script = f"""
import json, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
def show():
    line, = [l for l in plt.gca().lines if len(l.get_xdata()) > 0]
    print(json.dumps([list(map(float, line.get_xdata())), list(map(float, line.get_ydata()))]))
plt.show = show
sys.argv = ["plot_train", "--algo", "ddpg", "--env", "HalfCheetah-v5", "-f", {str(run.parent.parent)!r}, "-w", "1"]
import runpy
runpy.run_module("rl_zoo3.plots.plot_train", run_name="__main__")
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    x, y = json.loads(result.stdout.strip().splitlines()[-1])
    monitor = np.loadtxt(run / "0.monitor.csv", delimiter=",", skiprows=2)  # r, l, t per training episode
    steps, returns = np.cumsum(monitor[:, 1]), monitor[:, 0]
    assert len(returns) == 2  # 2,000 steps: two 1,000-step episodes
    assert x == pytest.approx(steps) and y == pytest.approx(returns)


@pytest.mark.slow
def test_plot_labels_name_the_settings_that_differ(run: Path, tmp_path: Path) -> None:
    import shutil

    other = tmp_path / "runs" / "HalfCheetah-v5_2"
    shutil.copytree(run, other)
    config = other / "HalfCheetah-v5" / "config.yml"
    config.write_text(config.read_text().replace("gamma: 0.99", "gamma: 0.9"))
    assert plot_main([str(run), str(other), "-o", str(tmp_path / "out"), "--smooth", "3"]) == 0
    data = json.loads((tmp_path / "out" / "curves.json").read_text())
    assert sorted(data["reward"]) == ["gamma=0.9", "gamma=0.99"]
    assert set(data) == {"reward", "evaluation", "actor_loss", "critic_loss"}


def test_smoothing_is_a_trailing_moving_average() -> None:
    assert smooth([1.0, 2.0, 3.0, 4.0], 2) == [1.0, 1.5, 2.5, 3.5]
    assert smooth([1.0, 2.0, 3.0, 4.0], 1) == [1.0, 2.0, 3.0, 4.0]
