"""``python -m sb3_cheetah.holdout``: an entry on fresh seeds, and ``docs/tuning.md`` from the search and those runs.

``run``: train an entry of ``ddpg.yml`` on seeds never used in tuning (one run folder per seed under
``<out>/holdout/<label>/seed_<s>``; a finished seed is kept, an unfinished one is rerun), several at a time.

``report``: the search study (every trial, the importance of each setting by Optuna's PED-ANOVA evaluator) and the
holdout runs of the tuned and the paper entries (per-seed final returns, mean ± 95% t-interval, learning curves
of the periodic evaluations) as ``docs/tuning.md`` with figures, and ``hyperparams/holdout.yml``: the documented
seeds of each entry, which the training CLI compares a finished run with.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.trial import TrialState
from scipy import stats

from sb3_cheetah import config as cfg
from sb3_cheetah import shipping
from sb3_cheetah.curves import aggregate
from sb3_cheetah.errors import fail
from sb3_cheetah.stats import met, t_interval
from sb3_cheetah.sweep import override, train_command, train_each
from sb3_cheetah.tune import (
    CONFIRM_STUDY,
    NETS,
    SEARCH_STUDY,
    UPDATES,
    best_setting,
    describe,
    entry_of,
    overrides,
)

ENTRIES = {"tuned": "HalfCheetah-v5", "paper": "HalfCheetah-v5-paper"}
# A runner-up of the search run on the holdout seeds as ``run --label tuned -params <its differences>`` with
# ``--out <out>/runner-up``: reported beside the entries, never written to holdout.yml.
RUNNER_UP = "runner-up"


def seed_folder(out: Path, label: str, seed: int) -> Path:
    return out / "holdout" / label / f"seed_{seed}"


def final_of(folder: Path) -> dict[str, Any] | None:
    found = sorted(folder.glob("ddpg/HalfCheetah-v5_*/final_eval.json"))
    return json.loads(found[0].read_text()) if found else None


def run_holdout(label: str, seeds: list[int], workers: int, out: Path, extra: list[str]) -> int:
    """Train ``ENTRIES[label]`` on each seed (skipping finished ones); the number of seeds that failed."""

    def job(seed: int) -> tuple[list[str], Path] | None:
        folder = seed_folder(out, label, seed)
        if final_of(folder) is not None:
            return None
        shutil.rmtree(folder, ignore_errors=True)  # an interrupted run starts again from scratch
        return train_command(ENTRIES[label], {}, seed, folder, extra, -1, 5000), folder

    return train_each(seeds, workers, job, label)


def holdout_results(out: Path, label: str) -> dict[int, dict[str, Any]]:
    """Finished holdout runs of a label: seed → ``final_eval.json`` plus the periodic evaluations."""
    results = {}
    for folder in sorted((out / "holdout" / label).glob("seed_*")):
        final = final_of(folder)
        if final is None:
            continue
        (npz,) = folder.glob("ddpg/HalfCheetah-v5_*/evaluations.npz")
        with np.load(npz) as data:
            final["curve"] = [data["timesteps"].tolist(), data["results"].mean(axis=1).tolist()]
        results[int(folder.name.removeprefix("seed_"))] = final
    return results


def plot_trials(search: optuna.Study, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    for state, color, label in (
        (TrialState.COMPLETE, "tab:blue", "complete (mean over tuning seeds)"),
        (TrialState.PRUNED, "tab:gray", "pruned (last periodic evaluation)"),
    ):
        trials = search.get_trials(deepcopy=False, states=(state,))
        shown = [t for t in trials if t.value is not None or t.intermediate_values]
        values = [
            float(t.value if t.value is not None else t.intermediate_values[max(t.intermediate_values)]) for t in shown
        ]
        numbers = [t.number for t in shown]
        ax.scatter(numbers, values, c=color, label=label, s=22)
    ax.axhline(3873, color="tab:red", lw=1, ls="--", label="paper, 1 run (v2): 3,873")
    ax.set(xlabel="trial", ylabel="final return (50,000 steps)", title="Search trials")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_importance(importance: dict[str, float], path: Path, title: str = "Which settings mattered") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(importance)[::-1]
    fig, ax = plt.subplots(figsize=(6, max(3.6, 0.35 * len(names) + 1.2)))
    ax.barh(names, [importance[n] for n in names], color="tab:blue")
    ax.set(xlabel="importance (PED-ANOVA)", title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_holdout(results: dict[str, dict[int, dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for (label, runs), color in zip(results.items(), ("tab:blue", "tab:orange", "tab:green"), strict=False):
        if not runs:
            continue
        band = aggregate([list(zip(*r["curve"], strict=True)) for r in runs.values()])
        if band is None:
            continue
        name = ENTRIES.get(label, "search trial")
        ax.plot(band.steps, band.mean, color=color, label=f"{label} ({name}), {band.seeds} seeds")
        ax.fill_between(band.steps, band.low, band.high, color=color, alpha=0.2)
    ax.set(
        xlabel="environment steps",
        ylabel="evaluation return (5 episodes)",
        title="Holdout seeds: periodic evaluations, mean and min–max band",
    )
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trial_rows(search: optuna.Study, confirm: dict[int, list[float]]) -> list[str]:
    rows = ["| trial | state | setting | final return per tuning seed | value |", "|---|---|---|---|---|"]
    for t in search.get_trials(deepcopy=False):
        if t.state not in (TrialState.COMPLETE, TrialState.PRUNED) or "update" not in t.params:
            continue
        returns = [*t.user_attrs.get("returns", []), *confirm.get(t.number, [])]
        value = f"{t.value:,.0f}" if t.value is not None else "pruned"
        rows.append(
            f"| {t.number} | {t.state.name.lower()} | {describe(t.params)} | "
            f"{', '.join(f'{r:,.0f}' for r in returns) or '–'} | {value} |"
        )
    return rows


def verdict_text(results: dict[str, dict[int, dict[str, Any]]]) -> str:
    """The tuned entry's holdout against the targets: the paper's single run (mean), a worst seed of 2,500, and
    gymnasium's reward threshold for HalfCheetah (4,800)."""
    tuned = [r["mean_return"] for r in results["tuned"].values()]
    paper = [r["mean_return"] for r in results["paper"].values()]
    if not tuned or not paper:
        return ""
    mean, worst = statistics.fmean(tuned), min(tuned)
    wins = sum(
        t > p
        for s, t in ((s, results["tuned"][s]["mean_return"]) for s in results["tuned"])
        for p in [results["paper"].get(s, {}).get("mean_return", math.inf)]
    )
    welch = stats.ttest_ind(tuned, paper, equal_var=False)

    return (
        f"Against the targets: mean {mean:,.0f} ≥ 3,873 (the paper's single run) — {met(mean >= 3873)}; worst seed "
        f"{worst:,.0f} ≥ 2,500 — {met(worst >= 2500)}; mean ≥ 4,800 (gymnasium's reward threshold) — "
        f"{met(mean >= 4800)}. Against the paper's configuration on the same seeds: higher on {wins} of "
        f"{len(tuned)} seeds, {mean - statistics.fmean(paper):+,.0f} on the mean (Welch's t-test p = "
        f"{welch.pvalue:.3f})."
    )


def trial_of(search: optuna.Study, config: dict[str, Any]) -> int | None:
    """The complete search trial whose setting a resolved configuration is (its thread count aside: that changes
    no number), or None."""

    def setting(c: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in c.items() if k != "num_threads"}

    for trial in search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        if setting(cfg.resolve(entry_of(trial.params))) == setting(config):
            return trial.number
    return None


def default_trial(search: optuna.Study) -> int:
    """The search trial whose setting the ``HalfCheetah-v5`` entry is (compared as resolved configurations)."""
    entry = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), ENTRIES["tuned"], cfg.DEFAULT_FILE)
    number = trial_of(search, cfg.resolve(entry))
    if number is None:
        raise ValueError(f"the {ENTRIES['tuned']} entry of {cfg.DEFAULT_FILE} is the setting of no search trial")
    return number


def run_config(out: Path, label: str) -> dict[str, Any] | None:
    """The resolved configuration of one finished holdout run of ``label`` under ``out``: its ``config.yml``, or,
    for a run from before the settings took ``PaperDDPG``'s keyword names, its command (entry and ``-params``)
    resolved against today's ``ddpg.yml``."""
    for params in sorted((out / "holdout" / label).glob("seed_*/ddpg/HalfCheetah-v5_*/HalfCheetah-v5")):
        config = dict(yaml.safe_load((params / "config.yml").read_text()))
        if "buffer_size" in config:
            return config
        words = (params / "command.txt").read_text().split()
        entry = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), words[words.index("--entry") + 1], cfg.DEFAULT_FILE)
        items = words[words.index("-params") + 1 :] if "-params" in words else []
        return cfg.resolve(entry, dict(cfg.parse_override(item) for item in items))
    return None


def runner_up_text(search: optuna.Study, confirm: dict[int, list[float]], number: int, results: dict, out: Path) -> str:
    """A paragraph on the runner-up's holdout runs, when there are any: the search trial whose setting they ran."""
    runs = results.get(RUNNER_UP)
    config = run_config(out / RUNNER_UP, "tuned")
    if not runs or config is None:
        return ""
    values = [r["mean_return"] for r in runs.values()]
    ranked = {n: statistics.fmean([*search.trials[n].user_attrs["returns"], *confirm.get(n, [])]) for n in confirm}
    other = trial_of(search, {**config, "n_timesteps": 50_000})
    if other is None or other not in ranked or number not in ranked:
        return ""
    mine, theirs = (overrides(search.trials[n].params) for n in (number, other))
    changes = " ".join(override(k, v) for k, v in theirs.items() if mine.get(k) != v)
    place = "above" if ranked[other] > ranked[number] else "below"
    n_seeds = len(search.trials[other].user_attrs["returns"]) + len(confirm[other])
    return (
        f"The `{RUNNER_UP}` column is search trial {other} ({describe(search.trials[other].params)}), which the "
        f"confirm runs ranked {place} the default's trial {number} on the tuning seeds (mean over its {n_seeds} "
        f"tuning seeds {ranked[other]:,.0f} against {ranked[number]:,.0f}); on the holdout seeds it scored "
        f"{statistics.fmean(values):,.0f} ± {t_interval(values):,.0f} (worst {min(values):,.0f}). The holdout seeds "
        "have now been seen for both settings, so a choice between the two is to be reported on seeds neither has "
        "seen; until then the default stays the setting chosen before them. Its runs:\n\n"
        "```bash\npython -m sb3_cheetah.holdout run --label tuned --seeds 2000 2001 2002 2003 2004 2005 2006 2007 "
        f"2008 2009 \\\n    --workers 2 --out sweeps/{RUNNER_UP} -params num_threads:1 {changes}\n```"
    )


def since_text(storage: str, number: int, returns: list[float]) -> str:
    """A sentence on the search's best setting now, when it is no longer the default's trial."""
    params, best_returns, best = best_setting(storage)
    if best == number:
        return ""
    return (
        f"The search went on after these holdout runs. Its best setting on the tuning seeds is now trial {best} "
        f"({describe(params)}; mean over its {len(best_returns)} tuning seeds {statistics.fmean(best_returns):,.0f} "
        f"against the default's {statistics.fmean(returns):,.0f}); it has not yet run on fresh seeds, so the "
        "default stays the setting chosen and checked before."
    )


def write_report(storage: str, out: Path, docs: Path, commit: str) -> Path:
    search = optuna.load_study(study_name=SEARCH_STUDY, storage=storage)
    confirm: dict[int, list[float]] = {}
    try:
        for t in optuna.load_study(study_name=CONFIRM_STUDY, storage=storage).get_trials(
            deepcopy=False, states=(TrialState.COMPLETE,)
        ):
            confirm.setdefault(t.user_attrs["search_trial"], []).extend(t.user_attrs["returns"])
    except KeyError:
        pass
    figures = docs / "tuning"
    figures.mkdir(parents=True, exist_ok=True)
    plot_trials(search, figures / "trials.png")
    complete = search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    importance = optuna.importance.get_param_importances(
        search, evaluator=optuna.importance.PedAnovaImportanceEvaluator()
    )
    plot_importance(importance, figures / "importance.png")
    results = {label: holdout_results(out, label) for label in ENTRIES}
    runner_up = holdout_results(out / RUNNER_UP, "tuned")
    if runner_up:
        results[RUNNER_UP] = runner_up
    plot_holdout(results, figures / "holdout.png")
    number = default_trial(search)
    params = search.trials[number].params
    returns = [*search.trials[number].user_attrs["returns"], *confirm.get(number, [])]

    holdout: dict[str, Any] = {}
    names = {**ENTRIES, RUNNER_UP: "search trial"}
    lines = ["| seed | " + " | ".join(f"{k} ({names[k]})" for k in results) + " |", "|---|" + "---|" * len(results)]
    seeds = sorted(set().union(*(r.keys() for r in results.values())))
    for seed in seeds:
        cells = [f"{results[k][seed]['mean_return']:,.0f}" if seed in results[k] else "–" for k in results]
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    summary = []
    for label, runs in results.items():
        values = [runs[s]["mean_return"] for s in sorted(runs)]
        if not values:
            summary.append("–")
            continue
        minutes = statistics.fmean(r["wall_time_s"] for r in runs.values()) / 60
        summary.append(
            f"**{statistics.fmean(values):,.0f} ± {t_interval(values):,.0f}** (worst {min(values):,.0f}; "
            f"{minutes:.1f} min per run, two at a time)"
        )
        rounded = [round(v, 1) for v in values]
        if label in ENTRIES:
            holdout[ENTRIES[label]] = {
                "n_timesteps": 50_000,
                "seeds": sorted(runs),
                "returns": rounded,
                "commit": commit,
            }
    lines.append("| mean ± 95% CI | " + " | ".join(summary) + " |")
    finished = list(out.glob("tune/*/trial_*/seed_*/ddpg/*/final_eval.json"))
    run_s = sum(json.loads(p.read_text())["wall_time_s"] for p in finished)
    entry = yaml.safe_dump(entry_of(params), sort_keys=False, default_flow_style=None).strip()
    space = "\n".join(
        [
            "| setting | values searched |",
            "|---|---|",
            f"| network sizes | {', '.join(NETS)} |",
            f"| batch size × gradient steps per env step | {', '.join(UPDATES)} |",
            "| buffer size | 10,000, 25,000, 50,000 |",
            "| initial random steps | 1,000, 2,500, 5,000, 10,000 |",
            "| actor / critic learning rate | 1e-4 … 3e-3 (log), each |",
            "| τ (the paper's ρ) | 1e-3 … 5e-2 (log) |",
            "| γ | 0.95, 0.98, 0.99, 0.995 |",
            "| noise | the paper's OU (θ 1, dt 1, uniform increments), Gaussian, adaptive Gaussian (σ_max → 0 over "
            "50,000 steps) |",
            "| noise scale (σ, or σ_max) | 0.05 … 0.4 (log) |",
            "| init | paper (section 6.1), torch (PyTorch's default) |",
            "| learning-rate schedule (from trial 16 on) | constant, linear to 0 over the run (SB3's LinearSchedule) |",
        ]
    )
    verdict = verdict_text(results)
    unfinished = search.get_trials(deepcopy=False, states=(TrialState.FAIL, TrialState.RUNNING))
    stopped = (
        (
            f", {len(unfinished)} not finished (killed, or stopped when the search was ended to leave time for "
            "the holdout runs)"
        )
        if unfinished
        else ""
    )
    confirm_trials = optuna.load_study(study_name=CONFIRM_STUDY, storage=storage).trials if confirm else []
    extra_seeds = sorted({s for t in confirm_trials for s in t.user_attrs.get("seeds", [])})
    confirm_seeds = (
        f" (the {len(confirm)} best settings then also on {', '.join(map(str, extra_seeds))})" if confirm else ""
    )
    text = TEMPLATE.format(
        stopped=stopped,
        confirm_seeds=confirm_seeds,
        verdict=verdict,
        runner_up=runner_up_text(search, confirm, number, results, out),
        since=since_text(storage, number, returns),
        n_enqueued=sum("fixed_params" in t.system_attrs for t in search.get_trials(deepcopy=False)),
        n_started=len([t for t in search.get_trials(deepcopy=False) if t.datetime_start is not None]),
        commit=commit,
        n_complete=len(complete),
        n_pruned=len(search.get_trials(states=(TrialState.PRUNED,))),
        runs_done=len(finished),
        hours=run_s / 3600,
        space=space,
        trials="\n".join(trial_rows(search, confirm)),
        number=number,
        returns=", ".join(f"{r:,.0f}" for r in returns),
        entry=entry,
        holdout="\n".join(lines),
        importance="\n".join(f"| {k} | {v:.2f} |" for k, v in importance.items()),
    )
    path = docs / "tuning.md"
    path.write_text(text)
    reference = yaml.safe_dump(holdout, sort_keys=True, default_flow_style=None)
    header = "# Final returns of the documented holdout seeds (python -m sb3_cheetah.holdout report)\n"
    cfg.REFERENCE_FILE.write_text(header + reference)
    (figures / "holdout.json").write_text(json.dumps(results, indent=1))
    return path


TEMPLATE = """# Tuning DDPG for HalfCheetah-v5 within 50,000 steps

Which DDPG setting learns HalfCheetah best within the paper's budget of 50,000 environment steps? This page is
written by `python -m sb3_cheetah.holdout report` from the search study and the holdout runs (report at code version
`{commit}`; the runs were made by this code and the versions just before it, which compute the same numbers: the
pinned-returns test; HalfCheetah-v5, final return = mean of 10 deterministic episodes after 50,000 steps).

## The result on fresh seeds

The search ran on tuning seeds 1000–1001{confirm_seeds}; the table below uses seeds 2000–2009, which no trial
used. `HalfCheetah-v5` is now the tuned setting (the default of
`python -m sb3_cheetah.train`); the paper's best configuration is `--entry HalfCheetah-v5-paper`, unchanged.

{holdout}

{verdict}

{runner_up}

{since}

What limited it: compute. {n_started} trials of the search have started and {n_complete} completed ({hours:.1f}
hours of training on the 2-core CPU, two runs at a time); {n_enqueued} of the trials were enqueued settings, so
TPE has had few trials of its own to model the space. The default is the best setting of the trials there were
when its holdout runs were made, not the optimum of the space. The holdout curves below still rise at 50,000
steps, and the seeds spread widely at the end (min–max band), as DDPG's do on HalfCheetah: with a spread of
about 1,000 between seeds (standard deviation), the mean of a trial's two tuning seeds is uncertain by about
700, so settings closer than that are often ranked the wrong way round.

![holdout learning curves](tuning/holdout.png)

```bash
python -m sb3_cheetah.holdout run --label tuned --seeds 2000 2001 2002 2003 2004 2005 2006 2007 2008 2009 \\
    --workers 2 -params num_threads:1
python -m sb3_cheetah.holdout run --label paper --seeds 2000 2001 2002 2003 2004 2005 2006 2007 2008 2009 \\
    --workers 2 -params num_threads:1
python -m sb3_cheetah.holdout report
```

## The tuned setting

Search trial {number}, final returns on its tuning seeds: {returns}. As the `HalfCheetah-v5` entry of
`hyperparams/ddpg.yml`:

```yaml
{entry}
```

## The search

An Optuna study (multivariate TPE, seeded; {n_enqueued} trials were enqueued settings: the paper's configuration,
common DDPG settings for MuJoCo, and the best setting so far with small batches and 2–4 updates per step; the
others TPE's own samples), through `python -m sb3_cheetah.tune` with two workers and one torch thread each. The
first ten trials found more updates on small batches better than fewer on large ones, so batch 32 with 2, 3 or 4
updates per environment step joined the space; Optuna cannot widen a categorical within a study, so the search
continued in a second study holding the first one's trials under their numbers. After trial 15, a
learning-rate schedule (constant, or linear to 0 over the run) joined the space, and three variants of the best
setting then were enqueued, from its holdout curves (most seeds still rising at 50,000 steps, the worst one
falling from 2,577 to 956 between its last two evaluations): a linear rate from 1e-3, one from 2e-3 (the same
mean rate as a constant 1e-3), and γ 0.98; the earlier trials count as constant-rate. A trial trains its setting on
the tuning seeds one after the other; its value
is the mean of their final returns, so one lucky seed does not win. While a run trains, its periodic evaluations
(5 episodes every 5,000 steps) are reported to Optuna's median pruner, which stops a trial below the median of
earlier trials at the same step from 25,000 steps on. The algorithm is DDPG throughout: one critic, a
deterministic actor, target networks, a FIFO buffer (no twin critics, no target-policy smoothing, no delayed
actor).

```bash
python -m sb3_cheetah.tune --trials 30 --workers 2 --seeds 1000 1001 -params num_threads:1
python -m sb3_cheetah.tune --best      # the tuned setting as a ddpg.yml entry
```

Compute: {runs_done} finished 50,000-step runs, {hours:.1f} hours of training (plus the partial time of pruned
and interrupted runs), on the 2-core development CPU with two runs at a time. Trials: {n_complete} complete,
{n_pruned} pruned{stopped}.

{space}

![search trials](tuning/trials.png)

{trials}

### Which settings mattered

Optuna's PED-ANOVA importance over the complete trials (with this few trials, a rough guide):

| setting | importance |
|---|---|
{importance}

![importance](tuning/importance.png)
"""


def ship(out: Path, label: str, commit: str, models: Path) -> Path:
    """Ship the holdout run of ``label`` whose final return is the lower median (a typical seed, not the best) as
    ``<models>/<entry>.zip`` (weights only) with its provenance in ``<entry>.yml``."""
    runs = holdout_results(out, label)
    ranked = sorted(runs, key=lambda seed: runs[seed]["mean_return"])
    seed = ranked[(len(ranked) - 1) // 2]
    (run,) = seed_folder(out, label, seed).glob("ddpg/HalfCheetah-v5_*")
    what = {"tuned": "the tuned default (HalfCheetah-v5)", "paper": "the paper's best configuration"}[label]
    provenance = {
        "setting": f"{what}, the lower median of its {len(runs)} holdout seeds",
        "command": (run / "HalfCheetah-v5" / "command.txt").read_text().strip(),
        "seed": seed,
        "final_mean_return": runs[seed]["mean_return"],
        "final_returns": runs[seed]["returns"],
        "seeds_of_this_entry": {s: round(runs[s]["mean_return"], 1) for s in sorted(runs)},
        "code_version": commit,
    }
    return shipping.ship(run, ENTRIES[label], provenance, models)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.holdout", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train an entry on holdout seeds")
    run.add_argument("--label", choices=list(ENTRIES), required=True)
    run.add_argument("--seeds", type=int, nargs="+", required=True)
    run.add_argument("--workers", type=int, default=1)
    run.add_argument("-params", "--hyperparams", nargs="+", default=[])
    report = sub.add_parser("report", help="write docs/tuning.md and hyperparams/holdout.yml")
    report.add_argument("--docs", default="docs")
    report.add_argument("--ship", choices=list(ENTRIES), nargs="*", default=[], help="ship these labels' median run")
    for q in (run, report):
        q.add_argument("--out", default="sweeps")
        q.add_argument("--storage", default=None, help="Optuna storage URL (default: sqlite:///<out>/sweeps.db)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    if args.command == "run":
        if args.workers < 1:
            return fail(f"workers={args.workers} is invalid: an integer >= 1")
        return 1 if run_holdout(args.label, args.seeds, args.workers, out, args.hyperparams) else 0
    storage = args.storage or f"sqlite:///{out / 'sweeps.db'}"
    commit = shipping.code_version()
    print(write_report(storage, out, Path(args.docs), commit))
    for label in args.ship:
        print(ship(out, label, commit, shipping.MODELS_DIR))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
