"""``python -m sb3_cheetah.scale``: the 1M-step runs of the ``HalfCheetah-v5-1M`` entry and ``docs/scale.md``.

``run``: train each seed (``<out>/scale/seed_<s>``), several at a time, with paired checkpoints every
``--save-freq`` steps; a seed whose run folder exists is resumed from its newest intact checkpoint
(``python -m sb3_cheetah.train --resume``), a finished one is kept, so the command can be repeated after any
interruption. ``report``: per seed the final deterministic return (10 episodes), its wall time and steps/s summed
over the sessions it took, the periodic evaluations as learning curves beside the published 1M-step DDPG results,
written to ``docs/scale.md``; ``--ship`` copies the best seed's model into the package.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_cheetah import shipping
from sb3_cheetah.curves import aggregate, session_number
from sb3_cheetah.errors import fail
from sb3_cheetah.stats import met, t_interval
from sb3_cheetah.sweep import train_each

ENTRY = "HalfCheetah-v5-1M"
# Published 1M-step DDPG on HalfCheetah: (who, final return, what it was measured on).
REFERENCES = [
    ("CleanRL `ddpg_continuous_action.py`", 10374, "HalfCheetah-v4, 3 seeds (± 157), actor updated every 2nd step"),
    (
        "OpenAI Spinning Up DDPG (PyTorch)",
        10000,
        "HalfCheetah-v3, 10 seeds, 400-300 networks; about 10,000 read off its benchmark plot, which runs 3M steps",
    ),
    ('TD3 paper, re-tuned DDPG ("our DDPG")', 8577, "HalfCheetah-v1, 10 seeds, max over evaluations"),
    ("TD3 paper, DDPG with the original hyperparameters", 3306, "HalfCheetah-v1, 10 seeds"),
]


def seed_folder(out: Path, seed: int) -> Path:
    return out / "scale" / f"seed_{seed}"


def run_folder(out: Path, seed: int) -> Path | None:
    found = sorted(seed_folder(out, seed).glob("ddpg/HalfCheetah-v5_*"))
    return found[0] if found else None


def train_command(out: Path, seed: int, save_freq: int, eval_freq: int, extra: list[str]) -> list[str]:
    """A fresh run of the entry for ``seed``, or the resumption of its run folder."""
    import sys

    run = run_folder(out, seed)
    if run is not None:
        return [sys.executable, "-m", "sb3_cheetah.train", "--resume", str(run)]
    params = ["-params", *extra] if extra else []
    fixed = [
        "--algo",
        "ddpg",
        "--env",
        "HalfCheetah-v5",
        "--entry",
        ENTRY,
        "--eval-episodes",
        "5",
        "--final-eval-episodes",
        "10",
        "--verbose",
        "0",
    ]
    per_run = [
        "--seed",
        str(seed),
        "-f",
        str(seed_folder(out, seed)),
        "--save-freq",
        str(save_freq),
        "--eval-freq",
        str(eval_freq),
    ]
    return [sys.executable, "-m", "sb3_cheetah.train", *fixed, *per_run, *params]


def run_seeds(out: Path, seeds: list[int], workers: int, save_freq: int, eval_freq: int, extra: list[str]) -> int:
    """Train or resume every seed that has no final evaluation yet; the number of seeds that failed."""

    def job(seed: int) -> tuple[list[str], Path] | None:
        run = run_folder(out, seed)
        if run is not None and (run / "final_eval.json").is_file():
            return None
        seed_folder(out, seed).mkdir(parents=True, exist_ok=True)
        return train_command(out, seed, save_freq, eval_freq, extra), seed_folder(out, seed)

    return train_each(seeds, workers, job, ENTRY)


def session_files(run: Path) -> list[Path]:
    """A run's TensorBoard event files, one per session (process): a resumed run appends a new file to its
    ``DDPG_<n>`` folder, or starts ``DDPG_<n+1>``."""
    folders = sorted(run.glob("DDPG_*"), key=session_number)
    return [f for folder in folders for f in sorted(folder.glob("events.out.tfevents.*"))]


def sessions_time(run: Path) -> tuple[float, int]:
    """Training seconds summed over the sessions of a run (first to last TensorBoard event of each session's
    file, so the time between sessions is not counted), and the environment steps they covered."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    seconds, steps = 0.0, 0
    for file in session_files(run):
        acc = EventAccumulator(str(file), size_guidance={"scalars": 0})
        acc.Reload()
        events = [e for tag in acc.Tags()["scalars"] for e in acc.Scalars(tag)]
        if len(events) >= 2:
            seconds += max(e.wall_time for e in events) - min(e.wall_time for e in events)
            steps += max(e.step for e in events) - min(e.step for e in events)
    return seconds, steps


def results(out: Path) -> dict[int, dict[str, Any]]:
    """Finished runs: seed → final evaluation, time, and the periodic evaluations."""
    found: dict[int, dict[str, Any]] = {}
    for folder in sorted((out / "scale").glob("seed_*")):
        seed = int(folder.name.removeprefix("seed_"))
        run = run_folder(out, seed)
        if run is None or not (run / "final_eval.json").is_file():
            continue
        final = json.loads((run / "final_eval.json").read_text())
        with np.load(run / "evaluations.npz") as data:
            curve = list(zip(data["timesteps"].tolist(), data["results"].mean(axis=1).tolist(), strict=True))
        seconds, steps = sessions_time(run)
        found[seed] = {
            "final": final["mean_return"],
            "returns": final["returns"],
            "curve": curve,
            "seconds": seconds,
            "steps_per_s": steps / seconds if seconds else float("nan"),
            "sessions": len(session_files(run)),
            "run": str(run),
        }
    return found


def plot(runs: dict[int, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    band = aggregate([r["curve"] for r in runs.values()])
    if band is not None:
        (line,) = ax.plot(band.steps, band.mean, label=f"PaperDDPG, {ENTRY} ({band.seeds} seeds)")
        ax.fill_between(band.steps, band.low, band.high, alpha=0.2, color=line.get_color())
    for (who, value, _), style in zip(REFERENCES, ("--", ":", "-.", (0, (1, 3))), strict=True):
        ax.axhline(value, color="gray", ls=style, lw=1, label=f"{who}: {value:,}")
    ax.set(
        xlabel="environment steps",
        ylabel="evaluation return (5 episodes)",
        title="HalfCheetah-v5, 1M steps: periodic evaluations, mean and min–max over seeds",
    )
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def targets(runs: dict[int, dict[str, Any]]) -> str:
    """The runs against the goals: mean ≥ 10,500 (above CleanRL's 10,374), every seed ≥ 9,500, ≤ 75 min a run."""
    if not runs:
        return "No run has finished yet."
    finals = [r["final"] for r in runs.values()]
    minutes = [r["seconds"] / 60 for r in runs.values()]

    return (
        f"Mean final return {statistics.fmean(finals):,.0f} ≥ 10,500 (above CleanRL's 10,374): "
        f"{met(statistics.fmean(finals) >= 10_500)}; every seed ≥ 9,500 (worst {min(finals):,.0f}): "
        f"{met(min(finals) >= 9_500)}; at most 75 minutes per run with another run sharing the CPU (longest "
        f"{max(minutes):.0f} min): {met(max(minutes) <= 75)}. {len(runs)} of the 3 seeds have finished."
    )


def write_report(out: Path, docs: Path, commit: str) -> Path:
    runs = results(out)
    (docs / "scale").mkdir(parents=True, exist_ok=True)
    plot(runs, docs / "scale" / "curves.png")
    rows = [
        "| seed | final return (10 episodes) | best periodic evaluation | training time | steps/s | sessions |",
        "|---|---|---|---|---|---|",
    ]
    for seed, r in sorted(runs.items()):
        best_step, best = max(r["curve"], key=lambda p: p[1])
        rows.append(
            f"| {seed} | {r['final']:,.0f} | {best:,.0f} at {best_step:,} | {r['seconds'] / 60:.0f} min | "
            f"{r['steps_per_s']:.0f} | {r['sessions']} |"
        )
    finals = [r["final"] for r in runs.values()]
    if finals:
        rows.append(
            f"| mean ± 95% CI | **{statistics.fmean(finals):,.0f} ± {t_interval(finals):,.0f}** "
            f"(worst {min(finals):,.0f}) | | | | |"
        )
    references = "\n".join(f"| {who} | {value:,} | {what} |" for who, value, what in REFERENCES)
    text = TEMPLATE.format(
        commit=commit, table="\n".join(rows), references=references, n=len(runs), targets=targets(runs)
    )
    (docs / "scale" / "results.json").write_text(json.dumps(runs, indent=1))
    path = docs / "scale.md"
    path.write_text(text)
    return path


TEMPLATE = """# A million steps: PaperDDPG at the standard budget

The paper works at 50,000 steps; DDPG libraries are judged at 1M steps on HalfCheetah, where published results
exist. This page is written by `python -m sb3_cheetah.scale report` (code version `{commit}`) from the runs of
the `HalfCheetah-v5-1M` entry of `hyperparams/ddpg.yml`: CleanRL's DDPG setting (256-256 networks with
PyTorch's default init, batch 256, Adam 3e-4 for both networks, Gaussian noise 0.1, 25,000 random steps, a buffer
that keeps every step, τ 0.005, γ 0.99), with the actor updated at every gradient step as DDPG does (CleanRL's
script delays it to every second step by default, TD3's trick).

## Results ({n} seeds)

{table}

Final return: mean of 10 deterministic episodes after 1M steps. Training time and steps/s: summed over the
sessions a run took (first to last TensorBoard event of each), one torch thread, another run sharing the 2-core
CPU; the machine also ran development work (tests, CI) beside the runs at times, so these times are upper
bounds. The cost section below gives the idle rates.

{targets}

![learning curves](scale/curves.png)

## Cost

At this setting the learning phase runs at 147 steps/s with `PaperDDPG`'s fast update against 128 steps/s for
stock SB3's DDPG (one process on the idle 2-core AMD EPYC machine, one thread; CleanRL's XLA-compiled JAX script:
199; `docs/benchmarks.md`, "Against CleanRL's DDPG"): about 1.9 hours per 1M steps alone against 2.2 for stock
SB3. Two runs sharing the two cores, as here, run at the steps/s in the table. The 75-minute goal needs about 220
steps/s per run while another runs; the batch-256 update is ten 256×256×256 matrix products, and on this CPU
torch's kernels for them (MKL) reach 75 GFLOP/s where XLA's reach 118.

## Published 1M-step DDPG on HalfCheetah

| who | final return | measured on |
|---|---|---|
{references}

These are other versions of the environment (v1–v4; v5 has the same model and reward on the maintained
bindings) and other evaluation protocols, so they place our numbers rather than rank them.

## Commands

```bash
python -m sb3_cheetah.scale run --seeds 1 2 3 --workers 2 -params num_threads:1   # repeat after any interruption
python -m sb3_cheetah.scale report --ship
python -m sb3_cheetah.enjoy --entry HalfCheetah-v5-1M                              # plays the shipped model
```
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.scale", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train or resume the 1M-step runs")
    run.add_argument("--seeds", type=int, nargs="+", required=True)
    run.add_argument("--workers", type=int, default=1)
    run.add_argument("--save-freq", type=int, default=50_000)
    run.add_argument("--eval-freq", type=int, default=10_000, help="steps between periodic evaluations (5 episodes)")
    run.add_argument("-params", "--hyperparams", nargs="+", default=[])
    report = sub.add_parser("report", help="write docs/scale.md")
    report.add_argument("--docs", default="docs")
    report.add_argument("--ship", action="store_true", help="ship the best seed's model as HalfCheetah-v5-1M")
    report.add_argument("--models", default=str(shipping.MODELS_DIR), help="where --ship puts the model")
    for q in (run, report):
        q.add_argument("--out", default="sweeps")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    if args.command == "run":
        for key in ("workers", "save_freq", "eval_freq"):
            if getattr(args, key) < 1:
                fail(f"{key}={getattr(args, key)} is invalid: an integer >= 1")
        failed = run_seeds(out, args.seeds, args.workers, args.save_freq, args.eval_freq, args.hyperparams)
        return 1 if failed else 0
    commit = shipping.code_version()
    print(write_report(out, Path(args.docs), commit))
    if args.ship:
        runs = results(out)
        if not runs:
            fail(f"out={str(out)!r} is invalid: no finished 1M-step run in {out / 'scale'}")
        seed = max(runs, key=lambda s: runs[s]["final"])
        provenance = {
            "setting": f"the {ENTRY} entry, the best of {len(runs)} seeds",
            "seed": seed,
            "final_mean_return": runs[seed]["final"],
            "final_returns": runs[seed]["returns"],
            "seeds_of_this_entry": {s: round(r["final"], 1) for s, r in sorted(runs.items())},
            "code_version": commit,
        }
        print(shipping.ship(Path(runs[seed]["run"]), ENTRY, provenance, Path(args.models)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
