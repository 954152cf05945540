"""``python -m sb3_cheetah.bench``: environment steps per second of stock SB3 DDPG and ``PaperDDPG``'s fast path.

For each setting (the paper's batch 32, the zoo's batch 256) it trains stock ``stable_baselines3.DDPG`` and
``PaperDDPG`` with the same hyperparameters, noise and networks on HalfCheetah-v5. Each measurement is a fresh
child process, as a user would run it, that fills the buffer to ``learning_starts``, runs ``--warmup`` learning
steps untimed (stock SB3 slows down over its first few thousand updates as Adam's moments decay into denormal
floats; the window should be what a training run sees), then times ``--steps`` learning steps and reports its
steps/s and peak memory (max RSS). Rounds alternate the variants, so machine drift hits them alike:

* ``stock``: SB3 as users run it (torch's defaults);
* ``stock+ftz``: the same with flush-denormal on from the start, the one process-wide setting the fast path
  changes (so the gain it alone gives stock SB3 is visible);
* ``fast``: ``PaperDDPG`` with ``fast=True``.

It prints a table: median steps/s [min–max] over rounds, the per-round ratio fast/stock (median [min–max]) and
the peak RSS of each variant.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import platform
import pstats
import statistics
import subprocess
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

from sb3_cheetah.algorithm import PaperDDPG

SETTINGS = {"paper": 32, "zoo": 256}
VARIANTS = ("stock", "stock+ftz", "fast")


def make_model(variant: str, batch_size: int, learning_starts: int, seed: int = 0) -> DDPG:
    """Stock or fast DDPG with identical hyperparameters (the paper's, at ``batch_size``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("HalfCheetah-v5")
    noise = OrnsteinUhlenbeckActionNoise(np.zeros(6), 0.1 * np.ones(6), theta=1.0, dt=1.0)
    common: dict[str, Any] = dict(
        buffer_size=10_000, learning_starts=learning_starts, batch_size=batch_size, tau=0.005, gamma=0.99,
        learning_rate=1e-3, action_noise=noise, seed=seed, device="cpu", policy_kwargs={"net_arch": [400, 300]},
    )  # fmt: skip
    if variant == "fast":
        return PaperDDPG("MlpPolicy", env, fast=True, **common)
    return DDPG("MlpPolicy", env, **common)


def child_run(
    variant: str,
    batch_size: int,
    steps: int,
    learning_starts: int,
    warmup: int,
    chunks: int = 1,
    threads: int | None = None,
) -> dict[str, Any]:
    """Train ``variant`` alone in a fresh process: steps/s over ``chunks`` consecutive timed windows of ``steps``
    learning steps after ``warmup`` untimed ones, their overall rate, and the peak RSS (MiB).
    ``threads``: torch intra-op threads (None: torch's default)."""
    code = (
        "import json, resource, time, torch as th\n"
        f"th.set_flush_denormal({variant == 'stock+ftz'})\n"  # before any op: torch's worker threads inherit it
        + ("" if threads is None else f"th.set_num_threads({threads})\n")
        + "from sb3_cheetah.bench import make_model\n"
        f"m = make_model({variant.replace('+ftz', '')!r}, {batch_size}, {learning_starts})\n"
        f"m.learn({learning_starts + warmup})\n"
        "times = []\n"
        f"for _ in range({chunks}):\n"
        "    t = time.perf_counter()\n"
        f"    m.learn({steps}, reset_num_timesteps=False)\n"
        "    times.append(time.perf_counter() - t)\n"
        f"print(json.dumps({{'steps_per_s': {steps} * len(times) / sum(times), "
        f"'chunks': [{steps} / t for t in times], "
        "'rss_mib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def bench_setting(
    batch_size: int, rounds: int, steps: int, learning_starts: int, warmup: int, threads: int | None
) -> dict[str, list[dict[str, Any]]]:
    runs: dict[str, list[dict[str, Any]]] = {v: [] for v in VARIANTS}
    for _ in range(rounds):
        for variant in VARIANTS:
            runs[variant].append(child_run(variant, batch_size, steps, learning_starts, warmup, threads=threads))
    return runs


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.0f} [{min(values):.0f}–{max(values):.0f}]"


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {th.get_num_threads()} torch threads, torch {th.__version__}, Python {platform.python_version()}"


def profile(batch_size: int, steps: int, learning_starts: int, top: int) -> None:
    """cProfile of ``steps`` learning steps of each variant: where the time of an update goes."""
    for variant in ("stock", "fast"):
        model = make_model(variant, batch_size, learning_starts)
        th.set_flush_denormal(variant == "fast")
        model.learn(learning_starts + 1000)
        profiler = cProfile.Profile()
        profiler.enable()
        model.learn(steps, reset_num_timesteps=False)
        profiler.disable()
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
        print(f"== {variant}, batch {batch_size}, {steps} learning steps ==")
        print("\n".join(line for line in text.getvalue().splitlines() if line.strip())[:6000])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_cheetah.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    parser.add_argument("--rounds", type=int, default=5, help="alternating timed rounds per variant")
    parser.add_argument("--steps", type=int, default=2000, help="timed environment steps per round")
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument(
        "--warmup", type=int, default=1000, help="learning steps before timing (stock slows as denormals build up)"
    )
    parser.add_argument("--threads", type=int, default=None, help="torch threads per run (default: torch's own)")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of each variant instead")
    parser.add_argument(
        "--drift", type=int, default=0, metavar="K", help="instead: steps/s of K consecutive windows in one process"
    )
    parser.add_argument("--json", default=None, help="also write the raw numbers to this file")
    args = parser.parse_args(argv)
    for key, low in (("rounds", 1), ("steps", 1), ("learning_starts", 1), ("warmup", 0), ("drift", 0), ("threads", 1)):
        if getattr(args, key) is not None and getattr(args, key) < low:
            print(f"error: {key}={getattr(args, key)} is invalid: an integer >= {low}", file=sys.stderr)
            return 2
    if args.profile:
        for name in args.settings:
            profile(SETTINGS[name], args.steps, args.learning_starts, top=20)
        return 0

    print(f"Machine: {machine()}" + ("" if args.threads is None else f"; runs use {args.threads} torch thread(s)"))
    if args.drift:
        for name in args.settings:
            for variant in ("stock", "fast"):
                run = child_run(
                    variant, SETTINGS[name], args.steps, args.learning_starts, args.warmup, args.drift, args.threads
                )
                print(
                    f"{name} {variant}: steps/s per window of {args.steps}: "
                    + ", ".join(f"{r:.0f}" for r in run["chunks"])
                    + f"; all {args.steps * args.drift}: {run['steps_per_s']:.0f}",
                    flush=True,
                )
        return 0
    results: dict[str, Any] = {"machine": machine(), "command": " ".join(sys.argv), "settings": {}}
    header = "| setting | batch | " + " | ".join(VARIANTS) + " | fast/stock | fast/stock+ftz | peak RSS stock, fast |"
    rows = [header, "|" + "---|" * (header.count("|") - 1)]
    for name in args.settings:
        batch = SETTINGS[name]
        runs = bench_setting(batch, args.rounds, args.steps, args.learning_starts, args.warmup, args.threads)
        rates = {v: [r["steps_per_s"] for r in runs[v]] for v in VARIANTS}
        ratio = [f / s for f, s in zip(rates["fast"], rates["stock"], strict=True)]
        ratio_ftz = [f / s for f, s in zip(rates["fast"], rates["stock+ftz"], strict=True)]
        rss = {v: max(r["rss_mib"] for r in runs[v]) for v in ("stock", "fast")}
        rows.append(
            f"| {name} | {batch} | " + " | ".join(spread(rates[v]) for v in VARIANTS)
            + f" | {statistics.median(ratio):.2f}× [{min(ratio):.2f}–{max(ratio):.2f}]"
            + f" | {statistics.median(ratio_ftz):.2f}× [{min(ratio_ftz):.2f}–{max(ratio_ftz):.2f}]"
            + f" | {rss['stock']:.0f}, {rss['fast']:.0f} MiB |"
        )  # fmt: skip
        results["settings"][name] = {"batch_size": batch, "runs": runs}
        print(rows[-1], flush=True)
    print("\nsteps/s: median [min–max] over rounds; ratio: per round, median [min–max]; RSS: max over rounds")
    print("\n".join(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
