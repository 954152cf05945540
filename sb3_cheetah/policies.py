"""The paper's actor and critic networks (section 6.1) as an SB3 TD3-style policy."""

from __future__ import annotations

import itertools
import math
from typing import Any, Literal, get_args

import torch as th
from sb3_contrib.common.torch_layers import BatchRenorm, BatchRenorm1d
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

InitScheme = Literal["paper", "torch"]
INIT_SCHEMES: tuple[str, ...] = get_args(InitScheme)  # the schema (config) and the search (tune) read these
LayerNormChoice = Literal["none", "critic", "both"]
LAYER_NORM_CHOICES: tuple[str, ...] = get_args(LayerNormChoice)

OPTIMIZERS: dict[str, type[th.optim.Optimizer]] = {
    "adam": th.optim.Adam,
    "rmsprop": th.optim.RMSprop,
    "sgd": th.optim.SGD,
}
"""Registry of the optimizers compared in section 6.1, by YAML name."""


def linear_layers(module: nn.Module) -> list[nn.Linear]:
    """The ``nn.Linear`` layers of ``module`` in forward order (SB3's MLPs are ``nn.Sequential``)."""
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


def paper_init_(layers: list[nn.Linear], final_layer_bound: float) -> None:
    """Initialise an MLP in place as in section 6.1.

    Hidden layers: weights and biases from U[-1/√n, 1/√n], n the layer's fan-in. Final layer: U[-b, b] with
    b = ``final_layer_bound`` (3e-3 in the paper, after Lillicrap et al.), so initial actions and Q-values are
    near zero and tanh is not saturated.
    """
    with th.no_grad():
        for layer in layers[:-1]:
            bound = 1.0 / math.sqrt(layer.in_features)
            layer.weight.uniform_(-bound, bound)
            layer.bias.uniform_(-bound, bound)
        layers[-1].weight.uniform_(-final_layer_bound, final_layer_bound)
        layers[-1].bias.uniform_(-final_layer_bound, final_layer_bound)


def with_layer_norm(mlp: nn.Module) -> nn.Sequential:
    """``mlp`` with a :class:`~torch.nn.LayerNorm` after each hidden ``Linear``, before its ReLU.

    Linear → LayerNorm → ReLU is the layer of OpenAI Baselines' DDPG with ``layer_norm=True`` (Plappert et al. 2018,
    "Parameter Space Noise for Exploration"), and normalising the critic's hidden features is what keeps critics
    from diverging when updated several times per environment step (Ball et al. 2023, RLPD). The same Linear modules
    are kept, so their initialisation does not change; the gain starts at 1 and the shift at 0.
    """
    layers: list[nn.Module] = []
    modules = list(mlp)  # type: ignore[call-overload]
    for i, module in enumerate(modules):
        layers.append(module)
        followed_by_relu = i + 1 < len(modules) and isinstance(modules[i + 1], nn.ReLU)
        if isinstance(module, nn.Linear) and followed_by_relu:
            layers.append(nn.LayerNorm(module.out_features, device=module.weight.device))
    return nn.Sequential(*layers)


def with_batch_renorm(mlp: nn.Module) -> nn.Sequential:
    """``mlp`` with a batch renormalisation before each ``Linear``, its input's included: CrossQ's critic (Bhatt et
    al. 2024, "CrossQ: Batch normalization in deep RL for greater sample efficiency and simplicity"), with
    sb3_contrib's :class:`~sb3_contrib.common.torch_layers.BatchRenorm1d` and CrossQ's numbers (momentum 0.01,
    ε 1e-3; batch statistics for its first 100,000 training-mode passes, then renormalised to the running ones).

    The critic's values of (s, a) and (s', μ(s')) come from one pass in training mode (:class:`~sb3_cheetah.PaperDDPG`
    with ``target_networks=False``), so the statistics it normalises with are those of both: what lets it bootstrap
    from itself without target networks. The same Linear modules are kept, so their initialisation does not change.
    """
    layers: list[nn.Module] = []
    for module in mlp:  # type: ignore[attr-defined]
        if isinstance(module, nn.Linear):
            layers.append(BatchRenorm1d(module.in_features).to(module.weight.device))
        layers.append(module)
    return nn.Sequential(*layers)


class _PenaltyGrad(th.autograd.Function):
    """Identity forward; backward adds the gradient of λ·mean(u²) over the batch's entries, 2λu / numel(u)."""

    @staticmethod
    def forward(ctx: Any, u: th.Tensor, penalty: float) -> th.Tensor:
        ctx.save_for_backward(u)
        ctx.penalty = penalty
        return u.view_as(u)

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor, None]:
        (u,) = ctx.saved_tensors
        return grad + u * (2.0 * ctx.penalty / u.numel()), None


class PreTanhPenalty(nn.Module):
    """Between the actor's last linear layer and its tanh: the identity, whose backward adds the gradient of
    λ·mean(u²) on the pre-tanh output u (the mean over the batch and the action's dimensions). The actor's loss
    so becomes, in every update that back-propagates through it (SB3's and the fast one),

        L(μ) = −mean_s Q(s, tanh u(s)) + λ · mean(u(s)²)

    A saturated tanh (|u| ≫ 1, all actions at their bounds) passes no gradient from Q (tanh' = 1 − tanh² ≈ 0),
    and a deterministic actor there stays put for the rest of a run; the penalty's gradient 2λu does not vanish,
    and Adam's normalised steps bring u back to where Q's gradient flows. SAC's first version regularised its
    pre-tanh mean in the same way (λ = 1e-3; Haarnoja et al. 2018). No parameter, nothing in the state dict; the
    logged ``actor_loss`` is −Q's part alone.
    """

    def __init__(self, penalty: float) -> None:
        super().__init__()
        self.penalty = penalty

    def forward(self, u: th.Tensor) -> th.Tensor:
        return _PenaltyGrad.apply(u, self.penalty) if u.requires_grad else u  # type: ignore[no-any-return]

    def extra_repr(self) -> str:
        return f"penalty={self.penalty}"


def with_pre_tanh_penalty(mlp: nn.Module, penalty: float) -> nn.Sequential:
    """``mlp`` (ending in Linear, Tanh) with a :class:`PreTanhPenalty` before its tanh; the same modules kept."""
    modules = list(mlp)  # type: ignore[call-overload]
    return nn.Sequential(*modules[:-1], PreTanhPenalty(penalty), modules[-1])


class PaperPolicy(TD3Policy):
    """TD3/DDPG policy with the paper's networks and initialisation.

    Actor: state → hidden ReLU layers → tanh output. Critic: [state, action] concatenated at the input → hidden
    ReLU layers → linear output (SB3's ``ContinuousCritic``). Hidden sizes come from ``net_arch`` (default
    [400, 300]).

    :param init: ``"paper"`` (section 6.1, see :func:`paper_init_`) or ``"torch"`` (PyTorch's default init, for
        ablations)
    :param final_layer_bound: bound b of the final layers' U[-b, b] init (paper: 3e-3)
    :param layer_norm: ``"none"`` (the paper's networks), ``"critic"`` or ``"both"``: those networks get a layer
        normalisation after each hidden layer (:func:`with_layer_norm`), their targets too
    :param batch_norm: the critic (and its target) batch-renormalised before each linear layer, as CrossQ's
        (:func:`with_batch_renorm`); not with a layer-normalised critic
    :param pre_tanh_penalty: λ ≥ 0 of a penalty λ·mean(u²) on the actor's pre-tanh output in its loss
        (:class:`PreTanhPenalty`); 0: none (the module is not there at all)
    :param args: passed to :class:`~stable_baselines3.td3.policies.TD3Policy`
    :param kwargs: passed to :class:`~stable_baselines3.td3.policies.TD3Policy`
    """

    def __init__(
        self,
        *args: Any,
        init: InitScheme = "paper",
        final_layer_bound: float = 3e-3,
        layer_norm: LayerNormChoice = "none",
        batch_norm: bool = False,
        pre_tanh_penalty: float = 0.0,
        **kwargs: Any,
    ) -> None:
        self.check_keywords(init, final_layer_bound, layer_norm, batch_norm, pre_tanh_penalty)
        self.init = init
        self.final_layer_bound = final_layer_bound
        self.layer_norm = layer_norm
        self.batch_norm = batch_norm
        self.pre_tanh_penalty = pre_tanh_penalty
        super().__init__(*args, **kwargs)

    @staticmethod
    def check_keywords(
        init: str, final_layer_bound: float, layer_norm: str, batch_norm: bool, pre_tanh_penalty: float = 0.0
    ) -> None:
        """The constructor's checks of its own keywords, in one place: the YAML schema asks them too.

        :raises ValueError: ``keyword=value: what is allowed``
        """
        if init not in INIT_SCHEMES:
            raise ValueError(f"init={init!r}: allowed values are {', '.join(INIT_SCHEMES)}")
        if layer_norm not in LAYER_NORM_CHOICES:
            raise ValueError(f"layer_norm={layer_norm!r}: allowed values are {', '.join(LAYER_NORM_CHOICES)}")
        if final_layer_bound <= 0:
            raise ValueError(f"final_layer_bound={final_layer_bound}: must be > 0")
        if batch_norm and layer_norm != "none":
            # (the actor's layer norm alone would do, but "both" normalises the critic too: one or the other)
            raise ValueError(f"batch_norm={batch_norm}: not with layer_norm={layer_norm!r} (one critic normalisation)")
        if not pre_tanh_penalty >= 0:
            raise ValueError(f"pre_tanh_penalty={pre_tanh_penalty}: must be >= 0")

    @staticmethod
    def bytes_needed(obs_dim: int, n_actions: int, net_arch: list[int] | dict[str, list[int]] | None) -> int:
        """The bytes of the actor and critic in training: five float32 copies of each network's weights (online,
        target, gradients and two optimizer moments). ``net_arch`` as SB3 takes it (None: [400, 300])."""
        arch = net_arch or [400, 300]
        pi, qf = (arch["pi"], arch["qf"]) if isinstance(arch, dict) else (arch, arch)

        def weights(sizes: list[int]) -> int:
            return sum((a + 1) * b for a, b in itertools.pairwise(sizes))

        return 5 * 4 * (weights([obs_dim, *pi, n_actions]) + weights([obs_dim + n_actions, *qf, 1]))

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        actor = super().make_actor(features_extractor)
        if self.layer_norm == "both":
            actor.mu = with_layer_norm(actor.mu)
        if self.pre_tanh_penalty:
            actor.mu = with_pre_tanh_penalty(actor.mu, self.pre_tanh_penalty)
        return actor

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        norm = with_layer_norm if self.layer_norm != "none" else with_batch_renorm if self.batch_norm else None
        if norm is not None:
            for idx, q_net in enumerate(critic.q_networks):
                critic.q_networks[idx] = norm(q_net)
                critic.add_module(f"qf{idx}", critic.q_networks[idx])  # replaces the registered module
        return critic

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        if self.init == "paper":
            paper_init_(linear_layers(self.actor.mu), self.final_layer_bound)  # not a CNN features extractor's
            for q_net in self.critic.q_networks:
                paper_init_(linear_layers(q_net), self.final_layer_bound)
            # Targets start as exact copies (the optimizers hold the same Parameter objects, so they stay valid).
            self.actor_target.load_state_dict(self.actor.state_dict())
            self.critic_target.load_state_dict(self.critic.state_dict())

    def reset_networks(self) -> None:
        """Initialise actor and critic again as at construction (the ``init`` scheme; layer norms to gain 1, shift
        0; batch renormalisations also to their first statistics) and their targets as copies, in place: the same
        Parameter objects, so optimizers and the fast update's flat storages stay bound to them (Nikishin et al.
        2022, "The primacy bias in deep RL")."""
        with th.no_grad():
            nets = [self.actor.mu, *self.critic.q_networks]
            for net in nets:
                for module in net.modules():
                    if isinstance(module, nn.LayerNorm) or (isinstance(module, nn.Linear) and self.init == "torch"):
                        module.reset_parameters()
                    elif isinstance(module, BatchRenorm):  # (it has no reset_parameters)
                        fresh = BatchRenorm1d(module.num_features, module.eps, module.momentum)
                        for name, tensor in [*module.named_parameters(), *module.named_buffers()]:
                            tensor.copy_(fresh.state_dict()[name])
                if self.init == "paper":
                    paper_init_(linear_layers(net), self.final_layer_bound)
            self.actor_target.load_state_dict(self.actor.state_dict())  # copies into the targets' own tensors
            self.critic_target.load_state_dict(self.critic.state_dict())

    # Set by PaperDDPG (its actor_average): whether the actor's Polyak average in actor_target acts, not the actor.
    act_with_target = False

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # DDPG's actions are deterministic (noise is added outside), as in TD3Policy._predict.
        return (self.actor_target if self.act_with_target else self.actor)(observation)

    def set_training_mode(self, mode: bool) -> None:
        # SB3 toggles the mode around every rollout step and update; walking the modules each time is not free.
        if getattr(self, "_mode", None) is not mode:
            super().set_training_mode(mode)
            self._mode = mode

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(init=self.init, final_layer_bound=self.final_layer_bound, layer_norm=self.layer_norm)
        if self.batch_norm:  # (a model saved without it loads in a version that does not know the keyword)
            data.update(batch_norm=True)
        if self.pre_tanh_penalty:
            data.update(pre_tanh_penalty=self.pre_tanh_penalty)
        return data


class PaperMultiInputPolicy(PaperPolicy):
    """:class:`PaperPolicy` on dict observations: SB3's ``CombinedExtractor`` features, the paper's MLPs and init.

    On a dict holding one vector it builds, draws and computes what :class:`PaperPolicy` does on that vector
    flattened (SB3's ``test_dict_env.py::test_consistency``).
    """

    def __init__(
        self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any
    ) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)
