"""docs/sample-efficiency.md from the records: the ablation's rows are the records' per-seed values."""

from __future__ import annotations

import statistics
from pathlib import Path

import optuna
import yaml
from scipy import stats

from sb3_cheetah import ledger, tune
from study.sample_efficiency import report

HERE = Path(report.__file__).parent


def test_the_ablation_rows_are_the_recorded_seeds_and_the_search_follows(tmp_path: Path) -> None:
    points = tune.load_points(str(HERE / "start.yml"), tune.SPACES["sample-efficient"])
    study = tune.open_search(optuna.storages.InMemoryStorage(), report.STUDY, 0, points[:3])
    finals = [[4100.0, 4500.0, 3900.0], [5200.0, 4800.0, 5600.0], [4700.0], [3000.0, 3300.0, 2900.0]]
    for values in finals:  # three designed points (the third stopped after one seed), then one of TPE's samples
        trial = study.ask()
        tune.sample_efficient(trial)
        trial.set_user_attr("seeds", [1100, 1101, 1102])
        trial.set_user_attr("returns", values)
        for seed in (1100, 1101, 1102):
            trial.set_user_attr(f"steps_per_s_{seed}", 100.0)  # 50,000 steps in 500 s: 8.3 min
            trial.set_user_attr(f"cpu_{seed}", [{"model_name": "X", "family_model": "1/2", "capability": "AVX2"}])
            trial.set_user_attr(f"code_{seed}", ["abc1234"])
            trial.set_user_attr(f"time_split_{seed}", {"updates": 300.0, "evaluations": 50.0, "rest": 150.0})
        if len(values) < 3:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            study.tell(trial, statistics.fmean(values))
    ledger.save(study, tmp_path)
    page = tmp_path / "page.md"
    assert report.main(["--ledger", str(tmp_path), "--page", str(page)]) == 0
    text = page.read_text()
    rows = [line for line in text.splitlines() if line[:5] in ("| 0 |", "| 1 |", "| 2 |")]
    sd = statistics.stdev(finals[1])
    assert rows == [
        "| 0 | the earlier default (`HalfCheetah-v5-layernorm`) | 4,100 | 4,500 | 3,900 | **4,167** ± 306 | 3,900 "
        "| 8.3 | 60% | 1/2 |",
        f"| 1 | 3-step targets | 5,200 | 4,800 | 5,600 | **5,200** ± {sd:,.0f} | 4,800 | 8.3 | 60% | 1/2 |",
        "| 2 | 32 × 8 updates per step | 4,700 | – | – | (4,700 on 1 of 3 seeds) | – | – | – | 1/2 |",
    ]  # an unfinished point: the seeds it finished, no summary
    search = text.split("## The search")[1].split("## The pre-registered round")[0]
    assert "| 3 | " in search and "3,000 | 3,300 | 2,900" in search and "| 2 | " not in search
    assert "X (family/model 1/2, AVX2); code version(s): `abc1234`" in text
    plan = yaml.safe_load((HERE / "plan.yml").read_text())
    assert f"Seeds {plan['seeds'][0]}–{plan['seeds'][-1]}" in text


def test_a_search_trials_run_alone_is_the_setting_its_record_ran() -> None:
    """The committed crossq search's first point: the command rebuilt from its parameters is the one its record
    ran on seed 1100 but for its folder, its thread count (alone: the package's own choice) and the policy delay
    that joined the space later stated as it ran (1)."""
    from study.sample_efficiency import alone

    records = Path("docs/trials")
    (first,) = [t for t in ledger.read(records / f"{alone.SEARCH}.jsonl") if t["state"] == "COMPLETE"][:1]
    cmd, seed = alone.trial_command(records, alone.SEARCH, first["number"], None, Path("here"))
    recorded = first["user_attrs"]["command_1100"].split(" -params ")
    ours = " ".join(cmd[1:]).split(" -params ")
    # the space's base entry ran as HalfCheetah-v5, the same setting's name until the promotion renamed it
    then = recorded[0].removeprefix("python ").replace("--entry HalfCheetah-v5 ", "--entry HalfCheetah-v5-layernorm ")
    assert seed == 1100 and ours[0] == then.replace("-f sweeps/tune/search/trial_0/seed_1100", "-f here")
    assert ours[1] == recorded[1].removeprefix("num_threads:1 ").replace(
        "target_networks:false", "target_networks:false policy_delay:1"
    )


def test_a_run_alone_is_refused_on_a_busy_machine_and_recorded_on_an_idle_one(tmp_path: Path, capsys) -> None:
    import json

    import pytest

    from study.sample_efficiency import alone

    base = ["--entry", "HalfCheetah-v5-paper", "--seed", "3", "--ledger", str(tmp_path), "--out", str(tmp_path)]
    with pytest.raises(SystemExit) as stop:
        alone.main([*base, "--max-load", "-1"])
    assert stop.value.code == 2 and capsys.readouterr().err.startswith("error: load=")
    assert not list(tmp_path.iterdir())  # nothing written
    assert alone.main([*base, "--max-load", "1000", "--", "-n", "600", "-params", "learning_starts:100"]) == 0
    (record,) = [json.loads(line) for line in (tmp_path / alone.RECORD.name).read_text().splitlines()]
    (final,) = tmp_path.glob("*/ddpg/*/final_eval.json")
    assert record["final_return"] == json.loads(final.read_text())["mean_return"] and record["num_timesteps"] == 600
    assert record["wall_s"] > 0 and record["max_rss_mib"] > 100  # torch alone takes more
    assert record["command"].startswith("python -m sb3_cheetah.train") and "-n 600" in record["command"]
    page = tmp_path / "page.md"
    assert report.main(["--ledger", str(tmp_path), "--page", str(page)]) == 0
    (row,) = [line for line in page.read_text().splitlines() if line.startswith("| entry HalfCheetah-v5-paper | 3 |")]
    assert f"| {record['wall_s'] / 60:.1f} |" in row and f"| {record['final_return']:,.0f} |" in row


KIND = {"model_name": "AMD EPYC", "family_model": "25/1", "capability": "AVX2"}


def test_the_round_is_the_records_table_and_the_rule_on_it(tmp_path: Path) -> None:
    from sb3_cheetah import config as cfg

    plan = yaml.safe_load((HERE / "plan.yml").read_text())
    plan |= {"candidate": "HalfCheetah-v5-paper", "beside": []}  # any entry stands for the candidate here
    seeds = plan["seeds"]
    mine = [6000.0 + 100 * i for i in range(10)]
    mine[3] = 3900.0  # one seed under the rule's 4,000
    theirs = [4400.0 + 50 * i for i in range(10)]

    def runs(entry: str, values: list[float]) -> list[dict]:
        setting = cfg.entry_setting(entry)
        return [
            {"label": entry, "round": seeds, "seed": s, "setting": setting, "mean_return": v, "returns": [v],
             "wall_time_s": 600.0, "curve": [[25000.0, 50000.0], [v / 2, v]], "code_version": "abc1234",
             "cpu": [KIND]}
            for s, v in zip(seeds, values, strict=True)
        ]  # fmt: skip

    records = runs("HalfCheetah-v5-paper", mine) + runs(plan["default"], theirs)
    for r in records[:10]:
        r["time_split_s"] = {"updates": 540.0, "evaluations": 30.0, "rest": 30.0}
    alone = [{"what": "entry HalfCheetah-v5-paper", "wall_s": 14.5 * 60}]
    figure = tmp_path / "sample-efficiency" / "round.png"
    text = "\n".join(report.round_lines(plan, records, alone, figure))
    assert figure.is_file()
    assert f"| {seeds[3]} | 4,550 | 3,900 |" in text  # the default first (as the holdout report orders entries)
    welch = stats.ttest_ind(mine, theirs, equal_var=False).pvalue
    gain = statistics.fmean(mine) - statistics.fmean(theirs)
    assert (
        f"The rule: mean {statistics.fmean(mine):,.0f} ≥ 5,500: met; worst seed 3,900 ≥ 4,000: not met; against "
        f"`HalfCheetah-v5-layernorm` on 10 shared seeds {gain:+,.0f} on the mean, higher on 9, Welch's two-sided p = "
        f"{welch:.2g}: met; 14.5 min alone ≤ 15: met. So, as the plan says: not all met: `HalfCheetah-v5-paper` "
        f"ships as its own entry, its model the round's lower-median seed ({seeds[4]}: 6,400;"
    ) in text  # the lower median of the ten: 3,900, 6,000, 6,100, 6,200, 6,400, ...
    for r in records[:10]:
        r["mean_return"] = max(r["mean_return"], 4100.0)  # every seed over 4,000: all four parts of the rule met
    assert (
        "all met: `HalfCheetah-v5-paper` becomes the default entry."
        in report.round_lines(plan, records, alone, figure)[-3]
    )
    kind = "AMD EPYC (family/model 25/1, AVX2)"
    assert (
        "Wall time (one thread, beside one other run): `HalfCheetah-v5-layernorm`: 10.0 min a run (no time split "
        f"recorded; 10 runs on {kind}; code abc1234); `HalfCheetah-v5-paper`: 10.0 min a run (90% of it in updates, "
        f"5% in evaluations; 10 runs on {kind}; code abc1234)."
    ) in text
    # before the round: the plan's candidate and nothing else
    assert report.round_lines(plan, [], [], figure)[-1] == "The round has not run yet."
    # a round without a rule (plan-4.yml): the same table and comparison, and no verdict
    undecided = "\n".join(report.round_lines(plan | {"rule": None}, records, alone, figure))
    now = [r["mean_return"] for r in records[:10]]
    welch = stats.ttest_ind(now, theirs, equal_var=False).pvalue
    assert f"| {seeds[3]} | 4,550 | 4,100 |" in undecided and "So, as the plan says" not in undecided
    assert (
        f"The plan has no rule: this round decides nothing. Against `HalfCheetah-v5-layernorm` on 10 shared seeds: "
        f"{statistics.fmean(now) - statistics.fmean(theirs):+,.0f} on the mean, higher on 9, Welch's two-sided "
        f"p = {welch:.2g}."
    ) in undecided
    assert "this round decides nothing (so far: 9 of 10 seeds)." in "\n".join(
        report.round_lines(plan | {"rule": None}, records[1:], alone, figure)
    )


def test_the_longer_runs_are_their_records_against_the_stretch_target() -> None:
    plan = yaml.safe_load((HERE / "plan.yml").read_text()) | {"candidate": "HalfCheetah-v5-paper"}
    anchors = yaml.safe_load((HERE / "anchors.yml").read_text())["anchors"]
    longer = plan["longer"]
    runs = [
        {"seed": s, "setting": {"n_timesteps": longer["n_timesteps"]}, "mean_return": v}
        for s, v in zip(longer["seeds"], [10500.0, 9800.0, 10400.0], strict=True)
    ]
    runs.append({"seed": longer["seeds"][0], "setting": {"n_timesteps": 50_000}, "mean_return": 6000.0})  # not it
    first, *rest = report.longer_lines(plan, runs, anchors)
    assert first.endswith(": final return 9000: 10,500, 9001: 9,800, 9002: 10,400; mean **10,233** ≥ 10,000: met.")
    assert "CrossQ, update-to-data 1 10,012" in rest[0]
    assert report.longer_lines(plan, [], anchors)[0].endswith("not run yet.")


def test_a_confirmed_trial_is_one_row_over_all_its_tuning_seeds() -> None:
    """The confirm study's reruns join their search trial's seeds: one row over the eight, best mean first; of two
    attempts at one trial the finished one counts, and an attempt at a trial the search did not finish is left out."""

    def trial(number: int, state: str, seeds: list[int], returns: list[float], **attrs) -> dict:
        per_seed = {f"steps_per_s_{s}": 50.0 for s in seeds} | {f"cpu_{s}": [KIND] for s in seeds}
        return {"number": number, "state": state, "params": {"update": "128x2"}, "system_attrs": {},
                "user_attrs": {"seeds": seeds, "returns": returns, **per_seed, **attrs}}  # fmt: skip

    search = [trial(11, "COMPLETE", [1, 2, 3], [6000.0, 5000.0, 6000.0]), trial(3, "COMPLETE", [1, 2, 3], [5800.0] * 3)]
    search.append(trial(4, "FAIL", [1, 2, 3], [9000.0]))
    more = [4, 5, 6, 7, 8]
    confirm = [
        trial(0, "FAIL", more, [100.0], search_trial=11),  # a dead worker's attempt, retried
        trial(1, "COMPLETE", more, [-600.0, 6000.0, 6000.0, 6000.0, 6000.0], search_trial=11),
        trial(2, "COMPLETE", more, [5800.0] * 5, search_trial=3),
        trial(3, "COMPLETE", more, [9000.0] * 5, search_trial=4),
    ]
    rows = report.confirmed(search, confirm)
    assert [r["number"] for r in rows] == [3, 11]  # 5,800 over eight seeds above trial 11's 5,050
    assert rows[1]["user_attrs"]["seeds"] == [1, 2, 3, *more]
    assert rows[1]["user_attrs"]["returns"] == [6000.0, 5000.0, 6000.0, -600.0, 6000.0, 6000.0, 6000.0, 6000.0]
    table = report.trials_table(rows, {"update": "256x1"}, "CrossQ's numbers", [1, 2, 3, *more])
    assert (
        "| 11 | 128 × 2 updates per step | 6,000 | 5,000 | 6,000 | -600 | 6,000 | 6,000 | 6,000 | 6,000 | **5,050** ±"
        in ("\n".join(table))
    )


def test_a_confirm_attempt_of_another_setting_is_left_out_and_said() -> None:
    """Search trial 3 predates the penalty choice; an attempt that drew a penalty of 1e-3 for it ran another
    setting: it does not join trial 3's seeds, and the page names it. One that set it to its earlier value, 0, does."""
    search_attrs = {"seeds": [1], "returns": [5800.0], "steps_per_s_1": 50.0, "cpu_1": [KIND]}
    search = [{"number": 3, "state": "COMPLETE", "params": {"update": "256x1"}, "user_attrs": search_attrs}]

    def attempt(number: int, penalty: float, returns: list[float]) -> dict:
        attrs = {"seeds": [2, 3], "returns": returns, "search_trial": 3, "setting": f"penalty {penalty}"}
        params = {"update": "256x1", "policy_delay": 1, "pre_tanh_penalty": penalty}
        return {"number": number, "state": "FAIL", "params": params, "user_attrs": attrs}

    drawn, whole = attempt(1, 1e-3, [6989.3]), attempt(5, 0.0, [4000.0])
    assert report.confirmed(search, [drawn]) == []
    (row,) = report.confirmed(search, [drawn, whole])
    assert row["user_attrs"]["returns"] == [5800.0, 4000.0]
    (line, _) = report.left_out(search, [drawn, whole])
    assert (
        "1 confirm attempt of another setting" in line and "attempt 1 for trial 3 (penalty 0.001): seed 2 6,989" in line
    )
