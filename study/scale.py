"""``python -m study.scale``: the 1M-step runs of the ``HalfCheetah-v5-1M`` entry and ``docs/scale.md``.

``run``: train each seed (``<out>/scale/seed_<s>``), several at a time, with paired checkpoints every
``--save-freq`` steps; a seed whose run folder exists is resumed from its newest intact checkpoint
(``python -m sb3_cheetah.train --resume``), a finished one is kept, so the command can be repeated after any
interruption (one ``--out`` folder per setting). ``report``: adds the finished runs to the committed record
(``docs/scale/runs.jsonl``: resolved setting, seed, final deterministic return over 10 episodes, wall time and
steps/s summed over the sessions a run took, periodic evaluations) and writes ``docs/scale.md`` from the record:
a table per setting, the learning curves beside the published 1M-step DDPG results (``study/scale.yml``);
``--ship`` copies the best seed's model of the entry into the checkout's ``sb3_cheetah/models/``. This project's
own study, not part of the installed package.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import stats

from sb3_cheetah import config as cfg
from sb3_cheetah import files, ledger, machine, shipping
from sb3_cheetah.children import train_each
from sb3_cheetah.curves import aggregate, session_number
from sb3_cheetah.errors import fail
from sb3_cheetah.stats import met, t_interval

ENTRY = "HalfCheetah-v5-1M"
RECORD = Path("scale") / "runs.jsonl"  # under docs/
Run = dict[str, Any]
REPO = Path(__file__).resolve().parent.parent  # this checkout: its record, its package's models
# Published 1M-step DDPG on HalfCheetah (who, return, measured_on, protocol).
REFERENCES: list[dict[str, Any]] = yaml.safe_load((REPO / "study" / "scale.yml").read_text())["references"]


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


def run_record(run: Path, seed: int) -> Run:
    """A finished run as the record keeps it: its setting, final evaluation, time and periodic evaluations."""
    final = json.loads((run / "final_eval.json").read_text())
    with np.load(run / "evaluations.npz") as data:
        curve = list(zip(data["timesteps"].tolist(), data["results"].mean(axis=1).tolist(), strict=True))
    seconds, steps = sessions_time(run)
    params = run / "HalfCheetah-v5"
    return {
        "seed": seed,
        "setting": cfg.canonical(yaml.safe_load((params / "config.yml").read_text())),
        "command": (params / "command.txt").read_text().strip(),
        "final": final["mean_return"],
        "returns": final["returns"],
        "curve": curve,
        "seconds": seconds,
        "steps_per_s": steps / seconds if seconds else float("nan"),
        "sessions": len(session_files(run)),
        "run": str(run),
        "code_versions": shipping.trained_by(run, "HalfCheetah-v5"),
        "cpu": shipping.cpu_of(run, "HalfCheetah-v5"),
    }


def results(out: Path) -> list[Run]:
    """The finished runs under ``out``."""
    found = []
    for folder in sorted((out / "scale").glob("seed_*"), key=lambda f: int(f.name.removeprefix("seed_"))):
        seed = int(folder.name.removeprefix("seed_"))
        run = run_folder(out, seed)
        if run is not None and (run / "final_eval.json").is_file():
            found.append(run_record(run, seed))
    return found


def record(out: Path, docs: Path) -> list[Run]:
    """Add the finished runs under ``out`` to the record in ``docs``; every recorded run, by setting and seed."""
    path = docs / RECORD
    path.parent.mkdir(parents=True, exist_ok=True)

    def run_key(r: Run) -> str:
        return f"{cfg.setting_key(r['setting'])} seed {r['seed']}"

    ledger.merge(path, results(out), run_key, lambda r: (cfg.setting_key(r["setting"]), r["seed"]))
    return ledger.read(path)


def namer() -> Any:
    """What the report calls a setting: the 1M-step entry of ``ddpg.yml`` it is, or the nearest one and what
    differs from it (``HalfCheetah-v5-1M with batch_size 128``)."""
    data = cfg.load_file(cfg.DEFAULT_FILE)
    entries = {n: cfg.entry_setting(n) for n in data if n.startswith(ENTRY)}

    def name(recorded: dict[str, Any]) -> str:
        setting = cfg.canonical(recorded)  # a record from before a setting joined the schema: the same setting

        def differs(n: str) -> list[str]:
            return [k for k in sorted(setting) if entries[n].get(k) != setting[k]]

        nearest = min(entries, key=lambda n: (len(differs(n)), n != ENTRY))
        changes = ", ".join(
            f"{k} {setting[k]:,}" if isinstance(setting[k], int) else f"{k} {setting[k]}" for k in differs(nearest)
        )
        return f"`{nearest}`" + (f" with {changes}" if changes else "")

    return name


def grouped(runs: list[Run]) -> dict[str, list[Run]]:
    """The runs by setting, the entry's setting first."""
    main = cfg.setting_key(cfg.entry_setting(ENTRY))
    groups: dict[str, list[Run]] = {}
    for r in sorted(
        runs, key=lambda r: (cfg.setting_key(r["setting"]) != main, cfg.setting_key(r["setting"]), r["seed"])
    ):
        groups.setdefault(cfg.setting_key(r["setting"]), []).append(r)
    return groups


def plot(groups: dict[str, list[Run]], name: Any, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for runs in groups.values():
        band = aggregate([r["curve"] for r in runs])
        if band is not None:
            label = f"PaperDDPG, {name(runs[0]['setting'])} ({band.seeds} seeds)".replace("`", "")
            (line,) = ax.plot(band.steps, band.mean, label=label)
            ax.fill_between(band.steps, band.low, band.high, alpha=0.2, color=line.get_color())
    styles = ("--", ":", "-.", (0, (1, 3)))
    for reference, style in zip(REFERENCES, styles, strict=True):
        who, value, protocol = reference["who"], reference["return"], reference["protocol"]
        ax.axhline(value, color="gray", ls=style, lw=1, label=f"{who}: {value:,} ({protocol})".replace("`", ""))
    ax.set(
        xlabel="environment steps",
        ylabel="evaluation return (5 episodes)",
    )
    ax.set_title("HalfCheetah-v5, 1M steps: periodic evaluations, mean and min–max over seeds", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def targets(runs: list[Run]) -> str:
    """The runs against the goals: mean ≥ 10,500 (above CleanRL's 10,374), every seed ≥ 9,500, ≤ 75 min a run."""
    if not runs:
        return "No run has finished yet."
    finals = [r["final"] for r in runs]
    minutes = [r["seconds"] / 60 for r in runs]
    cleanrl = REFERENCES[0]["return"]
    # One published number, measured otherwise (training episodes, v4): a one-sample test, and "on par" unless it
    # rejects.
    p = float(stats.ttest_1samp(finals, cleanrl).pvalue) if len(finals) > 1 else math.nan
    side = "above" if statistics.fmean(finals) > cleanrl else "below"
    versus = side if p < 0.05 else "on par with"
    return (
        f"Mean final return {statistics.fmean(finals):,.0f} ≥ 10,500: {met(statistics.fmean(finals) >= 10_500)} "
        + (
            f"({versus} CleanRL's {cleanrl:,}, training episodes on v4: one-sample t-test p = {p:.2f}); "
            if len(finals) > 1
            else f"(one run: not compared with CleanRL's {cleanrl:,}); "
        )
        + f"every seed ≥ 9,500 (worst {min(finals):,.0f}): "
        f"{met(min(finals) >= 9_500)}; at most 75 minutes per run with another run sharing the CPU (longest "
        f"{max(minutes):.0f} min): {met(max(minutes) <= 75)}. {len(runs)} of the 3 seeds have finished."
    )


def table(runs: list[Run]) -> str:
    rows = [
        "| seed | final return (10 episodes) | best periodic evaluation | training time | steps/s | sessions |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        best_step, best = max(r["curve"], key=lambda p: p[1])
        rows.append(
            f"| {r['seed']} | {r['final']:,.0f} | {best:,.0f} at {best_step:,} | {r['seconds'] / 60:.0f} min | "
            f"{r['steps_per_s']:.0f} | {r['sessions']} |"
        )
    finals = [r["final"] for r in runs]
    rows.append(
        f"| mean ± 95% CI | **{statistics.fmean(finals):,.0f} ± {t_interval(finals):,.0f}** "
        f"(worst {min(finals):,.0f}) | | | | |"
    )
    cpus = sorted({cpu_text(r.get("cpu")) for r in runs})
    return "\n".join(rows) + f"\n\nCPU: {'; '.join(cpus)}."


def cpu_text(cpu: Any) -> str:
    """A run record's CPU: the kinds that trained it (``machine.CpuKind`` records), or an older record's line."""
    if isinstance(cpu, list) and cpu:
        return " + ".join(machine.kind_text(kind) for kind in cpu)
    return cpu if isinstance(cpu, str) and cpu else "not recorded"


def write_report(out: Path, docs: Path, commit: str) -> Path:
    groups = grouped(record(out, docs))
    name = namer()
    (docs / "scale").mkdir(parents=True, exist_ok=True)
    plot(groups, name, docs / "scale" / "curves.png")
    main = groups.get(cfg.setting_key(cfg.entry_setting(ENTRY)), [])
    sections = [f"### {name(runs[0]['setting'])}\n\n{table(runs)}" for runs in groups.values()]
    references = "\n".join(f"| {r['who']} | {r['return']:,} | {r['measured_on']} |" for r in REFERENCES)
    text = TEMPLATE.format(
        commit=commit,
        tables="\n\n".join(sections) or "No run has finished yet.",
        references=references,
        targets=f"`{ENTRY}`: {targets(main)}",
    )
    path = docs / "scale.md"
    files.atomic_text(path, text)
    return path


TEMPLATE = """# A million steps: PaperDDPG at the standard budget

The paper works at 50,000 steps; DDPG libraries are judged at 1M steps on HalfCheetah, where published results
exist. This page is written by `python -m study.scale report` (code version `{commit}`) from the committed
record of the 1M-step runs (`docs/scale/runs.jsonl`: each run's resolved setting, command, returns, time and
periodic evaluations). The `HalfCheetah-v5-1M` entry of `hyperparams/ddpg.yml` is CleanRL's DDPG setting
(256-256 networks with PyTorch's default init, Adam 3e-4 for both networks, Gaussian noise 0.1, 25,000 random
steps, a buffer that keeps every step, τ 0.005, γ 0.99), with the actor updated at every gradient step as DDPG
does (CleanRL's script delays it to every second step by default, TD3's trick), on batches of 128 instead of
CleanRL's 256: the update's cost halves (see Cost below), so that a run fits in about an hour on a 2-core CPU
beside another run. `HalfCheetah-v5-1M-cleanrl` is the same with CleanRL's batch of 256, run first. Other
settings the record holds are named by what differs from the nearest entry.

## Results

{tables}

Final return: mean of 10 deterministic episodes after 1M steps. Training time and steps/s: summed over the
sessions a run took (first to last TensorBoard event of each), one torch thread, another run sharing the 2-core
CPU; the machine also ran development work (tests, CI) beside the runs at times, so these times are upper
bounds. [benchmarks.md](benchmarks.md) gives the idle rates.

{targets}

![learning curves](scale/curves.png)

## Cost

What a run costs on an idle machine, per CPU kind, against stock SB3's DDPG and CleanRL's scripts at batch 128
and 256: [benchmarks.md](benchmarks.md) (generated from the `bench` records). The times above are the runs' own
(two at a time on two cores).

## Published 1M-step DDPG on HalfCheetah

| who | final return | measured on |
|---|---|---|
{references}

These are other versions of the environment (v1–v4; v5 has the same model and reward on the maintained
bindings) and other evaluation protocols, so they place our numbers rather than rank them.

## Commands

```bash
python -m study.scale run --seeds 1 2 3 --workers 2 -params num_threads:1   # repeat after any interruption
python -m study.scale report --ship      # adds the finished runs to the record, ships the entry's best
python -m study.scale run --seeds 1 2 3 --workers 2 --out sweeps/cleanrl -params batch_size:256 num_threads:1
python -m study.scale report --out sweeps/cleanrl          # another setting (here -cleanrl's): its own --out
python -m sb3_cheetah.enjoy --entry HalfCheetah-v5-1M                              # plays the shipped model
```
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m study.scale", description=__doc__.split("\n")[0])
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
    report.add_argument("--models", default=str(REPO / "sb3_cheetah" / "models"), help="where --ship puts the model")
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
    runs: list[Run] = []
    if args.ship:  # checked before anything is written
        main_key = cfg.setting_key(cfg.entry_setting(ENTRY))
        runs = [r for r in results(out) if cfg.setting_key(r["setting"]) == main_key]
        if not runs:
            fail(f"out={str(out)!r} is invalid: no finished run of the {ENTRY} entry in {out / 'scale'}")
    print(write_report(out, Path(args.docs), commit))
    if runs:
        best = max(runs, key=lambda r: r["final"])
        provenance = {
            "setting": f"the {ENTRY} entry, the best of {len(runs)} seeds",
            "seed": best["seed"],
            "final_mean_return": best["final"],
            "final_returns": best["returns"],
            "seeds_of_this_entry": {r["seed"]: round(r["final"], 1) for r in runs},
            "code_version": commit,
        }
        print(shipping.ship(Path(best["run"]), ENTRY, provenance, Path(args.models)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
