"""``actor_average``: with CrossQ's update (no target networks), the acting actor is a Polyak average of the actor's
weights, kept in the policy's ``actor_target``; the critic's target and the actor's loss still read the actor."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure
from test_crossq import model as crossq_model

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.config import ConfigError, resolve

AVERAGE = 0.1  # large, so that a few updates move the average far from both the first and the last actor


def model(**kwargs: object) -> PaperDDPG:
    """test_crossq's small CrossQ model on Pendulum, its average acting, the actor on every second update."""
    return crossq_model(**{"actor_average": AVERAGE, "policy_delay": 2, **kwargs})


def actor_weights(m: PaperDDPG, target: bool = False) -> list[np.ndarray]:
    net = m.policy.actor_target if target else m.policy.actor
    return [p.detach().numpy().astype(np.float64) for p in net.parameters()]


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_the_acting_actor_is_the_polyak_average_of_the_actor_after_each_of_its_updates(fast: bool) -> None:
    m = model(fast=fast)
    m.set_logger(configure(None, [""]))
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, next_obs = rng.normal(size=(1, 3)).astype(np.float32), rng.normal(size=(1, 3)).astype(np.float32)
        action, reward = rng.uniform(-1, 1, size=(1, 1)).astype(np.float32), rng.normal(size=1)
        m.replay_buffer.add(obs, next_obs, action, reward, np.array([False]), [{}])  # type: ignore[union-attr]
    average = actor_weights(m)  # the average starts as the actor
    assert all(np.array_equal(a, b) for a, b in zip(average, actor_weights(m, target=True), strict=True))
    for update in range(1, 7):
        before = actor_weights(m)
        m.train(1, 8)
        after = actor_weights(m)
        moved = any(not np.array_equal(a, b) for a, b in zip(before, after, strict=True))
        assert moved == (update % 2 == 0)  # policy_delay 2: the actor (and so its average) on every second update
        if moved:  # eq. (11) with τ̄, by hand in float64
            average = [(1 - AVERAGE) * a + AVERAGE * x for a, x in zip(average, after, strict=True)]
        for ours, reference in zip(actor_weights(m, target=True), average, strict=True):
            np.testing.assert_allclose(ours, reference, rtol=1e-5, atol=1e-7)
    # three actor updates: the average is neither the first nor the last actor
    assert not np.allclose(actor_weights(m, target=True)[-1], actor_weights(m)[-1])


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "sb3"])
def test_predict_exploration_and_a_reloaded_model_act_with_the_average(fast: bool, tmp_path) -> None:
    m = model(fast=fast)
    m.learn(120)
    obs = np.array([[0.3, -0.8, 1.2]], np.float32)
    with th.no_grad():
        by_average = m.policy.actor_target(th.as_tensor(obs)).numpy()
        by_actor = m.policy.actor(th.as_tensor(obs)).numpy()
    assert not np.allclose(by_average, by_actor)
    action, _ = m.predict(obs, deterministic=True)
    np.testing.assert_allclose(action, m.policy.unscale_action(by_average), rtol=1e-6)
    if fast:  # the fast path's own action selection (exploration) reads the same weights
        m._last_obs = obs
        m.action_noise = None
        np.testing.assert_allclose(m._sample_action(0)[1], by_average, rtol=1e-6)
    m.save(tmp_path / "m.zip")
    back = PaperDDPG.load(tmp_path / "m.zip", device="cpu")
    assert back.actor_average == AVERAGE
    np.testing.assert_array_equal(back.predict(obs, deterministic=True)[0], action)


def test_without_it_the_actor_itself_acts() -> None:
    m = model(actor_average=0.0)
    m.learn(120)
    obs = th.as_tensor([[0.3, -0.8, 1.2]])
    with th.no_grad():
        np.testing.assert_array_equal(m.policy(obs).numpy(), m.policy.actor(obs).numpy())
    assert all(
        th.equal(p, q) for p, q in zip(m.policy.actor_target.parameters(), model().actor.parameters(), strict=True)
    )


def test_with_target_networks_or_out_of_range_it_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match=r"^actor_average=0.1: needs target_networks=false$"):
        model(target_networks=True, policy_kwargs={"net_arch": [32, 24]})
    with pytest.raises(ValueError, match=r"^actor_average=1.5: must be in \[0, 1\]"):
        model(actor_average=1.5)
    with pytest.raises(ConfigError, match=r"^actor_average=0.005 is invalid: needs target_networks=false$"):
        resolve({"actor_average": 0.005, "n_timesteps": 1000})
