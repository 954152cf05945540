"""The lean rollout loop (``sb3_cheetah.rollout``) against SB3's ``collect_rollouts``: same transitions, same
numbers, same callback contract; SB3's loop wherever the lean one does not apply."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback, StopTrainingOnMaxEpisodes
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_cheetah import GaussianNoise, OrnsteinUhlenbeckNoise, PaperDDPG, rollout

# Pendulum's episodes end by time limit after 200 steps: 700 steps hold three truncations and a partial episode.
STEPS = 700


class SB3Loop(PaperDDPG):
    """PaperDDPG with SB3's own ``collect_rollouts`` (the reference)."""

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> Any:
        return OffPolicyAlgorithm.collect_rollouts(self, *args, **kwargs)


def pendulum(normalize: bool) -> Any:
    env = make_vec_env("Pendulum-v1", n_envs=1, seed=3)
    return VecNormalize(env) if normalize else env


def trained(cls: type[PaperDDPG], normalize: bool, **kwargs: Any) -> PaperDDPG:
    settings: dict[str, Any] = dict(
        learning_starts=250, batch_size=16, buffer_size=500, seed=5, policy_kwargs={"net_arch": [16, 16]}
    )
    settings.update(kwargs)
    return cls("MlpPolicy", pendulum(normalize), **settings).learn(STEPS)


@pytest.mark.parametrize(
    "normalize, kwargs",
    [
        (False, {"action_noise": OrnsteinUhlenbeckNoise(sigma=0.1)}),
        (False, {"action_noise": GaussianNoise(sigma=0.2), "replay_buffer_kwargs": {"timeout_as_terminal": True}}),
        (True, {"action_noise": GaussianNoise(sigma=0.2)}),
        (False, {"optimize_memory_usage": True, "replay_buffer_kwargs": {"timeout_as_terminal": True}}),
    ],
    ids=["ou", "timeout-terminal", "vecnormalize", "optimize-memory"],
)
def test_lean_loop_stores_and_learns_exactly_what_sb3s_loop_does(normalize: bool, kwargs: dict) -> None:
    lean, reference = trained(PaperDDPG, normalize, **kwargs), trained(SB3Loop, normalize, **kwargs)
    a, b = lean.replay_buffer, reference.replay_buffer
    assert a is not None and b is not None
    names = ["observations", "actions", "rewards", "dones", "timeouts"]
    for name in names + ([] if a.optimize_memory_usage else ["next_observations"]):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.pos, a.full) == (b.pos, b.full) == (STEPS - 500, True)
    for p, q in zip(lean.policy.parameters(), reference.policy.parameters(), strict=True):
        assert p.data.equal(q.data)
    np.testing.assert_array_equal(lean._last_obs, reference._last_obs)  # type: ignore[arg-type]
    np.testing.assert_array_equal(lean._last_original_obs, reference._last_original_obs)  # type: ignore[arg-type]
    assert lean._episode_num == reference._episode_num == 3
    assert [e["r"] for e in lean.ep_info_buffer] == [e["r"] for e in reference.ep_info_buffer]
    assert lean.num_timesteps == reference.num_timesteps == STEPS


def test_an_episode_end_stores_the_terminal_observation_and_the_time_limit() -> None:
    model = trained(PaperDDPG, False, buffer_size=1000)
    buffer = model.replay_buffer
    assert buffer is not None
    # Step 200 ends the first episode: its next observation is the last one of that episode, the following
    # transition starts from the reset observation, which is not the stored next observation.
    assert buffer.timeouts[199, 0] == 1 and buffer.dones[199, 0] == 1 and buffer.timeouts[:199].sum() == 0
    assert not np.array_equal(buffer.next_observations[199], buffer.observations[200])
    np.testing.assert_array_equal(buffer.next_observations[198], buffer.observations[199])


class Recorder(BaseCallback):
    """Counts SB3's callback events, keeps the locals it was given, stops at ``stop_at`` steps."""

    def __init__(self, stop_at: int | None = None) -> None:
        super().__init__()
        self.stop_at, self.events = stop_at, {"rollout_start": 0, "step": 0, "rollout_end": 0}
        self.seen_dones = 0

    def _on_rollout_start(self) -> None:
        self.events["rollout_start"] += 1

    def _on_step(self) -> bool:
        self.events["step"] += 1
        for key in ("actions", "buffer_actions", "new_obs", "rewards", "dones", "infos"):
            assert key in self.locals, key
        assert self.locals["new_obs"].shape == (1, 3) and self.locals["actions"].shape == (1, 1)
        self.seen_dones += int(self.locals["dones"][0])
        return self.stop_at is None or self.num_timesteps < self.stop_at

    def _on_rollout_end(self) -> None:
        self.events["rollout_end"] += 1


def test_callbacks_see_every_step_with_sb3s_locals() -> None:
    recorder = Recorder()
    PaperDDPG("MlpPolicy", pendulum(False), learning_starts=100, batch_size=8, seed=0).learn(450, callback=recorder)
    assert recorder.events == {"rollout_start": 450, "step": 450, "rollout_end": 450}  # train_freq 1: one step each
    assert recorder.seen_dones == 2


def test_a_callback_that_returns_false_stops_training_at_that_step() -> None:
    recorder = Recorder(stop_at=137)
    model = PaperDDPG("MlpPolicy", pendulum(False), learning_starts=100, batch_size=8, seed=0)
    model.learn(1000, callback=recorder)
    assert model.num_timesteps == 137 and recorder.events["step"] == 137
    assert recorder.events["rollout_end"] == 136  # the stopped rollout does not end


@pytest.mark.parametrize("cls", [PaperDDPG, SB3Loop])
def test_sb3s_stop_on_max_episodes_callback(cls: type[PaperDDPG]) -> None:
    model = cls("MlpPolicy", pendulum(False), learning_starts=100, batch_size=8, seed=0)
    model.learn(5000, callback=StopTrainingOnMaxEpisodes(max_episodes=2))
    # It stops in on_step of the second episode's last step, before that episode is counted (SB3's order).
    assert model.num_timesteps == 400 and model._episode_num == 1


def test_two_envs_take_sb3s_loop_and_still_train(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    original = rollout.collect_steps
    monkeypatch.setattr("sb3_cheetah.algorithm.collect_steps", lambda *a, **k: calls.append(1) or original(*a, **k))
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = PaperDDPG("MlpPolicy", env, learning_starts=100, batch_size=8, seed=0).learn(300)
    assert calls == [] and model.num_timesteps == 300
    single = PaperDDPG("MlpPolicy", pendulum(False), learning_starts=100, batch_size=8, seed=0).learn(10)
    assert len(calls) == 10 and single.num_timesteps == 10


def test_dummy_step_returns_what_dummy_vec_env_returns() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        envs = [DummyVecEnv([lambda: gym.make("Pendulum-v1", max_episode_steps=5)]) for _ in range(2)]
    for env in envs:
        env.seed(11)
        env.reset()
    action = np.array([[0.5]], dtype=np.float32)
    for _ in range(7):  # past one auto-reset
        got, want = rollout.dummy_step(envs[0], action), envs[1].step(action)
        for x, y in zip(got[:3], want[:3], strict=True):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype and x.shape == y.shape
        assert got[3][0].keys() == want[3][0].keys()
        for key in ("TimeLimit.truncated", "terminal_observation"):
            np.testing.assert_array_equal(got[3][0].get(key), want[3][0].get(key))
