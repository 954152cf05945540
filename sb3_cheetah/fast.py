"""The fast DDPG update: SB3's algorithm with less overhead per step.

Same maths as ``TD3.train`` with DDPG's settings (one critic, no target smoothing, policy delay 1):

* critic: minimise (Q(s, a) − (r + γ (1 − d) Q'(s', μ'(s'))))², eq. (4);
* actor: maximise Q(s, μ(s)), eq. (5);
* targets: x' ← τ x + (1 − τ) x', eq. (11).

Where the time goes instead (see ``docs/benchmarks.md``):

* every network's parameters and gradients live in one flat tensor, so an optimizer step is one (fused, for
  Adam) call on one tensor and the Polyak update one ``lerp_``;
* forward and backward passes of the MLPs are written out by hand (``addmm``, ``relu_``, ``mm(out=...)`` into
  the flat gradient): no autograd graph, and the actor's loss does not compute gradients for the critic's
  weights that would be thrown away;
* the minibatch is drawn with ``torch.randint`` straight from zero-copy views of the buffer's numpy storage;
* action selection runs the actor's layers directly; losses stay on the tensor side and are read once per log
  dump; denormal floats are flushed to zero (they made elementwise ops 4–6× slower here).

``tests/test_fast.py`` checks one fast update against one SB3 update from the same weights and minibatch.
"""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

if TYPE_CHECKING:
    from sb3_cheetah.algorithm import PaperDDPG


class Batch(NamedTuple):
    """A minibatch; ``not_done`` is 1 − d of eq. (4) (truncations already folded in by the buffer's mode)."""

    observations: th.Tensor
    actions: th.Tensor
    rewards: th.Tensor
    next_observations: th.Tensor
    not_done: th.Tensor


def flatten_parameters_(module: nn.Module, with_grad: bool) -> nn.Parameter:
    """Move ``module``'s parameters into one flat tensor and make each parameter a view of it.

    In-place writes to the module's parameters (``load_state_dict``, SB3's ``set_parameters``) land in the flat
    tensor and the other way round. With ``with_grad``, gradients are views of one flat gradient too.
    """
    params = list(module.parameters())
    flat = nn.Parameter(th.cat([p.detach().reshape(-1) for p in params]))
    flat_grad = th.zeros_like(flat) if with_grad else None
    flat.grad = flat_grad
    offset = 0
    for p in params:
        n = p.numel()
        p.data = flat.data[offset : offset + n].view_as(p)
        if flat_grad is not None:
            p.grad = flat_grad[offset : offset + n].view_as(p)
        offset += n
    return flat


def is_plain_mlp(module: nn.Module) -> bool:
    """Whether ``module`` is Linear (ReLU Linear)* [Tanh], the only shape :class:`MLP` computes by hand."""
    layers = list(module)  # type: ignore[call-overload]
    if layers and isinstance(layers[-1], nn.Tanh):
        layers = layers[:-1]
    kinds = [type(m) for m in layers]
    return len(kinds) % 2 == 1 and all(k is (nn.Linear if i % 2 == 0 else nn.ReLU) for i, k in enumerate(kinds))


class MLP:
    """Hand-written forward and backward of a plain ReLU MLP, on the module's own (flattened) parameters.

    :param module: an ``nn.Sequential`` accepted by :func:`is_plain_mlp`
    """

    def __init__(self, module: nn.Module) -> None:
        linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
        self.weights = [m.weight.data for m in linears]
        self.biases = [m.bias.data for m in linears]
        self.weight_grads = [m.weight.grad for m in linears]
        self.bias_grads = [m.bias.grad for m in linears]
        self.tanh = isinstance(list(module)[-1], nn.Tanh)  # type: ignore[call-overload]

    def forward(self, x: th.Tensor) -> tuple[th.Tensor, list[th.Tensor]]:
        """Output and the input of each linear layer (what the backward pass needs)."""
        inputs = [x]
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = th.addmm(b, x, w.t()).relu_()
            inputs.append(x)
        out = th.addmm(self.biases[-1], x, self.weights[-1].t())
        return (out.tanh_() if self.tanh else out), inputs

    def backward(
        self, d_out: th.Tensor, inputs: list[th.Tensor], param_grads: bool = True, input_columns: slice | None = None
    ) -> th.Tensor | None:
        """Back-propagate ``d_out`` (gradient w.r.t. the last linear layer's output, before any tanh).

        With ``param_grads`` the weight and bias gradients are written (not added) into the flat gradient.
        With ``input_columns``, returns the gradient w.r.t. those columns of the network's input (else None: the
        last, input-side product is skipped).
        """
        dz = d_out
        for i in range(len(self.weights) - 1, -1, -1):
            if param_grads:
                th.mm(dz.t(), inputs[i], out=self.weight_grads[i])
                th.sum(dz, 0, out=self.bias_grads[i])
            if i == 0:
                return None if input_columns is None else dz.mm(self.weights[0][:, input_columns])
            # ReLU backward as autograd does it (one fused kernel; gradient 0 where the output is 0).
            dz = th.ops.aten.threshold_backward(dz.mm(self.weights[i]), inputs[i], 0.0)
        raise AssertionError("unreachable: an MLP has at least one layer")


def make_optimizer(
    optimizer_class: type[th.optim.Optimizer], param: nn.Parameter, lr: float, kwargs: dict
) -> th.optim.Optimizer:
    """The model's optimizer over one flat parameter, fused where the class offers it and the user did not choose."""
    kwargs = dict(kwargs)
    if "fused" in inspect.signature(optimizer_class).parameters and "foreach" not in kwargs:
        kwargs.setdefault("fused", True)
    return optimizer_class([param], lr=lr, **kwargs)  # type: ignore[call-arg]


class FastUpdate:
    """Fast update, sampling and action selection for a :class:`~sb3_cheetah.algorithm.PaperDDPG`.

    Built from the model after its policy exists; it replaces the actor's and critic's optimizers by the same
    optimizer class and settings over the flat parameters (so their state is saved and loaded by SB3 as usual).

    :param model: the algorithm whose networks it updates
    """

    def __init__(self, model: PaperDDPG) -> None:
        self.model = model
        policy = model.policy
        self.actor_flat = flatten_parameters_(policy.actor, with_grad=True)
        self.critic_flat = flatten_parameters_(policy.critic, with_grad=True)
        self.actor_target_flat = flatten_parameters_(policy.actor_target, with_grad=False)
        self.critic_target_flat = flatten_parameters_(policy.critic_target, with_grad=False)
        kwargs = policy.optimizer_kwargs
        policy.actor.optimizer = make_optimizer(policy.optimizer_class, self.actor_flat, model.lr_schedule(1), kwargs)
        policy.critic.optimizer = make_optimizer(
            policy.optimizer_class, self.critic_flat, model.critic_lr_schedule(1), kwargs
        )
        self.actor_step = policy.actor.optimizer.step
        self.critic_step = policy.critic.optimizer.step
        self.mu = MLP(policy.actor.mu)
        self.mu_target = MLP(policy.actor_target.mu)
        self.q = MLP(policy.critic.q_networks[0])
        self.q_target = MLP(policy.critic_target.q_networks[0])
        self.obs_dim = policy.actor.features_dim
        self.device = model.device
        seed = model.seed if model.seed is not None else int(np.random.SeedSequence().generate_state(1)[0])
        self.generator = th.Generator(device="cpu").manual_seed(int(seed))
        self._stat_sums = th.zeros(3, device=self.device)  # actor loss, critic loss, mean Q
        self._stat_count = 0
        self._views: tuple[th.Tensor, ...] = ()
        self._views_of: object = None

    @staticmethod
    def supports(model: PaperDDPG) -> bool:
        """Whether the model's networks are plain MLPs on flat observations (else SB3's update is used)."""
        policy = model.policy
        nets = (policy.actor.mu, policy.critic.q_networks[0])
        flat_obs = isinstance(policy.actor.features_extractor, FlattenExtractor)
        return len(policy.critic.q_networks) == 1 and flat_obs and all(is_plain_mlp(n) for n in nets)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Deterministic actions in [-1, 1] (the tanh output, SB3's "scaled" action) for a batch of observations."""
        with th.no_grad():
            obs = th.as_tensor(observation, device=self.device).float().reshape(len(observation), -1)
            return self.mu.forward(obs)[0].cpu().numpy()

    def _buffer_views(self) -> tuple[th.Tensor, ...]:
        buffer = self.model.replay_buffer
        assert buffer is not None
        if self._views_of is not buffer:
            # Rebuilt after load_replay_buffer; views share memory with the numpy arrays, nothing is copied.
            n = buffer.buffer_size * buffer.n_envs
            arrays = (buffer.observations, buffer.actions, buffer.rewards, buffer.next_observations)
            dones = (buffer.dones, buffer.timeouts)
            self._views = tuple(th.from_numpy(a).reshape(n, -1) for a in arrays + dones)
            self._views_of = buffer
        return self._views

    def sample(self, batch_size: int) -> Batch:
        """Uniform minibatch over the filled slots (and envs) of the replay buffer."""
        buffer = self.model.replay_buffer
        assert buffer is not None
        if (
            buffer.optimize_memory_usage
            or self.model._vec_normalize_env is not None
            or buffer.observations.dtype != np.float32
        ):
            data = buffer.sample(batch_size, env=self.model._vec_normalize_env)
            return Batch(data.observations, data.actions, data.rewards, data.next_observations, 1.0 - data.dones)
        obs, actions, rewards, next_obs, dones, timeouts = self._buffer_views()
        filled = (buffer.buffer_size if buffer.full else buffer.pos) * buffer.n_envs
        idx = th.randint(filled, (batch_size,), generator=self.generator)
        not_done = 1.0 - dones[idx] * (1.0 - timeouts[idx])
        to = self.device
        return Batch(obs[idx].to(to), actions[idx].to(to), rewards[idx].to(to), next_obs[idx].to(to), not_done.to(to))

    def step(self, batch: Batch) -> None:
        """One gradient step of critic then actor, then the soft target update (eqs. 4, 5, 11)."""
        model = self.model
        obs, batch_size = batch.observations, batch.observations.shape[0]
        # Critic, eq. (4): L = mean((Q(s, a) - y)^2), y = r + γ (1 - d) Q'(s', μ'(s')).
        next_actions = self.mu_target.forward(batch.next_observations)[0]
        next_q = self.q_target.forward(th.cat([batch.next_observations, next_actions], 1))[0]
        target_q = batch.rewards + model.gamma * batch.not_done * next_q
        q, q_inputs = self.q.forward(th.cat([obs, batch.actions], 1))
        error = q - target_q
        critic_loss = error.square().mean()
        self.q.backward(error.mul(2.0 / batch_size), q_inputs)
        self.critic_step()

        # Actor, eq. (5): L = -mean(Q(s, μ(s))) with the critic just updated, as in SB3.
        actions, mu_inputs = self.mu.forward(obs)
        q_pi, q_pi_inputs = self.q.forward(th.cat([obs, actions], 1))
        d_q = th.full_like(q_pi, -1.0 / batch_size)
        d_actions = self.q.backward(d_q, q_pi_inputs, param_grads=False, input_columns=slice(self.obs_dim, None))
        assert d_actions is not None
        self.mu.backward(d_actions * (1.0 - actions.square()), mu_inputs)  # tanh' = 1 - tanh^2
        self.actor_step()

        # Targets, eq. (11): x' <- τ x + (1 - τ) x'.
        self.critic_target_flat.data.lerp_(self.critic_flat.data, model.tau)
        self.actor_target_flat.data.lerp_(self.actor_flat.data, model.tau)
        self._stat_sums += th.stack([-q_pi.mean(), critic_loss, q.mean()])
        self._stat_count += 1

    def pop_means(self) -> dict[str, float]:
        """Means of the losses and Q since the last call (one device sync), then reset."""
        if self._stat_count == 0:
            return {}
        actor_loss, critic_loss, q_mean = (self._stat_sums / self._stat_count).tolist()
        self._stat_sums.zero_()
        self._stat_count = 0
        return {"actor_loss": actor_loss, "critic_loss": critic_loss, "q_mean": q_mean}
