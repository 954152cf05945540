"""The DDPG update (eqs. 4, 5 and 11) on flat parameters with hand-written backward passes."""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.td3.policies import TD3Policy

from sb3_cheetah import threads
from sb3_cheetah.fast import native
from sb3_cheetah.fast.flat import OptimizerStep, flatten_modules_, make_optimizer
from sb3_cheetah.fast.mlp import FUSED_FROM, MLP, has_batch_renorm, is_plain_mlp
from sb3_cheetah.fast.sampler import Batch
from sb3_cheetah.private import tanh_backward

_UNBUILT = object()  # FastUpdate._native before its first use


def supports(policy: TD3Policy, target_networks: bool = True) -> bool:
    """Whether the policy's networks are one critic and an actor, plain MLPs on flat observations; a batch-
    renormalised critic only without target networks (CrossQ's update), the actor never."""
    nets = (policy.actor.mu, policy.critic.q_networks[0])
    flat_obs = isinstance(policy.actor.features_extractor, FlattenExtractor)
    renorm = has_batch_renorm(policy.actor.mu) or (target_networks and has_batch_renorm(nets[1]))
    return len(policy.critic.q_networks) == 1 and flat_obs and all(is_plain_mlp(n) for n in nets) and not renorm


class FastUpdate:
    """One DDPG gradient step of critic, actor and targets, as SB3's ``TD3.train`` computes it for DDPG.

    The critic and actor share one flat storage, their targets another with the same layout (so the soft update of
    both targets is one ``lerp_``), and each network has one optimizer over its flat parameter, of the policy's
    optimizer class and keywords. Give :attr:`actor_optimizer` and :attr:`critic_optimizer` to the policy, so SB3
    saves, loads and schedules them.

    :param policy: the actor, critic and their targets (a policy accepted by :func:`supports`); their parameters
        are moved into the flat storages in place
    :param actor_lr: the actor's initial learning rate
    :param critic_lr: the critic's initial learning rate
    :param target_networks: False: CrossQ's update (:meth:`step` says how), on the Python step
    :param actor_average: without target networks, τ̄ of the Polyak average of the actor kept in its target
        after each actor update (:class:`~sb3_cheetah.PaperDDPG`'s ``actor_average``); 0: none
    """

    def __init__(
        self,
        policy: TD3Policy,
        actor_lr: float,
        critic_lr: float,
        target_networks: bool = True,
        actor_average: float = 0.0,
    ) -> None:
        self.online, (critic_flat, actor_flat) = flatten_modules_([policy.critic, policy.actor], True)
        self.target, (_, actor_target_flat) = flatten_modules_([policy.critic_target, policy.actor_target], False)
        self.actor_average = actor_average
        self._actor_flats = (actor_target_flat.detach(), actor_flat.detach())  # views of the storages
        kwargs = policy.optimizer_kwargs
        self.actor_optimizer = make_optimizer(policy.optimizer_class, actor_flat, actor_lr, kwargs)
        self.critic_optimizer = make_optimizer(policy.optimizer_class, critic_flat, critic_lr, kwargs)
        self.actor_step, self.critic_step = OptimizerStep(self.actor_optimizer), OptimizerStep(self.critic_optimizer)
        self.mu, self.mu_target = MLP(policy.actor.mu), MLP(policy.actor_target.mu)
        self.q, self.q_target = MLP(policy.critic.q_networks[0]), MLP(policy.critic_target.q_networks[0])
        self.action_rows = slice(policy.actor.features_dim, None)  # the critic's input is [s, a]
        self.target_networks = target_networks
        self.device = self.online.device
        self._stats_size = -1  # batch size the per-step accumulators below are allocated for
        self.two_threads = False  # the C++ step on two threads of its own (see use_threads)
        # The C++ step is built (compiled once per machine) on first use, so loading a model to replay it never
        # compiles the training update; None: the Python step.
        self._native: Any = _UNBUILT

    def _extension(self) -> Any:
        """The C++ step over these networks, built on the first call; None where it is unavailable."""
        if self._native is _UNBUILT:
            ext = native.module()
            nets = (self.mu, self.mu_target, self.q, self.q_target)
            self._native = (
                None
                if ext is None
                else ext.Update(
                    *map(native.net, nets),
                    self.online,
                    self.target,
                    self.action_rows.start,
                    FUSED_FROM,
                    list(threads.CPP_TIMING.values()),
                )
            )
        return self._native

    def _allocate_stats(self, batch_size: int) -> None:
        # Per-sample running sums, reduced only when logged: three fused ops per step instead of five reductions.
        self._stat_sums = th.zeros(3, batch_size, 1, device=self.device)
        self._q_pi_sum, self._sq_error_sum, self._q_sum = self._stat_sums  # views: Q(s, μ(s)), TD error², Q(s, a)
        self._stat_count = self._actor_count = 0  # critic updates, actor updates
        self._minus_mean_grad = th.full((batch_size, 1), -1.0 / batch_size, device=self.device)
        self._stats_size = batch_size
        self._native_stats = [self._q_pi_sum, self._sq_error_sum, self._q_sum, self._minus_mean_grad]

    def _native_step(self, batch: Batch, gamma: float, tau: float) -> bool:
        """The step below as one C++ call (:mod:`~sb3_cheetah.fast.native`), which computes the same floats;
        False where it does not apply (no extension, another device or optimizer step)."""
        if not self.native_applies():
            return False
        critic, actor = self.critic_step.fused_state(), self.actor_step.fused_state()
        if critic is None or actor is None:
            return False
        self._native.step(list(batch), gamma, tau, *critic, *actor, self._native_stats, self.two_threads)
        self._stat_count += 1
        self._actor_count += 1
        return True

    def native_applies(self) -> bool:
        """Whether the C++ step runs the updates (from the second: the first creates Adam's state through
        ``optimizer.step()``)."""
        steps = (self.critic_step, self.actor_step)
        if not self.target_networks or self.mu.penalty:  # the C++ step: eqs. (4, 5, 11) with targets, no
            return False  # batch renormalisation, no pre-tanh penalty
        return native.applies(self.device) and all(s.direct for s in steps) and self._extension() is not None

    def own_threads(self, batch_size: int) -> bool:
        """Whether two threads run the C++ step on threads of its own at this batch size (below
        :data:`~sb3_cheetah.threads.OWN_THREADS_BELOW`), rather than on torch's intra-op threads."""
        return self.native_applies() and batch_size < threads.OWN_THREADS_BELOW

    def use_threads(self, threads: int, batch_size: int) -> int:
        """Run the update on ``threads`` threads; returns torch's intra-op thread count to set for that.

        Below :data:`~sb3_cheetah.threads.OWN_THREADS_BELOW` the C++ step runs on at most two threads of its
        own (its independent products side by side), with torch on one, which beats torch's two intra-op threads
        at these sizes; from there, and for the Python step, torch's intra-op threads split each product
        (``docs/benchmarks.md``).
        """
        self.two_threads = threads >= 2 and self.own_threads(batch_size)
        if self.two_threads and self._extension() is not None:
            self._native.contended = False  # stalled before: try two threads again
        return 1 if self.two_threads else threads

    @property
    def contended(self) -> bool:
        """Whether the two-thread C++ step stalled on a busy CPU and went back to one thread (until the next
        :meth:`use_threads`)."""
        return self._native is not None and self._native is not _UNBUILT and bool(self._native.contended)

    def step(self, batch: Batch, gamma: float, tau: float, actor: bool = True) -> None:
        """One gradient step of critic then actor, then the soft target update (eqs. 4, 5, 11); with ``actor``
        False the critic's alone (TD3's delayed policy updates: the C++ step is critic, actor and targets together,
        so such a step is the Python one).

        Without target networks, CrossQ's update (as :meth:`~sb3_cheetah.PaperDDPG._train_without_targets`): y =
        r + γ (1 − d) Q(s', μ(s')) from the same training-mode pass as Q(s, a), not differentiated; the actor's
        loss on the critic in evaluation mode; no soft update.
        """
        obs, batch_size = batch.observations, batch.observations.shape[0]
        if batch_size != self._stats_size:
            self._allocate_stats(batch_size)
        if actor and self._native_step(batch, gamma, tau):
            return
        # Critic, eq. (4): L = mean((Q(s, a) - y)^2), y = r + γ (1 - d) Q'(s', μ'(s')).
        if self.target_networks:
            next_actions = self.mu_target.forward(batch.next_observations)[0]
            next_q = self.q_target.forward(th.cat([batch.next_observations, next_actions], 1))[0]
            q, q_inputs = self.q.forward(th.cat([obs, batch.actions], 1))
        else:
            next_actions = self.mu.forward(batch.next_observations)[0]
            pairs = th.cat([th.cat([obs, batch.actions], 1), th.cat([batch.next_observations, next_actions], 1)])
            both, q_inputs = self.q.forward(pairs)
            q, next_q = both[:batch_size], both[batch_size:]
        target_q = th.addcmul(batch.rewards, batch.not_done, next_q, value=gamma)
        error = q.sub(target_q)
        d_q = error.mul(2.0 / batch_size)
        self.q.backward(d_q if self.target_networks else th.cat([d_q, th.zeros_like(d_q)]), q_inputs)
        self.critic_step()
        self._sq_error_sum.addcmul_(error, error)
        self._q_sum.add_(q)
        self._stat_count += 1
        if not actor:
            return

        # Actor, eq. (5): L = -mean(Q(s, μ(s))) with the critic just updated, as in SB3.
        actions, mu_inputs = self.mu.forward(obs)
        q_pi, q_pi_inputs = self.q.forward(th.cat([obs, actions], 1), training=False)
        d_actions = self.q.backward(self._minus_mean_grad, q_pi_inputs, param_grads=False, input_rows=self.action_rows)
        assert d_actions is not None
        self.mu.backward(tanh_backward(d_actions, actions), mu_inputs)  # tanh' = 1 - tanh^2
        self.actor_step()

        # Targets, eq. (11): x' <- τ x + (1 - τ) x', critic and actor in one op; without them, the acting actor's
        # average, the same with τ̄ (one lerp as the SB3 path's per tensor: elementwise, so the same floats).
        if self.target_networks:
            self.target.lerp_(self.online, tau)
        elif self.actor_average:
            average, actor_flat = self._actor_flats
            average.lerp_(actor_flat, self.actor_average)
        self._q_pi_sum.add_(q_pi)
        self._actor_count += 1

    def pop_means(self) -> dict[str, float]:
        """Means of the losses and Q since the last call (one device sync), then reset."""
        if self._stats_size < 0 or self._stat_count == 0:
            return {}
        counts = th.tensor([max(self._actor_count, 1), self._stat_count, self._stat_count]) * self._stats_size
        q_pi, sq_error, q = (self._stat_sums.sum((1, 2)) / counts).tolist()
        means = {"critic_loss": sq_error, "q_mean": q} | ({"actor_loss": -q_pi} if self._actor_count else {})
        self._allocate_stats(self._stats_size)
        return means
