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

import ctypes
import inspect
import os
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

if TYPE_CHECKING:
    from sb3_cheetah.algorithm import PaperDDPG


def flush_denormals() -> bool:
    """Flush denormal floats to zero in this thread and in each of torch's OpenMP worker threads.

    Denormals (tiny Adam moments, converged Polyak differences) made the elementwise ops of an update 4-6x slower
    here. ``torch.set_flush_denormal`` only sets the calling thread's FPU mode; worker threads copy it when they
    are created, so if torch ran parallel work before this call (another model trained first, a notebook) the
    workers would keep denormals: the fast path then ran at ~330 instead of ~580 steps/s. So it also runs one
    OpenMP parallel region whose body sets the mode on each worker, through the GNU OpenMP runtime torch's
    wheels ship (only if that library is already loaded; other runtimes are left alone).

    :return: whether every thread is covered (False: only the calling thread)
    """
    th.set_flush_denormal(True)
    threads = th.get_num_threads()
    if threads <= 1:
        return True
    path = os.path.join(os.path.dirname(th.__file__), "lib", "libgomp.so.1")
    try:
        gomp = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)  # type: ignore[attr-defined]
        callback_type = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
        gomp.GOMP_parallel.argtypes = [callback_type, ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]
        gomp.GOMP_parallel.restype = None
    except (OSError, AttributeError):
        return False

    def set_in_this_thread(_: int | None) -> None:
        th.set_flush_denormal(True)

    body = callback_type(set_in_this_thread)
    gomp.GOMP_parallel(body, None, threads, 0)  # runs the body once on each thread of the team, then joins
    return True


class Batch(NamedTuple):
    """A minibatch; ``not_done`` is 1 − d of eq. (4) (truncations already folded in by the buffer's mode)."""

    observations: th.Tensor
    actions: th.Tensor
    rewards: th.Tensor
    next_observations: th.Tensor
    not_done: th.Tensor


def flatten_modules_(modules: list[nn.Module], with_grad: bool) -> tuple[th.Tensor, list[nn.Parameter]]:
    """Move the parameters of ``modules`` into one storage; return it and one flat parameter per module.

    Each module's parameters become views of its flat parameter, which is a slice of the storage, so in-place
    writes to the module's parameters (``load_state_dict``, SB3's ``set_parameters``) land in the storage and the
    other way round. Linear weights are stored transposed, (in, out) row-major: the forward pass ``x @ W^T`` and
    the weight gradient ``x^T @ dz`` are then products of contiguous matrices, the faster case for MKL here. With
    ``with_grad``, each parameter's gradient is the matching view of one flat gradient storage.
    """
    params = [list(m.parameters()) for m in modules]
    total = sum(p.numel() for ps in params for p in ps)
    first = params[0][0]
    storage = th.empty(total, dtype=first.dtype, device=first.device)
    grad_storage = th.zeros_like(storage) if with_grad else None
    flats: list[nn.Parameter] = []
    offset = 0
    for ps in params:
        size = sum(p.numel() for p in ps)
        flat = nn.Parameter(storage[offset : offset + size])  # shares the storage
        flat.grad = None if grad_storage is None else grad_storage[offset : offset + size]
        flats.append(flat)
        for p in ps:
            n = p.numel()
            views = [storage[offset : offset + n]] + (
                [] if grad_storage is None else [grad_storage[offset : offset + n]]
            )
            if p.dim() == 2:  # a Linear weight (out, in), stored as (in, out)
                views = [v.view(p.shape[1], p.shape[0]).t() for v in views]
            else:
                views = [v.view_as(p) for v in views]
            views[0].copy_(p.detach())
            p.data = views[0]
            if grad_storage is not None:
                p.grad = views[1]
            offset += n
    return storage, flats


# oneDNN's linear with the bias and ReLU in the matmul's epilogue (the op torch.compile uses on CPU). From batch
# 128 up it beat MKL's addmm + relu_ here (400->300 at batch 256: ~240 vs ~280 us); at batch 32 it is ~2x slower.
# The choice depends only on the batch size, so a seeded run computes the same floats every time.
LINEAR_RELU = (
    getattr(getattr(th.ops, "mkldnn", None), "_linear_pointwise", None) if th.backends.mkldnn.is_available() else None
)
ONEDNN_MIN_BATCH = 128


def is_plain_mlp(module: nn.Module) -> bool:
    """Whether ``module`` is Linear (ReLU Linear)* [Tanh], the only shape :class:`MLP` computes by hand."""
    layers = list(module)  # type: ignore[call-overload]
    if layers and isinstance(layers[-1], nn.Tanh):
        layers = layers[:-1]
    kinds = [type(m) for m in layers]
    return len(kinds) % 2 == 1 and all(k is (nn.Linear if i % 2 == 0 else nn.ReLU) for i, k in enumerate(kinds))


class MLP:
    """Hand-written forward and backward of a plain ReLU MLP, on the module's own (flattened) parameters.

    :param module: an ``nn.Sequential`` accepted by :func:`is_plain_mlp`, flattened by :func:`flatten_modules_`
    """

    def __init__(self, module: nn.Module) -> None:
        linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
        # W^T, (in, out) and contiguous as flatten_modules_ stores it; the same for the weight gradients.
        self.weights_t = [m.weight.data.t() for m in linears]
        self.biases = [m.bias.data for m in linears]
        self.weight_grads_t = [None if m.weight.grad is None else m.weight.grad.t() for m in linears]
        self.bias_grads = [m.bias.grad for m in linears]
        if not all(w.is_contiguous() for w in self.weights_t):
            raise ValueError("MLP needs weights stored transposed: flatten the module with flatten_modules_ first")
        self.tanh = isinstance(list(module)[-1], nn.Tanh)  # type: ignore[call-overload]

    def forward(self, x: th.Tensor) -> tuple[th.Tensor, list[th.Tensor]]:
        """Output and the input of each linear layer (what the backward pass needs)."""
        inputs = [x]
        fused = LINEAR_RELU is not None and x.device.type == "cpu" and x.shape[0] >= ONEDNN_MIN_BATCH
        for w_t, b in zip(self.weights_t[:-1], self.biases[:-1], strict=True):
            x = LINEAR_RELU(x, w_t.t(), b, "relu", [], "") if fused else th.addmm(b, x, w_t).relu_()  # type: ignore[misc]
            inputs.append(x)
        out = th.addmm(self.biases[-1], x, self.weights_t[-1])
        return (out.tanh_() if self.tanh else out), inputs

    def backward(
        self, d_out: th.Tensor, inputs: list[th.Tensor], param_grads: bool = True, input_rows: slice | None = None
    ) -> th.Tensor | None:
        """Back-propagate ``d_out`` (gradient w.r.t. the last linear layer's output, before any tanh).

        With ``param_grads`` the weight and bias gradients are written (not added) into the flat gradient.
        With ``input_rows`` (features of the network's input, i.e. rows of W^T), returns the gradient w.r.t.
        those inputs (else None: the last, input-side product is skipped).
        """
        dz = d_out
        for i in range(len(self.weights_t) - 1, -1, -1):
            if param_grads:
                th.mm(inputs[i].t(), dz, out=self.weight_grads_t[i])
                th.sum(dz, 0, out=self.bias_grads[i])
            if i == 0:
                return None if input_rows is None else dz.mm(self.weights_t[0][input_rows].t())
            # ReLU backward as autograd does it (one fused kernel; gradient 0 where the output is 0).
            dz = th.ops.aten.threshold_backward(dz.mm(self.weights_t[i].t()), inputs[i], 0.0)
        raise AssertionError("unreachable: an MLP has at least one layer")


def make_optimizer(
    optimizer_class: type[th.optim.Optimizer], param: nn.Parameter, lr: float, kwargs: dict
) -> th.optim.Optimizer:
    """The model's optimizer over one flat parameter, fused where the class offers it and the user did not choose."""
    kwargs = dict(kwargs)
    if "fused" in inspect.signature(optimizer_class).parameters and "foreach" not in kwargs:
        kwargs.setdefault("fused", True)
    return optimizer_class([param], lr=lr, **kwargs)  # type: ignore[call-arg]


class OptimizerStep:
    """``optimizer.step()`` for an optimizer over one flat parameter, without the Python around the kernel.

    For a plain fused :class:`torch.optim.Adam` (the default) it calls the fused kernel directly with the
    optimizer's own state and hyperparameters (what ``Adam.step`` does, less ~0.1 ms of hooks, grouping and
    checks per call here); the state stays in the optimizer, so SB3 saves and loads it as usual. The first
    step, and any other optimizer or setting, goes through ``optimizer.step()``.

    :param optimizer: the optimizer, with one param group holding one parameter
    """

    def __init__(self, optimizer: th.optim.Optimizer) -> None:
        self.optimizer = optimizer
        g = optimizer.param_groups[0]
        self.param = g["params"][0]
        self.data, self.grad = self.param.data, self.param.grad
        self.direct = (
            type(optimizer) is th.optim.Adam
            and len(optimizer.param_groups) == 1
            and len(g["params"]) == 1
            and bool(g.get("fused"))
            and not (g.get("capturable") or g.get("differentiable") or g.get("decoupled_weight_decay"))
            and not isinstance(g["lr"], th.Tensor)
            and getattr(optimizer, "grad_scale", None) is None
            and getattr(optimizer, "found_inf", None) is None
        )

    def __call__(self) -> None:
        state = self.optimizer.state.get(self.param)
        if not self.direct or not state:
            self.optimizer.step()  # also creates the state on the first step
            return
        g = self.optimizer.param_groups[0]  # not cached: load_state_dict replaces the group dicts
        step = state["step"]
        step.add_(1)
        beta1, beta2 = g["betas"]
        th._fused_adam_(
            [self.data],
            [self.grad],
            [state["exp_avg"]],
            [state["exp_avg_sq"]],
            [state["max_exp_avg_sq"]] if g["amsgrad"] else [],
            [step],
            amsgrad=g["amsgrad"],
            lr=g["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=g["maximize"],
            grad_scale=None,
            found_inf=None,
        )


class FastUpdate:
    """Fast update, sampling and action selection for a :class:`~sb3_cheetah.algorithm.PaperDDPG`.

    Built from the model after its policy exists; it replaces the actor's and critic's optimizers by the same
    optimizer class and settings over the flat parameters (so their state is saved and loaded by SB3 as usual).
    Critic and actor share one storage, their targets another with the same layout, so the soft update of both
    targets is one ``lerp_``.

    :param model: the algorithm whose networks it updates
    """

    def __init__(self, model: PaperDDPG) -> None:
        self.model = model
        policy = model.policy
        self.online, (self.critic_flat, self.actor_flat) = flatten_modules_([policy.critic, policy.actor], True)
        self.target, _ = flatten_modules_([policy.critic_target, policy.actor_target], False)
        kwargs = policy.optimizer_kwargs
        policy.actor.optimizer = make_optimizer(policy.optimizer_class, self.actor_flat, model.lr_schedule(1), kwargs)
        policy.critic.optimizer = make_optimizer(
            policy.optimizer_class, self.critic_flat, model.critic_lr_schedule(1), kwargs
        )
        self.device = model.device
        self.on_cpu = self.device.type == "cpu"
        self.actor_step = OptimizerStep(policy.actor.optimizer)
        self.critic_step = OptimizerStep(policy.critic.optimizer)
        self.mu = MLP(policy.actor.mu)
        self.mu_target = MLP(policy.actor_target.mu)
        self.q = MLP(policy.critic.q_networks[0])
        self.q_target = MLP(policy.critic_target.q_networks[0])
        if self.on_cpu:  # numpy views of the actor's storage for act(); in-place loads keep them current
            self._actor_arrays = [
                (w.numpy(), b.numpy()) for w, b in zip(self.mu.weights_t, self.mu.biases, strict=True)
            ]
        self.action_rows = slice(policy.actor.features_dim, None)  # the critic's input is [s, a]
        seed = model.seed if model.seed is not None else int(np.random.SeedSequence().generate_state(1)[0])
        self.generator = th.Generator(device="cpu").manual_seed(int(seed))
        self._views: tuple[th.Tensor, ...] = ()
        self._views_of: object = None
        self._stats_size = -1  # batch size the per-step accumulators below are allocated for

    @staticmethod
    def supports(model: PaperDDPG) -> bool:
        """Whether the model's networks are plain MLPs on flat observations (else SB3's update is used)."""
        policy = model.policy
        nets = (policy.actor.mu, policy.critic.q_networks[0])
        flat_obs = isinstance(policy.actor.features_extractor, FlattenExtractor)
        return len(policy.critic.q_networks) == 1 and flat_obs and all(is_plain_mlp(n) for n in nets)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Deterministic actions in [-1, 1] (the tanh output, SB3's "scaled" action) for a batch of observations.

        On CPU the actor runs in numpy on views of its weights: for one observation that is ~15 us against ~40 us
        for the same products through torch's dispatcher (the float32 results agree to ~1e-9).
        """
        x = np.asarray(observation, dtype=np.float32).reshape(len(observation), -1)
        if not self.on_cpu:
            with th.no_grad():
                return self.mu.forward(th.as_tensor(x, device=self.device))[0].cpu().numpy()
        for w_t, b in self._actor_arrays[:-1]:
            x = x @ w_t
            x += b
            np.maximum(x, 0.0, out=x)
        w_t, b = self._actor_arrays[-1]
        x = x @ w_t
        x += b
        return np.tanh(x, out=x)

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
        done = dones[idx]
        not_done = th.addcmul(1.0 - done, done, timeouts[idx])  # 1 - d (1 - timeout)
        batch = Batch(obs[idx], actions[idx], rewards[idx], next_obs[idx], not_done)
        return batch if self.on_cpu else Batch(*(t.to(self.device) for t in batch))

    def _allocate_stats(self, batch_size: int) -> None:
        # Per-sample running sums, reduced only when logged: three fused ops per step instead of five reductions.
        self._stat_sums = th.zeros(3, batch_size, 1, device=self.device)
        self._q_pi_sum, self._sq_error_sum, self._q_sum = self._stat_sums  # views: Q(s, μ(s)), TD error², Q(s, a)
        self._stat_count = 0
        self._minus_mean_grad = th.full((batch_size, 1), -1.0 / batch_size, device=self.device)
        self._stats_size = batch_size

    def step(self, batch: Batch) -> None:
        """One gradient step of critic then actor, then the soft target update (eqs. 4, 5, 11)."""
        model = self.model
        obs, batch_size = batch.observations, batch.observations.shape[0]
        if batch_size != self._stats_size:
            self._allocate_stats(batch_size)
        # Critic, eq. (4): L = mean((Q(s, a) - y)^2), y = r + γ (1 - d) Q'(s', μ'(s')).
        next_actions = self.mu_target.forward(batch.next_observations)[0]
        next_q = self.q_target.forward(th.cat([batch.next_observations, next_actions], 1))[0]
        target_q = th.addcmul(batch.rewards, batch.not_done, next_q, value=model.gamma)
        q, q_inputs = self.q.forward(th.cat([obs, batch.actions], 1))
        error = q.sub(target_q)
        self.q.backward(error.mul(2.0 / batch_size), q_inputs)
        self.critic_step()

        # Actor, eq. (5): L = -mean(Q(s, μ(s))) with the critic just updated, as in SB3.
        actions, mu_inputs = self.mu.forward(obs)
        q_pi, q_pi_inputs = self.q.forward(th.cat([obs, actions], 1))
        d_actions = self.q.backward(self._minus_mean_grad, q_pi_inputs, param_grads=False, input_rows=self.action_rows)
        assert d_actions is not None
        self.mu.backward(th.ops.aten.tanh_backward(d_actions, actions), mu_inputs)  # tanh' = 1 - tanh^2
        self.actor_step()

        # Targets, eq. (11): x' <- τ x + (1 - τ) x', critic and actor in one op.
        self.target.lerp_(self.online, model.tau)
        self._q_pi_sum.add_(q_pi)
        self._sq_error_sum.addcmul_(error, error)
        self._q_sum.add_(q)
        self._stat_count += 1

    def pop_means(self) -> dict[str, float]:
        """Means of the losses and Q since the last call (one device sync), then reset."""
        if self._stats_size < 0 or self._stat_count == 0:
            return {}
        q_pi, sq_error, q = (self._stat_sums.sum((1, 2)) / (self._stat_count * self._stats_size)).tolist()
        self._allocate_stats(self._stats_size)
        return {"actor_loss": -q_pi, "critic_loss": sq_error, "q_mean": q}
