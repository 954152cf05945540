"""A lean ``collect_rollouts`` for the common case: one environment, a flat-observation FIFO buffer.

SB3's :meth:`~stable_baselines3.common.off_policy_algorithm.OffPolicyAlgorithm.collect_rollouts` serves every
off-policy algorithm, every buffer and any number of environments; with ``train_freq=1`` it runs once per
environment step, and its generic parts (a deep copy of the observation and of the infos, the buffer's generic
``add``) cost more than the MuJoCo step itself. :func:`collect_steps` is the same loop with only what DDPG on
one environment needs, step for step in SB3's order, so a seeded run gives the same numbers:

1. action: random before ``learning_starts``, else actor + noise (the algorithm's ``_sample_action``);
2. ``env.step`` (for a plain one-env ``DummyVecEnv``, :func:`dummy_step`: its ``step_wait`` less the copies);
3. ``num_timesteps``, ``callback.update_locals`` and ``callback.on_step`` (``False`` stops training);
4. Monitor's episode info into ``ep_info_buffer``;
5. the transition into the buffer, the next observation taken from ``terminal_observation`` at an episode end
   and the time-limit flag from ``TimeLimit.truncated``; VecNormalize's original observation and reward;
6. progress, ``_on_step``, and at an episode end: ``_episode_num``, noise reset, ``dump_logs`` every
   ``log_interval`` episodes.

:func:`applies` says when it is used; anything else (several environments, episodic ``train_freq``, dict
observations, HER, another buffer class, gSDE) takes SB3's loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.type_aliases import RolloutReturn, TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_cheetah.buffers import FIFOReplayBuffer

if TYPE_CHECKING:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm


def applies(model: OffPolicyAlgorithm, env: VecEnv, train_freq: TrainFreq, replay_buffer: ReplayBuffer) -> bool:
    """Whether :func:`collect_steps` can stand in for SB3's loop."""
    return (
        env.num_envs == 1
        and train_freq.unit == TrainFrequencyUnit.STEP
        and type(replay_buffer) is FIFOReplayBuffer
        and not model.use_sde
    )


def dummy_step(env: DummyVecEnv, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
    """``env.step(actions)`` of a one-environment ``DummyVecEnv`` as its ``step_wait`` does it (same buffers, same
    auto-reset, same ``TimeLimit.truncated`` and ``terminal_observation``), without deep copies of the
    observation buffer and the infos: the returned info is the environment's own fresh dict."""
    env.actions = actions
    obs, env.buf_rews[0], terminated, truncated, info = env.envs[0].step(actions[0])
    env.buf_dones[0] = terminated or truncated
    info["TimeLimit.truncated"] = truncated and not terminated
    if env.buf_dones[0]:
        info["terminal_observation"] = obs
        obs, env.reset_infos[0] = env.envs[0].reset()
    env.buf_infos[0] = info
    env._save_obs(0, obs)
    # A Box observation is stored under the key None (SB3's obs-dict convention).
    obs_buffer = env.buf_obs[None]  # type: ignore[index]
    return obs_buffer.copy(), env.buf_rews.copy(), env.buf_dones.copy(), [info]


def store(
    model: OffPolicyAlgorithm,
    buffer: FIFOReplayBuffer,
    buffer_action: np.ndarray,
    new_obs: np.ndarray,
    reward: np.ndarray,
    dones: np.ndarray,
    infos: list[dict[str, Any]],
) -> None:
    """SB3's ``_store_transition`` followed by ``ReplayBuffer.add`` for one environment, written into the arrays."""
    vec_normalize = model._vec_normalize_env
    if vec_normalize is not None:
        new_obs_, reward_ = vec_normalize.get_original_obs(), vec_normalize.get_original_reward()
    else:
        model._last_original_obs, new_obs_, reward_ = model._last_obs, new_obs, reward
    next_obs = new_obs_
    terminal = infos[0].get("terminal_observation") if dones[0] else None
    if terminal is not None:
        next_obs = terminal if vec_normalize is None else vec_normalize.unnormalize_obs(terminal)
    pos = buffer.pos
    buffer.observations[pos] = model._last_original_obs
    if buffer.optimize_memory_usage:
        buffer.observations[(pos + 1) % buffer.buffer_size] = next_obs
    else:
        buffer.next_observations[pos] = next_obs
    buffer.actions[pos] = buffer_action.reshape(1, buffer.action_dim)
    buffer.rewards[pos] = reward_
    buffer.dones[pos] = dones
    if buffer.handle_timeout_termination:
        buffer.timeouts[pos] = infos[0].get("TimeLimit.truncated", False)
    buffer.pos = pos + 1
    if buffer.pos == buffer.buffer_size:
        buffer.full, buffer.pos = True, 0
    model._last_obs = new_obs  # type: ignore[assignment]
    if vec_normalize is not None:
        model._last_original_obs = new_obs_


def collect_steps(
    self: OffPolicyAlgorithm,
    env: VecEnv,
    callback: BaseCallback,
    train_freq: TrainFreq,
    replay_buffer: FIFOReplayBuffer,
    action_noise: ActionNoise | None = None,
    learning_starts: int = 0,
    log_interval: int | None = None,
) -> RolloutReturn:
    """Collect ``train_freq.frequency`` steps into ``replay_buffer``: SB3's ``collect_rollouts`` for one environment.

    The arguments and the local names that ``callback.update_locals`` hands to callbacks are SB3's.
    """
    self.policy.set_training_mode(False)
    num_collected_steps, num_collected_episodes = 0, 0
    step = dummy_step if type(env) is DummyVecEnv else None
    callback.on_rollout_start()
    continue_training = True
    while num_collected_steps < train_freq.frequency:
        actions, buffer_actions = self._sample_action(learning_starts, action_noise, 1)
        new_obs, rewards, dones, infos = env.step(actions) if step is None else step(env, actions)  # type: ignore[arg-type]
        self.num_timesteps += 1
        num_collected_steps += 1
        callback.update_locals(locals())
        if not callback.on_step():
            return RolloutReturn(num_collected_steps, num_collected_episodes, continue_training=False)
        self._update_info_buffer(infos, dones)
        store(self, replay_buffer, buffer_actions, new_obs, rewards, dones, infos)  # type: ignore[arg-type]
        self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
        self._on_step()
        if dones[0]:
            num_collected_episodes += 1
            self._episode_num += 1
            if action_noise is not None:
                action_noise.reset()
            if log_interval is not None and self._episode_num % log_interval == 0:
                self.dump_logs()
    callback.on_rollout_end()
    return RolloutReturn(num_collected_steps, num_collected_episodes, continue_training)
