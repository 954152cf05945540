"""Resets: the networks start afresh in place (same objects, the init's bounds, targets equal, optimizers zeroed),
at every interval but the last step, on both updates."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest
import torch as th
from torch import nn

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.policies import linear_layers


def trained(fast: bool, **kwargs: object) -> PaperDDPG:
    model = PaperDDPG(
        env=gym.make("Pendulum-v1"),
        fast=fast,
        learning_starts=100,
        batch_size=16,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32, 24], "layer_norm": "critic"},
        **kwargs,  # type: ignore[arg-type]
    )
    return model.learn(300)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_a_reset_initialises_the_networks_again_in_place(fast: bool) -> None:
    model = trained(fast)
    policy = model.policy
    params = {name: p for name, p in policy.named_parameters()}
    pointers = {name: p.data_ptr() for name, p in params.items()}
    before = {name: p.detach().clone() for name, p in params.items()}
    model.reset_networks()
    after = dict(policy.named_parameters())
    assert all(after[n] is params[n] and after[n].data_ptr() == pointers[n] for n in params)  # the same tensors
    moved = [n for n in params if not th.equal(before[n], after[n])]
    assert any(n.startswith("actor.") for n in moved) and any(n.startswith("critic.") for n in moved)
    # section 6.1's bounds again: hidden layers U[-1/sqrt(fan-in), 1/sqrt(fan-in)], final layers U[-3e-3, 3e-3]
    for net in (policy.actor.mu, policy.critic.q_networks[0]):
        layers = linear_layers(net)
        for layer in layers[:-1]:
            bound = 1 / math.sqrt(layer.in_features)
            assert layer.weight.abs().max() <= bound and layer.weight.abs().max() > 0.9 * bound
        assert layers[-1].weight.abs().max() <= 3e-3
        for norm in (m for m in net.modules() if isinstance(m, nn.LayerNorm)):
            assert th.equal(norm.weight, th.ones_like(norm.weight)) and th.equal(norm.bias, th.zeros_like(norm.bias))
    for online, target in ((policy.actor, policy.actor_target), (policy.critic, policy.critic_target)):
        for a, b in zip(online.state_dict().values(), target.state_dict().values(), strict=True):
            assert th.equal(a, b)
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        states = [v for state in optimizer.state.values() for v in state.values() if isinstance(v, th.Tensor)]
        assert states and all(not v.any() for v in states)
    # and training goes on from there on the same update
    model.learn(100, reset_num_timesteps=False)
    assert all(th.isfinite(p).all() for p in policy.parameters())
    assert fast is (model._fast_update is not None)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_resets_come_every_interval_but_not_at_the_end(fast: bool) -> None:
    # 300 steps, every 100: at 100 and 200, not at 300 (the final policy is the trained one)
    assert trained(fast, reset_interval=100)._resets == 2
    assert not hasattr(trained(fast), "_resets")


def test_a_reset_count_survives_save_and_load(tmp_path) -> None:
    model = trained(True, reset_interval=100)
    model.save(tmp_path / "m.zip")
    loaded = PaperDDPG.load(tmp_path / "m.zip", env=gym.make("Pendulum-v1"), device="cpu")
    assert loaded._resets == 2 and loaded.reset_interval == 100
    with pytest.raises(ValueError, match="reset_interval=-1"):
        PaperDDPG(env=gym.make("Pendulum-v1"), reset_interval=-1)
