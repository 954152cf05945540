"""Proof of sameness: one fast update equals one SB3 DDPG update from the same weights and minibatch."""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_cheetah import bench, threads
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.buffers import FIFOReplayBuffer
from sb3_cheetah.fast import Batch, BufferSampler, native
from sb3_cheetah.fast.sampler import from_samples


def random_batch(rng: th.Generator, size: int = 32, n_step: bool = False) -> ReplayBufferSamples:
    obs, next_obs = th.randn(size, 17, generator=rng), th.randn(size, 17, generator=rng)
    actions = th.rand(size, 6, generator=rng) * 2 - 1
    rewards = th.randn(size, 1, generator=rng)
    dones = (th.rand(size, 1, generator=rng) < 0.2).float()
    # an n-step sample (SB3's NStepReplayBuffer) carries its bootstrap discount γ^m, m = 1..3
    discounts = 0.99 ** th.randint(1, 4, (size, 1), generator=rng).float() if n_step else None
    return ReplayBufferSamples(obs, actions, next_obs, dones, rewards, discounts)


# batch 256 also covers the oneDNN linear+ReLU forward the fast path uses from batch 128 up; the Adam options go
# through the direct fused-Adam call (amsgrad, weight decay) or back to optimizer.step() (foreach)
@pytest.mark.parametrize(
    ("optimizer", "batch_size", "optimizer_kwargs", "n_step"),
    [
        ("adam", 32, {}, False),
        ("rmsprop", 32, {}, False),
        ("sgd", 32, {}, False),
        ("adam", 256, {}, False),
        ("adam", 32, {"amsgrad": True, "weight_decay": 1e-2}, False),
        ("adam", 32, {"foreach": True}, False),
        ("adam", 32, {"betas": (0.5, 0.999)}, True),  # CrossQ's β1 on n-step samples
    ],
)
def test_fast_update_equals_stock_update(
    cheetah, optimizer: str, batch_size: int, optimizer_kwargs: dict, n_step: bool
) -> None:
    fast = PaperDDPG(
        env=cheetah,
        seed=0,
        device="cpu",
        optimizer=optimizer,
        critic_learning_rate=2e-3,
        policy_kwargs={"optimizer_kwargs": optimizer_kwargs},
    )
    stock = DDPG(
        "MlpPolicy",
        cheetah,
        learning_rate=1e-3,
        batch_size=32,
        tau=0.005,
        gamma=0.99,
        device="cpu",
        policy_kwargs={
            "net_arch": [400, 300],
            "optimizer_class": type(fast.actor.optimizer),
            "optimizer_kwargs": optimizer_kwargs,
        },
    )
    stock.policy.load_state_dict(fast.policy.state_dict())
    stock.set_logger(configure(None, [""]))
    stock.critic.optimizer.param_groups[0]["lr"] = 2e-3
    stock._update_learning_rate = lambda optimizers: None  # keep the two rates SB3 would overwrite with one

    rng = th.Generator().manual_seed(1)
    for _ in range(3):  # several steps, so optimizer moments matter
        samples = random_batch(rng, batch_size, n_step)
        batch = from_samples(samples)  # an n-step batch holds its discounts: the update runs with γ = 1
        fast._fast_update.step(batch, 1.0 if n_step else fast.gamma, fast.tau)  # type: ignore[union-attr]
        stock.replay_buffer.sample = lambda *args, s=samples, **kwargs: s  # the same minibatch for SB3
        stock.train(gradient_steps=1, batch_size=batch_size)

    direct = optimizer == "adam" and "foreach" not in optimizer_kwargs
    assert fast._fast_update.critic_step.direct is direct  # type: ignore[union-attr]
    for net in ("actor", "critic", "actor_target", "critic_target"):
        ours, theirs = getattr(fast.policy, net).state_dict(), getattr(stock.policy, net).state_dict()
        for key in ours:
            np.testing.assert_allclose(
                ours[key].numpy(), theirs[key].numpy(), rtol=1e-4, atol=2e-6, err_msg=f"{net}.{key}"
            )
    # and the weights did move (the comparison is not between two untouched copies)
    assert not th.equal(fast.policy.actor.mu[0].weight, PaperDDPG(env=cheetah, seed=0, device="cpu").actor.mu[0].weight)


@pytest.mark.parametrize("target_networks", [True, False], ids=["ddpg", "crossq"])
def test_delayed_policy_updates_are_the_ones_sb3s_update_makes(cheetah, target_networks: bool) -> None:
    settings: dict = {"env": cheetah, "seed": 0, "device": "cpu", "policy_delay": 2, "learning_starts": 0}
    if not target_networks:
        settings |= {"target_networks": False, "policy_kwargs": {"batch_norm": True}}
    fast, stock = PaperDDPG(**settings), PaperDDPG(fast=False, **settings)
    stock.policy.load_state_dict(fast.policy.state_dict())
    initial = {k: v.clone() for k, v in fast.policy.state_dict().items()}
    rng = th.Generator().manual_seed(2)
    for update in range(1, 6):
        samples = random_batch(rng)
        fast._sampler.sample = lambda *args, s=samples, **kwargs: from_samples(s)  # type: ignore[method-assign]
        stock.replay_buffer.sample = lambda *args, s=samples, **kwargs: s  # type: ignore[method-assign,union-attr]
        for m in (fast, stock):
            m.set_logger(configure(None, [""]))
            m.train(gradient_steps=1, batch_size=32)
        ours = fast.policy.state_dict()
        # the actor (and the targets) move on the second and fourth updates only, the critic on each
        assert th.equal(ours["actor.mu.0.weight"], initial["actor.mu.0.weight"]) is (update == 1)
        assert not th.equal(
            ours["critic.qf0.0.weight" if target_networks else "critic.qf0.1.weight"],
            initial["critic.qf0.0.weight" if target_networks else "critic.qf0.1.weight"],
        )
        if update % 2:  # after an update without the actor, the actor is the one of the update before
            previous_actor = {k: v.clone() for k, v in ours.items() if k.startswith("actor")}
        else:
            assert not th.equal(ours["actor.mu.0.weight"], previous_actor["actor.mu.0.weight"])
    theirs = stock.policy.state_dict()
    atol = 2e-6 if target_networks else 1e-5  # the renormalisation by hand rounds otherwise (fast.renorm)
    for key in ours:
        np.testing.assert_allclose(ours[key].numpy(), theirs[key].numpy(), rtol=1e-4, atol=atol, err_msg=key)


@pytest.mark.parametrize("layer_norm", ["critic", "both"])
def test_fast_update_with_layer_norm_equals_sb3s_autograd_update(cheetah, layer_norm: str) -> None:
    """With layer-normalised hidden layers the fast path computes what autograd computes in SB3's ``train``."""
    kwargs = {"env": cheetah, "seed": 0, "device": "cpu", "critic_learning_rate": 2e-3}
    fast = PaperDDPG(**kwargs, policy_kwargs={"layer_norm": layer_norm})
    stock = PaperDDPG(**kwargs, policy_kwargs={"layer_norm": layer_norm}, fast=False)
    assert fast._fast_update is not None and stock._fast_update is None
    stock.policy.load_state_dict(fast.policy.state_dict())
    stock.set_logger(configure(None, [""]))
    rng = th.Generator().manual_seed(1)
    for _ in range(3):
        samples = random_batch(rng)
        batch = Batch(
            samples.observations, samples.actions, samples.rewards, samples.next_observations, 1 - samples.dones
        )
        fast._fast_update.step(batch, fast.gamma, fast.tau)
        stock.replay_buffer.sample = lambda *args, s=samples, **kwargs: s  # type: ignore[method-assign]
        stock.train(gradient_steps=1, batch_size=32)
    moved = 0
    for net in ("actor", "critic", "actor_target", "critic_target"):
        ours, theirs = getattr(fast.policy, net).state_dict(), getattr(stock.policy, net).state_dict()
        initial = getattr(PaperDDPG(**kwargs, policy_kwargs={"layer_norm": layer_norm}).policy, net).state_dict()
        for key in ours:
            np.testing.assert_allclose(ours[key].numpy(), theirs[key].numpy(), rtol=1e-4, atol=2e-6, err_msg=key)
            moved += ".1." in key and not th.equal(ours[key], initial[key])  # a LayerNorm gain or shift learned
    assert moved >= 2  # the critic's and its target's first LayerNorm parameters, at least


@pytest.mark.slow
@pytest.mark.parametrize("batch_size", [32, 128, 256])
@pytest.mark.parametrize("two_threads", [False, True], ids=["one-thread", "two-threads"])
@pytest.mark.parametrize("layer_norm", ["none", "critic", "both"])
def test_cpp_update_computes_the_python_update_to_the_bit(
    cheetah, layer_norm: str, two_threads: bool, batch_size: int
) -> None:
    """The C++ step (compiled here: CI has the compiler), on one thread and on two, against the Python step, 40
    updates from the same weights on the same batches: every parameter, target, Adam moment and logged mean equal
    to the last bit. Two threads are the C++ step's own at batches 32 and 128 (from 128 the forward passes use
    oneDNN's linear + ReLU) and torch's intra-op threads (both steps on them) at batch 256."""
    assert native.module() is not None, "the C++ update did not build"
    cpp, python = (PaperDDPG(env=cheetah, seed=0, device="cpu", policy_kwargs={"layer_norm": layer_norm}) for _ in "ab")
    python._fast_update._native = None  # type: ignore[union-attr]
    own = two_threads and batch_size < threads.OWN_THREADS_BELOW
    torch_threads = cpp._fast_update.use_threads(2 if two_threads else 1, batch_size)  # type: ignore[union-attr]
    assert cpp._fast_update.two_threads is own  # type: ignore[union-attr]
    assert torch_threads == (2 if two_threads and not own else 1)
    previous = th.get_num_threads()
    th.set_num_threads(torch_threads)
    try:
        rng = th.Generator().manual_seed(3)
        for i in range(40):
            samples = random_batch(rng, batch_size)
            batch = Batch(
                samples.observations, samples.actions, samples.rewards, samples.next_observations, 1 - samples.dones
            )
            if i == 0:  # the first step creates the optimizers' state, through optimizer.step() on both
                cpp._fast_update.step(batch, 0.99, 0.005)  # type: ignore[union-attr]
            else:
                assert cpp._fast_update._native_step(batch, 0.99, 0.005)  # type: ignore[union-attr]
            python._fast_update.step(batch, 0.99, 0.005)  # type: ignore[union-attr]
    finally:
        th.set_num_threads(previous)
    a, b = cpp._fast_update, python._fast_update
    assert a is not None and b is not None
    assert th.equal(a.online, b.online) and th.equal(a.target, b.target)
    for opt_a, opt_b in ((a.actor_optimizer, b.actor_optimizer), (a.critic_optimizer, b.critic_optimizer)):
        (state_a,), (state_b,) = opt_a.state.values(), opt_b.state.values()
        assert all(th.equal(state_a[k], state_b[k]) for k in ("exp_avg", "exp_avg_sq", "step"))
        assert float(state_a["step"]) == 40
    assert a.pop_means() == b.pop_means()
    assert not th.equal(a.online, PaperDDPG(env=cheetah, seed=0, device="cpu")._fast_update.online)  # type: ignore[union-attr]


@pytest.mark.slow
def test_a_build_killed_while_it_held_torchs_lock_does_not_hang_later_runs() -> None:
    """torch's loader leaves its lock file behind when the process holding it is killed, and every later load
    waits on it forever; the next run here goes on (and loads the built extension)."""
    assert native.module() is not None, "the C++ update did not build"
    with open(native.build_directory() / "sb3_cheetah.flock", "w") as flock:
        # what a run killed with SIGKILL while loading leaves (its OS lock died with it): never while another test's
        # run is loading under that lock (pytest -n 2)
        fcntl.flock(flock, fcntl.LOCK_EX)
        (native.build_directory() / "lock").touch()
    code = "from sb3_cheetah.fast import native; print(native.module() is not None)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["True"], out.stderr
    assert not (native.build_directory() / "lock").exists()


@pytest.mark.slow
def test_a_second_install_of_the_same_source_reuses_the_build_and_another_source_builds_apart(tmp_path: Path) -> None:
    """Two installs side by side (here: a copy of the package at another path) never rebuild each other's C++
    update: the same source with the same torch shares one build folder, which the copy loads without compiling;
    a changed source, or another torch installation (another venv), gets a folder of its own."""
    assert native.module() is not None, "the C++ update did not build"
    folder = native.build_directory()
    (built,) = folder.glob(f"{folder.name}*.so")
    before = built.stat().st_mtime_ns
    shutil.copytree(Path(native.__file__).parents[1], tmp_path / "sb3_cheetah", ignore=shutil.ignore_patterns("models"))
    code = (
        "import sb3_cheetah.fast.native as n; print(n.__file__); print(n.build_directory()); print(n.module().__file__)"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300
    )
    assert out.returncode == 0, out.stderr
    copy_file, copy_folder, loaded = out.stdout.split()
    assert Path(copy_file).is_relative_to(tmp_path)  # the copy ran, not this install
    assert Path(copy_folder) == folder and Path(loaded) == built
    assert "building" not in out.stderr and built.stat().st_mtime_ns == before
    assert native.build_directory(native._SOURCE.read_bytes() + b"// changed\n") != folder
    assert native.build_directory(torch_dir=str(tmp_path / "another-venv" / "torch")) != folder
    assert native.build_directory(ninja=str(tmp_path / "another-ninja")) != folder  # the system's beside the venv's


def test_replaying_a_model_builds_nothing(tmp_path: Path) -> None:
    """Loading a model and acting with it (``enjoy``) never compiles the training update."""
    model = Path(native.__file__).parents[1] / "models" / "HalfCheetah-v5.zip"
    code = (
        "import numpy as np; from sb3_cheetah.algorithm import PaperDDPG; "
        f"m = PaperDDPG.load({str(model)!r}, device='cpu'); print(m.predict(np.zeros(17, np.float32))[0].shape)"
    )
    env = {**os.environ, "TORCH_EXTENSIONS_DIR": str(tmp_path / "ext")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.split() == ["(6,)"], out.stderr
    assert not (tmp_path / "ext").exists()


@pytest.mark.slow
def test_without_the_cpp_update_the_python_update_runs() -> None:
    """``SB3_CHEETAH_NATIVE=0`` (as where no compiler is at hand): no extension, and the fast path still works."""
    code = (
        "from sb3_cheetah.fast import native; from sb3_cheetah.algorithm import PaperDDPG; "
        "m = PaperDDPG(env='HalfCheetah-v5', seed=0, learning_starts=50); m.learn(80); "
        "print(native.module() is None, m._fast_update._native is None, m._n_updates)"
    )
    env = {**os.environ, "SB3_CHEETAH_NATIVE": "0"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.split() == ["True", "True", "30"], out.stderr


@pytest.mark.parametrize("timeout_as_terminal", [False, True])
def test_fast_sampler_matches_sb3s_samples_on_terminal_and_truncated_transitions(timeout_as_terminal: bool) -> None:
    obs_space = spaces.Box(-np.inf, np.inf, (3,), np.float64)
    act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    buffer = FIFOReplayBuffer(10, obs_space, act_space, device="cpu", timeout_as_terminal=timeout_as_terminal)
    # slot: (done, truncated): running, truncated by the time limit, a real terminal state, running, ...
    kinds = [(False, False), (True, True), (False, False), (True, False), (False, False), (True, True)]
    for slot, (done, truncated) in enumerate(kinds):
        obs = np.full((1, 3), float(slot))
        buffer.add(
            obs,
            obs + 0.5,
            np.full((1, 2), slot / 10),
            np.array([slot]),
            np.array([done]),
            [{"TimeLimit.truncated": truncated}],
        )
    batch = BufferSampler(seed=0, device=th.device("cpu")).sample(buffer, 3000)
    slots = batch.observations[:, 0].long().numpy()
    assert set(slots) == set(range(len(kinds)))  # every filled slot, never an empty one (obs 0 with reward 0)
    reference = buffer._get_samples(slots)  # SB3's own minibatch of the same slots
    np.testing.assert_array_equal(batch.observations.numpy(), reference.observations.numpy())
    np.testing.assert_array_equal(batch.next_observations.numpy(), reference.next_observations.numpy())
    np.testing.assert_array_equal(batch.actions.numpy(), reference.actions.numpy())
    np.testing.assert_array_equal(batch.rewards.numpy(), reference.rewards.numpy())
    np.testing.assert_array_equal(batch.not_done.numpy(), 1.0 - reference.dones.numpy())
    # and what that means: a truncation bootstraps unless it is stored as terminal; a terminal never does
    not_done = {int(s): float(n) for s, n in zip(slots, batch.not_done[:, 0], strict=True)}
    assert not_done == {
        0: 1.0,
        1: 0.0 if timeout_as_terminal else 1.0,
        2: 1.0,
        3: 0.0,
        4: 1.0,
        5: 0.0 if timeout_as_terminal else 1.0,
    }


def test_flush_denormals_reaches_torch_worker_threads() -> None:
    # A fresh process: parallel work first (the workers start without flush-to-zero), then the main thread alone,
    # then flush_denormals. A denormal times 1.0 stays denormal unless the thread computing it flushes them.
    code = """
import torch as th
from sb3_cheetah.fast import flush_denormals
th.set_num_threads(2)
x = th.full((1 << 20,), 1e-40)
assert (x * 1.0).count_nonzero() == x.numel()  # denormals survive without flush-to-zero (and starts the workers)
th.set_flush_denormal(True)
main_only = int((x * 1.0).count_nonzero())
covered = flush_denormals()
print(main_only, int((x * 1.0).count_nonzero()), covered)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    main_only, after, covered = int(out[0]), int(out[1]), out[2] == "True"
    assert 0 < main_only < 1 << 20  # the main thread's half flushed, the worker's half not: the bug this fixes
    assert covered and after == 0


def test_fast_actor_with_layer_norm_acts_as_the_policy(cheetah) -> None:
    model = PaperDDPG(env=cheetah, seed=0, device="cpu", policy_kwargs={"layer_norm": "both"})
    obs = np.random.default_rng(0).normal(size=(4, 17)).astype(np.float32)
    before = model._fast_actor(obs).copy()  # type: ignore[union-attr]
    with th.no_grad():  # gains and shifts other than 1 and 0, written in place as a load or an update does
        for m in model.actor.mu:
            if isinstance(m, th.nn.LayerNorm):
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.5, 0.5)
        theirs = model.actor(th.as_tensor(obs)).numpy()
    ours = model._fast_actor(obs)  # type: ignore[union-attr]
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-6)
    assert np.abs(ours - before).max() > 1e-4  # it reads the live LayerNorm parameters, not copies


@pytest.mark.slow
def test_two_thread_cpp_update_goes_back_to_one_thread_on_a_busy_cpu() -> None:
    """Three busy programs on the two CPUs this run uses: the two threads stall on each other, and the C++ update
    turns to one thread by itself (where one busy program at a handover would cost a scheduler time slice)."""
    cpus = sorted(os.sched_getaffinity(0))[:2]
    if len(cpus) < 2:
        pytest.skip("needs two usable CPUs")
    code = f"""
import os, torch as th
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.fast import Batch
os.sched_setaffinity(0, {set(cpus)})
model = PaperDDPG(env="HalfCheetah-v5", seed=0, device="cpu")
update = model._fast_update
update.use_threads(2, 32)
g = th.Generator().manual_seed(0)
batch = Batch(th.randn(32, 17, generator=g), th.rand(32, 6, generator=g) * 2 - 1, th.randn(32, 1, generator=g),
              th.randn(32, 17, generator=g), th.ones(32, 1))
update.step(batch, 0.99, 0.005)  # creates Adam's state
steps = 0
while not update.contended and steps < 3000:
    update.step(batch, 0.99, 0.005)
    steps += 1
stalled = update.contended
update.use_threads(2, 32)  # the next choice of two threads tries them again
print(update.two_threads, stalled, steps, update.contended)
"""
    busy = [subprocess.Popen(bench.busy_command(set(cpus))) for _ in range(3)]
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    two_threads, stalled, steps, after = out.stdout.split()
    assert (two_threads, stalled, after) == ("True", "True", "False"), out.stderr
    assert int(steps) < 3000
