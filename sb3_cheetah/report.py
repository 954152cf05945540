"""``python -m sb3_cheetah.report``: finished sweeps → ``docs/reproduction.md``, figures, CSV and JSON.

Per table: the paper's single-run value | our mean ± 95% Student-t interval | the interquartile mean with its
95% stratified-bootstrap interval and the probability that a run of the row beats a run of the paper's best
configuration, with its interval (both from rliable, :mod:`sb3_cheetah.stats`) | the per-seed values | runs |
steps. A row that is the paper's best configuration shows the runs of the ``best`` table (one setting, run once
with more seeds). Then: a verdict on each of the paper's claims (``claims`` in ``experiments.yml``), which
settings matter over all runs (Optuna's PED-ANOVA importance), a figure per table (the paper's value, our per-seed
dots and interval) and learning curves per row (mean and min–max band over seeds).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import statistics
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.trial import TrialState

from sb3_cheetah import files, ledger, machine, shipping
from sb3_cheetah.children import storage_for, trial_curves
from sb3_cheetah.config import ConfigError
from sb3_cheetah.curves import aggregate
from sb3_cheetah.errors import fail
from sb3_cheetah.experiments import (
    BEST,
    EXPERIMENTS_FILE,
    STUDY_PREFIX,
    Table,
    effective,
    ledger_folder,
    load_tables,
    override,
    shared_rows,
    study_name,
)
from sb3_cheetah.figures import plot_importance
from sb3_cheetah.stats import Interval, iqm, probability_of_improvement, t_interval
from sb3_cheetah.verdict import (
    KINDS,
    OPEN,
    Rule,
    false_positive_rates,
    holm,
    p_greater,
    pooled,
    seeds_needed,
    verdict_of_pairs,
)

NOISE_TABLES = ("ou", "gaussian", "adaptive")
CURVE_PANELS = (
    ("rollout/episode_return", "training episode return\n(with exploration noise)"),
    ("train/actor_loss", "actor loss"),
    ("train/critic_loss", "critic loss"),
)


@dataclass
class RowResult:
    label: str
    paper: float | None
    values: list[float]  # final mean return of each seed, in seed order
    seeds: list[int]
    curves: list[dict[str, list[list[float]]]]
    steps: set[int] = field(default_factory=set)  # the runs' total environment steps
    codes: set[str] = field(default_factory=set)  # code versions that made the runs
    shared: bool = False  # the paper's best configuration: the best table's runs
    recovered: int = 0  # seeds whose value is known only from an earlier report (no curves)
    reruns: list[tuple[float, float]] = field(default_factory=list)  # (recovered value, its rerun's value)
    pooled: list[str] = field(default_factory=list)  # other tables' rows of the same setting, whose runs it shows

    @property
    def mean(self) -> float:
        return statistics.fmean(self.values) if self.values else math.nan

    @property
    def ci95(self) -> float:
        return t_interval(self.values)


def budget(trial: optuna.trial.FrozenTrial, default: int | None) -> int | None:
    """The run's total steps: ``-n`` in its command, else the row's own (None: not known)."""
    words = str(trial.user_attrs.get("command", "")).split()
    return int(words[words.index("-n") + 1]) if "-n" in words else default


def collect(storage: str, table: Table, steps: dict[str, int]) -> list[RowResult] | None:
    """The completed trials of a table's study, one value per row × seed (None when there is no study)."""
    try:
        study = optuna.load_study(study_name=STUDY_PREFIX + table.name, storage=storage)
    except KeyError:
        return None
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    # Per point, a trained run before one known only by the final return an earlier report listed (recovered).
    done: dict[tuple[str, int], optuna.trial.FrozenTrial] = {}
    for trial in sorted(complete, key=lambda t: "recovered" in t.user_attrs):
        done.setdefault(point_of(trial), trial)
    recovered = {point_of(t): float(t.value or 0.0) for t in complete if "recovered" in t.user_attrs}
    reruns = {
        p: (v, float(done[p].value or 0.0)) for p, v in recovered.items() if "recovered" not in done[p].user_attrs
    }
    results = []
    for row in table.rows:
        trials = sorted(((seed, t) for (label, seed), t in done.items() if label == row.label), key=lambda x: x[0])
        results.append(
            RowResult(
                row.label,
                row.paper,
                [float(t.value or 0.0) for _, t in trials],
                [s for s, _ in trials],
                [trial_curves(t) for _, t in trials],
                {n for _, t in trials if (n := budget(t, steps.get(row.label))) is not None},
                {
                    shipping.code_commit(str(c))
                    for _, t in trials
                    for c in t.user_attrs.get("codes", [t.user_attrs.get("code", "unknown")])
                },
                recovered=sum("recovered" in t.user_attrs for _, t in trials),
                reruns=[pair for (label, _), pair in sorted(reruns.items()) if label == row.label],
            )
        )
    return results


def point_of(trial: optuna.trial.FrozenTrial) -> tuple[str, int]:
    return trial.params["row"], int(trial.params["seed"])


def fmt(x: float | None, digits: int = 0) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:,.{digits}f}"


def interval_text(found: Interval | None, digits: int = 0) -> str:
    return "–" if found is None else found.text(digits)


def markdown_table(table: Table, rows: list[RowResult], best: RowResult | None) -> str:
    lines = [
        f"### {table.title}",
        "",
        "| setting | paper (v2, 1 run) | ours: mean ± 95% CI | IQM [95% CI] | P(beats best) [95% CI] | per seed | runs "
        "| steps |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        label = f"{r.label} (best configuration: shared runs)" if r.shared else r.label
        label += f" (the same setting as {', '.join(r.pooled)}: runs pooled)" if r.pooled else ""
        ours = "not run" if not r.values else f"{fmt(r.mean)} ± {fmt(r.ci95)}"
        beats = "–" if r.shared or best is None else interval_text(probability_of_improvement(r.values, best.values), 2)
        per_seed = ", ".join(f"{v:,.0f}" for v in r.values) or "–"
        steps = ", ".join(f"{s:,}" for s in sorted(r.steps)) or "–"
        lines.append(
            f"| {label} | {fmt(r.paper)} | {ours} | {interval_text(iqm(r.values))} | {beats} | {per_seed} "
            f"| {len(r.values)} | {steps} |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------- the paper's claims
@dataclass(frozen=True)
class Run:
    """One run of a round, as a verdict weighs it."""

    seed: int
    value: float
    kind: str  # its CPU kind in one line; "" when its record does not say
    code: str  # the code version that trained it
    done: str = ""  # when it completed (ISO time): chunks of a comparison are looked at in the order they completed

    @property
    def admissible(self) -> bool:
        """Whether it may count in a verdict: CPU kind recorded, a clean code version."""
        return bool(self.kind) and self.code not in ("", "unknown") and not self.code.endswith("-dirty")


RoundRuns = dict[tuple[str, str], list[Run]]  # (table, row) → the round's runs


def round_runs(storage: str, tables: dict[str, Table], round_name: str) -> RoundRuns:
    """(table, row) → the completed runs of the round's studies (``sweep --round``)."""
    found: dict[tuple[str, str], list[Run]] = {}
    for name in tables:
        try:
            study = optuna.load_study(study_name=study_name(name, round_name), storage=storage)
        except KeyError:
            continue
        for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
            kinds = t.user_attrs.get("cpu") or []
            kind = machine.kind_text(kinds[0]) if len(kinds) == 1 else ("mixed" if kinds else "")
            done = t.datetime_complete.isoformat() if t.datetime_complete else ""
            run = Run(int(t.params["seed"]), float(t.value or 0.0), kind, str(t.user_attrs.get("code", "")), done)
            found.setdefault((name, str(t.params["row"])), []).append(run)
    return found


def evidence(base: str, tables: dict[str, Table], runs: RoundRuns) -> Any:
    """(table, row) → the admissible runs of every row with the same resolved setting (pooled, one run a seed)."""

    def setting(name: str, label: str) -> str:
        return json.dumps(effective(base, tables[name].row(label).params), sort_keys=True, default=str)

    pooled: dict[str, dict[int, Run]] = {}
    for (name, label), found in sorted(runs.items()):
        for run in found:
            if run.admissible:
                pooled.setdefault(setting(name, label), {}).setdefault(run.seed, run)
    return lambda name, label: sorted(pooled.get(setting(name, label), {}).values(), key=lambda r: r.seed)


@dataclass(frozen=True)
class Plan:
    """A sequential plan (``study/verdicts/plan.yml``): its round, its rule, and which seeds each look holds."""

    round: str
    rule: Rule
    first_seed: int = 0
    batch: int = 5  # seeds a chunk: block b's chunk j holds its seeds first_b + j·batch .. first_b + (j + 1)·batch − 1
    one_sided_best_from: int = 1  # the look from which a best claim's equivalence is one-sided (Rule)
    # (CPU kind, the first seed of its block): amendment 2 of the verdicts; none: every kind's block from first_seed
    blocks: tuple[tuple[str, int], ...] = ()
    # the claims whose rows get chunks after the first looks (amendment 3; every claim is judged at every look
    # its rows' chunks complete)
    extended: tuple[str, ...] = ()

    def rule_at(self, look: int) -> Rule:
        return replace(self.rule.at(look), one_sided_best=look >= self.one_sided_best_from)

    def block_seed(self, kind: str) -> int | None:
        """The first seed of a kind's block (None: the kind has none, its runs do not count)."""
        return dict(self.blocks).get(kind) if self.blocks else self.first_seed


Chunk = tuple[str, list[Run], list[Run]]  # (CPU kind, its runs of one row, of the other): one chunk of a comparison


def shared_chunks(a: list[Run], b: list[Run], plan: Plan) -> list[Chunk]:
    """The chunks complete in both rows of a comparison (every seed of a block's chunk run on the block's kind), in
    the order they completed (the last of their runs): look k holds the first k, so a chunk that completes later
    never changes an earlier look. Runs of a kind without a block, or outside its block's seeds, are left out."""

    def by_chunk(row: list[Run]) -> dict[tuple[str, int], list[Run]]:
        found: dict[tuple[str, int], list[Run]] = {}
        for run in row:
            first = plan.block_seed(run.kind)
            if first is not None and first <= run.seed < first + plan.rule.all_looks * plan.batch:
                found.setdefault((run.kind, (run.seed - first) // plan.batch), []).append(run)
        return found

    of_a, of_b = by_chunk(a), by_chunk(b)
    both = [c for c in of_a if c in of_b and len(of_a[c]) == len(of_b[c]) == plan.batch]
    both.sort(key=lambda c: (max(r.done for r in of_a[c] + of_b[c]), c[1], c[0]))
    return [(c[0], of_a[c], of_b[c]) for c in both]


def by_block(chunks: list[Chunk]) -> tuple[list[list[float]], list[list[float]]]:
    """The two rows' returns per block (CPU kind) over some chunks, the blocks in the order they first appear."""
    kinds = list(dict.fromkeys(kind for kind, _, _ in chunks))
    first = [[r.value for k, mine, _ in chunks if k == kind for r in mine] for kind in kinds]
    second = [[r.value for k, _, other in chunks if k == kind for r in other] for kind in kinds]
    return first, second


@dataclass(frozen=True)
class Judged:
    """A claim weighed at the plan's looks: the rows it compares (first the claim's own), each comparison's chunks
    at the look that decided it (else the last complete look; all its chunks when none is), that look (0: none
    complete), the verdict."""

    claim: dict[str, Any]
    kind: str
    refs: list[list[str]]  # [table, row label] each
    chunks: list[list[Chunk]]  # per comparison of the first row with another
    look: int
    found: str  # a verdict of sb3_cheetah.verdict, or NOT_RUN
    runs: list[int]  # admissible runs of each row, in any block

    @property
    def pairs(self) -> list[tuple[list[list[float]], list[list[float]]]]:
        """Each comparison's two rows, per block."""
        return [by_block(c) for c in self.chunks]

    @property
    def first(self) -> list[float]:
        """The claim's own row over every chunk its comparisons use (each run once)."""
        seen = {(kind, r.seed): r.value for chunks in self.chunks for kind, mine, _ in chunks for r in mine}
        return list(seen.values())

    @property
    def cpu(self) -> str:
        """The CPU kinds of the chunks, each with the claim's own row's seeds on it (one kind: just its name)."""
        seeds: dict[str, set[int]] = {}
        for chunks in self.chunks:
            for kind, mine, _ in chunks:
                seeds.setdefault(kind, set()).update(r.seed for r in mine)
        if len(seeds) == 1:
            return next(iter(seeds))
        return "kinds as blocks: " + ", ".join(f"{kind} ({len(found)} seeds)" for kind, found in seeds.items())


NOT_RUN = "not run"


def judge(
    claims: list[dict[str, Any]], base: str, tables: dict[str, Table], runs: RoundRuns, plan: Plan
) -> list[Judged]:
    """Each claim's verdict on the round's admissible runs (rows of equal settings pooled), looked at as the plan
    looks: look k when each of its comparisons has k complete chunks (:func:`shared_chunks`), each test stratified
    by CPU kind, k = 1, 2, ..., stopped at the first look that decides it or the first one not complete (NOT_RUN:
    not even the first)."""
    judged = []
    of = evidence(base, tables, runs)
    for claim in claims:
        kind = next(k for k in KINDS if k in claim)
        if kind == "best":  # against every other setting of its table
            name, label = claim["best"]
            rows = [r.label for r in tables[name].rows if not _same(base, tables, [name, r.label], [name, label])]
            refs = [[name, label], *([name, r] for r in rows)]
        else:
            refs = claim[kind]
        ran = [of(*r) for r in refs]
        shared = [shared_chunks(ran[0], other, plan) for other in ran[1:]]
        at, seen, found = shared, 0, NOT_RUN
        for look in range(1, plan.rule.all_looks + 1):
            if any(len(chunks) < look for chunks in shared):
                break
            at, seen = [chunks[:look] for chunks in shared], look
            found = verdict_of_pairs(kind, [by_block(c) for c in at], plan.rule_at(look))
            if found != OPEN:
                break
        judged.append(Judged(claim, kind, refs, at, seen, found, [len(r) for r in ran]))
    return judged


def claims_table(
    claims: list[dict[str, Any]],
    base: str,
    tables: dict[str, Table],
    runs: dict[tuple[str, str], list[Run]],
    plan: Plan,
) -> str:
    """One line a claim: its rows' seeds and means at the look that decided it (or the last one complete), over the
    CPU kinds of the chunks it uses, P(first beats other) with the one-sided exact p-value (stratified by kind), the
    verdict, and for an undecided claim the seeds a row its comparisons would take."""
    lines = ["| claim | the paper's evidence | ours (CPU kinds as blocks) | verdict |", "|---|---|---|---|"]
    rule = plan.rule
    for judged in judge(claims, base, tables, runs, plan):
        claim, refs, found = judged.claim, judged.refs, judged.found
        if found == NOT_RUN:
            short = [
                f"{r[1]} ({n})"
                for i, (r, n) in enumerate(zip(refs, judged.runs, strict=True))
                if not i or not judged.chunks[i - 1]
            ]
            basis = (
                f"look 1 not complete (a chunk of {plan.batch} seeds run in both rows of each comparison on one CPU "
                f"kind); admissible runs: {', '.join(short)}"
            )
        else:
            first = judged.first
            parts = [f"{refs[0][1]}: {fmt(statistics.fmean(first))} ({len(first)} seeds)"]
            for r, (mine, other) in zip(refs[1:], judged.pairs, strict=True):
                o = list(pooled(other))
                poi = probability_of_improvement(list(pooled(mine)), o)
                parts.append(
                    f"vs {r[1]}: {fmt(statistics.fmean(o))} ({len(o)}), P(beats) {fmt(poi.value if poi else None, 2)}"
                    f", p {p_greater(mine, other):.3g}"
                )
            basis = "; ".join(parts) + f"; on {judged.cpu}, look {judged.look}"
            if found == OPEN:
                best = judged.kind == "best"
                need = [n for mine, o in judged.pairs if (n := seeds_needed(mine, o, rule, best=best)) is not None]
                basis += f"; decided at about {max(need)} seeds a row" if need else ""
        lines.append(f"| {claim['claim']} | {claim['evidence']} | {basis} | **{found}** |")
    return "\n".join(lines)


def _same(base: str, tables: dict[str, Table], a: list[str], b: list[str]) -> bool:
    return effective(base, tables[a[0]].row(a[1]).params) == effective(base, tables[b[0]].row(b[1]).params)


def kind_shift(base: str, tables: dict[str, Table], results: dict[str, list[RowResult]], runs: RoundRuns) -> str:
    """Does the CPU kind shift a setting's returns? Per setting with runs in both: the round's runs (one recorded
    kind) against the first sweep's (other seeds, kinds unrecorded), and within the round each pair of kinds with 3
    runs or more of a setting, a two-sided exact Mann–Whitney test, Holm's correction over the settings. A
    description: the verdicts, stratified by kind, do not depend on it."""
    of = evidence(base, tables, runs)
    found: dict[str, tuple[str, list[float], list[float]]] = {}
    between: dict[str, tuple[str, dict[str, list[float]]]] = {}
    for name, rows in results.items():
        for r in rows:
            here = of(name, r.label)
            key = setting_key(base, tables[name], r.label)
            if len(here) >= 3 and len(r.values) >= 3 and key not in found:
                found[key] = (f"{name}: {r.label}", [run.value for run in here], r.values)
            kinds: dict[str, list[float]] = {}
            for run in here:
                kinds.setdefault(run.kind, []).append(run.value)
            kinds = {k: v for k, v in kinds.items() if len(v) >= 3}
            if len(kinds) >= 2 and key not in between:
                between[key] = (f"{name}: {r.label}", kinds)
    if not found and not between:
        return "No setting has runs both in the round and in the first sweep yet: the CPU kind's shift is not tested."

    def two_sided(a: list[float], b: list[float]) -> float:
        return min(1.0, 2 * min(p_greater(a, b), p_greater(b, a)))

    p_values = [two_sided(a, b) for _, a, b in found.values()]
    shifted = holm(p_values, 0.05)
    lines = [
        "Does the CPU kind shift the results? The round's runs against the first sweep's runs of the same setting "
        "(other seeds; kinds not recorded), two-sided exact Mann–Whitney, Holm over the settings: "
        f"{sum(shifted)} of {len(found)} settings shifted at 0.05. (A description: every verdict's test is "
        "stratified by kind.)",
        "",
        "| setting | round: mean (seeds) | first sweep: mean (seeds) | p | shifted |",
        "|---|---|---|---|---|",
    ]
    for (label, a, b), p_value, moved in zip(found.values(), p_values, shifted, strict=True):
        lines.append(
            f"| {label} | {fmt(statistics.fmean(a))} ({len(a)}) | {fmt(statistics.fmean(b))} ({len(b)}) | "
            f"{p_value:.3g} | {'yes' if moved else 'no'} |"
        )
    if between:
        pairs = [
            (label, k1, kinds[k1], k2, kinds[k2])
            for label, kinds in between.values()
            for k1, k2 in itertools.combinations(kinds, 2)
        ]
        p_between = [two_sided(v1, v2) for _, _, v1, _, v2 in pairs]
        moved_between = holm(p_between, 0.05)
        lines += [
            "",
            "Within the round, the same setting on two CPU kinds (each kind's own seeds), two-sided exact "
            f"Mann–Whitney, Holm over the comparisons: {sum(moved_between)} of {len(pairs)} shifted at 0.05.",
            "",
            "| setting | kind | mean (seeds) | other kind | mean (seeds) | p | shifted |",
            "|---|---|---|---|---|---|---|",
        ]
        for (label, k1, v1, k2, v2), p_value, moved in zip(pairs, p_between, moved_between, strict=True):
            lines.append(
                f"| {label} | {k1} | {fmt(statistics.fmean(v1))} ({len(v1)}) | {k2} | "
                f"{fmt(statistics.fmean(v2))} ({len(v2)}) | {p_value:.3g} | {'yes' if moved else 'no'} |"
            )
    return "\n".join(lines)


def rule_text(rule: Rule, rates: dict[tuple[str, str], float], blocked: dict[tuple[str, str], float], reps: int) -> str:
    """The rule in a paragraph and its simulated false-positive rate per verdict type."""
    seeds = [str(5 * k) for k in range(1, rule.all_looks + 1)]
    later = (
        f", then at {rule.later_level:g} at each of {rule.later_looks} later looks "
        f"({', '.join(seeds[rule.looks :])} seeds a row; amendment 3: only the claims it names get their seeds, "
        f"and Bonferroni's bound is {rule.alpha + rule.later_looks * rule.later_level:g}, so the simulation below "
        "is the rate's check)"
        if rule.later_looks
        else ""
    )
    head = (
        f"Each comparison is a one-sided exact Mann–Whitney U test at level {rule.alpha} / {rule.looks} looks = "
        f"{rule.at(1).level:g}{later}; equivalence is two one-sided tests within ±{rule.margin:,.0f}; a claim "
        "that a row is best is contradicted through Holm's correction over the other rows, and equivalent (best or "
        f"tied within the margin) when each other row is beaten or shown not better by {rule.margin:,.0f} or more "
        "(`sb3_cheetah/verdict.py`). Only runs whose record states the CPU kind and a clean code version count; "
        "each CPU kind is a block with seeds of its own, a comparison's look k holds the first k chunks of 5 seeds "
        "that both its rows completed on one kind, and every test is stratified by kind (van Elteren: the kinds' "
        "U statistics summed). Simulated false-positive rate of each verdict type under its least favourable "
        f"null, over the sequential plan's looks at {', '.join(seeds[:-1])} and {seeds[-1]} seeds ({reps} "
        "simulated plans; normal and collapsing returns, the larger), with one kind and with two kinds in turn, "
        "the second moving every row by two margins and spreading it 1.5 times:"
        "\n\n| claim | verdict | one kind | two kinds as blocks |\n|---|---|---|---|\n"
    )
    return head + "\n".join(
        f"| {kind} | {wrong} | {rate:.3f} | {blocked[(kind, wrong)]:.3f} |" for (kind, wrong), rate in rates.items()
    )


# ---------------------------------------------------------------- which settings matter
IMPORTANCE_KEYS = {
    "buffer_size": "buffer size",
    "batch_size": "batch size",
    "n_timesteps": "total steps",
    "learning_starts": "random steps",
    "gamma": "γ",
    "tau": "τ (ρ)",
    "optimizer": "optimizer",
    "noise": "noise type",
    "noise_scale": "noise σ",
    "timeout_as_terminal": "time limit as terminal",
    "fast": "fast update",
}


def setting_of(config: dict[str, Any]) -> dict[str, Any]:
    """A run's configuration as the parameters of the importance analysis."""
    noise = config["noise"] or {}
    return {
        "buffer_size": float(config["buffer_size"]),
        "batch_size": float(config["batch_size"]),
        "n_timesteps": float(config["n_timesteps"]),
        "learning_starts": float(config["learning_starts"]),
        "gamma": float(config["gamma"]),
        "tau": float(config["tau"]),
        "optimizer": config["optimizer"],
        "noise": f"{noise.get('type', 'none')}/{noise.get('increments', '')}".rstrip("/"),
        "noise_scale": float(noise.get("sigma", noise.get("sigma_max", 0.0))),
        "timeout_as_terminal": str(config["replay_buffer_kwargs"]["timeout_as_terminal"]),
        "fast": str(config["fast"]),
    }


def importance(base: str, tables: dict[str, Table], results: dict[str, list[RowResult]]) -> dict[str, float]:
    """PED-ANOVA importance of each setting for the final return, over every run of the study (each once)."""
    runs: dict[tuple[str, int], tuple[dict[str, Any], float]] = {}
    for name, rows in results.items():
        for r in rows:
            setting = setting_of(effective(base, tables[name].row(r.label).params))
            key = json.dumps(setting, sort_keys=True)
            for seed, value in zip(r.seeds, r.values, strict=True):
                runs[(key, seed)] = (setting, value)
    if len(runs) < 4:
        return {}
    study = optuna.create_study(direction="maximize")
    distributions: dict[str, optuna.distributions.BaseDistribution] = {}
    for key in IMPORTANCE_KEYS:
        seen = sorted({setting[key] for setting, _ in runs.values()}, key=str)
        if isinstance(seen[0], float):
            distributions[key] = optuna.distributions.FloatDistribution(min(seen), max(seen) + 1e-12)
        else:
            distributions[key] = optuna.distributions.CategoricalDistribution(seen)
    for setting, value in runs.values():
        study.add_trial(optuna.trial.create_trial(params=setting, distributions=distributions, value=value))
    found = optuna.importance.get_param_importances(study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    return {IMPORTANCE_KEYS[k]: v for k, v in found.items()}


# ---------------------------------------------------------------- figures
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_table(table: Table, rows: list[RowResult], path: Path) -> None:
    plt = _pyplot()
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(rows) + 2), 3.6))
    means = [r.mean for r in rows]
    errs = [0.0 if math.isnan(r.ci95) else r.ci95 for r in rows]
    ax.errorbar(x, means, yerr=errs, fmt="o", capsize=4, label="ours (HalfCheetah-v5): mean ± 95% CI")
    for i, r in enumerate(rows):
        ax.scatter([i] * len(r.values), r.values, s=10, color="gray", alpha=0.6, zorder=1)
    papers = [math.nan if r.paper is None else r.paper for r in rows]
    ax.scatter(x, papers, marker="*", s=90, color="crimson", label="paper (HalfCheetah-v2, single run)", zorder=3)
    ax.set_xticks(x, [r.label for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("final return")
    ax.set_title(table.title, fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_curves(lines: list[tuple[str, RowResult]], path: Path, title: str, panels: tuple = CURVE_PANELS) -> bool:
    """Learning curves of some rows: mean and min–max band over the seeds whose curves were kept, one panel per
    scalar; False (and no file) when no run has kept its curves."""
    if not any(aggregate([c.get(tag, []) for c in row.curves]) for _, row in lines for tag, _ in panels):
        path.unlink(missing_ok=True)
        return False
    plt = _pyplot()
    # the legend goes below the panels, off the data (a table can have many rows), in as many columns as the longest
    # label leaves room for at 7 points across the figure's 7 inches (about 100 characters with the line handles);
    # the figure grows by its rows (0.16 inch each) so that the panels keep their height
    ncol = max(1, min(3, 100 // (max(len(name) for name, _ in lines) + len(" (10 seeds)") + 6)))
    legend_in = 0.15 + 0.16 * math.ceil(len(lines) / ncol)
    height = 2.5 * len(panels) + legend_in
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, height), sharex=True, squeeze=False)
    for name, row in lines:
        for ax, (tag, ylabel) in zip(axes[:, 0], panels, strict=True):
            band = aggregate([c.get(tag, []) for c in row.curves])
            if band is None:
                continue
            (line,) = ax.plot(band.steps, band.mean, label=f"{name} ({band.seeds} seeds)")
            ax.fill_between(band.steps, band.low, band.high, alpha=0.2, color=line.get_color())
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("environment steps")
    axes[0, 0].set_title(textwrap.fill(title, 90), fontsize=9)  # wrapped: a long title is not cut at the edge
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, legend_in / height, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ---------------------------------------------------------------- the report
def budgets(base: str | None, table: Table) -> dict[str, int]:
    """Each row's total steps under the base entry (empty without one)."""
    return {r.label: int(effective(base, r.params)["n_timesteps"]) for r in table.rows} if base else {}


def gather(
    storage: str, tables: dict[str, Table], names: list[str], base: str | None
) -> tuple[dict[str, list[RowResult]], RowResult | None]:
    """Each table's rows, with the best configuration's shared runs in the rows that are it."""
    shared = shared_rows(base, tables) if base and BEST in tables else {}
    results: dict[str, list[RowResult]] = {}
    best_rows = collect(storage, tables[BEST], budgets(base, tables[BEST])) if BEST in tables else None
    best = best_rows[0] if best_rows and best_rows[0].values else None
    for name in names:
        rows = collect(storage, tables[name], budgets(base, tables[name]))
        rows = rows or [RowResult(r.label, r.paper, [], [], []) for r in tables[name].rows]
        for i, r in enumerate(rows):
            if shared.get(name) == r.label and best is not None:
                rows[i] = RowResult(r.label, r.paper, best.values, best.seeds, best.curves, best.steps, best.codes)
                rows[i].shared = True
        results[name] = rows
    if base:
        pool(base, tables, results)
    return results, best


def setting_key(base: str, table: Table, label: str) -> str:
    return json.dumps(effective(base, table.row(label).params), sort_keys=True, default=str)


def pool(base: str, tables: dict[str, Table], results: dict[str, list[RowResult]]) -> None:
    """Rows of different tables with one resolved setting (Table 8's "θ 1, σ 0.1, 100k" and Table 3's 100,000) are
    one row: each shows the runs of all of them, one run a seed (the same seed of one setting is one computation)."""
    groups: dict[str, list[tuple[str, RowResult]]] = {}
    for name, rows in results.items():
        for r in rows:
            if not r.shared:
                groups.setdefault(setting_key(base, tables[name], r.label), []).append((name, r))
    for members in groups.values():
        if len(members) < 2:
            continue
        by_seed: dict[int, tuple[float, dict[str, list[list[float]]]]] = {}
        for _, r in members:
            for seed, value, curve in zip(r.seeds, r.values, r.curves or [{}] * len(r.seeds), strict=True):
                by_seed.setdefault(seed, (value, curve))
        seeds = sorted(by_seed)
        steps = set().union(*(r.steps for _, r in members))
        codes = set().union(*(r.codes for _, r in members))
        for _, r in members:
            r.seeds, r.values, r.curves = seeds, [by_seed[s][0] for s in seeds], [by_seed[s][1] for s in seeds]
            r.steps, r.codes = set(steps), set(codes)
            r.pooled = [f"{other}: {o.label}" for other, o in members if o is not r]


def write_report(
    storage: str,
    out: Path,
    tables: dict[str, Table],
    names: list[str],
    notes: str = "",
    base: str | None = None,
    claims: list[dict[str, Any]] | None = None,
    verdicts: Plan | None = None,
    simulations: int = 2000,
) -> Path:
    """Write ``reproduction.md`` (+ PNGs, CSV, JSON under ``reproduction/``) into ``out``; returns the .md."""
    figures = out / "reproduction"
    figures.mkdir(parents=True, exist_ok=True)
    results, best = gather(storage, tables, names, base)
    sections: list[str] = []
    noise_best: list[tuple[str, RowResult]] = []
    for name in names:
        rows = results[name]
        if not any(r.values for r in rows):
            sections.append(markdown_table(tables[name], rows, best))
            continue
        plot_table(tables[name], rows, figures / f"{name}.png")
        ran = [(r.label, r) for r in rows if r.values]
        title = f"{tables[name].title}: mean and min–max over seeds"
        curves = (
            f"![{name} curves](reproduction/{name}-curves.png)"
            if plot_curves(ran, figures / f"{name}-curves.png", title, CURVE_PANELS[:1])
            else "No learning curves were kept for these runs."
        )
        sections.append(
            markdown_table(tables[name], rows, best) + f"\n\n![{name}](reproduction/{name}.png)\n\n{curves}"
        )
        at_50k = [r for _, r in ran if r.steps == {50_000}]  # the paper's Figure 4: each noise's best at 50,000 steps
        if name in NOISE_TABLES and at_50k:
            top = max(at_50k, key=lambda r: r.mean)
            noise_best.append((f"{name}: {top.label}", top))
    if noise_best:
        title = "Best 50,000-step setting of each noise: mean and min–max over seeds (cf. the paper's Figure 4)"
        if plot_curves(noise_best, figures / "curves.png", title):
            sections.append(
                "### Learning curves of the best setting of each noise\n\n![curves](reproduction/curves.png)"
            )
    front: list[str] = []
    codes = sorted({c for rows in results.values() for r in rows for c in r.codes})
    runs = {
        (setting_key(base, tables[name], r.label) if base else f"{name}/{r.label}", s)
        for name, rows in results.items()
        for r in rows
        if not r.shared
        for s in r.seeds
    }
    complete = [r for rows in results.values() for r in rows if len(r.values) >= (5 if r.shared else 3)]
    status = (
        f"Runs: {len(runs) + (len(best.values) if best else 0)}, made by code version "
        f"{', '.join(f'`{c}`' for c in codes) or '–'}. Rows with at least 3 seeds (5 for the best configuration): "
        f"{len(complete)} of {sum(len(rows) for rows in results.values())}.{recovery_text(results, best)}\n"
    )
    if claims and verdicts and base:
        round_name, rule = verdicts.round, verdicts.rule
        in_round = round_runs(storage, tables, round_name)
        front.append(
            f"## The paper's claims\n\nFrom the runs of the round `{round_name}` (studies "
            f"`{study_name('<table>', round_name)}`). "
            + rule_text(
                rule,
                false_positive_rates(rule, reps=simulations),
                false_positive_rates(rule, reps=simulations, two_blocks=True),
                simulations,
            )
            + "\n\n"
            + claims_table(claims, base, tables, in_round, verdicts)
            + "\n\n"
            + kind_shift(base, tables, results, in_round)
        )
    if base:
        found = importance(base, tables, results)
        if found:
            plot_importance(found, figures / "importance.png", "Which settings matter: every run of the study")
            front.append(
                "## Which settings matter\n\nOptuna's PED-ANOVA importance of each setting for the final return, over "
                "every run of the study (each setting × seed once):\n\n![importance](reproduction/importance.png)"
            )
    write_data(results, tables, best, figures)
    md = out / "reproduction.md"
    header = (
        "# Reproduction of the paper's tables\n\nGenerated by `python -m sb3_cheetah.report` from the sweeps "
        "in the Optuna storage. Paper values are single runs on HalfCheetah-v2; ours are the final "
        "deterministic return (mean of 10 episodes) of each seed on HalfCheetah-v5.\n"
    )
    body = "\n\n".join([*front, "## The tables", *sections])
    files.atomic_text(md, header + "\n" + status + (f"\n{notes}\n" if notes else "") + "\n" + body + "\n")
    return md


LISTED_RERUNS = 5
"""Up to this many reruns that differ from their recovered runs are listed one by one in the status line."""


def recovery_text(results: dict[str, list[RowResult]], best: RowResult | None) -> str:
    """What the status line says of runs recovered from an earlier report, and of their reruns."""
    shown = [r for rows in results.values() for r in rows if not r.shared] + ([best] if best else [])
    kept = sum(r.recovered for r in shown)
    pairs = [pair for r in shown for pair in r.reruns]
    if not kept and not pairs:
        return ""
    text = (
        f" {kept} of the runs are known only by their final return, recovered from an earlier version of this "
        "page after their database was lost (no learning curves)."
        if kept
        else ""
    )
    if pairs:
        differ = [(a, b) for a, b in pairs if not math.isclose(a, b, abs_tol=1e-6)]
        if len(differ) <= LISTED_RERUNS:
            changes = ": " + ", ".join(f"{a:.1f} → {b:.1f}" for a, b in differ)
        else:  # a list of dozens of pairs says less than its size; the tables show every rerun
            changes = f" (median change {statistics.median(abs(b - a) for a, b in differ):,.0f})"
        text += (
            f" {len(pairs)} recovered runs were trained again: {len(pairs) - len(differ)} gave the same final return "
            "to 1e-6" + (f", {len(differ)} differ{changes}" if differ else "") + "."
        )
    return text


def interval_fields(name: str, found: Interval | None) -> dict[str, float | None]:
    """A statistic and its interval as three fields (None where it was not computed)."""
    if found is None:
        return {name: None, f"{name}_low": None, f"{name}_high": None}
    return {name: found.value, f"{name}_low": found.low, f"{name}_high": found.high}


def write_data(
    results: dict[str, list[RowResult]], tables: dict[str, Table], best: RowResult | None, figures: Path
) -> None:
    """``summary.json`` and ``summary.csv``: every row's overrides, per-seed values and statistics."""
    summary: dict[str, list[dict[str, Any]]] = {
        name: [
            {
                "label": r.label,
                "overrides": " ".join(override(k, v) for k, v in row.params.items()),
                "paper": r.paper,
                "mean": r.mean,
                "ci95": r.ci95,
                **interval_fields("iqm", iqm(r.values)),
                **interval_fields(
                    "p_beats_best",
                    None if r.shared or best is None else probability_of_improvement(r.values, best.values),
                ),
                "seeds": r.seeds,
                "values": r.values,
                "steps": sorted(r.steps),
                "code": sorted(r.codes),
                "shared_best": r.shared,
            }
            for r, row in zip(rows, tables[name].rows, strict=True)
        ]
        for name, rows in results.items()
    }
    columns = ["table", "setting", "overrides", "paper", "mean", "ci95", "iqm", "iqm_low", "iqm_high"]
    columns += ["p_beats_best", "p_beats_best_low", "p_beats_best_high", "n", "values", "steps", "code"]
    with (figures / "summary.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for name, rows_ in summary.items():
            for r in rows_:
                text = {
                    "table": name,
                    "setting": r["label"],
                    "n": len(r["values"]),
                    "values": " ".join(f"{v:.2f}" for v in r["values"]),
                    "steps": " ".join(map(str, r["steps"])),
                    "code": " ".join(r["code"]),
                }
                writer.writerow([text[c] if c in text else r[c] for c in columns])
    files.atomic_text(figures / "summary.json", json.dumps(summary, indent=2, allow_nan=True))


def ship_median(
    storage: str, table: Table, label: str, name: str, models_dir: Path, round_name: str | None = None
) -> Path:
    """Ship the final model of a row's lower-median seed (a typical run, not the luckiest; weights only) as
    ``<name>.zip`` with its configuration and provenance (the row's seeds, the code version and CPU kind)."""
    study = optuna.load_study(study_name=study_name(table.name, round_name), storage=storage)
    trials = [t for t in study.get_trials(states=(TrialState.COMPLETE,)) if t.params["row"] == label]
    ranked = sorted(trials, key=lambda t: float(t.value or -math.inf))
    chosen = ranked[(len(ranked) - 1) // 2]
    run = Path(chosen.user_attrs["run"])
    provenance = {
        "table": table.name,
        "row": label,
        "study": study.study_name,
        # report --ship ships the paper's best configuration only (main checks the row's setting is it)
        "setting": f"the paper's best configuration ({name}), the lower median of its {len(trials)} seeds",
        "seed": chosen.params["seed"],
        "final_mean_return": chosen.value,
        "final_returns": chosen.user_attrs["returns"],
        "command": chosen.user_attrs["command"],
        "code_version": chosen.user_attrs.get("code", "unknown"),
        "seeds_of_this_row": {int(t.params["seed"]): t.value for t in trials},
    }
    return shipping.ship(run, name, provenance, models_dir)


DEFAULT_STORAGE = "sqlite:///sweeps/sweeps.db"


def read_plan(path: Path) -> Plan:
    """A sequential plan file: its round, rule and looks."""
    try:
        plan = yaml.safe_load(path.read_text())
        later = plan.get("later") or {}
        rule = Rule(
            float(plan["alpha"]),
            int(plan["looks"]),
            float(plan["margin"]),
            later_looks=int(later.get("looks", 0)),
            later_level=float(later.get("level", 0.0)),
        )
        return Plan(
            str(plan["round"]),
            rule,
            int(plan["first_seed"]),
            int(plan["batch"]),
            int(plan.get("one_sided_best_from", 1)),
            tuple((str(kind), int(seed)) for kind, seed in (plan.get("blocks") or {}).items()),
            tuple(str(claim) for claim in later.get("claims", [])),
        )
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as error:
        fail(
            f"verdicts={str(path)!r} is invalid: a readable YAML plan with round, alpha, looks, margin, first_seed "
            f"and batch, and optionally later: {{looks, level, claims}} ({error})"
        )
        raise  # fail exits


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_cheetah.report", description=__doc__.split("\n")[0])
    parser.add_argument("--storage", default=DEFAULT_STORAGE)
    parser.add_argument("--out", default="docs", help="folder for reproduction.md and reproduction/")
    parser.add_argument("--experiments", default=str(EXPERIMENTS_FILE))
    parser.add_argument(
        "--ledger",
        default=None,
        help="folder of the committed record of finished runs, merged with the storage first (default: "
        "docs/trials under the current folder for the packaged experiments file, none for another file)",
    )
    parser.add_argument("--table", action="append", help="tables to include (default: all)")
    parser.add_argument(
        "--verdicts",
        default=None,
        metavar="PLAN",
        help="a sequential plan (YAML: round, alpha, looks, margin): judge the experiments file's claims on that "
        "round's runs by sb3_cheetah.verdict's rule (without it, no verdicts)",
    )
    parser.add_argument("--notes", default=None, help="a Markdown file inserted after the header")
    parser.add_argument(
        "--ship",
        nargs=2,
        metavar=("TABLE", "ROW"),
        default=None,
        help="also copy the lower-median seed's model of TABLE/ROW (of the --verdicts round, if given) into --models",
    )
    parser.add_argument("--models", default="models", help="the folder --ship writes the model and its provenance to")
    args = parser.parse_args(argv)
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # as sweep's: not a line for each study it reads
    try:
        base, tables = load_tables(Path(args.experiments))
    except ConfigError as error:
        fail(str(error))
    claims = yaml.safe_load(Path(args.experiments).read_text()).get("claims", [])
    names = args.table or [n for n in tables if n != BEST]
    unknown = [n for n in names if n not in tables]
    if unknown:
        fail(f"table={unknown[0]!r} is invalid: one of {', '.join(tables)}")
    if args.ship:  # before anything is written
        table, row = args.ship
        if table not in tables or row not in [r.label for r in tables[table].rows]:
            fail(f"ship={args.ship!r} is invalid: a table and one of its row labels")
        if effective(base, tables[table].row(row).params) != effective(base, {}):
            fail(f"ship={args.ship!r} is invalid: only the best configuration ships (as {base}'s model)")
    notes = Path(args.notes).read_text() if args.notes else ""
    verdicts = read_plan(Path(args.verdicts)) if args.verdicts else None
    record = ledger_folder(args)
    if args.ledger and not Path(args.ledger).is_dir():
        fail(f"ledger={args.ledger!r} is invalid: no such folder (the committed record of finished runs)")
    if args.storage == DEFAULT_STORAGE:  # a fresh checkout regenerates the page from the committed record alone
        Path(args.storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    try:
        storage_for(args.storage)  # reachable, before anything is written
    except ConfigError as error:
        fail(str(error))
    if record is not None:
        studies = [study_name(n) for n in tables] + (
            [study_name(n, verdicts.round) for n in tables] if verdicts else []
        )
        ledger.sync(args.storage, record, studies)
    print(write_report(args.storage, Path(args.out), tables, names, notes, base, claims, verdicts))
    if args.ship:
        table, row = args.ship
        round_name = verdicts.round if verdicts else None
        print(ship_median(args.storage, tables[table], row, base, Path(args.models), round_name))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
