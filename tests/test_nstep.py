"""n-step returns: SB3's own n-step samples from the FIFO buffer, the formula's values on a hand-made buffer, the
fast sampler equal to the buffer's samples, and both updates training with them."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.buffers import FIFOReplayBuffer
from sb3_cheetah.fast import BufferSampler

GAMMA = 0.9
OBS = spaces.Box(-np.inf, np.inf, (1,), np.float64)
ACT = spaces.Box(-1.0, 1.0, (1,), np.float32)


def fill(buffer: FIFOReplayBuffer | NStepReplayBuffer, kinds: list[tuple[bool, bool]]) -> None:
    """One transition per entry of ``kinds`` (done, truncated): observation = step, reward = step + 1."""
    for step, (done, truncated) in enumerate(kinds):
        obs = np.array([[float(step)]])
        buffer.add(
            obs,
            obs + 0.5,
            np.zeros((1, 1)),
            np.array([step + 1.0]),
            np.array([done]),
            [{"TimeLimit.truncated": truncated}],
        )


def test_n_step_samples_stop_at_episode_ends_and_at_the_newest_step() -> None:
    # slots: running, running, truncated (bootstraps), running, terminal, running, running (the newest)
    kinds = [(False, False), (False, False), (True, True), (False, False), (True, False)] + [(False, False)] * 2
    buffer = FIFOReplayBuffer(10, OBS, ACT, "cpu", n_steps=3, gamma=GAMMA)
    fill(buffer, kinds)
    samples = buffer._get_samples(np.arange(7))
    g = GAMMA
    # (return, done of the window's last step, bootstrap discount γ^m, last step = next observation - 0.5)
    expected = [
        (1 + 2 * g + 3 * g**2, 0, g**3, 2),  # three steps, the third a truncation: bootstraps from it
        (2 + 3 * g, 0, g**2, 2),  # stops at the truncation
        (3, 0, g, 2),
        (4 + 5 * g, 1, g**2, 4),  # stops at the terminal step: no bootstrap (done 1)
        (5, 1, g, 4),
        (6 + 7 * g, 0, g**2, 6),  # stops at the newest stored step
        (7, 0, g, 6),
    ]
    assert samples.discounts is not None
    np.testing.assert_allclose(samples.rewards[:, 0].numpy(), [e[0] for e in expected], rtol=1e-6)
    np.testing.assert_array_equal(samples.dones[:, 0].numpy(), [e[1] for e in expected])
    np.testing.assert_allclose(samples.discounts[:, 0].numpy(), [e[2] for e in expected], rtol=1e-6)
    np.testing.assert_array_equal(samples.next_observations[:, 0].numpy(), [e[3] + 0.5 for e in expected])


def test_the_fifo_buffer_samples_what_sb3s_n_step_buffer_samples() -> None:
    rng = np.random.default_rng(0)
    kinds = [(bool(d), bool(d and t)) for d, t in zip(rng.random(37) < 0.15, rng.random(37) < 0.5, strict=True)]
    ours = FIFOReplayBuffer(16, OBS, ACT, "cpu", n_steps=4, gamma=GAMMA)  # 37 steps into 16 slots: wrapped
    theirs = NStepReplayBuffer(16, OBS, ACT, "cpu", n_steps=4, gamma=GAMMA)
    fill(ours, kinds)
    fill(theirs, kinds)
    assert ours.full and ours.pos == theirs.pos == 37 % 16
    a, b = ours._get_samples(np.arange(16)), theirs._get_samples(np.arange(16))
    for field in ("observations", "actions", "next_observations", "dones", "rewards", "discounts"):
        np.testing.assert_array_equal(getattr(a, field).numpy(), getattr(b, field).numpy().astype(np.float32))


def test_the_fast_sampler_gives_the_buffers_n_step_samples_with_the_discount_folded_in() -> None:
    rng = np.random.default_rng(1)
    kinds = [(bool(d), bool(d and t)) for d, t in zip(rng.random(60) < 0.1, rng.random(60) < 0.5, strict=True)]
    buffer = FIFOReplayBuffer(50, OBS, ACT, "cpu", n_steps=3, gamma=GAMMA)
    fill(buffer, kinds)
    batch = BufferSampler(seed=0, device=th.device("cpu")).sample(buffer, 2000)
    slots = batch.observations[:, 0].long().numpy() % 50  # 60 steps into 50 slots: step 50 is in slot 0
    assert len(set(slots)) == 50  # every filled slot
    theirs = buffer._get_samples(slots)
    assert theirs.discounts is not None
    np.testing.assert_array_equal(batch.rewards.numpy(), theirs.rewards.numpy())
    np.testing.assert_array_equal(batch.next_observations.numpy(), theirs.next_observations.numpy())
    # the update runs with γ = 1 on these: (1 - d) γ^m Q', SB3's TD3.train's product
    np.testing.assert_array_equal(batch.not_done.numpy(), ((1 - theirs.dones) * theirs.discounts).numpy())


def test_the_option_is_off_by_default_and_refused_where_it_cannot_work() -> None:
    model = PaperDDPG(env=gym.make("Pendulum-v1"), device="cpu", learning_starts=50, batch_size=8, seed=0)
    assert model.n_steps == 1 and model.replay_buffer.n_steps == 1  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="n_steps=0"):
        PaperDDPG(env=gym.make("Pendulum-v1"), n_steps=0)
    with pytest.raises(ValueError, match="n_steps=3"):
        PaperDDPG(env=gym.make("Pendulum-v1"), n_steps=3, optimize_memory_usage=True, device="cpu")


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_training_with_n_step_returns_runs_on_both_updates(fast: bool) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored" would say the option was lost
        model = PaperDDPG(
            env=gym.make("Pendulum-v1"), n_steps=3, fast=fast, learning_starts=100, batch_size=16, seed=0, device="cpu"
        )
    model.learn(300)
    assert model.replay_buffer.n_steps == 3 and model.replay_buffer.gamma == model.gamma  # type: ignore[attr-defined]
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


def test_the_fast_sampler_keeps_each_window_in_its_own_environment() -> None:
    buffer = FIFOReplayBuffer(2 * 20, OBS, ACT, "cpu", n_envs=2, n_steps=3, gamma=GAMMA)  # 20 slots per env
    for step in range(12):
        obs = np.array([[float(step)], [100.0 + step]])  # env 1's steps are 100 on
        infos = [{"TimeLimit.truncated": False}] * 2
        buffer.add(obs, obs + 0.5, np.zeros((2, 1)), obs[:, 0] + 1.0, np.array([False, False]), infos)
    batch = BufferSampler(seed=0, device=th.device("cpu")).sample(buffer, 500)
    columns = (batch.observations, batch.rewards, batch.next_observations, batch.not_done)
    for o, r, nxt, nd in zip(*(t[:, 0].tolist() for t in columns), strict=True):
        step, env = int(o) % 100, int(o) // 100
        m = min(3, 12 - step)  # stops at the newest stored step (11)
        assert r == pytest.approx(sum(GAMMA**k * (o + k + 1) for k in range(m)), rel=1e-6)
        assert nxt == o + m - 1 + 0.5 and nd == pytest.approx(GAMMA**m, rel=1e-6)
        assert int(nxt) // 100 == env
