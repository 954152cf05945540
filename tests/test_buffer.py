"""FIFO buffer: eviction order, done semantics, sampling support, memory."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from sb3_cheetah.buffers import FIFOReplayBuffer

OBS = spaces.Box(-np.inf, np.inf, (3,), np.float64)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)


def add(buffer: FIFOReplayBuffer, value: float, done: bool = False, truncated: bool = False) -> None:
    obs = np.full((1, 3), value)
    info = {"TimeLimit.truncated": truncated}
    buffer.add(obs, obs + 0.5, np.full((1, 2), 0.1), np.array([value]), np.array([done]), [info])


def test_eviction_order_over_wraparound() -> None:
    buffer = FIFOReplayBuffer(5, OBS, ACT, device="cpu")
    for v in range(8):
        add(buffer, float(v))
    assert buffer.full and buffer.pos == 3
    # 0, 1, 2 were overwritten in arrival order by 5, 6, 7; the next write (pos 3) evicts 3, the oldest left.
    np.testing.assert_array_equal(buffer.observations[:, 0, 0], [5, 6, 7, 3, 4])
    np.testing.assert_array_equal(buffer.rewards[:, 0], [5, 6, 7, 3, 4])
    add(buffer, 8.0)
    np.testing.assert_array_equal(buffer.rewards[:, 0], [5, 6, 7, 8, 4])


def test_float32_storage() -> None:
    buffer = FIFOReplayBuffer(100, OBS, ACT, device="cpu")
    arrays = (buffer.observations, buffer.next_observations, buffer.actions, buffer.rewards)
    assert [a.dtype for a in arrays] == [np.float32] * 4  # float64 MuJoCo observations stored at half the size
    assert buffer.observations.shape == (100, 1, 3) and buffer.actions.shape == (100, 1, 2)


@pytest.mark.parametrize(("timeout_as_terminal", "expected"), [(False, [0.0, 1.0]), (True, [1.0, 1.0])])
def test_truncation_vs_termination(timeout_as_terminal: bool, expected: list[float]) -> None:
    buffer = FIFOReplayBuffer(2, OBS, ACT, device="cpu", timeout_as_terminal=timeout_as_terminal)
    add(buffer, 0.0, done=True, truncated=True)  # time limit at step 1000
    add(buffer, 1.0, done=True, truncated=False)  # a real terminal state
    samples = buffer._get_samples(np.array([0, 1]))
    np.testing.assert_array_equal(samples.dones.numpy().ravel(), expected)


def test_sampling_covers_only_filled_slots() -> None:
    buffer = FIFOReplayBuffer(1000, OBS, ACT, device="cpu")
    for v in range(1, 31):
        add(buffer, float(v))
    np.random.seed(0)
    rewards = buffer.sample(5000).rewards.numpy().ravel()
    assert set(np.unique(rewards)) == set(range(1, 31))  # every filled slot, never an empty (zero) one


def test_too_large_capacity_fails_at_construction() -> None:
    with pytest.raises(MemoryError, match="buffer_size"):
        FIFOReplayBuffer(10**12, OBS, ACT, device="cpu")


def test_rejects_non_positive_size() -> None:
    with pytest.raises(ValueError, match="buffer_size"):
        FIFOReplayBuffer(0, OBS, ACT, device="cpu")
