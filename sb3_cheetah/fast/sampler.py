"""Uniform minibatches drawn with torch straight from zero-copy views of a replay buffer's numpy arrays."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class Batch(NamedTuple):
    """A minibatch; ``not_done`` is 1 − d of eq. (4) (truncations already folded in by the buffer's mode)."""

    observations: th.Tensor
    actions: th.Tensor
    rewards: th.Tensor
    next_observations: th.Tensor
    not_done: th.Tensor


class BufferSampler:
    """Minibatches from a :class:`~stable_baselines3.common.buffers.ReplayBuffer`, the same transitions SB3's
    ``sample`` would return (d = done · (1 − timeout), SB3's rule), drawn with a seeded torch generator.

    :param seed: seed of the index generator
    :param device: device of the returned batches
    """

    def __init__(self, seed: int, device: th.device) -> None:
        self.generator = th.Generator(device="cpu").manual_seed(int(seed))
        self.device = device
        self._views: tuple[th.Tensor, ...] = ()
        self._views_of: object = None

    def _buffer_views(self, buffer: ReplayBuffer) -> tuple[th.Tensor, ...]:
        if self._views_of is not buffer:
            # Rebuilt after load_replay_buffer; views share memory with the numpy arrays, nothing is copied.
            n = buffer.buffer_size * buffer.n_envs
            arrays = (buffer.observations, buffer.actions, buffer.rewards, buffer.next_observations)
            dones = (buffer.dones, buffer.timeouts)
            self._views = tuple(th.from_numpy(a).reshape(n, -1) for a in arrays + dones)
            self._views_of = buffer
        return self._views

    def sample(self, buffer: ReplayBuffer, batch_size: int, vec_normalize: VecNormalize | None = None) -> Batch:
        """Uniform minibatch over the filled slots (and envs) of ``buffer``.

        SB3's own ``sample`` serves what the views cannot: a memory-optimised buffer (no next-observation array),
        VecNormalize (observations normalised when sampled) and non-float32 storage.
        """
        if buffer.optimize_memory_usage or vec_normalize is not None or buffer.observations.dtype != np.float32:
            return from_samples(buffer.sample(batch_size, env=vec_normalize))
        obs, actions, rewards, next_obs, dones, timeouts = self._buffer_views(buffer)
        filled = (buffer.buffer_size if buffer.full else buffer.pos) * buffer.n_envs
        idx = th.randint(filled, (batch_size,), generator=self.generator)
        if getattr(buffer, "n_steps", 1) > 1:  # SB3's n-step samples of these slots (the env drawn by SB3)
            batch = from_samples(buffer._get_samples(th.div(idx, buffer.n_envs, rounding_mode="floor").numpy()))
            return batch if self.device.type == "cpu" else Batch(*(t.to(self.device) for t in batch))
        done = dones[idx]
        not_done = th.addcmul(1.0 - done, done, timeouts[idx])  # 1 - d (1 - timeout)
        batch = Batch(obs[idx], actions[idx], rewards[idx], next_obs[idx], not_done)
        return batch if self.device.type == "cpu" else Batch(*(t.to(self.device) for t in batch))


def from_samples(data: ReplayBufferSamples) -> Batch:
    """A batch of SB3's samples. An n-step sample's bootstrap discount γ^m (``discounts``) goes into ``not_done``,
    and the update then runs with γ = 1 (``PaperDDPG`` passes it): (1 - d) γ^m Q', as SB3's ``TD3.train``."""
    not_done = 1.0 - data.dones if data.discounts is None else (1.0 - data.dones) * data.discounts
    return Batch(data.observations, data.actions, data.rewards, data.next_observations, not_done)
