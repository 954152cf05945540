"""The settings schema: YAML keys are the constructors' keywords, defaults are theirs, the zoo's flat keys work."""

from __future__ import annotations

import inspect
import typing
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from rl_zoo3.utils import linear_schedule
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

from sb3_cheetah import GaussianNoise, OrnsteinUhlenbeckNoise, PaperDDPG
from sb3_cheetah import config as cfg

ZOO_RUN_KEYS = {"n_timesteps", "n_envs", "env_kwargs", "noise", "noise_type", "noise_std"}


def entry(name: str = "HalfCheetah-v5-paper") -> dict[str, Any]:
    return cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), name, cfg.DEFAULT_FILE)


def build(config: dict[str, Any]) -> PaperDDPG:
    env = gym.make("Pendulum-v1")
    return PaperDDPG(env=env, device="cpu", **cfg.model_kwargs(config, 1))


def test_every_key_is_a_keyword_of_paperddpg_with_its_default() -> None:
    signature = inspect.signature(PaperDDPG.__init__).parameters
    for name, field in cfg.Entry.model_fields.items():
        if name in ZOO_RUN_KEYS or name in ("replay_buffer_kwargs", "policy_kwargs"):
            continue
        assert name in signature, name
        assert field.default == signature[name].default, name


def test_a_setting_left_out_is_the_constructors_default() -> None:
    from_yaml = build(cfg.resolve({"n_timesteps": 20_000}))
    from_python = PaperDDPG(env=gym.make("Pendulum-v1"), device="cpu")
    for name in ("buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps", "fast"):
        assert getattr(from_yaml, name) == getattr(from_python, name), name
    assert from_yaml.action_noise is None and from_python.action_noise is None
    assert from_yaml.policy.init == from_python.policy.init == "paper"
    assert from_yaml.replay_buffer.timeout_as_terminal is from_python.replay_buffer.timeout_as_terminal is False
    assert from_yaml.critic_learning_rate == from_python.critic_learning_rate == 1e-3


def test_the_paper_entry_states_the_papers_values() -> None:
    config = cfg.resolve(entry())
    # Section 6: buffer 10,000 = random steps (Tables 1, 4), batch 32 (Table 2), rho 0.005 (Table 5), gamma 0.99
    # (6.4), Adam (6.1), OU theta 1 sigma 0.1 (Table 8) with the paper's U[0, 1) increments and dt 1 (4.0.1).
    assert (config["buffer_size"], config["learning_starts"], config["batch_size"]) == (10_000, 10_000, 32)
    assert (config["tau"], config["gamma"], config["optimizer"]) == (0.005, 0.99, "adam")
    assert config["noise"] == {
        "type": "ornstein-uhlenbeck",
        "mean": 0.0,
        "sigma": 0.1,
        "theta": 1.0,
        "dt": 1.0,
        "initial_noise": None,
        "increments": "uniform",
    }
    assert config["policy_kwargs"]["init"] == "paper" and config["policy_kwargs"]["final_layer_bound"] == 3e-3
    assert set(entry()) - {"policy"} <= set(cfg.Entry.model_fields)


def test_zoo_noise_keys_give_sb3s_noises() -> None:
    sb3 = inspect.signature(OrnsteinUhlenbeckActionNoise.__init__).parameters
    ou = build(cfg.resolve(entry(), {"noise_type": "ornstein-uhlenbeck", "noise_std": 0.3})).action_noise
    assert isinstance(ou, OrnsteinUhlenbeckNoise) and ou.increments == "gaussian"
    assert (ou.theta, ou.dt) == (sb3["theta"].default, sb3["dt"].default) == (0.15, 0.01)
    np.testing.assert_array_equal(ou.sigma, [0.3])
    normal = build(cfg.resolve(entry(), {"noise_type": "normal", "noise_std": 0.2})).action_noise
    assert isinstance(normal, GaussianNoise)
    np.testing.assert_array_equal(normal.sigma, [0.2])
    np.testing.assert_array_equal(normal.mean, [0.0])


def test_zoo_noise_keys_in_an_entry_beside_noise_are_refused() -> None:
    with pytest.raises(cfg.ConfigError, match=r"^noise_type='normal' is invalid: give either noise or noise_type$"):
        cfg.resolve({**entry(), "noise_type": "normal", "noise_std": 0.1})


def test_learning_rate_reaches_both_networks_and_buffer_size_the_buffer() -> None:
    model = build(cfg.resolve(entry(), {"learning_rate": 3e-4, "buffer_size": 5000, "batch_size": 64}))
    rates = [model.actor.optimizer.param_groups[0]["lr"], model.critic.optimizer.param_groups[0]["lr"]]
    assert rates == [3e-4, 3e-4]
    assert model.replay_buffer.buffer_size == 5000 and model.batch_size == 64
    model = build(cfg.resolve(entry(), {"learning_rate": 3e-4, "critic_learning_rate": 2e-3}))
    assert [model.actor.optimizer.param_groups[0]["lr"], model.critic.optimizer.param_groups[0]["lr"]] == [3e-4, 2e-3]


def test_lin_schedule_is_the_zoos_linear_schedule() -> None:
    ours, zoo = cfg.schedule("lin_1e-3"), linear_schedule(1e-3)
    assert callable(ours)
    for progress_remaining in (1.0, 0.75, 0.5, 0.1, 0.0):
        assert ours(progress_remaining) == pytest.approx(zoo(progress_remaining), rel=1e-12, abs=1e-18)
    assert ours(0.25) == pytest.approx(2.5e-4)


def test_overrides_update_policy_kwargs_key_by_key_and_replace_noise_whole() -> None:
    config = cfg.resolve(entry(), {"policy_kwargs": {"init": "torch"}, "noise": {"type": "gaussian", "sigma": 0.2}})
    assert config["policy_kwargs"]["net_arch"] == [400, 300] and config["policy_kwargs"]["init"] == "torch"
    assert config["noise"] == {"type": "gaussian", "mean": 0.0, "sigma": 0.2}
    zoo = cfg.resolve(entry(), {"noise_type": "normal", "noise_std": 0.1})  # beats the entry's noise
    assert zoo["noise"] == {"type": "gaussian", "mean": 0.0, "sigma": 0.1}


def test_the_effective_configuration_reads_back_to_itself() -> None:
    for name in (
        "HalfCheetah-v5",
        "HalfCheetah-v5-paper",
        "HalfCheetah-v5-1M",
        "HalfCheetah-v5-1M-cleanrl",
        "HalfCheetah-v5-zoo",
        "Pendulum-v1",
    ):
        config = cfg.resolve(entry(name))
        assert cfg.resolve(config) == config, name  # config.yml, read back by --resume


def test_a_setting_recorded_before_layer_norm_existed_is_the_same_setting() -> None:
    setting = cfg.entry_setting("HalfCheetah-v5-paper")
    assert setting["policy_kwargs"]["layer_norm"] == "none"
    recorded = {**setting, "policy_kwargs": {k: v for k, v in setting["policy_kwargs"].items() if k != "layer_norm"}}
    assert cfg.setting_key(recorded) == cfg.setting_key(setting)
    assert cfg.canonical(recorded) == setting
    with_norm = {**setting, "policy_kwargs": {**setting["policy_kwargs"], "layer_norm": "critic"}}
    assert cfg.setting_key(with_norm) != cfg.setting_key(recorded)


def test_each_choice_has_one_registry_that_the_schema_reads() -> None:
    # The schema's allowed values are the library's own lists (no second copy to drift apart).
    from sb3_cheetah import noise, policies

    assert set(cfg.NOISE_SPECS) == set(noise.NOISE_CLASSES)
    fields = cfg.PolicyKwargs.model_fields
    assert typing.get_args(fields["init"].annotation) == policies.INIT_SCHEMES
    assert typing.get_args(fields["layer_norm"].annotation) == policies.LAYER_NORM_CHOICES
    assert typing.get_args(cfg.OUNoiseSpec.model_fields["increments"].annotation) == noise.INCREMENTS


def test_a_relation_the_constructor_checks_is_refused_by_the_schema_in_the_same_words() -> None:
    # One check, two callers: the YAML is refused before any environment, the constructor in Python.
    entry = {"n_timesteps": 1000, "learning_starts": 100, "batch_size": 64, "buffer_size": 32}
    with pytest.raises(cfg.ConfigError) as from_yaml:
        cfg.resolve(entry)
    with pytest.raises(ValueError) as from_python:
        PaperDDPG("MlpPolicy", gym.make("Pendulum-v1"), batch_size=64, buffer_size=32, device="cpu")
    assert str(from_yaml.value) == "batch_size=64 is invalid: must be <= buffer_size (32)"
    assert str(from_python.value) == "batch_size=64: must be <= buffer_size (32)"


def test_the_memory_check_counts_what_the_buffer_allocates() -> None:
    # The schema's figure for the buffer is the buffer's own: refused with one byte too few, passed with enough.
    from sb3_cheetah.buffers import FIFOReplayBuffer
    from sb3_cheetah.policies import PaperPolicy

    config = cfg.resolve({"n_timesteps": 1000, "learning_starts": 100, "buffer_size": 1000})
    env = gym.make("HalfCheetah-v5")
    buffer = FIFOReplayBuffer(1000, env.observation_space, env.action_space, device="cpu")
    stored = sum(a.nbytes for a in (buffer.observations, buffer.next_observations, buffer.actions))
    stored += sum(a.nbytes for a in (buffer.rewards, buffer.dones, buffer.timeouts))
    needed = PaperPolicy.bytes_needed(17, 6, None) + FIFOReplayBuffer.bytes_needed(1000, 17, 6)
    assert FIFOReplayBuffer.bytes_needed(1000, 17, 6) == stored
    cfg.check_against_env(config, 17, 6, needed)
    with pytest.raises(cfg.ConfigError, match=r"buffer_size=1000 with policy_kwargs\.net_arch=\[400, 300\]"):
        cfg.check_against_env(config, 17, 6, needed - 1)
