"""What the algorithm computes does not depend on how it is run, on any CPU.

The float rounding of the matrix products depends on the CPU's kernels, so no number is pinned here: these tests
compare two paths of the same computation on the machine that runs them. That a change moved no number since an
earlier commit is checked on one machine by ``python tools/compare_numbers.py REF`` (README, "Contributing").
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.logger import configure

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.fast import Batch, native
from sb3_cheetah.noise import OrnsteinUhlenbeckNoise


def paper_run(num_threads: int | None, cpp: bool, steps: int = 1500, seed: int = 7) -> PaperDDPG:
    """The paper's setting (OU noise, batch 32, buffer 10,000), 500 random steps then ``steps - 500`` updates."""
    noise = OrnsteinUhlenbeckNoise(sigma=0.1, theta=1.0, dt=1.0, increments="uniform")
    env = gym.make("HalfCheetah-v5")
    model = PaperDDPG(
        env=env, seed=seed, device="cpu", learning_starts=500, action_noise=noise, num_threads=num_threads
    )
    assert model._fast_update is not None
    if not cpp:
        model._fast_update._native = None  # the Python step
    previous = th.get_num_threads()
    try:
        model.learn(steps)
    finally:
        th.set_num_threads(previous)
    assert (model._fast_update._native is not None) is cpp
    return model


def parameters(model: PaperDDPG) -> list[th.Tensor]:
    return [t.clone() for t in model.policy.state_dict().values()]


@pytest.mark.slow
def test_a_seeded_run_is_the_same_to_the_bit_on_one_or_two_threads_and_the_cpp_or_python_step() -> None:
    """The same seed twice gives the same weights, and so do one thread, two threads (the C++ step's own) and the
    Python step instead of the C++ one: 1,000 updates and 1,500 environment steps, every parameter and target equal
    to the last bit."""
    assert native.module() is not None, "the C++ update did not build"
    reference = parameters(paper_run(None, cpp=True))
    for num_threads, cpp in ((None, True), (1, True), (2, True), (1, False)):
        assert all(th.equal(a, b) for a, b in zip(reference, parameters(paper_run(num_threads, cpp)), strict=True)), (
            f"num_threads={num_threads}, C++ step {cpp}"
        )
    other_seed = parameters(paper_run(None, cpp=True, steps=600, seed=8))
    assert not all(th.equal(a, b) for a, b in zip(reference, other_seed, strict=True))


def flat_weights(model: DDPG) -> th.Tensor:
    return th.cat([t.flatten() for t in model.policy.state_dict().values()])


@pytest.mark.slow
def test_the_fast_update_is_sb3s_update_at_every_state_of_300_updates(cheetah) -> None:
    """Along 300 fast updates (the C++ step where it builds) on real HalfCheetah transitions, every 10th state —
    weights, targets and Adam moments — is copied into SB3's own DDPG, and both take one update on the same minibatch:
    SB3's ``TD3.train`` (autograd, ``torch.optim.Adam``) and the fast update land at the same weights up to float32
    rounding, under 0.1% of the update's own length (a wrong gradient, learning rate, γ or τ puts it near 100%).

    One update at a time, from the same state: two whole trainings part after about 50 updates whatever computes
    them, as float32 rounding differences grow through Adam's normalisation (measured: 2e-5 apart after 50, 0.07
    after 100, for the Python step as well as the C++ one)."""
    collector = PaperDDPG(env=cheetah, seed=1, device="cpu")  # 2,000 uniform random steps, no update
    collector.learn(2000)
    fast = PaperDDPG(env=cheetah, seed=0, device="cpu", critic_learning_rate=2e-3)
    stock = DDPG("MlpPolicy", cheetah, learning_rate=1e-3, batch_size=32, tau=0.005, gamma=0.99, device="cpu")
    stock.set_logger(configure(None, [""]))
    stock._update_learning_rate = lambda optimizers: None  # type: ignore[method-assign]  # keep the two rates
    np.random.seed(2)
    ratios = []
    for i in range(301):
        samples = collector.replay_buffer.sample(32)  # SB3's sample: d = done · (1 − timeout)
        batch = Batch(
            samples.observations, samples.actions, samples.rewards, samples.next_observations, 1 - samples.dones
        )
        check = i % 10 == 0 and i > 0  # from the second update, Adam's state exists
        if check:
            stock.set_parameters(fast.get_parameters(), device="cpu")  # policy and both optimizers, per parameter
            before = flat_weights(stock)
            stock.replay_buffer.sample = lambda *args, s=samples, **kwargs: s  # type: ignore[method-assign]
            stock.train(gradient_steps=1, batch_size=32)
        fast._fast_update.step(batch, fast.gamma, fast.tau)  # type: ignore[union-attr]
        if check:
            ours, theirs = flat_weights(fast), flat_weights(stock)
            ratios.append(float((ours - theirs).norm() / (theirs - before).norm()))
    assert fast._fast_update.native_applies() is (native.module() is not None)  # type: ignore[union-attr]
    assert stock.critic.optimizer.param_groups[0]["lr"] == 2e-3  # the critic's own rate came with its state
    print(f"max distance / update length over {len(ratios)} states: {max(ratios):.3g}")
    assert max(ratios) < 1e-3
