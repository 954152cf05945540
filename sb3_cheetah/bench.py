"""``python -m sb3_cheetah.bench``: environment steps per second of stock SB3 DDPG, ``PaperDDPG`` and its peers.

Each measurement is a fresh child process, as a user would run it (``python -m sb3_cheetah.bench --child``), that
trains one variant on HalfCheetah-v5, fills the buffer to ``learning_starts``, runs ``--warmup`` learning steps
untimed (stock SB3 slows down over its first thousands of updates as Adam's moments decay into denormal floats),
then times ``--steps`` learning steps and reports steps/s and its peak memory. Rounds alternate the variants, so
drift of the machine hits them alike. Variants:

* ``stock``: ``stable_baselines3.DDPG`` as users run it (torch's default threads);
* ``stock+ftz``: the same with flush-denormal on from the start, the one process-wide setting ``PaperDDPG``
  changes (what it alone gives stock SB3);
* ``fast``: ``PaperDDPG`` as users run it (its own thread choice, :mod:`sb3_cheetah.threads`);
* ``fast-1t``: ``PaperDDPG`` with ``num_threads=1``;
* ``fast-py``: ``PaperDDPG`` with its Python update instead of the C++ one (``SB3_CHEETAH_NATIVE=0``), the same
  floats: what the C++ step gains;
* ``fast:NAME=VALUE[,NAME=VALUE]`` (also ``fast-1t:…``, ``fast-py:…``): the variant with constants of
  :mod:`sb3_cheetah.threads` set otherwise (``threads.CONSTANTS``): each constant's value measured against another
  in one alternating run, ``fast/fast:NAME=VALUE`` (above 1: the package's value pays);
* ``cleanrl-torch``, ``cleanrl-jax``: CleanRL's ``ddpg_continuous_action.py`` and ``ddpg_continuous_action_jax.py``
  (``--cleanrl`` names a checkout of CleanRL; they run with ``--policy-frequency 1``, i.e. DDPG, and their
  learning-phase rate is read from the cumulative ``SPS:`` lines they print). CleanRL's networks are 256-256,
  so they run in the settings with 256-256 networks only; they run HalfCheetah-v4 (CleanRL pins gymnasium 0.29, which
  has no v5: same MuJoCo model), in their own virtual environment (``--peer-python``).

``--whole N`` times whole runs instead: N steps from the first (random) one, with the periodic and final
evaluations of ``python -m sb3_cheetah.train`` (a user's wall time, not the learning phase alone).

``--same-process`` runs every round of every variant of a setting in one child process instead, alternating, as a
harness that imports both libraries would: the first variant starts in a fresh interpreter and each later one finds
the process-wide torch settings the previous one left (``PaperDDPG`` sets one torch thread and flush-denormal).

``--load N`` starts N busy processes for the whole measurement (a CPU shared with other programs) and stops them
after; with ``--load-after S`` they start S seconds into each measurement instead (programs that start while a run
goes on: after the run chose its threads). ``--sgemm`` prints how fast the update's matrix products run against
this CPU's peak single-thread sgemm.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_cheetah import files, machine, shipping, stats, threads
from sb3_cheetah.errors import fail


def setting(
    batch_size: int,
    gradient_steps: int,
    net_arch: list[int],
    learning_rate: float,
    noise: str,
    layer_norm: str = "none",
    crossq: bool = False,
    policy_delay: int = 1,
    critic: list[int] | None = None,
) -> dict:
    """One benchmark setting: batch size, gradient steps per environment step, hidden layers, learning rate, noise
    (``ou``: the paper's OU θ 1 σ 0.1 dt 1; ``gaussian``: σ 0.1), layer norm (:class:`PaperPolicy`'s), CrossQ's
    update (no target networks, the critic batch-renormalised), the policy delay and the critic's hidden layers
    where they differ from the actor's (``net_arch``)."""
    return dict(
        batch_size=batch_size,
        gradient_steps=gradient_steps,
        net_arch=net_arch,
        learning_rate=learning_rate,
        noise=noise,
        layer_norm=layer_norm,
        crossq=crossq,
        policy_delay=policy_delay,
        critic=critic,
    )


# The paper's best configuration (batch 32), the searches' tuned update ("default": HalfCheetah-v5-layernorm, the
# default entry when it was named; four gradient steps on batches of 32, the critic layer-normalised; its stock
# variant is SB3's DDPG class on PaperPolicy's networks, as SB3's MlpPolicy has no layer norm), the same update
# without the layer norm, the default before it ("earlier-default": two on batches of 64), the zoo's
# batch 256, and CleanRL's DDPG (256-256, Adam 3e-4, Gaussian 0.1) at its batch 256, at 32 and at the 1M entry's
# 128. An update's cost depends on the batch, the gradient steps and the networks, not on the learning rates, τ or
# the noise's schedule.
SETTINGS: dict[str, dict[str, Any]] = {
    "paper": setting(32, 1, [400, 300], 1e-3, "ou"),
    "default": setting(32, 4, [400, 300], 1e-3, "gaussian", layer_norm="critic"),
    "default-no-ln": setting(32, 4, [400, 300], 1e-3, "gaussian"),
    "earlier-default": setting(64, 2, [400, 300], 1e-3, "gaussian"),
    "zoo": setting(256, 1, [400, 300], 1e-3, "ou"),
    "cleanrl": setting(256, 1, [256, 256], 3e-4, "gaussian"),
    "cleanrl-32": setting(32, 1, [256, 256], 3e-4, "gaussian"),
    "1M": setting(128, 1, [256, 256], 3e-4, "gaussian"),  # HalfCheetah-v5-1M: CleanRL's, on batches of 128
    # the crossq search's first point (study/sample_efficiency/crossq.yml): CrossQ's update, batch 256, one step;
    # its stock variant is PaperDDPG on SB3's update path (SB3's DDPG always has target networks)
    "crossq": setting(256, 1, [400, 300], 1e-3, "gaussian", crossq=True),
    "crossq-delay3": setting(256, 1, [400, 300], 1e-3, "gaussian", crossq=True, policy_delay=3),  # its point 4
    # HalfCheetah-v5-crossq (the crossq search's trial 11): CrossQ's update, two steps on batches of 128
    "crossq-128x2": setting(128, 2, [400, 300], 1e-3, "gaussian", crossq=True),
    # the crossq search's points 11 and 12 (trials 24, 25): HalfCheetah-v5-crossq-delay3 with a 512-512 critic, the
    # update of the default entry HalfCheetah-v5 (whose actor's pre-tanh penalty adds one term to a loss)
    "crossq-delay3-512": setting(256, 1, [400, 300], 1e-3, "gaussian", crossq=True, policy_delay=3, critic=[512, 512]),
}
VARIANT_TEXT = {
    "stock": "stable_baselines3.DDPG as users run it",
    "stock+ftz": "the same, denormal floats flushed (PaperDDPG's one process-wide setting)",
    "fast": "PaperDDPG as users run it (its own thread choice)",
    "fast-1t": "PaperDDPG on one thread",
    "fast-py": "PaperDDPG's Python update instead of the C++ one (the same floats)",
    "cleanrl-torch": "CleanRL's ddpg_continuous_action.py (v4, policy frequency 1)",
    "cleanrl-jax": "CleanRL's ddpg_continuous_action_jax.py (v4, policy frequency 1)",
}
VARIANTS = tuple(VARIANT_TEXT)
CONSTANT_TEXT = {
    "v:NAME=VALUE": "variant v with the constant NAME of `sb3_cheetah.threads` set to VALUE (the C++ update's waiting "
    "rule, `CPP_TIMING`, by key); the ratio `v/v:NAME=VALUE` is the package's value against that one, per round"
}
PEERS = {"cleanrl-torch": "ddpg_continuous_action.py", "cleanrl-jax": "ddpg_continuous_action_jax.py"}
BUFFER_SIZE = 10_000
# CleanRL pins gymnasium 0.29, which has HalfCheetah up to v4 (v5 is the same model and reward, gymnasium 1.x).
PEER_ENV = "HalfCheetah-v4"


def make_model(variant: str, setting: str, learning_starts: int, device: str = "cpu", seed: int = 0) -> Any:
    """Stock or fast DDPG with identical hyperparameters, noise and networks for ``setting``."""
    import gymnasium as gym
    from stable_baselines3 import DDPG
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    from sb3_cheetah.algorithm import PaperDDPG
    from sb3_cheetah.policies import PaperPolicy

    s = SETTINGS[setting]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("HalfCheetah-v5")
    zero, sigma = np.zeros(6), 0.1 * np.ones(6)
    noise = OrnsteinUhlenbeckActionNoise(zero, sigma, theta=1.0, dt=1.0) if s["noise"] == "ou" else None
    common: dict[str, Any] = dict(
        buffer_size=BUFFER_SIZE,
        learning_starts=learning_starts,
        batch_size=s["batch_size"],
        tau=0.005,
        gamma=0.99,
        gradient_steps=s["gradient_steps"],
        learning_rate=s["learning_rate"],
        action_noise=noise or NormalActionNoise(zero, sigma),
        seed=seed,
        device=device,
        policy_kwargs={"net_arch": {"pi": s["net_arch"], "qf": s["critic"]} if s["critic"] else s["net_arch"]},
    )
    if s["layer_norm"] != "none":  # SB3's MlpPolicy has no layer norm: both variants take PaperPolicy
        common["policy_kwargs"].update(layer_norm=s["layer_norm"], init="torch")
    if variant == "fast-py":
        os.environ["SB3_CHEETAH_NATIVE"] = "0"  # read once, when the first PaperDDPG builds its update
    if s["crossq"]:
        common["policy_kwargs"].update(batch_norm=True)
        fast = variant.startswith("fast")
        threads = 1 if variant == "fast-1t" else None
        delay = s["policy_delay"]
        return PaperDDPG(
            "MlpPolicy", env, fast=fast, num_threads=threads, target_networks=False, policy_delay=delay, **common
        )
    if variant.startswith("fast"):
        return PaperDDPG("MlpPolicy", env, fast=True, num_threads=1 if variant == "fast-1t" else None, **common)
    return DDPG(PaperPolicy if s["layer_norm"] != "none" else "MlpPolicy", env, **common)


def whole_run(model: Any, total: int) -> tuple[float, int]:
    """Seconds of a whole training run as ``python -m sb3_cheetah.train`` makes it: ``total`` steps (random ones
    first), a 5-episode deterministic evaluation every 5,000 steps, and the final 10-episode evaluation; and the
    evaluations' environment steps."""
    import gymnasium as gym
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.evaluation import evaluate_policy

    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        periodic, final = gym.make("HalfCheetah-v5"), gym.make("HalfCheetah-v5")
    callback = EvalCallback(periodic, n_eval_episodes=5, eval_freq=5000, verbose=0)
    model.learn(total, callback=callback)
    _, lengths = evaluate_policy(model, final, n_eval_episodes=10, deterministic=True, return_episode_rewards=True)
    evaluated = int(np.sum(callback.evaluations_length)) + int(np.sum(lengths))
    return time.perf_counter() - start, evaluated


def child_main(spec: dict[str, Any]) -> None:
    """The measurement inside the child process: print one JSON line of steps/s per window and peak RSS."""
    if spec.get("variants"):
        same_process_main(spec)
        return
    variant, constants = split_variant(spec["variant"])
    threads.set_constants(constants)  # before the model is built: its update reads them then
    th.set_flush_denormal(variant == "stock+ftz")  # before any parallel op: worker threads inherit it
    if spec["threads"] is not None:
        th.set_num_threads(spec["threads"])
    model = make_model(variant, spec["setting"], spec["learning_starts"], spec["device"])
    if spec["threads"] is not None and variant == "fast":
        model.num_threads = spec["threads"]
    if spec.get("whole"):
        seconds, evaluated = whole_run(model, spec["whole"])
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        result = {"steps_per_s": spec["whole"] / seconds, "seconds": seconds, "rss_mib": rss}
        print(json.dumps({**result, "evaluation_steps": evaluated, "updates": model._n_updates}))
        return
    print(json.dumps({**learning_phase(model, spec), "package": shipping.code_version()}))


def split_variant(text: str) -> tuple[str, dict[str, float]]:
    """``"fast:RECHOOSE_EVERY=1000,stall_window=128"`` as the variant and the thread constants it sets.

    :raises ValueError: ``variants=...: what is allowed`` for an unknown variant, a constant on a variant that is
        not ``PaperDDPG``'s, or a constant :func:`sb3_cheetah.threads.check_constants` refuses
    """
    variant, _, rest = text.partition(":")
    if variant not in VARIANTS:
        raise ValueError(f"variants={text!r} is invalid: one of {', '.join(VARIANTS)} (fast ones with :NAME=VALUE)")
    constants: dict[str, float] = {}
    for item in filter(None, rest.split(",")):
        name, equals, value = item.partition("=")
        if not (variant.startswith("fast") and equals and re.fullmatch(r"[0-9.e+-]+", value)):
            raise ValueError(f"variants={text!r} is invalid: fast, fast-1t or fast-py with :NAME=NUMBER,...")
        constants[name] = float(value)
    try:
        threads.check_constants(constants)
    except ValueError as error:
        raise ValueError(f"variants={text!r} is invalid: {error}") from None
    return variant, constants


def learning_phase(model: Any, spec: dict[str, Any]) -> dict[str, Any]:
    """Fill the buffer, warm up, then time ``spec["chunks"]`` windows of ``spec["steps"]`` learning steps."""
    model.learn(spec["learning_starts"] + spec["warmup"])
    times = []
    for _ in range(spec["chunks"]):
        start = time.perf_counter()
        model.learn(spec["steps"], reset_num_timesteps=False)
        times.append(time.perf_counter() - start)
    rate = spec["steps"] * len(times) / sum(times)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result = {"steps_per_s": rate, "chunks": [spec["steps"] / t for t in times], "rss_mib": rss}
    result["updates"] = model._n_updates
    update = getattr(model, "_fast_update", None)
    if update is not None:  # the thread count it chose, the C++ or Python step, whether the C++ one's threads stalled
        result.update(threads=model._threads, native=update.native_applies(), stalled=update.contended)
    return result


def same_process_main(spec: dict[str, Any]) -> None:
    """``spec["rounds"]`` alternating rounds of ``spec["variants"]`` in this one process: one JSON line of each
    variant's runs, each with the torch thread count and flush-denormal state it started with."""
    runs: dict[str, list[dict[str, Any]]] = {v: [] for v in spec["variants"]}
    for _ in range(spec["rounds"]):
        for variant in spec["variants"]:
            found = {"threads_found": th.get_num_threads(), "ftz_found": denormals_flushed()}
            model = make_model(variant, spec["setting"], spec["learning_starts"], spec["device"])
            runs[variant].append({**learning_phase(model, spec), **found})
    print(json.dumps(runs))


def denormals_flushed() -> bool:
    """Whether this thread flushes denormal floats to zero (a subnormal input reads as 0)."""
    tiny = th.tensor([1e-40], dtype=th.float32)
    return bool((tiny * 1.0).item() == 0.0)


def child_run(
    variant: str,
    setting: str,
    steps: int,
    learning_starts: int,
    warmup: int,
    chunks: int = 1,
    threads: int | None = None,
    device: str = "cpu",
    whole: int = 0,
    checkout: Path | None = None,
) -> dict[str, Any]:
    """Train ``variant`` alone in a fresh process: steps/s over ``chunks`` consecutive timed windows of ``steps``
    learning steps after ``warmup`` untimed ones, their overall rate, and the peak RSS (MiB).
    ``threads``: torch intra-op threads (None: the variant's default). ``whole``: instead, time a whole run of
    that many steps (:func:`whole_run`): its seconds and overall steps/s. ``checkout``: run the package of that
    checkout instead (another code version, ``--against``)."""
    spec = dict(
        variant=variant,
        setting=setting,
        steps=steps,
        learning_starts=learning_starts,
        warmup=warmup,
        chunks=chunks,
        threads=threads,
        device=device,
        whole=whole,
    )
    cmd = [sys.executable, "-m", "sb3_cheetah.bench", "--child", json.dumps(spec)]
    # From another checkout's root, ``python -m`` imports that checkout's package before the installed one.
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=checkout).stdout
    return json.loads(out.strip().splitlines()[-1])


def same_process_run(args: argparse.Namespace, setting: str) -> dict[str, list[dict[str, Any]]]:
    """All rounds of ``args.variants`` for ``setting`` in one fresh child process (:func:`same_process_main`)."""
    spec = dict(
        variants=args.variants,
        rounds=args.rounds,
        setting=setting,
        steps=args.steps,
        learning_starts=args.learning_starts,
        warmup=args.warmup,
        chunks=1,
        device=args.device,
    )
    cmd = [sys.executable, "-m", "sb3_cheetah.bench", "--child", json.dumps(spec)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def learning_rate_from_sps(lines: list[tuple[int, int]], start: int, end: int) -> float:
    """Steps/s between steps ``start`` and ``end`` from CleanRL's cumulative ``SPS`` prints (step, int(step / t)).

    Each print gives the elapsed time t = step / SPS; the rate between two prints is their step difference over
    their time difference.
    """
    by_step = dict(lines)
    first = min((s for s in by_step if s >= start), default=None)
    last = max((s for s in by_step if s <= end), default=None)
    if first is None or last is None or last <= first:
        raise RuntimeError(f"no SPS lines between steps {start} and {end}")
    return (last - first) / (last / by_step[last] - first / by_step[first])


def peer_run(
    variant: str,
    setting: str,
    steps: int,
    learning_starts: int,
    warmup: int,
    threads: int | None,
    cleanrl: Path,
    python: str,
) -> dict[str, Any]:
    """One CleanRL script for ``learning_starts + warmup + steps`` steps; its learning-phase rate over the last
    ``steps`` (same hyperparameters as :func:`make_model`, DDPG: ``--policy-frequency 1``)."""
    s = SETTINGS[setting]
    start, end = learning_starts + warmup, learning_starts + warmup + steps
    cmd = [
        python,
        str(cleanrl / "cleanrl" / PEERS[variant]),
        "--env-id",
        PEER_ENV,
        "--seed",
        "0",
        "--total-timesteps",
        str(end + 1),
        "--learning-starts",
        str(learning_starts),
        "--policy-frequency",
        "1",
        "--batch-size",
        str(s["batch_size"]),
        "--learning-rate",
        str(s["learning_rate"]),
        "--buffer-size",
        str(BUFFER_SIZE),
        "--exploration-noise",
        "0.1",
    ]
    env = {**os.environ, "PYTHONPATH": str(cleanrl)}
    if threads is not None:
        env.update(OMP_NUM_THREADS=str(threads), XLA_FLAGS="--xla_cpu_multi_thread_eigen=false")
    with tempfile.TemporaryDirectory() as cwd:  # CleanRL writes its TensorBoard runs/ into the working folder
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=cwd, env=env).stdout
    # CleanRL prints "SPS: <int>" every 100 learning steps, after its "global_step=..." episode lines.
    prints = [int(v) for v in re.findall(r"^SPS: (\d+)$", out, flags=re.M)]
    first_print = learning_starts + 100 - learning_starts % 100
    steps_at = range(first_print, first_print + 100 * len(prints), 100)
    return {"steps_per_s": learning_rate_from_sps(list(zip(steps_at, prints, strict=True)), start, end)}


BUSY = "parent = os.getppid()\nwhile os.getppid() == parent:  # sb3_cheetah: busy\n    pass"
"""A loop that keeps one CPU busy until the process that started it ends (a benchmark or a test killed with
SIGKILL cannot stop it, and a plain ``while True`` would spin on for good)."""


def busy_command(cpus: set[int] | None = None) -> list[str]:
    """The command of one :data:`BUSY` program, on ``cpus`` only if given."""
    pin = f"os.sched_setaffinity(0, {sorted(cpus)})\n" if cpus else ""
    return [sys.executable, "-c", f"import os\n{pin}{BUSY}"]


@contextlib.contextmanager
def busy_processes(n: int, after: float = 0.0) -> Iterator[None]:
    """``n`` processes that keep one CPU each busy while the block runs (other programs on a shared machine),
    starting ``after`` seconds into it (other programs that start while a run goes on)."""
    procs: list[subprocess.Popen[bytes]] = []
    start = threading.Timer(after, lambda: procs.extend(subprocess.Popen(busy_command()) for _ in range(n)))
    start.start()
    try:
        yield
    finally:
        start.cancel()
        start.join()
        for p in procs:
            p.kill()
            p.wait()


def gflops(m: int, k: int, n: int, seconds: float) -> float:
    return 2 * m * k * n / seconds / 1e9


def time_matmul(m: int, k: int, n: int, repeats: int = 300) -> float:
    """Seconds of one (m×k)·(k×n) float32 product, single thread, best of three batches."""
    a, b = th.randn(m, k), th.randn(k, n)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeats):
            th.mm(a, b)
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def sgemm_report(setting: str) -> str:
    """The update's largest products (the hidden × hidden layer, 10 per update) against a 512³ product."""
    previous = th.get_num_threads()
    th.set_num_threads(1)
    try:
        peak = gflops(512, 512, 512, time_matmul(512, 512, 512, 30))
        s = SETTINGS[setting]
        h1, h2 = s["net_arch"]
        batch = s["batch_size"]
        shapes = [(batch, h1, h2), (batch, h2, h1), (h1, batch, h2)]  # forward, input gradient, weight gradient
        rates = [gflops(*shape, time_matmul(*shape)) for shape in shapes]
    finally:
        th.set_num_threads(previous)
    return (
        f"{setting}: sgemm peak (512³, 1 thread) {peak:.0f} GFLOP/s; the update's {h1}×{h2} products at batch "
        f"{batch}: forward {rates[0]:.0f}, input gradient {rates[1]:.0f}, weight gradient {rates[2]:.0f} "
        f"GFLOP/s ({min(rates) / peak:.0%}–{max(rates) / peak:.0%} of peak)"
    )


def threads_note(run: dict[str, Any]) -> str:
    """``(2 threads)``, or ``(2 threads, stalled: then 1)`` where the C++ update went back to one thread."""
    if "threads" not in run:
        return ""
    return f"({run['threads']} threads{', stalled: then 1' if run['stalled'] else ''})"


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.0f} [{min(values):.0f}–{max(values):.0f}]"


def measure(args: argparse.Namespace, setting: str, variant: str) -> dict[str, Any]:
    if variant in PEERS:
        return peer_run(
            variant,
            setting,
            args.steps,
            args.learning_starts,
            args.warmup,
            args.threads,
            Path(args.cleanrl),
            args.peer_python,
        )
    base, _, other = variant.partition("@")  # "fast@<version>": the variant from the --against checkout
    return child_run(
        base,
        setting,
        args.steps,
        args.learning_starts,
        args.warmup,
        args.drift or 1,
        args.threads,
        args.device,
        args.whole,
        Path(args.against) if other else None,
    )


def table(variants: list[str], results: dict[str, Any]) -> list[str]:
    """Markdown rows: median [min–max] steps/s per variant, then each variant's per-round ratio to stock (to the
    same variant of this version for ``v@version``, to the package's constants for ``v:NAME=VALUE``)."""

    def against(v: str) -> str:
        return v.split("@")[0] if "@" in v else v.split(":")[0] if ":" in v else "stock"

    ratios = [f"{against(v)}/{v}" if against(v) != "stock" else f"{v}/stock" for v in variants if v != "stock"]
    header = "| setting | batch | " + " | ".join(variants) + " | " + " | ".join(ratios) + " |"
    rows = [header, "|" + "---|" * (header.count("|") - 1)]
    for setting, data in results["settings"].items():
        rates = {v: [r["steps_per_s"] for r in data["runs"][v]] for v in variants}
        cells = [spread(rates[v]) for v in variants]
        for v in variants:
            if against(v) != "stock" and against(v) in rates:  # two versions, or two values of constants, per round
                ratio = [a / b for a, b in zip(rates[against(v)], rates[v], strict=True)]
                cells.append(f"{statistics.median(ratio):.2f}× [{min(ratio):.2f}–{max(ratio):.2f}]")
            elif v != "stock" and "stock" in rates:
                ratio = [a / b for a, b in zip(rates[v], rates["stock"], strict=True)]
                cells.append(f"{statistics.median(ratio):.2f}× [{min(ratio):.2f}–{max(ratio):.2f}]")
            elif v != "stock":
                cells.append("–")
        rows.append(f"| {setting} | {SETTINGS[setting]['batch_size']} | " + " | ".join(cells) + " |")
    return rows


PAGE_HEADER = """# Benchmarks

Written by `python -m sb3_cheetah.bench --page {page} --records {records}` from the benchmark records in
`{records}/` (one JSON file per `bench --json` run: its command, CPU kind, code version and every round). Nothing
here is typed by hand: a new measurement is a new record, and this page is regenerated.

How `bench` measures: each measurement is a fresh process that trains one variant on HalfCheetah-v5 as a user
would, fills the buffer with random steps, runs warm-up updates untimed, then times the learning phase (or, with
`--whole N`, a whole N-step run with the evaluations `train` makes); the variants alternate round by round, so
the machine's drift hits them alike. A cell is the median steps/s over the rounds [min–max]; a ratio is taken per
round (variant / stock of the same round), median [min–max]. Settings (`sb3_cheetah.bench.SETTINGS`):
{settings}

Variants:
{variants}
"""


# The entries of ddpg.yml whose update a setting times (the names of the records stay as they were measured).
ENTRIES = {
    "paper": "HalfCheetah-v5-paper",
    "default": "HalfCheetah-v5-layernorm",
    "1M": "HalfCheetah-v5-1M",
    "crossq-128x2": "HalfCheetah-v5-crossq",
    "crossq-delay3": "HalfCheetah-v5-crossq-delay3",
    "crossq-delay3-512": "HalfCheetah-v5",
}


def setting_text(name: str) -> str:
    s = SETTINGS[name]
    layer = ", critic layer norm" if s["layer_norm"] != "none" else ""
    layer += ", CrossQ's update (no targets, critic batch-renormalised)" if s["crossq"] else ""
    layer += f", the actor on one update in {s['policy_delay']}" if s["policy_delay"] > 1 else ""
    net = "-".join(map(str, s["net_arch"]))
    net += f" actor, {'-'.join(map(str, s['critic']))} critic" if s["critic"] else ""
    updates = f"batch {s['batch_size']} × {s['gradient_steps']} update(s) per step"
    entry = f" (`{ENTRIES[name]}`'s update)" if name in ENTRIES else ""
    return f"{updates}, {net} networks, {s['noise']} noise{layer}{entry}"


def versions_text(variants: list[str], record: dict[str, Any]) -> str:
    """The two versions' ratio ``v/v@…`` as the geometric mean over the rounds with its 95% Student-t interval
    (on the log ratio): how far apart the versions can be at this machine's drift."""
    said = []
    for setting, data in record["settings"].items():
        for v in (v for v in variants if "@" in v and v.split("@")[0] in data["runs"]):
            pairs = zip(data["runs"][v.split("@")[0]], data["runs"][v], strict=True)
            logs = [math.log(a["steps_per_s"] / b["steps_per_s"]) for a, b in pairs]
            mean, half = statistics.fmean(logs), stats.t_interval(logs)
            interval = f" [{math.exp(mean - half):.3f}–{math.exp(mean + half):.3f}]" if len(logs) > 1 else ""
            said.append(f"{setting} {math.exp(mean):.3f}×{interval} ({len(logs)} rounds)")
    return f"Geometric mean of the per-round ratio, with its 95% interval: {'; '.join(said)}."


def record_text(name: str, record: dict[str, Any]) -> list[str]:
    """One record's section: what it measured, its command and code version, its table."""
    measured = {v for data in record["settings"].values() for v in data["runs"]}
    variants = [v for v in VARIANTS if v in measured] + sorted(v for v in measured if v not in VARIANTS)
    what = f"whole runs of {record['whole']:,} steps" if record.get("whole") else "the learning phase"
    load = record.get("load", 0)
    beside = f"{load} busy processes beside it" if load else "idle"
    if load and record.get("load_after") is not None:
        beside += f" from {record['load_after']:g} s into each measurement"
    lines = [
        f"### {what}, {beside} (`{name}`)",
        "",
        f"`{record['command']}` at code version `{record.get('code_version', 'not recorded')}`, torch "
        f"{record.get('torch', 'not recorded')}, {record.get('date', 'undated')}."
        + (
            f" `v@{record['against']}` is variant v from a checkout of code version `{record['against']}`, "
            "alternating with this version's round by round; `v/v@…` is their ratio."
            if record.get("against")
            else ""
        ),
        "",
        *table(variants, record),
    ]
    if record.get("against"):
        lines += ["", versions_text(variants, record)]
    for setting, data in record["settings"].items():  # the C++ update's two threads that gave up on each other
        stalled = {v: sum(bool(r.get("stalled")) for r in data["runs"][v]) for v in variants}
        said = ", ".join(f"{v} in {k} of {len(data['runs'][v])}" for v, k in stalled.items() if k)
        if said:
            lines += ["", f"Rounds whose C++ update went back to one thread after its two stalled ({setting}): {said}."]
    if record.get("whole"):
        for setting, data in record["settings"].items():
            times = {v: [r["seconds"] / 60 for r in data["runs"][v] if "seconds" in r] for v in variants}
            said = "; ".join(
                f"{v} {statistics.median(t):.1f} [{min(t):.1f}–{max(t):.1f}] min" for v, t in times.items() if t
            )
            lines += ["", f"Minutes per run ({setting}): {said}." if said else ""]
    return lines


def page_text(records: Path, page: Path) -> str:
    """The benchmarks page from every record in ``records``, grouped by CPU kind."""
    kinds: dict[str, list[str]] = {}
    for path in sorted(records.glob("*.json")):
        record = json.loads(path.read_text())
        kind = machine.kind_text(record["cpu"]) if "cpu" in record else "CPU kind not recorded"
        kinds.setdefault(kind, []).extend(["", *record_text(path.stem, record)])
    used = sorted({s for path in records.glob("*.json") for s in json.loads(path.read_text())["settings"]})
    text = PAGE_HEADER.format(
        page=page,
        records=records,
        settings="\n".join(f"- `{n}`: {setting_text(n)}" for n in used),
        variants="\n".join(f"- `{v}`: {t}" for v, t in {**VARIANT_TEXT, **CONSTANT_TEXT}.items()),
    )
    for kind, lines in kinds.items():
        text += f"\n## {kind}\n" + "\n".join(lines) + "\n"
    return text


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.bench", description=__doc__.split("\n")[0])
    p.add_argument("--settings", nargs="+", default=["paper", "zoo"], choices=list(SETTINGS))
    p.add_argument(
        "--variants",
        nargs="+",
        default=["stock", "stock+ftz", "fast"],
        metavar="VARIANT",
        help=f"{', '.join(VARIANTS)}; fast ones also as fast:NAME=VALUE,... (constants of sb3_cheetah.threads)",
    )
    p.add_argument("--rounds", type=int, default=5, help="alternating timed rounds per variant")
    p.add_argument("--steps", type=int, default=2000, help="timed environment steps per round")
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=1000, help="learning steps before timing")
    p.add_argument("--threads", type=int, default=None, help="torch threads per run (default: each variant's own)")
    p.add_argument("--load", type=int, default=0, metavar="N", help="busy processes running beside the measurement")
    p.add_argument(
        "--load-after",
        type=float,
        default=None,
        metavar="S",
        help="the --load processes start S seconds into each measurement (other programs starting meanwhile)",
    )
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--cleanrl", default=None, help="a CleanRL checkout, for the cleanrl-* variants")
    p.add_argument("--peer-python", default=sys.executable, help="the Python that runs CleanRL (its own venv)")
    p.add_argument("--sgemm", action="store_true", help="also print the update's matmul speed against sgemm peak")
    p.add_argument("--drift", type=int, default=0, metavar="K", help="K consecutive windows in one process each")
    p.add_argument(
        "--whole",
        type=int,
        default=0,
        metavar="N",
        help="time whole runs of N steps instead (random steps to --learning-starts, evaluations as train makes them)",
    )
    p.add_argument(
        "--same-process",
        action="store_true",
        help="run all rounds of the variants in one process, alternating (stock, fast, fast-1t)",
    )
    p.add_argument(
        "--against",
        default=None,
        metavar="CHECKOUT",
        help="also run each variant from this checkout of another code version, alternating (before/after a change)",
    )
    p.add_argument("--json", default=None, help="also write the raw numbers to this file (a record)")
    p.add_argument("--page", default=None, help="write this Markdown page from the --records, measure nothing")
    p.add_argument("--records", default="docs/bench", help="the folder of bench records --page reads")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)  # one measurement, inside its own process
    return p


def check(args: argparse.Namespace) -> str | None:
    """The first bad argument as one line, or None."""
    bounds = (
        ("rounds", 1),
        ("steps", 1),
        ("learning_starts", 1),
        ("warmup", 0),
        ("drift", 0),
        ("whole", 0),
        ("threads", 1),
        ("load", 0),
        ("load_after", 0),
    )
    for key, low in bounds:
        if getattr(args, key) is not None and getattr(args, key) < low:
            return f"{key}={getattr(args, key)} is invalid: an integer >= {low}"
    for variant in args.variants:
        try:
            split_variant(variant)
        except ValueError as error:
            return str(error)
    if args.load_after is not None and (not args.load or args.same_process):
        return f"load_after={args.load_after} is invalid: with --load N (N >= 1), not with --same-process"
    if args.device not in ("cpu", "cuda"):
        return f"device={args.device!r} is invalid: cpu or cuda"
    if args.device == "cuda" and not th.cuda.is_available():
        return "device='cuda': no CUDA GPU is present here (torch.cuda.is_available() is False); use --device cpu"
    if args.same_process and (odd := [v for v in args.variants if v not in ("stock", "fast", "fast-1t")]):
        return f"variants={odd[0]!r} is invalid with --same-process: stock, fast or fast-1t"
    if args.same_process and (args.whole or args.threads or args.drift):
        return "same_process: not with --whole, --threads or --drift (each variant keeps the settings it finds)"
    if args.against is not None and not (Path(args.against) / "sb3_cheetah" / "bench.py").is_file():
        return f"against={args.against!r} is invalid: a checkout of sb3_cheetah (holding sb3_cheetah/bench.py)"
    if args.against is not None and (args.same_process or any(v in PEERS for v in args.variants)):
        return "against: not with --same-process or CleanRL's variants (it reruns this package's own variants)"
    peers = [v for v in args.variants if v in PEERS]
    if peers and not (args.cleanrl and (Path(args.cleanrl) / "cleanrl" / PEERS[peers[0]]).is_file()):
        return f"cleanrl={args.cleanrl!r}: {', '.join(peers)} need --cleanrl, a checkout of CleanRL holding cleanrl/"
    return None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.child is not None:
        child_main(json.loads(args.child))
        return 0
    if args.page is not None:
        if not Path(args.records).is_dir():
            fail(f"records={args.records!r} is invalid: a folder of bench records (bench --json)")
        files.atomic_text(Path(args.page), page_text(Path(args.records), Path(args.page)))
        print(args.page)
        return 0
    error = check(args)
    if error:
        fail(error)
    against = shipping.code_version(Path(args.against).resolve()) if args.against else None
    if against:  # each variant also from the other checkout, alternating with this one's
        args.variants = [*args.variants, *(f"{v}@{against}" for v in args.variants)]
    arriving = args.load_after is not None
    with busy_processes(0 if arriving else args.load):
        later = f" from {args.load_after:g} s into each measurement" if arriving else ""
        print(f"Machine: {machine.description()}; {args.load} busy processes beside it{later}", flush=True)
        if args.sgemm:
            for setting in args.settings:
                print(sgemm_report(setting), flush=True)
        results: dict[str, Any] = {
            "machine": machine.description(),
            "cpu": machine.cpu_kind(),
            "command": shipping.command_line(),
            "code_version": shipping.code_version(),
            "torch": th.__version__,
            "date": time.strftime("%Y-%m-%d"),
            "load": args.load,
            "load_after": args.load_after,
            "whole": args.whole,
            "against": against,
            "rounds": args.rounds,
            "settings": {},
        }
        for setting in args.settings:
            # CleanRL's networks are 256-256: peers run only where the setting uses them too.
            like_cleanrl = SETTINGS[setting]["net_arch"] == [256, 256] and SETTINGS[setting]["gradient_steps"] == 1
            variants = [v for v in args.variants if v not in PEERS or like_cleanrl]
            runs: dict[str, list[dict[str, Any]]] = {v: [] for v in variants}
            if args.same_process:
                runs = same_process_run(args, setting)
                for variant, measured in runs.items():
                    rates = ", ".join(f"{r['steps_per_s']:.0f} ({r['threads_found']} threads found)" for r in measured)
                    print(f"{setting} {variant}: {rates}", flush=True)
            for _ in range(0 if args.same_process else args.rounds):
                for variant in variants:
                    with busy_processes(args.load if arriving else 0, args.load_after or 0.0):
                        run = measure(args, setting, variant)
                    runs[variant].append(run)
                    windows = ", ".join(f"{r:.0f}" for r in run.get("chunks", [])) if args.drift else ""
                    took = f"({run['seconds']:.0f} s)" if args.whole else ""
                    notes = " ".join(n for n in (windows, took, threads_note(run)) if n)
                    print(f"{setting} {variant}: {run['steps_per_s']:.0f} steps/s {notes}", flush=True)
            for variant in (v for v in args.variants if v not in variants):
                runs[variant] = [{"steps_per_s": float("nan")}] * args.rounds
            results["settings"][setting] = {"batch_size": SETTINGS[setting]["batch_size"], "runs": runs}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        files.atomic_text(Path(args.json), json.dumps(results, indent=2))
    print("\nsteps/s: median [min–max] over rounds; ratio: per round, median [min–max]")
    print("\n".join(table(args.variants, results)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
