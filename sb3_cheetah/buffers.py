"""The paper's FIFO replay buffer (sections 3 and 6.2.1), as an SB3 :class:`ReplayBuffer`."""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


def available_memory_bytes() -> int | None:
    """Memory the kernel could give us now (``MemAvailable``), or None where that is not known."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


class FIFOReplayBuffer(ReplayBuffer):
    """Fixed-capacity first-in-first-out replay buffer with uniform minibatches.

    New transitions fill the first free slot; once full, the oldest is overwritten (SB3's ring index). Storage is
    preallocated float32 for observations, actions and rewards whatever the spaces' dtypes (MuJoCo observations
    are float64: this halves the memory, and the networks are float32 anyway) and is touched at construction, so
    a capacity that does not fit fails at once with :class:`MemoryError` rather than later by swapping.

    HalfCheetah never terminates: its ``done`` at step 1000 is a time-limit truncation. By default the buffer
    stores it as not terminal, so the target bootstraps through it (eq. 4 with d = 0). ``timeout_as_terminal=True``
    stores it as terminal (d = 1), as the paper's code did.

    :param buffer_size: capacity in transitions (> 0)
    :param observation_space: observation space
    :param action_space: action space
    :param device: torch device of sampled batches
    :param n_envs: number of parallel environments
    :param optimize_memory_usage: SB3's variant that stores each observation once (next obs = following slot)
    :param timeout_as_terminal: store time-limit truncations as terminal (the paper) instead of bootstrapping
    :param n_steps: sample n-step returns as SB3's ``NStepReplayBuffer`` does (1: one-step, eq. 4 as it is)
    :param gamma: the discount of the n-step sums (the algorithm's γ, given by ``PaperDDPG``)
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        timeout_as_terminal: bool = False,
        n_steps: int = 1,
        gamma: float = 0.99,
    ) -> None:
        if buffer_size <= 0:
            raise ValueError(f"buffer_size={buffer_size}: must be > 0")
        if n_steps < 1 or (n_steps > 1 and optimize_memory_usage):
            raise ValueError(f"n_steps={n_steps}: must be >= 1, and 1 with optimize_memory_usage")
        self.timeout_as_terminal, self.n_steps, self.gamma = timeout_as_terminal, n_steps, gamma
        # Check the size before SB3's np.zeros, which only reserves address space and would fail late.
        obs_dim = int(np.prod(get_obs_shape(observation_space)))  # type: ignore[arg-type]
        needed = self.bytes_needed(buffer_size, obs_dim, get_action_dim(action_space), n_envs, optimize_memory_usage)
        free = available_memory_bytes()
        if free is not None and needed > free:
            raise MemoryError(
                f"buffer_size={buffer_size}: needs {needed / 2**30:.2f} GiB but only {free / 2**30:.2f} GiB "
                "of memory is available"
            )
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=not timeout_as_terminal,
        )
        # float32 storage, written through so every page is really allocated now.
        self.observations = np.zeros(self.observations.shape, dtype=np.float32)
        if not optimize_memory_usage:
            self.next_observations = np.zeros(self.next_observations.shape, dtype=np.float32)
        self.actions = np.zeros(self.actions.shape, dtype=np.float32)
        for array in self._storage():
            array.fill(0)

    @staticmethod
    def bytes_needed(
        buffer_size: int, obs_dim: int, act_dim: int, n_envs: int = 1, optimize_memory_usage: bool = False
    ) -> int:
        """The bytes of this buffer's storage (float32 observations, next observations, actions, reward, done and
        timeout), which its constructor allocates at once."""
        per_slot = 4 * (obs_dim * (1 if optimize_memory_usage else 2) + act_dim + 3)
        return per_slot * max(buffer_size // n_envs, 1) * n_envs

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """SB3's samples; with ``n_steps`` > 1 SB3's own n-step samples (``NStepReplayBuffer``'s computation on
        this storage: the return of up to n rewards, the next observation and done of the window's last step and
        the bootstrap's discount γ^m, stopping at an episode's end and at the newest stored step)."""
        if self.n_steps == 1:
            return super()._get_samples(batch_inds, env)
        return NStepReplayBuffer._get_samples(self, batch_inds, env)  # type: ignore[arg-type]

    def _storage(self) -> list[np.ndarray]:
        arrays = [self.observations, self.actions, self.rewards, self.dones, self.timeouts]
        if not self.optimize_memory_usage:
            arrays.append(self.next_observations)
        return arrays
