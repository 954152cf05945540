"""The actor's pre-tanh penalty (``PaperPolicy(pre_tanh_penalty=λ)``): L(μ) = −mean Q(s, tanh u) + λ·mean(u²), as a
plain torch loss computes it, on SB3's update and the fast one; off by default, and the way out of a saturated tanh."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.config import ConfigError, resolve
from sb3_cheetah.fast import Batch
from sb3_cheetah.policies import PreTanhPenalty

PENALTY = 0.05


def model(penalty: float = PENALTY, **kwargs: object) -> PaperDDPG:
    settings: dict = {"learning_starts": 0, "batch_size": 8, "buffer_size": 100, "seed": 0, "device": "cpu"}
    policy = {"net_arch": [32, 24], "pre_tanh_penalty": penalty, **kwargs.pop("policy_kwargs", {})}  # type: ignore[dict-item]
    return PaperDDPG(env=gym.make("Pendulum-v1"), policy_kwargs=policy, **{**settings, **kwargs})


def batches(n: int, seed: int = 1) -> list[tuple[ReplayBufferSamples, Batch]]:
    rng = th.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        obs, next_obs = th.randn(8, 3, generator=rng), th.randn(8, 3, generator=rng)
        samples = ReplayBufferSamples(
            obs, th.rand(8, 1, generator=rng) * 2 - 1, next_obs, (th.rand(8, 1, generator=rng) < 0.2).float(),
            th.randn(8, 1, generator=rng), None,
        )  # fmt: skip
        out.append((samples, Batch(obs, samples.actions, samples.rewards, next_obs, 1 - samples.dones)))
    return out


def test_its_gradient_is_the_explicit_losses_and_it_is_off_by_default() -> None:
    m = model()
    mu = m.actor.mu
    assert isinstance(mu[-2], PreTanhPenalty) and isinstance(mu[-1], th.nn.Tanh)
    plain = th.nn.Sequential(*[layer for layer in mu if not isinstance(layer, PreTanhPenalty)])  # the same modules
    obs = th.randn(16, 3, generator=th.Generator().manual_seed(0)) * 50  # large inputs: u far beyond tanh's range
    weight = th.randn(16, 1)

    def grads(loss: th.Tensor) -> list[th.Tensor]:
        return [g.clone() for g in th.autograd.grad(loss, list(mu.parameters()))]

    ours = grads((weight * mu(obs)).mean())
    u = plain[:-1](obs)
    reference = grads((weight * th.tanh(u)).mean() + PENALTY * u.pow(2).mean())  # plain torch, the loss written out
    for a, b in zip(ours, reference, strict=True):
        th.testing.assert_close(a, b, rtol=1e-6, atol=1e-9)
    assert not th.equal(ours[-1], grads((weight * plain(obs)).mean())[-1])  # the penalty's term is there
    with th.no_grad():
        assert th.equal(mu(obs), plain(obs))  # the identity in the forward pass
    assert not any(isinstance(x, PreTanhPenalty) for x in model(0.0).actor.modules())
    assert resolve({"n_timesteps": 20000})["policy_kwargs"]["pre_tanh_penalty"] == 0.0
    with pytest.raises(ConfigError, match=r"^policy_kwargs.pre_tanh_penalty=-0.1 is invalid"):
        resolve({"n_timesteps": 20000, "policy_kwargs": {"pre_tanh_penalty": -0.1}})


@pytest.mark.parametrize("targets", [True, False], ids=["ddpg", "crossq"])
def test_the_fast_update_computes_what_sb3s_update_computes(targets: bool) -> None:
    extra: dict = {} if targets else {"target_networks": False, "policy_kwargs": {"batch_norm": True}}
    fast, stock = model(**extra), model(fast=False, **extra)
    assert fast._fast_update is not None and not fast._fast_update.native_applies()  # the Python step
    stock.policy.load_state_dict(fast.policy.state_dict())
    stock.set_logger(configure(None, [""]))
    for samples, batch in batches(5):
        fast._fast_update.step(batch, fast.gamma, fast.tau)
        stock.replay_buffer.sample = lambda *args, s=samples, **kw: s  # type: ignore[method-assign]
        stock.train(gradient_steps=1, batch_size=8)
    ours, theirs = fast.policy.state_dict(), stock.policy.state_dict()
    for key in ours:
        np.testing.assert_allclose(ours[key].numpy(), theirs[key].numpy(), rtol=1e-4, atol=2e-6, err_msg=key)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_a_saturated_actor_moves_back_only_with_the_penalty(fast: bool) -> None:
    """Every action at its bound (u ≈ 10, where float32's tanh is exactly ±1): Q passes the actor no gradient, so
    without the penalty no update moves it at all; with it, u shrinks."""
    runs = {}
    for penalty in (0.0, PENALTY):
        m = model(penalty, fast=fast, learning_rate=1e-2)
        m.set_logger(configure(None, [""]))
        with th.no_grad():
            last = [x for x in m.actor.mu if isinstance(x, th.nn.Linear)][-1]
            last.bias.fill_(10.0)
        before = [p.detach().clone() for p in m.actor.parameters()]
        for samples, batch in batches(20):
            if m._fast_update is not None:
                m._fast_update.step(batch, m.gamma, m.tau)
            else:
                m.replay_buffer.sample = lambda *args, s=samples, **kw: s  # type: ignore[method-assign]
                m.train(gradient_steps=1, batch_size=8)
        runs[penalty] = (before, [p.detach() for p in m.actor.parameters()], last.bias.item())
    before, after, _ = runs[0.0]
    assert all(th.equal(a, b) for a, b in zip(before, after, strict=True))
    assert runs[PENALTY][2] < 10.0 - 0.1  # 20 Adam steps of about lr each, towards 0
