"""PaperDDPG end to end on real environments: seeding, warm-up, noise time, learning, TensorBoard."""

from __future__ import annotations

import glob
import os
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_cheetah import bench, threads
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.noise import AdaptiveGaussianNoise, GaussianNoise, OrnsteinUhlenbeckNoise


def train_briefly(env: gym.Env, fast: bool, seed: int = 3) -> PaperDDPG:
    noise = OrnsteinUhlenbeckNoise(sigma=0.1, theta=1.0, dt=1.0, increments="uniform", shape=(6,))
    model = PaperDDPG(env=env, seed=seed, device="cpu", learning_starts=100, action_noise=noise, fast=fast)
    model.learn(300)
    return model


@pytest.mark.slow
@pytest.mark.parametrize("fast", [True, False])
def test_same_seed_same_parameters(fast: bool) -> None:
    a = train_briefly(gym.make("HalfCheetah-v5"), fast)
    b = train_briefly(gym.make("HalfCheetah-v5"), fast)
    for p, q in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        assert th.equal(p, q)
    c = train_briefly(gym.make("HalfCheetah-v5"), fast, seed=4)
    assert not th.equal(next(a.policy.parameters()), next(c.policy.parameters()))


def test_initial_steps_are_uniform_random(cheetah) -> None:
    # With zero noise the policy's actions are ~0 (final layer init ±3e-3): uniform random ones fill [-1, 1].
    silent = GaussianNoise(sigma=0.0, shape=(6,))
    model = PaperDDPG(env=cheetah, seed=0, device="cpu", learning_starts=2000, buffer_size=3000, action_noise=silent)
    model.learn(2500)
    warmup, first_policy_action = model.replay_buffer.actions[:2000, 0], model.replay_buffer.actions[2000, 0]
    assert warmup.min() < -0.99 and warmup.max() > 0.99
    np.testing.assert_allclose(warmup.std(0), 1 / np.sqrt(3), atol=5 * 0.6 / np.sqrt(2 * 2000))
    assert np.abs(first_policy_action).max() < 0.05  # step 2001: the untrained actor, no longer uniform draws


def test_adaptive_noise_follows_num_timesteps_through_save_load(cheetah, tmp_path) -> None:
    noise = AdaptiveGaussianNoise(sigma_max=0.4, sigma_min=0.0, decay_period=1000, shape=(6,))
    model = PaperDDPG(env=cheetah, seed=0, device="cpu", learning_starts=100, action_noise=noise)
    model.learn(400)
    assert model.current_noise_sigma == pytest.approx(noise.sigma_at(400))
    model.save(tmp_path / "m.zip")
    loaded = PaperDDPG.load(tmp_path / "m.zip", env=cheetah, device="cpu")
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps == 600
    assert loaded.current_noise_sigma == pytest.approx(noise.sigma_at(600))


@pytest.mark.slow
def test_learns_pendulum() -> None:
    env = gym.make("Pendulum-v1")
    noise = GaussianNoise(sigma=0.1, shape=(1,))
    # Small networks: the test is of learning, not of the cheetah's 400-300 (which takes eight times as long here).
    # A random policy scores about -1,200; seeds 0-5 of this setting reached -126 to -214.
    settings = {"buffer_size": 15_000, "learning_starts": 1000, "batch_size": 64, "gamma": 0.98}
    model = PaperDDPG(
        env=env, seed=0, device="cpu", action_noise=noise, policy_kwargs={"net_arch": [64, 64]}, **settings
    )
    model.learn(10_000)
    mean_return, _ = evaluate_policy(model, gym.make("Pendulum-v1"), n_eval_episodes=10, deterministic=True)
    assert mean_return > -400


@pytest.mark.slow
def test_cheetah_tensorboard_losses(cheetah, tmp_path) -> None:
    model = PaperDDPG(
        env=cheetah,
        seed=0,
        device="cpu",
        learning_starts=1000,
        tensorboard_log=str(tmp_path),
        action_noise=OrnsteinUhlenbeckNoise(sigma=0.1, shape=(6,)),
    )
    model.learn(2000, log_interval=1)
    (event_file,) = glob.glob(str(tmp_path / "DDPG_1" / "events.out.tfevents.*"))
    acc = EventAccumulator(event_file)
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/actor_loss", "train/critic_loss", "train/q_mean", "noise/sigma"} <= tags
    steps = [e.step for e in acc.Scalars("train/critic_loss")]
    assert steps == [2000]  # episodes end at 1000 and 2000; losses exist only after learning starts
    assert np.isfinite(acc.Scalars("train/critic_loss")[0].value)


def test_default_threads_follow_the_update_size_and_the_cpus_this_process_may_use() -> None:
    code = (
        "import os, torch\n"
        "from sb3_cheetah.threads import default_threads\n"
        "small, large = default_threads(32), default_threads(256)\n"
        "os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})\n"
        "print(small, large, default_threads(256))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    small, large, one_cpu = map(int, out)
    assert small == 1  # batch 32: a second thread gains little and collapses under load
    assert large in (1, 2) and large <= len(os.sched_getaffinity(0))
    assert one_cpu == 1  # never more threads than the CPUs this process may run on


@pytest.mark.slow
def test_a_run_with_two_threads_drops_to_one_when_other_programs_load_the_cpu(monkeypatch) -> None:
    monkeypatch.setattr(threads, "usable_cpus", lambda: 2)
    monkeypatch.setattr(threads, "load_of_others", lambda: 0.1)
    # the check runs every RECHOOSE_EVERY updates (5,000): every 100 here, so that two threads on a CPU the other
    # test process shares run a few hundred updates, not ten thousand
    monkeypatch.setattr(threads, "RECHOOSE_EVERY", 100)
    assert threads.default_threads(256) == 2 and threads.default_threads(64) == 1
    assert threads.default_threads(32, own_threads=True) == 2  # the C++ update's own second thread pays at batch 32
    model = PaperDDPG(
        "MlpPolicy", "Pendulum-v1", learning_starts=100, batch_size=256, seed=0, policy_kwargs={"net_arch": [8]}
    )
    try:
        model.learn(150)
        assert th.get_num_threads() == 2  # idle at the start: two threads for batch 256
        monkeypatch.setattr(threads, "load_of_others", lambda: 2.0)  # two busy programs on the 2 CPUs
        model.learn(100, reset_num_timesteps=False)  # past update 100: the check
        assert th.get_num_threads() == 1
        monkeypatch.setattr(threads, "load_of_others", lambda: 0.0)  # they ended: two threads again
        model.learn(100, reset_num_timesteps=False)  # past update 200
        assert th.get_num_threads() == 2
    finally:
        th.set_num_threads(1)


@pytest.mark.slow
def test_the_cpp_update_takes_its_second_thread_on_an_idle_cpu_and_torch_one(monkeypatch) -> None:
    monkeypatch.setattr(threads, "usable_cpus", lambda: 2)
    monkeypatch.setattr(threads, "load_of_others", lambda: 0.1)
    model = PaperDDPG("MlpPolicy", "Pendulum-v1", learning_starts=100, seed=0, policy_kwargs={"net_arch": [8]})
    assert model._fast_update is not None and model._fast_update.own_threads(32)
    try:
        model.learn(200)
        assert model._threads == 2 and model._fast_update.two_threads and th.get_num_threads() == 1
        monkeypatch.setattr(threads, "load_of_others", lambda: 1.0)  # one busy program: one idle CPU left
        model.learn(100)
        assert model._threads == 1 and not model._fast_update.two_threads
    finally:
        th.set_num_threads(1)


def test_load_of_others_sees_busy_programs_now_and_not_this_processs_threads() -> None:
    # Other tests run beside this one (pytest -n 2) and their load comes and goes: two busy programs start and
    # end three times, and at least one of the three looks must show both (the load average takes a minute).
    seen = []
    for _ in range(3):
        before = threads.load_of_others()
        busy = [subprocess.Popen(bench.busy_command()) for _ in range(2)]
        try:
            time.sleep(0.5)  # both started and spinning
            seen.append(threads.load_of_others() - before)
        finally:
            for p in busy:
                p.kill()
                p.wait()
    assert max(seen) >= 1.5, seen
    assert threads.own_running() >= 1  # the thread reading it, excluded from the count above
