"""``python -m study.sample_efficiency.report``: ``docs/sample-efficiency.md`` from the records alone.

What it reads: the two searches on the tuning seeds (``docs/trials/sb3_cheetah-tune-se.jsonl`` and
``sb3_cheetah-tune-crossq.jsonl``, written by ``python -m sb3_cheetah.tune --space sample-efficient`` and ``--space
crossq``; their first trials are the designed points of ``start.yml`` and ``crossq.yml``), the pre-registered round
(``plan.yml``) and the published anchors (``anchors.yml``). Nothing on the page is typed by hand: a new trial is a
new record, and the page is written again.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from sb3_cheetah import config as cfg
from sb3_cheetah import files, ledger, machine, shipping, tune
from sb3_cheetah.errors import fail
from sb3_cheetah.stats import met
from study import holdout

HERE = Path(__file__).parent
STUDY = "sb3_cheetah-tune-se"
CROSSQ_STUDY = "sb3_cheetah-tune-crossq"
# Each search: its study, designed points, space, and what its first point is (what the others change)
SEARCHES = {
    STUDY: ("start.yml", "sample-efficient", "the earlier default (`HalfCheetah-v5-layernorm`)"),
    CROSSQ_STUDY: ("crossq.yml", "crossq", "CrossQ's numbers (`crossq.yml`'s first point)"),
}
N_TIMESTEPS = 50_000
ROUND_RECORD = holdout.ROUND_RECORD  # the rounds' runs (python -m study.holdout run --record ...)
ALONE_RECORD = "sample-efficiency-alone.jsonl"  # runs timed alone (python -m study.sample_efficiency.alone)
LONGER_RECORD = "sample-efficiency-300k.jsonl"  # the candidate at 300,000 steps (plan.yml's longer)
FIGURE = Path("docs/sample-efficiency/round.png")
# The pre-registered rounds in the order they were written (README.md beside this file), each with its figure.
PLANS = {
    "plan.yml": FIGURE,
    "plan-2.yml": FIGURE.with_name("round-2.png"),
    "plan-3.yml": FIGURE.with_name("round-3.png"),
    "plan-4.yml": FIGURE.with_name("round-4.png"),
}
ORDINALS = {2: ("second", "Two", "two"), 3: ("third", "Three", "three"), 4: ("fourth", "Four", "four")}

# How each parameter of the sample-efficient space (sb3_cheetah.tune.sample_efficient) reads as a change.
CHANGES = {
    "update": lambda v: f"{v.replace('x', ' × ')} updates per step",
    "n_steps": lambda v: f"{v}-step targets",
    "reset_interval": lambda v: f"resets every {v:,} steps" if v else "no resets",
    "critic": lambda v: f"critic {v}",
    "beta1": lambda v: f"Adam β1 {v}",
    "layer_norm": lambda v: "layer norm in both networks" if v == "both" else f"layer norm: {v}",
    "lr_schedule": lambda v: "rates decayed linearly to 0" if v == "linear" else "constant rates",
    "policy_delay": lambda v: f"the actor on one update in {v} (policy delay)" if v > 1 else "no policy delay",
    "pre_tanh_penalty": lambda v: f"pre-tanh penalty λ {v:g}" if v else "no pre-tanh penalty",
    "actor_average": lambda v: f"the actor's average acts (τ̄ {v:g})" if v else "the actor itself acts",
}


def change_text(params: dict[str, Any], first: dict[str, Any], first_text: str) -> str:
    """What a trial's setting changes from its search's first point, in words (``first_text`` where nothing)."""
    changed = []
    for key, value in params.items():
        if value == first.get(key):
            continue
        words = CHANGES.get(key)
        changed.append(words(value) if words else f"{key.replace('_', ' ')} {value:.3g}")
    return ", ".join(changed) or first_text


def minutes(trial: dict[str, Any]) -> float:
    """Minutes of one run of the trial's setting: 50,000 steps at its runs' mean rate (evaluations included)."""
    rates = [trial["user_attrs"][f"steps_per_s_{s}"] for s in trial["user_attrs"]["seeds"]]
    return N_TIMESTEPS / statistics.fmean(rates) / 60


def updates_share(trial: dict[str, Any]) -> str:
    """The share of the runs' wall time spent in gradient updates (``–`` where the record has no time split)."""
    splits = [trial["user_attrs"].get(f"time_split_{s}") for s in trial["user_attrs"]["seeds"]]
    if not splits or any(s is None for s in splits):
        return "–"
    return f"{sum(s['updates'] for s in splits) / sum(sum(s.values()) for s in splits):.0%}"


def kinds(trials: list[dict[str, Any]]) -> str:
    """The CPU kinds that ran these trials, and their code versions."""
    seen: dict[str, None] = {}
    versions: dict[str, None] = {}
    for t in trials:
        for seed in t["user_attrs"]["seeds"]:
            for kind in t["user_attrs"].get(f"cpu_{seed}", []):
                seen.setdefault(machine.kind_text(kind))
            for version in t["user_attrs"].get(f"code_{seed}", []):
                versions.setdefault(version)
    return (
        f"CPU kind: {'; '.join(seen) or 'not recorded'}; code version(s): "
        f"{', '.join(f'`{v}`' for v in versions) or 'not recorded'}"
    )


def family_models(trial: dict[str, Any]) -> str:
    """The family/model of the CPU kinds that ran the trial's seeds (``–`` where not recorded)."""
    seen = {
        k["family_model"]: None for s in trial["user_attrs"]["seeds"] for k in trial["user_attrs"].get(f"cpu_{s}", [])
    }
    return ", ".join(seen) or "–"


def trial_row(trial: dict[str, Any], first: dict[str, Any], first_text: str) -> str:
    attrs = trial["user_attrs"]
    returns = attrs.get("returns", [])
    per_seed = " | ".join(f"{r:,.0f}" for r in returns) + " | –" * (len(attrs["seeds"]) - len(returns))
    if trial["state"] == "COMPLETE":
        spread = f" ± {statistics.stdev(returns):,.0f}" if len(returns) > 1 else ""
        summary = f"**{statistics.fmean(returns):,.0f}**{spread} | {min(returns):,.0f} | {minutes(trial):.1f}"
        summary += f" | {updates_share(trial)}"
    elif returns:  # a designed point no attempt finished yet: the seeds its furthest attempt finished
        summary = f"({statistics.fmean(returns):,.0f} on {len(returns)} of {len(attrs['seeds'])} seeds) | – | – | –"
    else:
        summary = f"{trial['state'].lower()} | – | – | –"
    changes = change_text(trial["params"], first, first_text)
    return f"| {trial['number']} | {changes} | {per_seed} | {summary} | {family_models(trial)} |"


def trials_table(trials: list[dict[str, Any]], first: dict[str, Any], first_text: str, seeds: list[int]) -> list[str]:
    head = f"| trial | what changes from {first_text.split(' (')[0]} | " + " | ".join(f"seed {s}" for s in seeds)
    return [
        head + " | mean ± sd | worst | min per run | in updates | CPU |",
        "|---|---|" + "---|" * len(seeds) + "---|---|---|---|---|",
        *(trial_row(t, first, first_text) for t in trials),
    ]


def table_or(
    trials: list[dict[str, Any]], first: dict[str, Any], first_text: str, seeds: list[int], none: str
) -> list[str]:
    """The trials' table, or the line ``none`` where there is no trial."""
    return trials_table(trials, first, first_text, seeds) if trials else [none]


def split(study: str, trials: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]], Any]:
    """A search's finished designed points (in their file's order: a point interrupted and run again has a later
    trial number), its finished samples (best mean first), and its first designed point."""
    file, space, _ = SEARCHES[study]
    finished = [t for t in trials if t["state"] in ("COMPLETE", "PRUNED")]
    points = tune.load_points(str(HERE / file), tune.SPACES[space])
    complete = tune.SPACES[space].completed  # a trial from before a choice joined the space, as it ran
    order = {json.dumps(complete(p), sort_keys=True): i for i, p in enumerate(points)}  # as their trials' params
    designed = [t for t in finished if "fixed_params" in t["system_attrs"]]
    done = {json.dumps(complete(t["params"]), sort_keys=True) for t in designed}
    unfinished: dict[str, dict[str, Any]] = {}  # a point no attempt finished: the attempt with the most seeds
    for t in trials:
        point, returns = json.dumps(complete(t["params"]), sort_keys=True), t["user_attrs"].get("returns", [])
        designed_attempt = t["state"] == "FAIL" and "fixed_params" in t["system_attrs"]
        best = unfinished.get(point, {"user_attrs": {"returns": []}})["user_attrs"]["returns"]
        if designed_attempt and point in order and point not in done and len(returns) > len(best):
            unfinished[point] = t
    designed += unfinished.values()
    designed.sort(key=lambda t: order.get(json.dumps(complete(t["params"]), sort_keys=True), len(points)))
    sampled = sorted((t for t in finished if t not in designed), key=lambda t: -(t["value"] or float("-inf")))
    return designed, sampled, points[0]


def alone_table(runs: list[dict[str, Any]]) -> list[str]:
    """The runs timed alone on the idle machine (``alone.py``'s record), in the order run."""
    if not runs:
        return ["No run has been timed alone yet."]
    lines = [
        "| setting | seed | minutes alone | of it in updates | peak memory | final return | CPU | code |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        split = r.get("time_split_s") or {}
        share = f"{split['updates'] / sum(split.values()):.0%}" if split else "–"
        lines.append(
            f"| {r['what']} | {r['seed']} | {r['wall_s'] / 60:.1f} | {share} | {r['max_rss_mib']:,.0f} MiB | "
            f"{r['final_return']:,.0f} | {r['cpu']['family_model']} | `{r['code']}` |"
        )
    return lines


def of_its_setting(attempt: dict[str, Any], search_trial: dict[str, Any]) -> bool:
    """Whether a confirm attempt ran its search trial's setting (a choice the trial predates at its earlier value)."""
    return tune.same_setting(attempt["params"], search_trial["params"], tune.SPACES["crossq"])


def left_out(search: list[dict[str, Any]], confirm: list[dict[str, Any]]) -> list[str]:
    """A sentence on the confirm attempts that ran another setting than their search trial's (none: no line)."""
    finished = {t["number"]: t for t in search if t["state"] == "COMPLETE"}
    other = [
        a
        for a in confirm
        if a["user_attrs"].get("returns") and a["user_attrs"].get("search_trial") in finished
        and not of_its_setting(a, finished[a["user_attrs"]["search_trial"]])
    ]  # fmt: skip
    if not other:
        return []

    def finished_seeds(attrs: dict[str, Any]) -> str:  # returns in seed order, as many as finished
        return ", ".join(f"seed {s} {r:,.0f}" for s, r in zip(attrs["seeds"], attrs["returns"], strict=False))

    runs = "; ".join(
        f"attempt {a['number']} for trial {a['user_attrs']['search_trial']} ({a['user_attrs']['setting']}): "
        + finished_seeds(a["user_attrs"])
        for a in other
    )
    return [
        f"Left out: {len(other)} confirm {'attempt' if len(other) == 1 else 'attempts'} of another setting than "
        "the search trial's (a choice the trial predates was drawn by the sampler instead of taking its earlier "
        f"value; `tune --confirm` enqueues each point whole): {runs}.",
        "",
    ]


def confirmed(search: list[dict[str, Any]], confirm: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each confirmed search trial as one trial over all its tuning seeds (the search's, then the confirm study's),
    best mean first: of a trial's confirm attempts of its setting (:func:`~sb3_cheetah.tune.same_setting`) the
    finished one, else the one with the most seeds."""
    finished = {t["number"]: t for t in search if t["state"] == "COMPLETE"}
    chosen: dict[int, dict[str, Any]] = {}
    for attempt in confirm:
        number = attempt["user_attrs"].get("search_trial")
        if number not in finished or not of_its_setting(attempt, finished[number]):
            continue
        rank = (attempt["state"] == "COMPLETE", len(attempt["user_attrs"].get("returns", [])))
        had = chosen.get(number)
        if had is None or rank > (had["state"] == "COMPLETE", len(had["user_attrs"].get("returns", []))):
            chosen[number] = attempt
    merged = []
    for number, attempt in chosen.items():
        first, more = finished[number]["user_attrs"], attempt["user_attrs"]
        attrs = {**first, **more}  # their per-seed keys name their own seeds
        attrs["seeds"] = [*first["seeds"], *more.get("seeds", [])]
        attrs["returns"] = [*first["returns"], *more.get("returns", [])]
        merged.append({"number": number, "params": finished[number]["params"], "state": attempt["state"],
                       "user_attrs": attrs})  # fmt: skip
    return sorted(merged, key=lambda t: (t["state"] != "COMPLETE", -statistics.fmean(t["user_attrs"]["returns"])))


def highest(confirm: list[dict[str, Any]]) -> list[str]:
    """The confirmed trial of the highest mean over all its seeds (``confirm``: :func:`confirmed`'s order), for the
    README's step that reads it (which round, if any, it leads to)."""
    done = [t for t in confirm if t["state"] == "COMPLETE"]
    if not done:
        return []
    top = done[0]["user_attrs"]["returns"]
    return [
        f"Highest mean over its {len(top)} tuning seeds: trial {done[0]['number']} ({statistics.fmean(top):,.0f}); "
        "the study's README (section 4, step 3) says what follows from it.",
        "",
    ]


def round_split(runs: dict[str, list[dict[str, Any]]], name: Callable[[dict[str, Any]], str]) -> str:
    """Per setting of a round: its runs' mean wall time, the share of it in updates and in evaluations (runs
    recorded with a time split), the CPU kinds and code versions that ran them."""
    parts = []
    for rs in runs.values():
        splits = [r["time_split_s"] for r in rs if "time_split_s" in r]
        total = sum(sum(s.values()) for s in splits)
        share = (
            f"{sum(s['updates'] for s in splits) / total:.0%} of it in updates, "
            f"{sum(s['evaluations'] for s in splits) / total:.0%} in evaluations"
            if splits
            else "no time split recorded"
        )
        kinds = {machine.kind_text(k): None for r in rs for k in r.get("cpu") or []}
        versions = {r["code_version"]: None for r in rs}
        parts.append(
            f"{name(rs[0]['setting'])}: {statistics.fmean(r['wall_time_s'] for r in rs) / 60:.1f} min a run ({share}"
            f"; {len(rs)} runs on {'; '.join(kinds) or 'an unrecorded kind'}; code {', '.join(versions)})"
        )
    return "Wall time (one thread, beside one other run): " + "; ".join(parts) + "."


def round_lines(
    plan: dict[str, Any], records: list[dict[str, Any]], alone: list[dict[str, Any]], figure: Path
) -> list[str]:
    """The round's table (a row per seed, a column per setting), the rule's verdicts and its curves (``figure``)."""
    if not plan["candidate"]:
        return ["Candidate: not chosen yet."]
    candidate, default = plan["candidate"], plan["default"]
    entries = [candidate, default, *plan.get("beside", [])]
    names = {cfg.setting_key(cfg.entry_setting(e)): f"`{e}`" for e in entries}

    def name(setting: dict[str, Any]) -> str:
        return names.get(cfg.setting_key(setting), "another setting")

    seeds = tuple(plan["seeds"])
    runs = holdout.rounds([r for r in records if tuple(r["round"]) == seeds]).get(seeds, {})
    lines = [f"Candidate: `{candidate}`.", ""]
    by_name = {name(rs[0]["setting"]): holdout.finals(rs) for rs in runs.values()}
    mine, theirs = by_name.get(f"`{candidate}`", {}), by_name.get(f"`{default}`", {})
    if not mine:
        return [*lines, "The round has not run yet."]
    compared = holdout.compare(mine, theirs)
    if plan["rule"] is None:  # a round that decides nothing: what it measured, beside the default it ran with
        verdicts_line = undecided_line(compared, default, len(mine), len(seeds))
    else:
        verdicts_line = rule_line(plan, mine, compared, alone)
    figure.parent.mkdir(parents=True, exist_ok=True)
    holdout.plot_round(runs, lambda setting: name(setting).strip("`"), figure)  # Markdown's backticks off a plot
    return [
        *lines,
        holdout.round_table(runs, name),
        "",
        round_split(runs, name),
        "",
        verdicts_line,
        "",
        f"![the round's periodic evaluations]({figure.parent.name}/{figure.name})",
    ]


def rule_line(
    plan: dict[str, Any], mine: dict[int, float], compared: holdout.Comparison | None, alone: list[dict[str, Any]]
) -> str:
    """The plan's rule on the candidate's finals ``mine`` (``compared``: against the default on shared seeds)."""
    candidate, default, rule, seeds = plan["candidate"], plan["default"], plan["rule"], plan["seeds"]
    values = list(mine.values())
    mean, worst = statistics.fmean(values), min(values)
    timed = [r["wall_s"] / 60 for r in alone if r["what"] == f"entry {candidate}"]
    passed = [mean >= rule["mean_at_least"], worst >= rule["every_seed_at_least"]]
    verdicts = [
        f"mean {mean:,.0f} ≥ {rule['mean_at_least']:,}: {met(passed[0])}",
        f"worst seed {worst:,.0f} ≥ {rule['every_seed_at_least']:,}: {met(passed[1])}",
    ]
    if compared is not None:
        beats = compared.gain > 0 and compared.p < rule["welch_two_sided_p_below"]
        passed.append(beats)
        verdicts.append(
            f"against `{default}` on {compared.seeds} shared seeds {compared.gain:+,.0f} on the mean, higher on "
            f"{compared.wins}, Welch's two-sided p = {compared.p:.2g}: {met(beats)}"
        )
    if timed:
        minutes = timed[-1]
        budget = rule["minutes_alone_at_most"]
        passed.append(minutes <= budget)
        verdicts.append(f"{minutes:.1f} min alone ≤ {budget}: {met(minutes <= budget)}")
    else:
        verdicts.append("minutes alone: not timed yet")
    if not (len(values) == len(seeds) and compared is not None and compared.seeds == len(seeds)):
        return f"The rule (so far: {len(values)} of {len(seeds)} seeds): " + "; ".join(verdicts) + "."
    if all(passed) and timed:
        outcome = f"all met: `{candidate}` becomes the default entry."
    else:
        typical = holdout.lower_median(mine)  # the seed holdout.ship ships
        outcome = (
            f"not all met: `{candidate}` ships as its own entry, its model the round's lower-median seed "
            f"({typical}: {mine[typical]:,.0f}; `python -m sb3_cheetah.enjoy --entry {candidate}`), and "
            f"`{default}` stays the default."
        )
    return "The rule: " + "; ".join(verdicts) + ". So, as the plan says: " + outcome


def undecided_line(compared: holdout.Comparison | None, default: str, done: int, planned: int) -> str:
    """A round without a rule: the candidate against ``default`` as figures only."""
    so_far = "" if done == planned else f" (so far: {done} of {planned} seeds)"
    against = (
        f" Against `{default}` on {compared.seeds} shared seeds: {compared.gain:+,.0f} on the mean, higher on "
        f"{compared.wins}, Welch's two-sided p = {compared.p:.2g}."
        if compared is not None
        else ""
    )
    return f"The plan has no rule: this round decides nothing{so_far}.{against}"


def longer_lines(plan: dict[str, Any], records: list[dict[str, Any]], anchors: list[dict[str, Any]]) -> list[str]:
    """The candidate's runs at ``plan['longer']``'s budget: per seed, their mean against the stretch target and the
    anchors' returns at that step."""
    longer = plan["longer"]
    steps, target = longer["n_timesteps"], longer["mean_at_least"]
    runs = sorted(
        (r for r in records if r["setting"].get("n_timesteps") == steps and r["seed"] in longer["seeds"]),
        key=lambda r: r["seed"],
    )
    head = f"The candidate trained for {steps:,} steps on the seeds {', '.join(map(str, longer['seeds']))}"
    if not plan["candidate"] or not runs:
        return [f"{head}: not run yet."]
    values = [float(r["mean_return"]) for r in runs]
    mean = statistics.fmean(values)
    per_seed = ", ".join(f"{r['seed']}: {r['mean_return']:,.0f}" for r in runs)
    others = "; ".join(f"{a['agent']} {a['return_300k']:,}" for a in anchors if steps == 300_000)
    state = "" if len(runs) == len(longer["seeds"]) else f" (so far: {len(runs)} of {len(longer['seeds'])} seeds)"
    return [
        f"{head}{state}: final return {per_seed}; mean **{mean:,.0f}** ≥ {target:,}: {met(mean >= target)}.",
        *([f"At 300,000 steps the anchors reach: {others}."] if others else []),
    ]


def mean_sd(mean: float, sd: float | None) -> str:
    return f"{mean:,} ± {sd:,}" if sd is not None else f"≈ {mean:,}"


def anchors_table(anchors: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| agent | seeds | what it adds | at 50k: mean ± sd | at 100k | at 300k |",
        "|---|---|---|---|---|---|",
    ]
    for a in anchors:
        lines.append(
            f"| {a['agent']} | {a['seeds']} | {a['adds']} | {mean_sd(a['return_50k'], a['sd_50k'])} | "
            f"{a['return_100k']:,} | {a['return_300k']:,} |"
        )
    return lines


class Records(NamedTuple):
    """What the page is written from: the two searches' trials, the runs timed alone, the round's and the longer
    runs' records (``docs/trials``)."""

    trials: list[dict[str, Any]]
    crossq: list[dict[str, Any]]
    alone: list[dict[str, Any]]
    round_runs: list[dict[str, Any]]
    longer: list[dict[str, Any]]
    confirm: list[dict[str, Any]]  # the crossq search's confirm study (README.md, section 3)


def rule_text(plan: dict[str, Any]) -> str:
    """A round's seeds and rule, as committed before its first run."""
    rule = plan["rule"]
    if rule is None:
        return (
            f"Seeds {plan['seeds'][0]}–{plan['seeds'][-1]}, `{plan['candidate']}` (the default's setting since the "
            f"third round) beside the earlier default (`{plan['default']}`) on the same seeds, committed before the "
            "round's first run, with no rule: it decides nothing, so it is an unbiased estimate of both (README.md "
            "beside the plans, section 7)."
        )
    return (
        f"Seeds {plan['seeds'][0]}–{plan['seeds'][-1]}, the candidate against the default (`{plan['default']}`) on "
        "the same seeds; the rule, committed before the round's first run: the candidate's mean final return "
        f"≥ {rule['mean_at_least']:,}, every seed ≥ {rule['every_seed_at_least']:,}, above the default by Welch's "
        f"two-sided t-test at p < {rule['welch_two_sided_p_below']}, and at most {rule['minutes_alone_at_most']} "
        "minutes a run alone on the idle 2-core machine."
    )


def page(records: Records, plans: list[tuple[dict[str, Any], Path]], anchors: dict[str, Any]) -> str:
    """The page, from the records, the rounds' plans (each with its figure's path) and the anchors."""
    trials, crossq, alone, round_runs = records.trials, records.crossq, records.alone, records.round_runs
    designed, sampled, default = split(STUDY, trials)
    cq_designed, cq_sampled, cq_first = split(CROSSQ_STUDY, crossq)
    cq_text = SEARCHES[CROSSQ_STUDY][2]
    seeds: list[int] = next((t["user_attrs"]["seeds"] for t in [*designed, *sampled, *cq_designed, *cq_sampled]), [])
    (plan, figure), *later = plans
    confirm = confirmed(crossq, records.confirm)
    lines = [
        "# More return per environment step",
        "",
        "Written by `python -m study.sample_efficiency.report` from the records: the search on the tuning seeds",
        f"(`docs/trials/{STUDY}.jsonl`), the rounds' plans (`study/sample_efficiency/{'`, `'.join(PLANS)}`) and",
        "the published anchors (`study/sample_efficiency/anchors.yml`). The question, the options and the plan:",
        "[`study/sample_efficiency/README.md`](../study/sample_efficiency/README.md).",
        "",
        "## The ablation, on the tuning seeds",
        "",
        f"The designed points first (`start.yml`), each run whole on the tuning seeds {', '.join(map(str, seeds))}",
        "(never reported as a result): the default entry, then one option at a time and their combinations.",
        "Final return: 10 deterministic episodes after 50,000 steps; ± is the standard deviation over the seeds;",
        "minutes per run on one torch thread, two runs at a time on the 2-core machine (evaluations included),",
        "and the share of that time spent in gradient updates (the rest: environment steps, action selection,",
        "evaluations); CPU: the family/model of the CPU kind that ran it (minutes compare within one kind).",
        kinds(designed) + ".",
        "",
        *table_or(designed, default, SEARCHES[STUDY][2], seeds, "No designed point has finished yet."),
        "",
        "## The search",
        "",
        "TPE's own samples after the designed points, best mean first (pruned: stopped below the median of the",
        "earlier trials at the same step, from 25,000 steps of a run).",
        "",
        *table_or(sampled, default, SEARCHES[STUDY][2], seeds, "No sampled trial has finished yet."),
        "",
        "## CrossQ's update, on the tuning seeds",
        "",
        f"The second search (`docs/trials/{CROSSQ_STUDY}.jsonl`): the default entry with CrossQ's update (no target",
        "networks, the critic batch-renormalised), the designed points of `crossq.yml` first, then TPE's samples;",
        "columns as above. " + kinds(cq_designed + cq_sampled) + ".",
        "",
        *table_or(cq_designed + cq_sampled, cq_first, cq_text, seeds, "No trial has finished yet."),
        "",
        "## Runs alone on the idle machine",
        "",
        "The time budget's measure (`python -m study.sample_efficiency.alone`, record",
        "`docs/trials/sample-efficiency-alone.jsonl`): a whole run of 50,000 steps as a user starts it, with the",
        "package's own thread choice, nothing else running, timed with `/usr/bin/time` (evaluations included).",
        "",
        *alone_table(list(alone)),
        "",
        "## The pre-registered round",
        "",
        rule_text(plan),
        "",
        *round_lines(plan, round_runs, alone, figure),
        "",
        "## Confirmed on more tuning seeds",
        "",
        "The crossq search's best trials on its three tuning seeds (the four best by the study's README, section 3,"
        " the six best by section 4, the eight best by section 5, the ten best by section 6, each written before these"
        " runs), each run again on "
        f"five more (`docs/trials/sb3_cheetah-tune-crossq-confirm.jsonl`; {len(confirm)} begun): the next candidate is "
        "the highest mean over the eight within the time budget. Columns as above.",
        "",
        *(trials_table(confirm, cq_first, cq_text, confirm[0]["user_attrs"]["seeds"]) if confirm else ["Not run yet."]),
        "",
        *highest(confirm),
        *left_out(crossq, records.confirm),
        *(
            line
            for nth, (second, second_figure) in enumerate(later, start=2)
            for line in (
                f"## The {ORDINALS[nth][0]} round",
                "",
                rule_text(second)
                + (
                    f" {ORDINALS[nth][1]} rounds give a setting {ORDINALS[nth][2]} chances to pass by luck: this one "
                    "is read beside the earlier."
                    if second["rule"]
                    else ""
                ),
                "",
                *round_lines(second, round_runs, alone, second_figure),
                "",
            )
        ),
        "## Longer",
        "",
        *longer_lines(plan, records.longer, anchors["anchors"]),
        "",
        "## Published anchors",
        "",
        "Evaluation return on HalfCheetah-v4 at 50,000, 100,000 and 300,000 environment steps, mean and standard",
        "deviation over seeds, recomputed from the per-seed result files named in `anchors.yml`.",
        "",
        *anchors_table(anchors["anchors"]),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m study.sample_efficiency.report", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--ledger", default="docs/trials", help="folder of the committed trial records")
    parser.add_argument("--page", default="docs/sample-efficiency.md")
    parser.add_argument("--ship", action="store_true", help="ship the candidate's lower-median round run as its model")
    parser.add_argument("--out", default="sweeps", help="the round's run folders (study.holdout run's --out)")
    parser.add_argument(
        "--plan", default="plan.yml", choices=list(PLANS), help="the round whose candidate --ship ships"
    )
    args = parser.parse_args(argv)

    def records(study: str) -> list[dict[str, Any]]:
        path = Path(args.ledger) / f"{study}.jsonl"
        return sorted(ledger.read(path), key=lambda t: t["number"]) if path.is_file() else []

    plans = [
        (yaml.safe_load((HERE / name).read_text()), Path(args.page).parent / figure.relative_to("docs"))
        for name, figure in PLANS.items()
    ]
    plan = plans[list(PLANS).index(args.plan)][0]
    anchors = yaml.safe_load((HERE / "anchors.yml").read_text())
    alone, round_runs, longer = (
        ledger.read(Path(args.ledger) / n) for n in (ALONE_RECORD, ROUND_RECORD, LONGER_RECORD)
    )
    searches = (
        records(STUDY),
        records(CROSSQ_STUDY),
        alone,
        round_runs,
        longer,
        records(tune.confirm_name(CROSSQ_STUDY)),
    )
    text = page(Records(*searches), plans, anchors)
    # the round's record gives every seed's return: some were trained where their run folders are gone
    mine = [r for r in round_runs if r["label"] == plan["candidate"] and r["seed"] in plan["seeds"]]
    recorded = {r["seed"]: r["mean_return"] for r in mine}
    if args.ship:  # before anything is written
        if not plan["candidate"]:
            fail(f"ship=True is invalid: {args.plan} names no candidate yet")
        if plan["rule"] is None:
            fail(f"ship=True is invalid: {args.plan} decides nothing (no rule), so it ships no model")
        try:
            holdout.shipped_seed(Path(args.out), plan["candidate"], plan["seeds"], recorded)
        except ValueError as error:
            fail(str(error))
    files.atomic_text(Path(args.page), text)
    print(args.page)
    if args.ship:
        shipped = holdout.ship(
            Path(args.out), plan["candidate"], shipping.code_version(), holdout.MODELS, plan["seeds"], recorded
        )
        print(shipped)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
