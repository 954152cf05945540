"""``PaperDDPG``: SB3's DDPG with the paper's networks, buffer, optimizers and noises, and a fast CPU update."""

from __future__ import annotations

import time
import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, RolloutReturn, Schedule, TrainFreq
from stable_baselines3.common.utils import FloatSchedule, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.td3.policies import CnnPolicy

from sb3_cheetah import threads
from sb3_cheetah.buffers import FIFOReplayBuffer
from sb3_cheetah.fast import Actor, BufferSampler, FastUpdate, flush_denormals, layout, supports
from sb3_cheetah.noise import AdaptiveGaussianNoise, OrnsteinUhlenbeckNoise, SeededNoise
from sb3_cheetah.policies import OPTIMIZERS, PaperMultiInputPolicy, PaperPolicy
from sb3_cheetah.rollout import applies, collect_steps
from sb3_cheetah.threads import default_threads, usable_cpus

SelfPaperDDPG = TypeVar("SelfPaperDDPG", bound="PaperDDPG")


def both(first: Any, second: Any) -> Any:
    """Two batches of observations as one (tensors, or dicts of them: each key's)."""
    if isinstance(first, dict):
        return {key: th.cat([first[key], second[key]]) for key in first}
    return th.cat([first, second])


def member_noises(action_noise: ActionNoise | None) -> list[ActionNoise]:
    """The noises inside ``action_noise``: itself, or each env's copy in a ``VectorizedActionNoise``."""
    if action_noise is None:
        return []
    if isinstance(action_noise, VectorizedActionNoise):
        return list(action_noise.noises)
    return [action_noise]


class PaperDDPG(DDPG):
    """DDPG as in the study (sections 2–6), on HalfCheetah by default with its best configuration.

    Differences from SB3's :class:`~stable_baselines3.DDPG`, and nothing else:

    * the policy is :class:`~sb3_cheetah.policies.PaperPolicy` (section 6.1 init, ``net_arch`` [400, 300]);
    * the optimizer is chosen by name (``adam``, ``rmsprop``, ``sgd``; section 6.1) with separate actor and
      critic learning rates;
    * the replay buffer is :class:`~sb3_cheetah.buffers.FIFOReplayBuffer` (float32, FIFO, bootstraps through
      time-limit truncations unless ``replay_buffer_kwargs={"timeout_as_terminal": True}``);
    * defaults are the paper's best setting (section 6): buffer 10,000, 10,000 initial random steps, batch 32,
      γ = 0.99, τ = 0.005 (the paper's ρ of eq. 11);
    * a :class:`~sb3_cheetah.noise.SeededNoise` is seeded from ``seed``, and an adaptive noise's t follows
      ``num_timesteps``;
    * ``fast=True`` (default) runs the same update (eqs. 4, 5 and 11) through
      :class:`~sb3_cheetah.fast.update.FastUpdate`: flat parameter and gradient buffers, one optimizer step and
      one ``lerp_`` per network, a torch-side minibatch sampler and a direct actor call for action selection;
      ``fast=False`` is SB3's own ``TD3.train``;
    * one environment into the FIFO buffer collects through :mod:`sb3_cheetah.rollout`, SB3's loop without its
      generic copies (the same steps and numbers).

    Options beyond the paper, each off by default (so every setting without them computes what it did before):

    * ``n_steps`` > 1: SB3's n-step returns (its ``NStepReplayBuffer``'s samples, from the FIFO buffer): eq. (4)'s
      y sums up to n rewards and bootstraps from the n-th next state, so rewards propagate n times faster through
      the critic;
    * ``reset_interval`` > 0: every that many environment steps (but not at the last), actor, critic, targets and
      the optimizers' state start afresh, keeping the replay buffer (Nikishin et al. 2022, "The primacy bias in deep
      RL"; D'Oro et al. 2023, "Sample-efficient RL by breaking the replay ratio barrier"): what lets many updates
      per environment step keep learning from the data rather than from the networks' first fits;
    * ``target_networks=False``: CrossQ's update (Bhatt et al. 2024) for a deterministic actor, no target networks
      (:meth:`_train_without_targets`); with ``policy_kwargs={"batch_norm": True}`` (a batch-renormalised critic,
      :func:`~sb3_cheetah.policies.with_batch_renorm`) it is CrossQ's critic. The fast update's Python step and
      SB3's update path run it (the C++ step does not: it computes eqs. 4, 5 and 11 with targets);
    * ``policy_delay`` > 1: TD3's delayed policy updates (Fujimoto et al. 2018, section 5.2; CrossQ takes 3): the
      actor and the targets are updated on every ``policy_delay``-th update only, the critic on each, as SB3's
      ``TD3.train`` counts them; the updates without the actor take the fast update's Python step;
    * ``actor_average`` > 0 (with ``target_networks=False``): the policy that acts (exploration, ``predict``,
      evaluations) is a Polyak average of the actor's weights, μ̄ ← τ̄ μ + (1 − τ̄) μ̄ after each actor update (eq. 11
      with τ̄ for the actor alone; Nikishin et al. 2018, "Improving stability in deep RL with weight averaging"),
      held in the policy's ``actor_target``, which CrossQ's update leaves unused otherwise; the critic's target and
      the actor's loss still read the actor itself. It damps the swings of an actor that no target network slows.
      Stock SB3's ``DDPG.load`` of such a model acts with the actor itself.

    Process-wide state it changes, and leaves so after ``learn`` (a model built later in the same process sees it):
    torch's intra-op thread count (``torch.set_num_threads``: ``num_threads``, or the default of
    :func:`~sb3_cheetah.threads.default_threads`), and with the fast update the flush of denormal floats to zero
    in every torch thread (:func:`~sb3_cheetah.fast.flush_denormals`: denormals make an update's elementwise ops
    several times slower). Restoring them after ``learn`` would change the numbers of what runs next (the final
    evaluation of ``train``): call ``torch.set_num_threads`` and ``torch.set_flush_denormal(False)`` to undo them.

    :param policy: ``"MlpPolicy"`` (= :class:`PaperPolicy`) or a policy class
    :param env: the environment or its id
    :param learning_rate: actor learning rate (constant or schedule); also the critic's unless given
    :param critic_learning_rate: critic learning rate (default: ``learning_rate``)
    :param optimizer: ``"adam"``, ``"rmsprop"`` or ``"sgd"``
    :param fast: use the fast update path
    :param num_threads: threads the update runs on (None: :func:`~sb3_cheetah.threads.default_threads` on CPU):
        the C++ update's own, at most two, with torch on one thread; else torch's intra-op threads
    :param n_steps: the critic's target looks this many transitions ahead (1: eq. 4; needs the FIFO buffer)
    :param reset_interval: environment steps between resets of the networks and optimizers (0: none)
    :param target_networks: eq. (4)'s target from target networks updated by eq. (11) (False: from the critic and
        actor themselves, CrossQ's update)
    :param policy_delay: critic updates per actor (and target) update (1: DDPG's one each)
    :param actor_average: τ̄ of the acting actor's Polyak average (0: the actor itself acts; needs
        ``target_networks=False``)
    :param args: see :class:`~stable_baselines3.DDPG`
    """

    # Dict observations (HER included) get the paper's MLPs on SB3's combined features, and SB3's update; images
    # SB3's CNN policy.
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": PaperPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": PaperMultiInputPolicy,
    }
    # TD3's options DDPG fixes: no target smoothing (its delayed policy updates are the option policy_delay).
    TD3_ONLY: ClassVar[tuple[str, ...]] = ("target_policy_noise", "target_noise_clip")

    def __init__(
        self,
        policy: str | type[PaperPolicy] = "MlpPolicy",
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 10_000,
        learning_starts: int = 10_000,
        batch_size: int = 32,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[FIFOReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        critic_learning_rate: float | Schedule | None = None,
        optimizer: str = "adam",
        fast: bool = True,
        num_threads: int | None = None,
        n_steps: int = 1,
        reset_interval: int = 0,
        target_networks: bool = True,
        policy_delay: int = 1,
        actor_average: float = 0.0,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        self.check_keywords(
            optimizer, batch_size, buffer_size, n_steps, reset_interval, policy_delay, actor_average, target_networks
        )
        policy_kwargs = dict(policy_kwargs or {})
        policy_kwargs.setdefault("optimizer_class", OPTIMIZERS[optimizer])
        super().__init__(
            policy=policy,
            env=env,  # type: ignore[arg-type]
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.optimizer = optimizer
        self.critic_learning_rate = learning_rate if critic_learning_rate is None else critic_learning_rate
        self.fast = fast
        self.num_threads = num_threads
        self.reset_interval = reset_interval
        self.target_networks = target_networks
        self.policy_delay = policy_delay  # (DDPG's constructor sets TD3's to 1)
        self.actor_average = actor_average
        if _init_setup_model:
            self._setup_model()

    @staticmethod
    def check_keywords(
        optimizer: str,
        batch_size: int,
        buffer_size: int,
        n_steps: int,
        reset_interval: int,
        policy_delay: int = 1,
        actor_average: float = 0.0,
        target_networks: bool = True,
    ) -> None:
        """The constructor's checks of its own keywords that SB3 does not make, in one place: the YAML schema
        (:mod:`sb3_cheetah.config`) asks them too, before any environment exists.

        :raises ValueError: ``keyword=value: what is allowed``
        """
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer={optimizer!r}: allowed values are {', '.join(OPTIMIZERS)}")
        if batch_size > buffer_size:  # SB3 would sample the same transitions several times in every batch
            raise ValueError(f"batch_size={batch_size}: must be <= buffer_size ({buffer_size})")
        if n_steps < 1:
            raise ValueError(f"n_steps={n_steps}: must be >= 1")  # SB3 would take 0 as one step
        if reset_interval < 0:
            raise ValueError(f"reset_interval={reset_interval}: must be >= 0 (0: no resets)")
        if policy_delay < 1:  # SB3's TD3 would divide by it
            raise ValueError(f"policy_delay={policy_delay}: must be >= 1 (1: an actor update with each critic update)")
        if not 0 <= actor_average <= 1:
            raise ValueError(f"actor_average={actor_average}: must be in [0, 1] (0: the actor itself acts)")
        if actor_average and target_networks:  # there the actor's target is that average already, and eq. (4) reads it
            raise ValueError(f"actor_average={actor_average}: needs target_networks=false")

    def _setup_model(self) -> None:
        if self.fast:
            # Denormal floats make the elementwise ops of an update several times slower (see flush_denormals). It is
            # process-wide: it also speeds up other torch code in this process.
            flush_denormals()
        if self.replay_buffer_class is None and not isinstance(self.observation_space, spaces.Dict):
            self.replay_buffer_class = FIFOReplayBuffer  # dict observations keep SB3's DictReplayBuffer
        if self.n_steps > 1:  # (SB3's __init__ sets it, also for a loaded model saved before the option)
            fifo = isinstance(self.replay_buffer_class, type) and issubclass(self.replay_buffer_class, FIFOReplayBuffer)
            if not fifo:
                raise ValueError(f"n_steps={self.n_steps}: needs the FIFO replay buffer (flat observations)")
            # What SB3 does for its own buffer, for ours: the buffer samples n-step returns with the algorithm's γ.
            self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, "n_steps": self.n_steps, "gamma": self.gamma}
        with warnings.catch_warnings():
            # SB3 warns that n_steps is ignored with a buffer class of one's own: ours takes it (above).
            warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored", category=UserWarning)
            super()._setup_model()
        self.critic_lr_schedule = FloatSchedule(self.critic_learning_rate)
        average = getattr(self, "actor_average", 0.0)  # (a model saved before the option: the actor acts)
        if isinstance(self.policy, PaperPolicy):
            self.policy.act_with_target = bool(average)
        elif average:
            raise ValueError(f"actor_average={average}: needs PaperPolicy (MlpPolicy or MultiInputPolicy)")
        for noise in member_noises(self.action_noise):
            if isinstance(noise, SeededNoise):
                noise.fit_to(self.action_space.shape or ())  # type: ignore[union-attr]
            if isinstance(noise, OrnsteinUhlenbeckNoise) and np.any(np.abs(noise.stationary_mean) > 1):
                warnings.warn(
                    f"{noise!r}: its stationary mean {np.max(noise.stationary_mean):.3g} (uniform increments: "
                    "mu + sigma/(2 theta dt)) is outside the action range [-1, 1], so actions saturate",
                    stacklevel=2,
                )
                break
        # Seed each noise once, at construction; a loaded model keeps its noise's generator state.
        if self.seed is not None and not getattr(self, "_noise_seeded", False):
            self.seed_noise(self.seed)
        self._fast_update: FastUpdate | None = None
        self._auto_threads = False  # set by learn(): whether the thread count is this class's choice
        self._threads = 1  # threads the update runs on (set by learn())
        targets = getattr(self, "target_networks", True)  # (a model saved before the option has targets)
        if self.fast and not supports(self.policy, targets):
            warnings.warn(
                "fast=True needs plain ReLU MLPs on flat observations (a batch-renormalised critic: without target "
                "networks): using SB3's update",
                stacklevel=2,
            )
        elif self.fast:
            update = FastUpdate(self.policy, self.lr_schedule(1), self.critic_lr_schedule(1), targets, average)
            # The policy holds the optimizers over the flat parameters: SB3 saves, loads and schedules them.
            self.actor.optimizer, self.critic.optimizer = update.actor_optimizer, update.critic_optimizer
            seed = self.seed if self.seed is not None else int(np.random.SeedSequence().generate_state(1)[0])
            self._fast_update, self._sampler = update, BufferSampler(seed, self.device)
            self._fast_actor = Actor(update.mu_target if average else update.mu, self.device)

    def seed_noise(self, seed: int) -> None:
        """Seed the noise generator(s) from ``seed``; each env's copy gets its own stream."""
        for i, noise in enumerate(member_noises(self.action_noise)):
            if isinstance(noise, SeededNoise):
                noise.seed(int(np.random.SeedSequence([seed, i]).generate_state(1)[0]))
        self._noise_seeded = True

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        was_vectorized = isinstance(self.action_noise, VectorizedActionNoise)
        result = super()._setup_learn(*args, **kwargs)
        # SB3 deep-copies the noise per env: the copies would draw identical streams, so split them.
        if not was_vectorized and isinstance(self.action_noise, VectorizedActionNoise) and self.seed is not None:
            self.seed_noise(self.seed)
        self._auto_threads = self.num_threads is None and self.device.type == "cpu"
        if self.num_threads is not None:
            self._use_threads(self.num_threads)
        elif self._auto_threads:
            self._use_threads(self._default_threads())
        if self._fast_update is not None:
            flush_denormals()  # again: the thread count may have changed, or something turned it off since
        return result

    def _default_threads(self) -> int:
        own = self._fast_update is not None and self._fast_update.own_threads(self.batch_size)
        return default_threads(self.batch_size * self.gradient_steps, own)

    def _use_threads(self, threads: int) -> None:
        """Train on ``threads`` threads: the C++ update's own (at most two) with torch on one, or torch's."""
        self._threads = threads
        if self._fast_update is not None:
            threads = self._fast_update.use_threads(threads, self.batch_size)
        th.set_num_threads(threads)

    @classmethod
    def load(cls: type[SelfPaperDDPG], path: Any, *args: Any, **kwargs: Any) -> SelfPaperDDPG:  # type: ignore[override]
        """SB3's ``load``; TD3's options are refused as in the constructor (DDPG fixes them)."""
        for key in cls.TD3_ONLY:
            if key in kwargs:
                raise ValueError(f"{key}={kwargs[key]!r}: PaperDDPG is DDPG (no {key}); use SB3's TD3 for it")
        return super().load(path, *args, **kwargs)

    def _optimized_modules(self) -> dict[str, list[th.nn.Parameter]]:
        """The saved optimizers' names and the parameters each one's flat parameter holds, in storage order."""
        return {"actor.optimizer": list(self.actor.parameters()), "critic.optimizer": list(self.critic.parameters())}

    def get_parameters(self) -> dict[str, dict]:
        """SB3's ``get_parameters``, with the fast path's optimizer state in torch's per-parameter form
        (:func:`~sb3_cheetah.fast.layout.per_parameter`), so stock SB3's ``DDPG.load`` reads a saved zip."""
        params = super().get_parameters()
        if self._fast_update is not None:
            for name, module_params in self._optimized_modules().items():
                params[name] = layout.per_parameter(params[name], module_params)
        return params

    def set_parameters(self, load_path_or_dict: Any, exact_match: bool = True, device: Any = "auto") -> None:
        """SB3's ``set_parameters``; optimizer state saved per parameter (this package's saves, SB3's own) is read
        back into the fast path's flat layout (:func:`~sb3_cheetah.fast.layout.flat`); the flat layout of earlier
        saves loads as it is."""
        if self._fast_update is not None:
            if not isinstance(load_path_or_dict, dict):
                _, load_path_or_dict, _ = load_from_zip_file(load_path_or_dict, device=device, load_data=False)
            params = dict(load_path_or_dict)
            for name, module_params in self._optimized_modules().items():
                if name in params:
                    params[name] = layout.flat(params[name], module_params)
            load_path_or_dict = params
        super().set_parameters(load_path_or_dict, exact_match, device)

    def _excluded_save_params(self) -> list[str]:
        excluded = ["_fast_update", "_sampler", "_fast_actor", "critic_lr_schedule", "update_seconds"]
        return [*super()._excluded_save_params(), *excluded]

    @property
    def current_noise_sigma(self) -> float | None:
        """Mean current σ over the noise(s), or None without noise (``noise/sigma``)."""
        sigmas = [n.current_sigma for n in member_noises(self.action_noise) if isinstance(n, SeededNoise)]
        return float(np.mean(sigmas)) if sigmas else None

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        for noise in member_noises(action_noise):
            if isinstance(noise, AdaptiveGaussianNoise):
                noise.t = self.num_timesteps
        if self._fast_update is None or self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        scaled_action = self._fast_actor(self._last_obs)  # type: ignore[arg-type]
        scaled_action = scaled_action.reshape(n_envs, *self.action_space.shape)  # type: ignore[misc]
        if action_noise is not None:
            scaled_action = scaled_action + action_noise()
            # np.clip's dispatch costs more than the clip of six numbers; max then min is the same operation.
            np.minimum(np.maximum(scaled_action, -1.0, out=scaled_action), 1.0, out=scaled_action)
        return self.policy.unscale_action(scaled_action), scaled_action

    def collect_rollouts(  # type: ignore[override]
        self,
        env: VecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: ReplayBuffer,
        *args: Any,
        **kwargs: Any,
    ) -> RolloutReturn:
        """SB3's ``collect_rollouts``; one environment into the FIFO buffer takes the lean loop of
        :mod:`sb3_cheetah.rollout` (the same steps and numbers). The rest: noise, learning starts, log interval."""
        if applies(self, env, train_freq, replay_buffer):
            return collect_steps(self, env, callback, train_freq, replay_buffer, *args, **kwargs)  # type: ignore[arg-type]
        return super().collect_rollouts(env, callback, train_freq, replay_buffer, *args, **kwargs)

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        # Actor and critic have their own rates (SB3 would give both ``learning_rate``).
        progress = self._current_progress_remaining
        actor_lr, critic_lr = self.lr_schedule(progress), self.critic_lr_schedule(progress)
        self.logger.record("train/learning_rate", actor_lr)
        update_learning_rate(self.actor.optimizer, actor_lr)
        update_learning_rate(self.critic.optimizer, critic_lr)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        start = time.perf_counter()
        interval = getattr(self, "reset_interval", 0)
        if interval and self.num_timesteps < self._total_timesteps:
            due = self.num_timesteps // interval  # resets there should have been by now
            if due > getattr(self, "_resets", 0):
                self.reset_networks()
                self._resets = due
        self._train(gradient_steps, batch_size)
        # The run's time split (train's final_eval.json): not saved with the model, counted from its (re)load.
        self.update_seconds = getattr(self, "update_seconds", 0.0) + time.perf_counter() - start

    def reset_networks(self) -> None:
        """Actor, critic and targets initialised afresh (:meth:`PaperPolicy.reset_networks`) and the optimizers'
        state zeroed, in place, so both updates (and a checkpoint) go on with the same objects."""
        self.policy.reset_networks()  # type: ignore[operator]
        for optimizer in (self.actor.optimizer, self.critic.optimizer):
            for state in optimizer.state.values():
                for value in state.values():
                    if isinstance(value, th.Tensor):
                        value.zero_()  # moments and step count: Adam's bias correction starts again
        self.logger.record("train/resets", getattr(self, "_resets", 0) + 1)

    def _train(self, gradient_steps: int, batch_size: int) -> None:
        if self._fast_update is None:
            if getattr(self, "target_networks", True):
                super().train(gradient_steps, batch_size)
            else:
                self._train_without_targets(gradient_steps, batch_size)
            return
        # No set_training_mode(True): the MLPs have no dropout or batch norm, and the toggle walks every module.
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        # Other programs started or ended since the last choice: two threads that wait on each other would cost
        # several-fold, and one thread on an idle CPU a quarter. The C++ update's second thread notices a busy CPU
        # itself (its stalls, within a few updates), so it is simply tried again; torch's threads are chosen anew.
        if self._auto_threads and self._n_updates % threads.RECHOOSE_EVERY == 0 and self._n_updates > 0:
            own = self._threads > 1 and self._fast_update.own_threads(self.batch_size)
            self._use_threads(min(2, usable_cpus()) if own else self._default_threads())
        gamma = 1.0 if self.n_steps > 1 else self.gamma  # an n-step batch holds its discounts (fast.sampler)
        for _ in range(gradient_steps):
            self._n_updates += 1
            batch = self._sampler.sample(self.replay_buffer, batch_size, self._vec_normalize_env)  # type: ignore[arg-type]
            self._fast_update.step(batch, gamma, self.tau, actor=self._n_updates % self.policy_delay == 0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    def _train_without_targets(self, gradient_steps: int, batch_size: int) -> None:
        """CrossQ's update (Bhatt et al. 2024) for DDPG's deterministic actor, on SB3's update path.

        Critic, eq. (4) with the critic and actor in place of their targets: y = r + γ (1 − d) Q(s', μ(s')), where
        Q(s, a) and Q(s', μ(s')) come from one pass in training mode over both batches, so that a batch-renormalised
        critic normalises both with their joint statistics; y is not differentiated. Actor, eq. (5), on the critic
        just updated in evaluation mode (its running statistics, which this pass does not move). No eq. (11).
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = data.discounts if data.discounts is not None else self.gamma  # n-step samples hold γ^k
            with th.no_grad():
                next_actions = self.actor(data.next_observations)
            both_obs = both(data.observations, data.next_observations)
            q, next_q = th.split(self.critic.q1_forward(both_obs, th.cat([data.actions, next_actions])), batch_size)
            target_q = data.rewards + (1 - data.dones) * discounts * next_q.detach()
            critic_loss = th.nn.functional.mse_loss(q, target_q)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            critic_losses.append(critic_loss.item())
            if self._n_updates % self.policy_delay:
                continue
            self.critic.set_training_mode(False)
            actor_loss = -self.critic.q1_forward(data.observations, self.actor(data.observations)).mean()
            self.critic.set_training_mode(True)
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()
            if self.actor_average:  # the acting actor's average: one lerp per tensor, as the fast update's flat one
                with th.no_grad():
                    for param, average in zip(self.actor.parameters(), self.actor_target.parameters(), strict=True):
                        average.lerp_(param, self.actor_average)
            actor_losses.append(actor_loss.item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))

    def dump_logs(self) -> None:
        if self._fast_update is not None:
            for key, value in self._fast_update.pop_means().items():
                self.logger.record(f"train/{key}", value)
        sigma = self.current_noise_sigma
        if sigma is not None:
            self.logger.record("noise/sigma", sigma)
        super().dump_logs()
