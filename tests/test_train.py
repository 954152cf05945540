"""The training CLI end to end: zoo layout, TensorBoard tags, validation, interrupt + resume, determinism."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

from sb3_cheetah import shipping
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.train import main

QUICK = ["--eval-freq", "1000", "--eval-episodes", "1", "--final-eval-episodes", "2", "--verbose", "0"]


def train_cli(tmp: Path, *args: str, **kwargs) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "--algo", "ddpg", "-f", str(tmp / "logs"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp, **kwargs)


def events(run: Path) -> EventAccumulator:
    """TensorBoard's reader over the run's event folder (a resumed run adds a second file to it)."""
    (folder,) = run.glob("DDPG_*")
    acc = EventAccumulator(str(folder))
    acc.Reload()
    return acc


@pytest.mark.slow
def test_default_command_writes_zoo_layout_and_tensorboard(tmp_path: Path) -> None:
    result = train_cli(tmp_path, "-n", "2500", "-params", "learning_starts:1000", "--seed", "0", *QUICK)
    assert result.returncode == 0, result.stderr
    run = tmp_path / "logs" / "ddpg" / "HalfCheetah-v5_1"
    for name in ("HalfCheetah-v5.zip", "best_model.zip", "evaluations.npz", "final_eval.json", "0.monitor.csv"):
        assert (run / name).is_file(), name
    config = yaml.safe_load((run / "HalfCheetah-v5" / "config.yml").read_text())
    # The default entry is the crossq search's trial 24 (the third round's candidate), every key explicit in
    # config.yml: CrossQ's update (no target networks, a batch-renormalised 512-512 critic, Adam β1 0.5), the actor
    # on every third update with a pre-tanh penalty.
    policy = config["policy_kwargs"]
    assert policy["net_arch"] == {"pi": [400, 300], "qf": [512, 512]} and policy["layer_norm"] == "none"
    assert policy["batch_norm"] is True and policy["pre_tanh_penalty"] == 1e-3
    assert policy["optimizer_kwargs"] == {"betas": [0.5, 0.999]} and config["target_networks"] is False
    sigma = {"sigma_max": 0.052461683612986525, "sigma_min": 0.0, "decay_period": 50_000, "mean": 0.0}
    assert config["noise"] == {"type": "adaptive-gaussian", **sigma}
    assert (config["buffer_size"], config["batch_size"], config["learning_starts"]) == (50_000, 256, 1000)
    assert config["gradient_steps"] == 1 and config["policy_delay"] == 3
    assert config["replay_buffer_kwargs"] == {"timeout_as_terminal": False}
    assert config["n_timesteps"] == 2500 and config["optimizer"] == "adam"
    assert (config["learning_rate"], config["critic_learning_rate"]) == (0.001, None)
    # What the entry leaves out is the constructor's default, written out.
    assert config["optimize_memory_usage"] is False and config["num_threads"] is None
    args = yaml.safe_load((run / "HalfCheetah-v5" / "args.yml").read_text())
    assert args["seed"] == 0 and args["env"] == "HalfCheetah-v5"

    acc = events(run)
    scalars = set(acc.Tags()["scalars"])
    expected = {
        "rollout/ep_rew_mean",
        "rollout/episode_return",
        "train/actor_loss",
        "train/critic_loss",
        "train/q_mean",
        "noise/sigma",
        "eval/mean_reward",
        "time/fps",
        "eval/final_mean_reward",
    }
    assert expected <= scalars
    assert [e.step for e in acc.Scalars("rollout/episode_return")] == [1000, 2000]  # env steps, one per episode
    assert [e.step for e in acc.Scalars("eval/mean_reward")] == [1000, 2000]
    assert [e.step for e in acc.Scalars("train/critic_loss")] == [2000]  # first episode end after learning starts
    final = json.loads((run / "final_eval.json").read_text())
    assert acc.Scalars("eval/final_mean_reward")[0].value == pytest.approx(final["mean_return"], rel=1e-5)
    assert final["num_timesteps"] == 2500 and len(final["returns"]) == 2
    split = final["time_split_s"]  # its parts add up to the training's wall time; each was spent
    assert sum(split.values()) == pytest.approx(final["wall_time_s"], rel=1e-9)
    assert split["updates"] > 0 and split["evaluations"] > 0 and split["rest"] > 0
    hparams = plugin_data_pb2.HParamsPluginData.FromString(
        acc.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    ).session_start_info.hparams
    assert hparams["batch_size"].number_value == 256 and hparams["noise.type"].string_value == "adaptive-gaussian"
    evaluations = np.load(run / "evaluations.npz")
    np.testing.assert_array_equal(evaluations["timesteps"], [1000, 2000])
    assert "Final return" in result.stdout and "tensorboard --logdir" in result.stdout


def write(tmp: Path, name: str, text: str) -> str:
    (tmp / name).write_text(text)
    return str(tmp / name)


BAD_INPUTS = [
    (["-params", "buffer_size:0"], "buffer_size=0 is invalid: must be greater than or equal to 1"),
    (["-params", "batch_size:60000"], "batch_size=60000 is invalid: must be <= buffer_size (50000)"),
    (["-params", "learning_starts:60000"], "learning_starts=60000"),
    (["-params", "tau:0"], "tau=0 is invalid: must be greater than 0"),
    (["-params", "tau:1.5"], "tau=1.5"),
    (["-params", "gamma:1.2"], "gamma=1.2 is invalid: must be less than or equal to 1"),
    (["-params", "buffer_size:1.0e+4"], "buffer_size=10000.0 is invalid: must be a valid integer"),
    (["-params", "noise:{type: gaussian, sigma: -0.1}"], "noise.sigma=-0.1 is invalid: must be greater than or equal"),
    (["-params", "noise:{type: gaussian, sigma: [0.1, -1]}"], "noise.sigma[1]=-1 is invalid"),
    (
        ["-params", "noise:{type: gaussian, mu: 0.1}"],
        "noise.mu=0.1 is not a known setting: allowed keys are mean, sigma",
    ),
    (["-params", "noise:{type: adaptive-gaussian, sigma_max: 0.1, sigma_min: 0.3}"], "noise.sigma_min=0.3"),
    (["-params", "noise:{type: adaptive-gaussian, decay_period: 0}"], "noise.decay_period=0"),
    (["-params", "noise:{type: laplace}"], "noise.type='laplace' is invalid: must be one of ornstein-uhlenbeck, "),
    (["-params", "noise:{sigma: 0.1}"], "noise.type is missing"),
    (["-params", "noise_type:normal"], "noise_std is missing: noise_type and noise_std go together"),
    (["-params", "optimizer:adamax"], "optimizer='adamax' is invalid: must be 'adam', 'rmsprop' or 'sgd'"),
    (["-params", "learning_rate:lin_x"], "learning_rate='lin_x' is invalid: must be a number > 0 or 'lin_<number>'"),
    (["-params", "train_freq:[1, epoch]"], "train_freq[1]='epoch' is invalid: must be 'step' or 'episode'"),
    (["-params", "gradient_steps:0"], "gradient_steps=0 is invalid: must be greater than or equal to 1 or -1"),
    (["-params", "batch_size:big"], "batch_size='big' is invalid: must be a valid integer"),
    (["-params", "fast:1"], "fast=1 is invalid: must be a valid boolean"),
    (["-params", "lerning_rate:0.1"], "lerning_rate=0.1 is not a known setting: allowed keys are n_timesteps"),
    (
        ["-params", "policy_kwargs:{nett: [64]}"],
        "policy_kwargs.nett=[64] is not a known setting: allowed keys are net_",
    ),
    (["-params", "policy_kwargs:{net_arch: [64, 0]}"], "policy_kwargs.net_arch[1]=0 is invalid"),
    (["-params", "policy_kwargs:{net_arch: {pi: [64]}}"], "policy_kwargs.net_arch={'pi': [64]} is invalid"),
    (["-params", "policy_kwargs:dict(net_arch=[64])"], "policy_kwargs="),
    (
        ["-params", "policy_kwargs:{layer_norm: actor}"],
        "policy_kwargs.layer_norm='actor' is invalid: must be 'none', 'critic' or 'both'",
    ),
    (["--env", "HalfCheetah-v9"], "env='HalfCheetah-v9'"),
    (["-conf", "missing.yml"], "conf_file="),
    (["-conf", "{tmp}/bad.yml"], "not YAML"),
    (["-n", "0"], "n_timesteps=0"),
    (["--entry", "HalfCheetah-v5-1m"], "entry='HalfCheetah-v5-1m' is invalid"),
    (["--eval-episodes", "0"], "eval_episodes=0"),
    (["--device", "tpu"], "device='tpu'"),
    # Settings that pass the per-key checks but could not be built:
    (
        ["-params", "policy_kwargs:{optimizer_kwargs: {momentum: 0.9}}"],
        "policy_kwargs.optimizer_kwargs.momentum=0.9 is invalid: adam takes",
    ),
    (["-params", "optimizer:sgd", "policy_kwargs:{optimizer_kwargs: {betas: [0.9, 0.99]}}"], "optimizer_kwargs.betas="),
    (
        ["-params", "optimizer:sgd", "policy_kwargs:{optimizer_kwargs: {nesterov: true}}"],
        "could not be built: ValueError: Nesterov",
    ),
    (["-params", "buffer_size:100000000000"], "buffer_size=100000000000 with policy_kwargs.net_arch="),
    (
        ["-params", "noise:{type: gaussian, sigma: [0.1, 0.2]}"],
        "noise.sigma=[0.1, 0.2] is invalid: a number or a list of 6",
    ),
    (["-params", "noise:{type: ornstein-uhlenbeck, mean: [0, 0, 0, 0, 0, 0, 0]}"], "noise.mean="),
    (["-params", "policy_kwargs:{net_arch: [100000000, 100000000]}"], "net_arch=[100000000, 100000000] is invalid"),
    (["-params", "policy_kwargs:{net_arch: {pi: [64], qf: [1000000, 100000]}}"], "is invalid: needs"),
    # The zoo's keys that name Python objects: refused, not silently dropped.
    (["-params", "frame_stack:4"], "frame_stack=4 is not supported: frame stacking is for image"),
    (
        ["-params", "env_wrapper:gymnasium.wrappers.ClipAction"],
        "env_wrapper='gymnasium.wrappers.ClipAction' is not",
    ),
    (["-params", "callback:rl_zoo3.callbacks.SaveVecNormalizeCallback"], "callback='rl_zoo3.callbacks.SaveVecNorma"),
]


@pytest.mark.parametrize(("argv", "needle"), BAD_INPUTS, ids=[needle for _, needle in BAD_INPUTS])
def test_bad_input_one_line_exit_2_no_folder(tmp_path: Path, capsys, argv: list[str], needle: str) -> None:
    write(tmp_path, "bad.yml", "HalfCheetah-v5: {n_timesteps: [1, 2\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit) as exit_info:
        main(["--algo", "ddpg", "-f", str(tmp_path / "logs"), *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert not (tmp_path / "logs").exists()


def test_bad_input_as_a_user_sees_it(tmp_path: Path) -> None:
    result = train_cli(tmp_path, "-params", "gamma:-1")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == ["error: gamma=-1 is invalid: must be greater than or equal to 0"]
    assert not (tmp_path / "logs").exists()


@pytest.mark.slow
def test_sigterm_then_resume(tmp_path: Path) -> None:
    noise = "noise:{type: adaptive-gaussian, sigma_max: 0.4, sigma_min: 0.0, decay_period: 4000}"
    args = ["--entry", "HalfCheetah-v5-paper", "-n", "4000", "-params", "learning_starts:500", noise]  # 1 update/step
    args += ["--save-freq", "1000", "--seed", "2", *QUICK]
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "--algo", "ddpg", "-f", str(tmp_path / "logs"), *args]
    run = tmp_path / "logs" / "ddpg" / "HalfCheetah-v5_1"
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (run / "rl_model_2000_steps.zip").exists() and time.time() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Resume with: python -m sb3_cheetah.train" in err and f"--resume {run}" in err
    assert not (run / "HalfCheetah-v5.zip").exists()  # interrupted: no final model, only checkpoints
    checkpoints = sorted(run.glob("rl_model_*_steps.zip"), key=os.path.getmtime)
    interrupted = PaperDDPG.load(checkpoints[-1], device="cpu")
    assert 2000 <= interrupted.num_timesteps < 4000
    assert not list(run.glob(".*tmp*"))  # no temporary files left

    result = train_cli(tmp_path, "--resume", str(run), *QUICK)
    assert result.returncode == 0, result.stderr
    final = PaperDDPG.load(run / "HalfCheetah-v5.zip", device="cpu")
    assert final.num_timesteps == 4000
    starts = (run / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()  # the code version of each start
    assert len(starts) == 2 and "--resume" not in starts[0] and f"--resume {run}" in starts[1]
    assert all(line.split("\t")[0] == shipping.code_version() for line in starts)
    assert final.action_noise.t == 4000  # type: ignore[union-attr]
    sigma = events(run).Scalars("noise/sigma")
    steps = [e.step for e in sigma]
    # points on both sides of the interruption (a resumed run starts a new episode at its checkpoint step)
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert steps[0] < interrupted.num_timesteps < steps[-1]
    for e in sigma:  # σ continues from the right t across the interruption: eq. (9) at every logged step
        assert e.value == pytest.approx(0.4 * (1 - min(1.0, e.step / 4000)), abs=1e-6)


@pytest.mark.slow
def test_same_seed_same_returns(tmp_path: Path) -> None:
    returns = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        result = train_cli(tmp_path / name, "-n", "1200", "-params", "learning_starts:700", "--seed", "5", *QUICK)
        assert result.returncode == 0, result.stderr
        run = tmp_path / name / "logs" / "ddpg" / "HalfCheetah-v5_1"
        returns.append(
            (
                json.loads((run / "final_eval.json").read_text())["returns"],
                np.load(run / "evaluations.npz")["results"].tolist(),
            )
        )
    assert returns[0] == returns[1]


@pytest.mark.slow
def test_optimize_gives_the_sampled_learning_rate_to_both_networks(tmp_path: Path, monkeypatch) -> None:
    rates: list[tuple[float, float]] = []
    setup_model = PaperDDPG._setup_model

    def record(self: PaperDDPG) -> None:
        setup_model(self)
        rates.append((self.actor.optimizer.param_groups[0]["lr"], self.critic.optimizer.param_groups[0]["lr"]))

    monkeypatch.setattr(PaperDDPG, "_setup_model", record)
    argv = [
        "--algo",
        "ddpg",
        "--env",
        "Pendulum-v1",
        "-f",
        str(tmp_path / "logs"),
        "-optimize",
        "--n-trials",
        "1",
        "-n",
        "300",
        "-params",
        "learning_starts:100",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--sampler",
        "random",
        "--seed",
        "3",
        "--storage",
        f"sqlite:///{tmp_path / 'study.db'}",
        "--study-name",
        "lr",
    ]
    main(argv)
    import optuna

    sampled = optuna.load_study(study_name="lr", storage=f"sqlite:///{tmp_path / 'study.db'}").trials[0].params
    trial_rates = rates[-1]
    assert trial_rates[0] == pytest.approx(sampled["learning_rate"]) and trial_rates[1] == trial_rates[0]
    assert sampled["learning_rate"] != 1e-3  # not the entry's rate by chance
