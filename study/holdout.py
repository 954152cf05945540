"""``python -m study.holdout``: settings on fresh seeds, and ``docs/tuning.md`` from the search and those runs.

This project's own study of its default (not part of the installed package): the search is
``python -m sb3_cheetah.tune`` on ``study/tuning.yml``'s study and starting points; this script runs the rounds
of fresh seeds that decide the default, and writes what they found.

``run``: train a setting on seeds never used in tuning, several at a time: an entry of ``ddpg.yml`` (``--label
tuned``: ``HalfCheetah-v5``; ``--label paper``: ``HalfCheetah-v5-paper``) or a search trial's setting (``--trial
N``). One run folder per seed under ``<out>/holdout/<label>/seed_<s>``; a finished seed is kept, an interrupted
one goes on from its last checkpoint (``python -m sb3_cheetah.train --resume``, which starts a new episode there:
a run of the same setting and seed, not the floats of one never stopped), one without a checkpoint starts again.
Two commands of the same round on one machine share its seeds: each claims a seed before training it
(``seed_<s>.claim`` beside its folder) and leaves the seeds another live command has claimed. Every finished run
goes into the committed record ``docs/trials/holdout.jsonl`` (its resolved setting, the seeds of its round, final
returns, periodic evaluations, wall time, code version), so that the report is regenerated on any checkout; also
when the command is stopped (Ctrl-C, SIGTERM: the runs that finished are recorded, the ones training stop with a
checkpoint), and a seed the record holds is not trained again.

``report``: the search study (every trial, the importance of each setting by Optuna's PED-ANOVA evaluator) and the
holdout record (per round of seeds: each setting's per-seed final returns, mean ± 95% t-interval, learning
curves) as ``docs/tuning.md`` with figures, and the checkout's ``sb3_cheetah/hyperparams/holdout.yml``: the
documented seeds of each entry, which the training CLI compares a finished run with (``--ship``: the lower-median
run of an entry into the checkout's ``sb3_cheetah/models/``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import shutil
import statistics
import sys
from collections.abc import Callable, Sequence
from datetime import date
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import optuna
import yaml
from optuna.trial import TrialState
from scipy import stats

from sb3_cheetah import config as cfg
from sb3_cheetah import files, ledger, shipping
from sb3_cheetah.children import earlier_run, interruptible, train_command, train_each
from sb3_cheetah.curves import aggregate
from sb3_cheetah.errors import fail
from sb3_cheetah.figures import plot_importance
from sb3_cheetah.stats import met, t_interval
from sb3_cheetah.tune import BASE_ENTRY, NETS, UPDATES, best_setting, confirm_name, describe, entry_of, overrides

REPO = Path(__file__).resolve().parent.parent  # this checkout: its record, its package's data and models
LEDGER = REPO / "docs" / "trials"
REFERENCE_FILE = REPO / "hyperparams" / "holdout.yml"  # the package's (sb3_cheetah/hyperparams links to it)
MODELS = REPO / "sb3_cheetah" / "models"
TUNING = yaml.safe_load((REPO / "study" / "tuning.yml").read_text())
SEARCH_STUDY: str = TUNING["study"]
CONFIRM_STUDY = confirm_name(SEARCH_STUDY)
EARLIER_DEFAULTS: list[dict[str, Any]] = TUNING["earlier_defaults"]
# "tuned": the searches' choice, the default until the sample-efficiency study replaced it (its name since then)
ENTRIES = {"tuned": "HalfCheetah-v5-layernorm", "paper": "HalfCheetah-v5-paper"}
RECORD = "holdout.jsonl"
ROUND_RECORD = "sample-efficiency-round.jsonl"  # the sample-efficiency study's rounds (study/sample_efficiency)
Setting = dict[str, Any]
Record = dict[str, Any]


def seed_folder(out: Path, label: str, seed: int) -> Path:
    return out / "holdout" / label / f"seed_{seed}"


def run_folder(folder: Path) -> Path | None:
    """The finished run under a seed's folder (the one holding ``final_eval.json``), or None."""
    found = sorted(folder.glob("ddpg/HalfCheetah-v5_*/final_eval.json"))
    return found[0].parent if found else None


def trial_setting(params: dict[str, Any]) -> Setting:
    return cfg.canonical(cfg.resolve(entry_of(params)))


key = cfg.setting_key


def run_holdout(
    label: str,
    seeds: list[int],
    workers: int,
    out: Path,
    extra: list[str],
    params: dict[str, Any] | None = None,
    recorded: Path | None = None,
) -> int:
    """Train ``ENTRIES[label]`` (or, given a search trial's ``params``, its setting) on each seed, skipping
    finished ones and those the record file ``recorded`` holds (the same label, round and setting: a fresh machine
    has the record, not the run folders); the number of seeds that failed."""
    entry, changes = (BASE_ENTRY, overrides(params)) if params is not None else (ENTRIES.get(label, label), {})
    done = set() if recorded is None else recorded_seeds(recorded, label, seeds, entry, {**parsed(extra), **changes})

    def job(seed: int) -> tuple[list[str], Path] | None:
        folder = seed_folder(out, label, seed)
        if seed in done or run_folder(folder) is not None:
            return None
        if not claim(folder):
            print(f"{label} seed {seed}: trained by another command (process {claimant(folder)})")
            return None
        cmd = train_command(entry, changes, seed, folder, extra, -1, 5000)
        if (run := earlier_run([folder], cmd, folder, finished=False)) is not None:  # stopped with a checkpoint
            return [sys.executable, "-m", "sb3_cheetah.train", "--resume", str(run)], folder
        shutil.rmtree(folder, ignore_errors=True)  # stopped before its first checkpoint: from the start
        return cmd, folder

    return train_each(seeds, workers, job, label)


def claim_file(folder: Path) -> Path:
    return folder.with_name(f"{folder.name}.claim")


def claimant(folder: Path) -> int | None:
    """The process that claimed a seed's folder, while it lives (None: no claim, or its process has ended)."""
    try:
        pid = int(claim_file(folder).read_text())
        os.kill(pid, 0)
    except (OSError, ValueError):
        return None
    return pid


def claim(folder: Path) -> bool:
    """Claim a seed's folder for this process (a file beside it, made atomically, naming this process), so that two
    commands of the same round on one machine share its seeds (both cores on one setting) instead of training a
    seed twice; False where another live process holds it. A claim whose process has ended is taken over."""
    path = claim_file(folder)
    mine = path.with_name(f"{path.name}.{os.getpid()}")
    mine.parent.mkdir(parents=True, exist_ok=True)
    mine.write_text(str(os.getpid()))
    try:
        for _ in range(2):
            try:
                os.link(mine, path)  # made whole or not at all: no reader sees an empty claim
                return True
            except FileExistsError:
                holder = claimant(folder)
                if holder is not None:
                    return holder == os.getpid()
                path.unlink(missing_ok=True)  # its process has ended
        return False
    finally:
        mine.unlink()


def parsed(items: list[str]) -> dict[str, Any]:
    """``-params`` items as the overrides they are."""
    return dict(cfg.parse_override(item) for item in items)


def recorded_seeds(path: Path, label: str, seeds: list[int], entry: str, changes: dict[str, Any]) -> set[int]:
    """The seeds of the round ``seeds`` whose run of ``entry`` changed by ``changes`` is in the record file
    ``path`` under ``label``."""
    base = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), entry, cfg.DEFAULT_FILE, "entry")
    wanted = key(cfg.canonical(cfg.resolve(base, changes)))
    return {
        r["seed"]
        for r in ledger.read(path)
        if r["label"] == label and r["round"] == sorted(seeds) and key(r["setting"]) == wanted
    }


def run_record(folder: Path, label: str, seeds: list[int], version: str) -> Record | None:
    """A finished holdout run as the record keeps it (None when it has not finished)."""
    run = run_folder(folder)
    if run is None:
        return None
    final = json.loads((run / "final_eval.json").read_text())
    curve: list[list[float]] = [[], []]  # a run shorter than its evaluation interval has no periodic evaluation
    if (run / "evaluations.npz").is_file():
        with np.load(run / "evaluations.npz") as data:
            curve = [data["timesteps"].tolist(), data["results"].mean(axis=1).tolist()]
    return {
        "label": label,
        "round": sorted(seeds),
        "seed": int(folder.name.removeprefix("seed_")),
        "setting": run_setting(run),
        "command": (run / "HalfCheetah-v5" / "command.txt").read_text().strip(),
        "mean_return": final["mean_return"],
        "returns": final["returns"],
        "wall_time_s": final["wall_time_s"],
        **({"time_split_s": final["time_split_s"]} if "time_split_s" in final else {}),  # updates, evaluations, rest
        "curve": curve,
        # what trained it (its starts), not what records it: the checkout may have moved on since the run began
        "code_version": "+".join(shipping.trained_by(run, "HalfCheetah-v5")) or version,
        "cpu": shipping.cpu_of(run, "HalfCheetah-v5"),
        "date": date.fromtimestamp((run / "final_eval.json").stat().st_mtime).isoformat(),
    }


def record_runs(out: Path, label: str, seeds: list[int], record: Path, name: str = RECORD) -> int:
    """Add the finished runs of ``seeds`` to the record ``name`` in the folder ``record`` (a run already there
    keeps its record); how many."""
    version = shipping.code_version()
    new = [r for s in seeds if (r := run_record(seed_folder(out, label, s), label, seeds, version)) is not None]
    ledger.merge(record / name, new, run_key, lambda r: (r["round"], r["label"], r["seed"]))
    return len(new)


def run_key(record: Record) -> str:
    return f"{key(record['setting'])} seed {record['seed']}"


def namer(search: optuna.Study) -> Callable[[Setting], str]:
    """What the report calls a setting: the entry of ``ddpg.yml`` it is, the search trial it is, or both."""
    entries = {key(cfg.entry_setting(name)): f"{label} ({name})" for label, name in ENTRIES.items()}
    trials: dict[str, int] = {}
    for t in search.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)):
        trials.setdefault(key(trial_setting(t.params)), t.number)

    def name(setting: Setting) -> str:
        k = key(setting)
        parts = [entries[k]] if k in entries else []
        parts += [f"search trial {trials[k]}"] if k in trials else []
        return ", ".join(parts) or "another setting"

    return name


def rounds(records: list[Record]) -> dict[tuple[int, ...], dict[str, list[Record]]]:
    """The record's runs by round (the seeds one ``run`` command was given) and setting, entries' columns first."""
    first = {key(cfg.entry_setting(name)): i for i, name in enumerate(ENTRIES.values())}
    grouped: dict[tuple[int, ...], dict[str, list[Record]]] = {}
    for r in sorted(records, key=lambda r: (r["round"], first.get(key(r["setting"]), len(first)), r["seed"])):
        grouped.setdefault(tuple(r["round"]), {}).setdefault(key(r["setting"]), []).append(r)
    return grouped


def finals(runs: list[Record]) -> dict[int, float]:
    return {r["seed"]: float(r["mean_return"]) for r in runs}


def round_table(runs: dict[str, list[Record]], name: Callable[[Setting], str]) -> str:
    """One round's table: a row per seed, a column per setting, mean ± 95% CI (worst seed, minutes per run)."""
    names = [name(rs[0]["setting"]) for rs in runs.values()]
    lines = ["| seed | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    by_seed = [finals(rs) for rs in runs.values()]
    for seed in sorted(set().union(*by_seed)):
        lines.append(f"| {seed} | " + " | ".join(f"{f[seed]:,.0f}" if seed in f else "–" for f in by_seed) + " |")
    summary = []
    for rs, f in zip(runs.values(), by_seed, strict=True):
        values = list(f.values())
        minutes = statistics.fmean(r["wall_time_s"] for r in rs) / 60
        summary.append(
            f"**{statistics.fmean(values):,.0f} ± {t_interval(values):,.0f}** (worst {min(values):,.0f}; "
            f"{minutes:.1f} min per run, two at a time)"
        )
    return "\n".join([*lines, "| mean ± 95% CI | " + " | ".join(summary) + " |"])


class Comparison(NamedTuple):
    """Two settings on the seeds both ran: where the first is higher, how many seeds, its gain on the mean and
    Welch's t-test p."""

    wins: int
    seeds: int
    gain: float
    p: float

    @property
    def beats(self) -> bool:
        """The first rule for replacing the default (:func:`replaced_text`): a higher mean with Welch's p < 0.05."""
        return self.gain > 0 and self.p < 0.05


def compare(mine: dict[int, float], theirs: dict[int, float]) -> Comparison | None:
    """Two settings' final returns compared on the seeds both ran, or None below two shared seeds."""
    both = sorted(set(mine) & set(theirs))
    if len(both) < 2:
        return None
    a, b = [mine[s] for s in both], [theirs[s] for s in both]
    wins = sum(x > y for x, y in zip(a, b, strict=True))
    welch = stats.ttest_ind(a, b, equal_var=False)
    return Comparison(wins, len(both), statistics.fmean(a) - statistics.fmean(b), float(welch.pvalue))


PAPER_RETURN, WORST_TARGET, THRESHOLD = 3873.0, 2500.0, 4800.0
"""The targets: the paper's single run as the mean, a worst seed of 2,500, gymnasium's reward threshold."""


def meets_targets(setting: dict[int, float]) -> bool:
    """Both must-targets on one round: a mean of at least the paper's single run and no seed below 2,500."""
    return statistics.fmean(setting.values()) >= PAPER_RETURN and min(setting.values()) >= WORST_TARGET


def verdict_text(setting: dict[int, float], others: dict[str, dict[int, float]]) -> str:
    """A setting's holdout against the targets (the paper's single run as the mean, a worst seed of 2,500,
    gymnasium's reward threshold for HalfCheetah, 4,800) and against each other setting on the same seeds.

    :param setting: the setting's final return per seed
    :param others: what to compare it with (for example "the paper's configuration") and their returns per seed
    """
    values = list(setting.values())
    mean, worst = statistics.fmean(values), min(values)
    text = (
        f"Against the targets: mean {mean:,.0f} ≥ 3,873 (the paper's single run) — {met(mean >= PAPER_RETURN)}; "
        f"worst seed {worst:,.0f} ≥ 2,500 — {met(worst >= WORST_TARGET)}; mean ≥ 4,800 (gymnasium's reward "
        f"threshold) — {met(mean >= THRESHOLD)}."
    )
    for against, other in others.items():
        if (compared := compare(setting, other)) is not None:
            wins, n, gain, p = compared
            text += (
                f" Against {against} on the same seeds: higher on {wins} of {n} seeds, {gain:+,.0f} on the mean "
                f"(Welch's t-test p = {p:.3f})."
            )
    return text


def plot_round(runs: dict[str, list[Record]], name: Callable[[Setting], str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for rs, color in zip(runs.values(), ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"), strict=False):
        band = aggregate([list(zip(*r["curve"], strict=True)) for r in rs])
        if band is None:
            continue
        ax.plot(band.steps, band.mean, color=color, label=f"{name(rs[0]['setting'])}, {band.seeds} seeds")
        ax.fill_between(band.steps, band.low, band.high, color=color, alpha=0.2)
    seeds = sorted({r["seed"] for rs in runs.values() for r in rs})
    ax.set(
        xlabel="environment steps",
        ylabel="evaluation return (5 episodes)",
        title=f"Holdout seeds {seeds[0]}–{seeds[-1]}: periodic evaluations, mean and min–max band",
    )
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
        ax.scatter([t.number for t in shown], values, c=color, label=label, s=22)
    ax.axhline(3873, color="tab:red", lw=1, ls="--", label="paper, 1 run (v2): 3,873")
    ax.set(xlabel="trial", ylabel="final return (50,000 steps)", title="Search trials")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trial_rows(search: optuna.Study, confirm: dict[int, list[float]]) -> str:
    rows = ["| trial | state | setting | final return per tuning seed | value |", "|---|---|---|---|---|"]
    first: dict[str, int] = {}  # a setting's first trial: a later one with the same setting repeats it
    for t in search.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)):
        returns = [*t.user_attrs.get("returns", []), *confirm.get(t.number, [])]
        value = f"{t.value:,.0f}" if t.value is not None else "pruned"
        seen = first.setdefault(json.dumps(t.params, sort_keys=True), t.number)
        state = t.state.name.lower() + (f" (repeats trial {seen})" if seen != t.number else "")
        rows.append(
            f"| {t.number} | {state} | {describe(t.params)} | "
            f"{', '.join(f'{r:,.0f}' for r in returns) or '–'} | {value} |"
        )
    return "\n".join(rows)


def default_trial(search: optuna.Study) -> int:
    """The search trial whose setting the ``tuned`` entry is (compared as resolved settings)."""
    tuned = key(cfg.entry_setting(ENTRIES["tuned"]))
    for t in search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        if key(trial_setting(t.params)) == tuned:
            return t.number
    raise ValueError(f"the {ENTRIES['tuned']} entry of {cfg.DEFAULT_FILE} is the setting of no search trial")


def confirm_returns(storage: str) -> tuple[dict[int, list[float]], list[int]]:
    """The confirm study's final returns per search trial, and its seeds (none when it has not run)."""
    returns: dict[int, list[float]] = {}
    seeds: set[int] = set()
    try:
        study = optuna.load_study(study_name=CONFIRM_STUDY, storage=storage)
    except KeyError:
        return returns, []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        returns.setdefault(t.user_attrs["search_trial"], []).extend(t.user_attrs["returns"])
        seeds.update(t.user_attrs["seeds"])
    return returns, sorted(seeds)


def documented(records: list[Record]) -> dict[str, Any]:
    """``holdout.yml``: for each HalfCheetah-v5 entry of ``ddpg.yml``, the holdout runs of its setting in ``records``
    (every round of either study, under any label), by seed: more seeds place a run better."""
    reference: dict[str, Any] = {}
    for name in cfg.load_file(cfg.DEFAULT_FILE):
        if not name.startswith("HalfCheetah-v5"):  # the rounds ran HalfCheetah-v5
            continue
        k = key(cfg.entry_setting(name))
        runs = sorted((r for r in records if key(r["setting"]) == k), key=lambda r: r["seed"])
        if not runs:
            continue
        versions = [r["code_version"] for r in runs]
        reference[name] = {
            "n_timesteps": runs[0]["setting"]["n_timesteps"],
            "seeds": [r["seed"] for r in runs],
            "returns": [round(r["mean_return"], 1) for r in runs],
            "commit": max(sorted(set(versions)), key=versions.count),  # ties: the first in order, every time
        }
    return reference


def importance_of(search: optuna.Study) -> dict[str, float]:
    """PED-ANOVA importance over the complete trials; empty below 10 of them (too few to say anything)."""
    if len(search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < 10:
        return {}
    return optuna.importance.get_param_importances(search, evaluator=optuna.importance.PedAnovaImportanceEvaluator())


def span(seeds: Sequence[int]) -> str:
    """Seeds as ranges: 2000–2009, 3000–3009 (two neighbours stay a list: 5, 6)."""
    ordered, parts = sorted(seeds), []
    while ordered:
        n = 1
        while n < len(ordered) and ordered[n] == ordered[0] + n:
            n += 1
        parts += [f"{ordered[0]}–{ordered[n - 1]}"] if n > 2 else [str(s) for s in ordered[:n]]
        ordered = ordered[n:]
    return ", ".join(parts)


def holdout_text(grouped: dict[tuple[int, ...], dict[str, list[Record]]], name: Callable[[Setting], str]) -> str:
    """Every round of the record, latest first: its table, figure and, where the default ran, its verdict."""
    tuned, paper = (key(cfg.entry_setting(n)) for n in ENTRIES.values())
    earlier = [key(trial_setting(point)) for point in EARLIER_DEFAULTS]  # the defaults before this one
    parts = []
    for seeds, runs in sorted(grouped.items(), reverse=True):
        figure = f"holdout-{seeds[0]}.png"
        # Every setting but the paper's against the targets, the default first; the paper's entry beside each, and
        # the default beside the others (the comparison that decides whether one replaces it).
        beside = {"the paper's configuration": paper, "the default": tuned}
        for k in earlier[::-1]:
            if k != tuned and k in runs:
                beside[f"the earlier default, {name(runs[k][0]['setting'])}"] = k
        verdict = "\n\n".join(
            f"{name(rs[0]['setting'])}: "
            + verdict_text(finals(rs), {a: finals(runs[b]) for a, b in beside.items() if b in runs and b != k})
            for k, rs in sorted(runs.items(), key=lambda kv: kv[0] != tuned)
            if k != paper
        )
        parts.append(
            f"### Seeds {span(seeds)}\n\n{round_table(runs, name)}\n\n{verdict}\n\n"
            f"![holdout learning curves, seeds {span(seeds)}](tuning/{figure})\n\n"
            f"Code versions: {', '.join(sorted({r['code_version'] for rs in runs.values() for r in rs}))} (each "
            "run's training command is in `docs/trials/holdout.jsonl`)."
        )
    return "\n\n".join(parts)


def pooled_text(reference: dict[str, Any]) -> str:
    """Each entry over all its holdout seeds (``holdout.yml``, what the end of a run compares with)."""
    lines = ["| entry | seeds | final return, mean ± 95% CI | range |", "|---|---|---|---|"]
    for name, r in reference.items():
        values = r["returns"]
        lines.append(
            f"| `{name}` | {span(r['seeds'])} | **{statistics.fmean(values):,.0f} ± {t_interval(values):,.0f}** "
            f"({len(values)} seeds) | {min(values):,.0f} to {max(values):,.0f} |"
        )
    return "All the holdout seeds of each entry (the end of a run places its final return among them):\n\n" + "\n".join(
        lines
    )


def search_hours(search: optuna.Study) -> tuple[int, float]:
    """The search's finished runs and their hours of training (a run's steps over its steps per second)."""
    rates = [v for t in search.trials for k, v in t.user_attrs.items() if k.startswith("steps_per_s_")]
    return len(rates), sum(50_000 / r for r in rates) / 3600


def since_text(
    storage: str, number: int, returns: list[float], grouped: dict[tuple[int, ...], dict[str, list[Record]]]
) -> str:
    """A sentence on the search's best setting, when it is not the default's trial, and what its holdout decided.

    The best setting replaces the default only by one of :func:`replaced_text`'s rules, on rounds of seeds neither
    was tuned on: with a spread of about 1,000 between seeds, a smaller or unsure gain is as likely the seeds' as
    the setting's, and the default keeps its documented seeds.
    """
    params, best_returns, best = best_setting(storage, SEARCH_STUDY)
    if best == number:
        return (
            f"The default is also the search's best setting on the tuning seeds so far (mean "
            f"{statistics.fmean(returns):,.0f} over {len(returns)} seeds)."
        )
    text = (
        f"The search's best setting on the tuning seeds is trial {best} ({describe(params)}; mean over its "
        f"{len(best_returns)} tuning seeds {statistics.fmean(best_returns):,.0f} against the default's "
        f"{statistics.fmean(returns):,.0f}). It replaces the default only when it beats it on seeds neither has "
        "seen: a higher mean with Welch's t-test p < 0.05 on one round, or a higher mean and both must-targets "
        "(mean ≥ 3,873, worst seed ≥ 2,500) met where the default misses them, on two rounds."
    )
    challenger, default = key(trial_setting(params)), key(cfg.entry_setting(ENTRIES["tuned"]))
    for seeds, runs in sorted(grouped.items()):
        if (
            challenger in runs
            and default in runs
            and (compared := compare(finals(runs[challenger]), finals(runs[default])))
        ):
            outcome = "it beats the default on the mean" if compared.beats else "not a replacement by the mean rule"
            text += f" On seeds {span(seeds)}: {compared.gain:+,.0f} on the mean, p = {compared.p:.3f}, so {outcome}."
    return text


def replaced_text(
    earlier: Setting,
    later: Setting,
    grouped: dict[tuple[int, ...], dict[str, list[Record]]],
    name: Callable[[Setting], str],
) -> str | None:
    """How ``later`` replaced the default ``earlier``, or None where no round shows it. Either rule, on rounds of
    fresh seeds that ran both: a higher mean with Welch's p < 0.05 on one round; or, on two rounds, a higher mean
    and both must-targets met by ``later`` and not by ``earlier``. (With a spread of about 1,000 between seeds, the
    first rule needs a gain of about 900 on ten seeds; the second adopts a setting that twice meets the targets the
    default misses without being lower on the mean.)"""
    old, new = key(earlier), key(later)
    target_rounds: list[tuple[tuple[int, ...], Comparison]] = []
    for seeds, runs in sorted(grouped.items()):
        if old not in runs or new not in runs:
            continue
        mine, theirs = finals(runs[new]), finals(runs[old])
        if (compared := compare(mine, theirs)) is None:
            continue
        if compared.beats:
            return (
                f"{name(later)} replaced {name(earlier)} when it beat it on the fresh seeds {span(seeds)}: "
                f"{compared.gain:+,.0f} on the mean, Welch's p = {compared.p:.3f}"
            )
        if compared.gain > 0 and meets_targets(mine) and not meets_targets(theirs):
            target_rounds.append((seeds, compared))
            if len(target_rounds) == 2:
                return (
                    f"{name(later)} replaced {name(earlier)} when it met both must-targets (mean ≥ 3,873, worst seed "
                    f"≥ 2,500) on two rounds of fresh seeds, {' and '.join(span(r) for r, _ in target_rounds)}, where "
                    f"{name(earlier)} did not, with a higher mean on both ("
                    + ", ".join(f"{c.gain:+,.0f}, p = {c.p:.2f}" for _, c in target_rounds)
                    + ")"
                )
    return None


def adoption_text(grouped: dict[tuple[int, ...], dict[str, list[Record]]], name: Callable[[Setting], str]) -> str:
    """How the default came to be: from the earlier searches' choice (``study/tuning.yml``'s trial 0),
    each later default replacing the one before it by :func:`replaced_text`'s rules."""
    chain = [trial_setting(point) for point in EARLIER_DEFAULTS] + [cfg.entry_setting(ENTRIES["tuned"])]
    while len(chain) > 1 and key(chain[-2]) == key(chain[-1]):
        chain.pop()  # the entry is still the last earlier default
    if len(chain) == 1:
        return "the earlier searches' choice, enqueued first"
    steps = []
    for earlier, later in itertools.pairwise(chain):
        text = replaced_text(earlier, later, grouped, name)
        if text is None:
            return f"{name(later)} has not yet replaced {name(earlier)} by either rule on fresh seeds"
        steps.append(text)
    return f"{name(chain[0])} was the earlier searches' choice; " + "; then ".join(steps)


def write_report(storage: str, record: Path, docs: Path, commit: str) -> Path:
    search = optuna.load_study(study_name=SEARCH_STUDY, storage=storage)
    confirm, confirm_seeds = confirm_returns(storage)
    figures = docs / "tuning"
    figures.mkdir(parents=True, exist_ok=True)
    plot_trials(search, figures / "trials.png")
    importance = importance_of(search)
    if importance:
        plot_importance(importance, figures / "importance.png")
    name = namer(search)
    records = ledger.read(record / RECORD)
    grouped = rounds(records)
    for seeds, runs in grouped.items():
        plot_round(runs, name, figures / f"holdout-{seeds[0]}.png")
    number = default_trial(search)
    returns = [*search.trials[number].user_attrs["returns"], *confirm.get(number, [])]
    tuning_seeds = sorted({s for t in search.trials for s in t.user_attrs.get("seeds", [])})
    overlap = sorted({r["seed"] for r in records} & {*tuning_seeds, *confirm_seeds})
    if overlap:
        raise ValueError(f"holdout seeds {overlap} overlap the tuning seeds: they cannot tell a setting's quality")
    runs_done, hours = search_hours(search)
    pooled = documented([*records, *ledger.read(record / ROUND_RECORD)])
    # The latest round of the default and the paper's entry: its training time, two runs at a time.
    entries = {key(cfg.entry_setting(n)) for n in ENTRIES.values()}
    latest = [runs for runs in grouped.values() if entries <= set(runs)][-1:]
    round_s = sum(r["wall_time_s"] for runs in latest for k in entries for r in runs[k]) / 2
    states = {s: len(search.get_trials(deepcopy=False, states=(s,))) for s in TrialState}
    text = TEMPLATE.format(
        commit=commit,
        tuning_seeds=span(tuning_seeds),
        confirm=f" (the best settings then also on {span(confirm_seeds)})" if confirm_seeds else "",
        holdout=holdout_text(grouped, name),
        pooled=pooled_text(pooled),
        since=since_text(storage, number, returns, grouped),
        adoption=adoption_text(grouped, name),
        number=number,
        returns=", ".join(f"{r:,.0f}" for r in returns),
        entry=yaml.safe_dump(entry_of(search.trials[number].params), sort_keys=False, default_flow_style=None).strip(),
        n_enqueued=sum("fixed_params" in t.system_attrs for t in search.trials if t.state != TrialState.FAIL),
        n_seeds=len(tuning_seeds),
        n_seeds_error=1000 / math.sqrt(len(tuning_seeds)),
        round_minutes=round_s / 60,
        nets=", ".join(NETS),
        updates=", ".join(UPDATES),
        runs_done=runs_done,
        hours=hours,
        n_complete=states[TrialState.COMPLETE],
        n_pruned=states[TrialState.PRUNED],
        n_failed=states[TrialState.FAIL],
        trials=trial_rows(search, confirm),
        importance=(
            "Optuna's PED-ANOVA importance over the complete trials (with this few trials, a rough guide):\n\n"
            "| setting | importance |\n|---|---|\n"
            + "\n".join(f"| {k} | {v:.2f} |" for k, v in importance.items())
            + "\n\n![importance](tuning/importance.png)"
            if importance
            else "Not computed yet: fewer than 10 complete trials."
        ),
    )
    path = docs / "tuning.md"
    files.atomic_text(path, text)
    reference = yaml.safe_dump(pooled, sort_keys=True, default_flow_style=None)
    header = "# Final returns of the documented holdout seeds (python -m study.holdout report)\n"
    files.atomic_text(REFERENCE_FILE, header + reference)
    return path


TEMPLATE = """# Tuning DDPG for HalfCheetah-v5 within 50,000 steps

Which DDPG setting learns HalfCheetah best within the paper's budget of 50,000 environment steps? This page is
written by `python -m study.holdout report` from the committed record of the search (`docs/trials/`) and of
the holdout runs (`docs/trials/holdout.jsonl`), at code version `{commit}` (the runs were made by the code versions
each table names, which compute the same numbers: `tools/compare_numbers.py`). HalfCheetah-v5; a run's final return
is the mean of 10 deterministic episodes after 50,000 steps.

## The result on fresh seeds

`HalfCheetah-v5-layernorm` is the tuned setting: the default of `python -m sb3_cheetah.train` (`HalfCheetah-v5`)
from this search until the sample-efficiency study's third round replaced it by another update
([sample-efficiency.md](sample-efficiency.md)); the paper's best configuration is `--entry HalfCheetah-v5-paper`,
unchanged. A setting is tried on seeds never used in tuning
(the search's seeds are {tuning_seeds}{confirm}), ten at a time, with the paper's entry on the same seeds beside
it. A round's seeds are never trained on by the search, but a round that was seen before a setting or a rule was
written (its curves, its worst seeds) helped design them and does not test them; and when a round decides that a
setting replaces the default (by the rule below), its mean for that setting is the best of the compared ones and
so flatters it. Only a round whose seeds, settings and rule were committed before it ran, and which decided
nothing, is an unbiased estimate (`study/README.md` says which rounds chose the default).

{holdout}

{pooled}

{since}

What limits the result is the spread between seeds: with a standard deviation of about 1,000 between the final
returns of one setting's seeds, as DDPG's are on HalfCheetah at 50,000 steps (some seeds flip onto the back and
scoot), the mean of a trial's {n_seeds} tuning seeds is uncertain by about {n_seeds_error:,.0f}, so settings
closer than that are often ranked the wrong way round; and a round of fresh seeds for the default and the paper's
entry took {round_minutes:.0f} minutes of this 2-core CPU (two runs at a time). The curves still rise at 50,000
steps.

```bash
python -m study.holdout run --label tuned --seeds 4000 4001 4002 4003 4004 4005 4006 4007 4008 4009 \\
    --workers 2 -params num_threads:1    # an entry (tuned: HalfCheetah-v5-layernorm, then HalfCheetah-v5)
python -m study.holdout run --label paper --seeds 4000 4001 4002 4003 4004 4005 4006 4007 4008 4009 \\
    --workers 2 -params num_threads:1
python -m study.holdout run --trial 45 --seeds 4000 4001 4002 4003 4004 4005 4006 4007 4008 4009 \\
    --workers 2 -params num_threads:1    # a search trial's setting
python -m study.holdout report --ship tuned    # this page; the tuned setting's lower-median run as its model
```

## The tuned setting

The tuned setting is search trial {number}: {adoption}. Its final returns on the tuning seeds: {returns}. As
the `HalfCheetah-v5-layernorm` entry of `hyperparams/ddpg.yml`:

```yaml
{entry}
```

## The search

An Optuna study (multivariate TPE, seeded, `constant_liar` for two workers) through `python -m sb3_cheetah.tune`
with two workers and one torch thread each. Each trial trains its setting on {n_seeds} tuning seeds one after the
other; its value is the mean of their final returns, so one seed that flips onto its back or one lucky seed does
not decide a ranking. While a run trains, its periodic evaluations (5 episodes every 5,000 steps) go to Optuna's
median pruner, which stops a trial below the median of earlier trials at the same point from 25,000 steps of a
run on. The first {n_enqueued} trials were enqueued: the default, the best settings of the earlier searches and
the best rows of the paper's tables (Gaussian σ 0.05; σ decaying from 0.2 to 0); the rest are TPE's own samples,
but for trial 47, enqueued as a candidate: trial 45 (then the default) with its critic's hidden layers
layer-normalised (Linear → LayerNorm → ReLU, the layer of OpenAI Baselines' DDPG with `layer_norm=True`), against
the late collapses and slow starts of trial 45's worst seeds.
The algorithm is DDPG throughout: one critic, a deterministic actor, target networks, a FIFO buffer (no twin
critics, no target-policy smoothing, no delayed actor). The two earlier searches, with two tuning seeds a trial,
and how they chose the default are in [tuning-earlier.md](tuning-earlier.md).

```bash
python -m sb3_cheetah.tune --study sb3_cheetah-tune-3 --enqueue study/tuning.yml --workers 2 \\
    -params num_threads:1                                     # resumes from the record on any checkout
python -m sb3_cheetah.tune --study sb3_cheetah-tune-3 --confirm 3 --seeds 1003 1004 -params num_threads:1
python -m sb3_cheetah.tune --study sb3_cheetah-tune-3 --best   # the best setting on the tuning seeds, as an entry
python -m sb3_cheetah.tune --study sb3_cheetah-tune-3 --best --trial 45   # a given trial's setting as one
```

Compute: {runs_done} finished 50,000-step runs, {hours:.1f} hours of training (plus the partial runs of pruned
and interrupted trials), on the 2-core development CPU with two runs at a time. Trials: {n_complete} complete,
{n_pruned} pruned, {n_failed} not finished (interrupted; an enqueued one runs again).

| setting | values searched |
|---|---|
| network sizes | {nets} |
| batch size × gradient steps per env step | {updates} |
| buffer size | 10,000, 25,000, 50,000 |
| initial random steps | 1,000, 2,500, 5,000, 10,000 |
| actor / critic learning rate | 1e-4 … 3e-3 (log), each |
| learning-rate schedule | constant, linear to 0 over the run (SB3's LinearSchedule) |
| τ (the paper's ρ) | 1e-3 … 5e-2 (log) |
| γ | 0.95, 0.98, 0.99, 0.995 |
| noise | the paper's OU (θ 1, dt 1, uniform increments), Gaussian, adaptive Gaussian (σ_max → 0 over 50,000 steps) |
| noise scale (σ, or σ_max) | 0.05 … 0.4 (log) |
| init | paper (section 6.1), torch (PyTorch's default) |
| critic layer norm | none, LayerNorm before each hidden ReLU (from trial 47 on; earlier trials ran without) |

![search trials](tuning/trials.png)

Up to trial 19 the two workers' samplers were seeded alike, so TPE's random first settings ran twice, one worker
after the other (marked "repeats" below; a repeated complete trial gives the same returns to the digit, as a
seeded run should). Since then each worker seeds its sampler by its index and machine.

{trials}

### Which settings mattered

{importance}
"""


def run_setting(run: Path) -> Setting:
    """The resolved setting a finished run trained with (its ``config.yml``, as the record keeps it)."""
    return cfg.canonical(yaml.safe_load((run / "HalfCheetah-v5" / "config.yml").read_text()))


def entry_runs(out: Path, label: str) -> dict[int, tuple[Path, dict[str, Any]]]:
    """The finished local holdout runs of ``label``'s entry (a label of :data:`ENTRIES`, or an entry's name) as it
    is now, by seed (run folder, final evaluation).

    They are the runs of the entry's present setting, under any label: when a search trial's setting becomes the
    default, its ``trial-N`` runs are the default's, and the ``tuned`` runs of the earlier default are not.
    """
    entry = ENTRIES.get(label, label)
    wanted, runs = key(cfg.entry_setting(entry)), {}
    for folder in sorted((out / "holdout").glob("*/seed_*")):
        if (run := run_folder(folder)) is not None and key(run_setting(run)) == wanted:
            runs[int(folder.name.removeprefix("seed_"))] = (run, json.loads((run / "final_eval.json").read_text()))
    if not runs:
        raise ValueError(f"ship={label!r}: no finished run under {out / 'holdout'} has {entry}'s setting")
    return runs


def lower_median(returns: dict[int, float]) -> int:
    """The seed whose final return is the lower median of ``returns`` (a typical seed, not the best): the one
    :func:`ship` ships."""
    ranked = sorted(returns, key=returns.__getitem__)
    return ranked[(len(ranked) - 1) // 2]


def ship_choice(local: dict[int, float], recorded: dict[int, float]) -> tuple[int, dict[int, float]]:
    """The seed to ship, the lower median of the local runs' final returns and the committed record's ``recorded``
    ones together (a round's seeds may have been trained on machines whose run folders are gone; the record's value
    is the one kept where both have a seed), with those returns. Its run must be local: a ``ValueError`` names it
    when it is not."""
    returns = local | recorded
    seed = lower_median(returns)
    if seed not in local:
        raise ValueError(f"its lower-median seed {seed} has no finished run here (local: {sorted(local)})")
    return seed, returns


def shipped_seed(
    out: Path, label: str, seeds: Sequence[int] | None = None, recorded: dict[int, float] | None = None
) -> tuple[int, dict[int, float], dict[int, tuple[Path, dict[str, Any]]]]:
    """:func:`ship_choice` over ``label``'s finished runs under ``out`` (of ``seeds`` only, if given), with the
    runs themselves."""
    runs = {s: r for s, r in entry_runs(out, label).items() if seeds is None or s in seeds}
    if not runs:
        raise ValueError(f"ship={label!r}: none of its finished runs is of the seeds {list(seeds or [])}")
    try:
        seed, returns = ship_choice({s: final["mean_return"] for s, (_, final) in runs.items()}, recorded or {})
    except ValueError as error:
        raise ValueError(f"ship={label!r}: {error}") from None
    return seed, returns, runs


def ship(
    out: Path,
    label: str,
    commit: str,
    models: Path,
    seeds: Sequence[int] | None = None,
    recorded: dict[int, float] | None = None,
) -> Path:
    """Ship the run of :func:`shipped_seed` (a typical seed, not the best) as ``<models>/<entry>.zip`` (weights
    only) with its provenance in ``<entry>.yml``."""
    seed, returns, runs = shipped_seed(out, label, seeds, recorded)
    run, final = runs[seed]
    names = {"tuned": "the earlier tuned default (HalfCheetah-v5-layernorm)", "paper": "the paper's best configuration"}
    what = names.get(label, f"the entry {label}")
    provenance = {
        "setting": f"{what}, the lower median of its {len(returns)} holdout seeds",
        "command": (run / "HalfCheetah-v5" / "command.txt").read_text().strip(),
        "seed": seed,
        "final_mean_return": final["mean_return"],
        "final_returns": final["returns"],
        "seeds_of_this_entry": {s: round(returns[s], 1) for s in sorted(returns)},
        "code_version": commit,
    }
    return shipping.ship(run, ENTRIES.get(label, label), provenance, models)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m study.holdout", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train an entry, or a search trial's setting, on holdout seeds")
    what = run.add_mutually_exclusive_group(required=True)
    what.add_argument("--label", choices=list(ENTRIES), help="an entry: tuned (HalfCheetah-v5-layernorm) or paper")
    what.add_argument("--trial", type=int, help="the setting of this search trial")
    what.add_argument("--entry", help="any entry of ddpg.yml, labelled by its name (e.g. a pre-registered round's)")
    run.add_argument("--seeds", type=int, nargs="+", required=True)
    run.add_argument("--workers", type=int, default=1)
    run.add_argument("-params", "--hyperparams", nargs="+", default=[])
    run.add_argument("--record", default=RECORD, help=f"the record's file in --ledger (default: {RECORD})")
    report = sub.add_parser("report", help="write docs/tuning.md and sb3_cheetah/hyperparams/holdout.yml")
    report.add_argument("--docs", default="docs")
    report.add_argument("--ship", choices=list(ENTRIES), nargs="*", default=[], help="ship these labels' median run")
    for q in (run, report):
        q.add_argument("--out", default="sweeps")
        q.add_argument("--storage", default=None, help="Optuna storage URL (default: sqlite:///<out>/sweeps.db)")
        q.add_argument("--ledger", default=str(LEDGER), help="folder of the committed record (default: docs/trials)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "run" and args.workers < 1:  # before anything is created or synced
        return fail(f"workers={args.workers} is invalid: an integer >= 1")
    if args.command == "run" and args.entry is not None:
        try:
            cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), args.entry, cfg.DEFAULT_FILE, "entry")
        except cfg.ConfigError as error:
            return fail(str(error))
    if args.command == "run" and (Path(args.record).name != args.record or not args.record.endswith(".jsonl")):
        return fail(f"record={args.record!r} is invalid: a file name ending in .jsonl (in --ledger)")
    out = Path(args.out)
    record = Path(args.ledger)
    out.mkdir(parents=True, exist_ok=True)
    storage = args.storage or f"sqlite:///{out / 'sweeps.db'}"
    if args.command == "report" or args.trial is not None:  # an entry's runs read no search (and two such
        ledger.sync(storage, record, [SEARCH_STUDY, CONFIRM_STUDY])  # commands may start at once): as recorded
    if args.command == "run":
        params = None
        if args.trial is not None:
            search = optuna.load_study(study_name=SEARCH_STUDY, storage=storage)
            done = [t for t in search.get_trials(deepcopy=False) if t.number == args.trial and t.params]
            if not done or done[0].state not in (TrialState.COMPLETE, TrialState.PRUNED):
                return fail(f"trial={args.trial} is invalid: a complete or pruned trial of {SEARCH_STUDY}")
            params = done[0].params
        label = args.label or args.entry or f"trial-{args.trial}"
        try:
            failed = run_holdout(label, args.seeds, args.workers, out, args.hyperparams, params, record / args.record)
        finally:  # a stopped round keeps the runs it finished
            print(f"{record_runs(out, label, args.seeds, record, args.record)} runs in {record / args.record}")
        return 1 if failed else 0
    for label in args.ship:  # before anything is written
        try:
            entry_runs(out, label)
        except ValueError as error:
            return fail(str(error))
    commit = shipping.code_version()
    print(write_report(storage, record, Path(args.docs), commit))
    for label in args.ship:
        print(ship(out, label, commit, MODELS))
    return 0


if __name__ == "__main__":
    raise SystemExit(interruptible(main))
