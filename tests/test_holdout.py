"""Holdout runs: an entry trained on fresh seeds, a finished seed kept and recorded once, the default entry matched
to its trial, and the report written from the record."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import yaml

from sb3_cheetah import checkpoints, ledger, tune
from sb3_cheetah import config as cfg
from study import holdout

POINTS = holdout.TUNING  # study/tuning.yml: the search's study, its enqueued points and the defaults' trials
STARTING_POINTS, CANDIDATES = POINTS["enqueue"][:5], POINTS["enqueue"][5:]
DEFAULT_POINT, EARLIER_TUNED_POINT, TUNED_POINT = (POINTS["trials"][n] for n in (0, 45, 47))
TINY = ["n_timesteps:5000", "learning_starts:4000", "num_threads:1"]  # one periodic evaluation, at 5,000


@pytest.mark.slow
def test_run_trains_each_seed_once(tmp_path: Path) -> None:
    assert holdout.run_holdout("paper", [4, 5], 2, tmp_path, TINY) == 0
    assert holdout.record_runs(tmp_path, "paper", [4, 5], tmp_path / "record") == 2
    records = ledger.read(tmp_path / "record" / holdout.RECORD)
    assert [(r["seed"], r["round"]) for r in records] == [(4, [4, 5]), (5, [4, 5])]
    for r in records:
        final = json.loads(
            next(holdout.seed_folder(tmp_path, "paper", r["seed"]).glob("ddpg/*/final_eval.json")).read_text()
        )
        assert r["mean_return"] == final["mean_return"] and len(r["returns"]) == 10
        starts = next(holdout.seed_folder(tmp_path, "paper", r["seed"]).glob("ddpg/*/HalfCheetah-v5/starts.txt"))
        assert r["code_version"] == starts.read_text().split("\t", 1)[0]  # the version that trained it
        assert r["curve"][0] == [5000]  # one periodic evaluation
        # The paper's entry as TINY changed it; the thread count is not part of a setting.
        assert r["setting"]["learning_starts"] == 4000 and r["setting"]["batch_size"] == 32
        assert "num_threads" not in r["setting"]
    text = (tmp_path / "record" / holdout.RECORD).read_text()
    stamp = {
        s: next(holdout.seed_folder(tmp_path, "paper", s).glob("ddpg/*/final_eval.json")).stat().st_mtime
        for s in (4, 5)
    }
    assert holdout.run_holdout("paper", [4, 5], 2, tmp_path, TINY) == 0  # finished seeds are kept
    again = {
        s: next(holdout.seed_folder(tmp_path, "paper", s).glob("ddpg/*/final_eval.json")).stat().st_mtime
        for s in (4, 5)
    }
    assert again == stamp
    holdout.record_runs(tmp_path, "paper", [4, 5], tmp_path / "record")  # recorded runs keep their records
    assert (tmp_path / "record" / holdout.RECORD).read_text() == text
    # TINY changed the paper's setting: these runs are not the paper entry's, so none of them is shipped as it,
    # and the report is not written either (nothing half-done)
    with pytest.raises(ValueError, match="no finished run"):
        holdout.entry_runs(tmp_path, "paper")
    docs = tmp_path / "docs"
    argv = ["report", "--ship", "paper", "--out", str(tmp_path), "--docs", str(docs)]
    with pytest.raises(SystemExit) as exit_info:
        holdout.main([*argv, "--ledger", str(tmp_path / "record")])
    assert exit_info.value.code == 2 and not docs.exists()


@pytest.mark.slow
def test_any_entry_runs_into_a_record_of_its_own_and_bad_input_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = tmp_path / "record"
    common = ["--out", str(tmp_path), "--ledger", str(record), "--seeds", "4"]
    for bad, message in (
        (["--entry", "HalfCheetah-v9"], "entry='HalfCheetah-v9' is invalid"),
        (["--entry", "HalfCheetah-v5-paper", "--record", "../x.jsonl"], "record='../x.jsonl' is invalid"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            holdout.main(["run", *bad, *common])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not record.exists()  # nothing written
    assert holdout.run_holdout("HalfCheetah-v5-paper", [4], 1, tmp_path, TINY) == 0  # an entry's name as its label
    assert holdout.record_runs(tmp_path, "HalfCheetah-v5-paper", [4], record, "round.jsonl") == 1
    (run,) = ledger.read(record / "round.jsonl")
    assert run["label"] == "HalfCheetah-v5-paper" and "--entry HalfCheetah-v5-paper" in run["command"]


def test_the_shipped_seed_is_the_lower_median_of_the_record_and_the_local_runs_together() -> None:
    # The third round's returns (docs/trials/sample-efficiency-round.jsonl); only 9202-9209 were trained here.
    recorded = {9200: 6583.4, 9201: 5865.4, 9202: 6333.9, 9203: 4850.3, 9204: 5774.7}
    recorded |= {9205: 5592.0, 9206: 6195.3, 9207: 5919.3, 9208: 6856.4, 9209: 6831.0}
    local = {s: v for s, v in recorded.items() if s >= 9202}
    seed, returns = holdout.ship_choice(local, recorded)
    assert seed == 9207 and returns == recorded  # sorted, the fifth of ten: 4,850 5,592 5,775 5,865 5,919 ...
    assert holdout.ship_choice({9203: 4850.3}, {})[0] == 9203  # without a record: the local runs alone
    with pytest.raises(ValueError, match="lower-median seed 9201 has no finished run here"):
        holdout.ship_choice({9200: 6583.4}, {9201: 5865.4, 9203: 4850.3})  # the median's folder is elsewhere


@pytest.mark.slow
def test_a_round_stopped_mid_run_records_what_finished_and_goes_on_from_the_checkpoint(tmp_path: Path) -> None:
    """Ctrl-C while seed 5 trains and seed 4 has finished (one worker): exit 130, seed 4 in the record at once, seed
    5's run stopped with a checkpoint. The same command resumes seed 5 in its folder (its second start) and
    records it beside seed 4, in the round of both seeds; seed 4 is not trained again."""
    record = tmp_path / "record"
    cmd = [sys.executable, "-m", "study.holdout", "run", "--entry", "HalfCheetah-v5-paper", "--seeds", "4", "5"]
    # Four episodes: the signal comes after seed 5's first, three before its training ends. With two, one CI run
    # found no checkpoint: the training had ended before the signal came (a finished run keeps no checkpoint).
    cmd += ["--out", str(tmp_path), "--ledger", str(record), "-params", "n_timesteps:4000", "learning_starts:900"]
    cmd += ["num_threads:1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=holdout.REPO)
    five = holdout.seed_folder(tmp_path, "HalfCheetah-v5-paper", 5)
    deadline = time.monotonic() + 300

    def episodes() -> int:  # of seed 5's run so far (its monitor's lines after two of header)
        return sum(len(m.read_text().splitlines()) - 2 for m in five.glob("ddpg/*/0.monitor.csv"))

    while episodes() < 1 and time.monotonic() < deadline:
        assert proc.poll() is None, "the round ended before it was interrupted"
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err[-2000:]
    assert [(r["seed"], r["round"]) for r in ledger.read(record / holdout.RECORD)] == [(4, [4, 5])]
    (run,) = five.glob("ddpg/HalfCheetah-v5_*")
    assert checkpoints.checkpoint_steps(run) and not (run / "final_eval.json").exists()
    four = next(holdout.seed_folder(tmp_path, "HalfCheetah-v5-paper", 4).glob("ddpg/*/final_eval.json"))
    stamp = four.stat().st_mtime
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=holdout.REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    assert [(r["seed"], r["round"]) for r in ledger.read(record / holdout.RECORD)] == [(4, [4, 5]), (5, [4, 5])]
    assert len((run / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()) == 2  # resumed, not started again
    assert (run / "final_eval.json").is_file() and four.stat().st_mtime == stamp
    assert all(r["curve"] == [[], []] for r in ledger.read(record / holdout.RECORD))  # 4,000 steps: none at 5,000
    assert not (tmp_path / "sweeps.db").exists()  # an entry's round opens no search: two can start at once
    text = (record / holdout.RECORD).read_text()
    shutil.rmtree(tmp_path / "holdout")  # a fresh machine: the record, no run folders
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=holdout.REPO)
    assert again.returncode == 0, again.stderr[-2000:]
    assert not list((tmp_path / "holdout").glob("*/seed_*/ddpg")) and (record / holdout.RECORD).read_text() == text


@pytest.mark.slow
def test_two_commands_of_one_round_share_its_seeds(tmp_path: Path) -> None:
    """Two commands of the same round started at once on one machine (one worker each): each seed trained once, by
    one of them (a claim beside its folder), both recorded; the other command says so and goes on to the next."""
    record = tmp_path / "record"
    cmd = [sys.executable, "-m", "study.holdout", "run", "--entry", "HalfCheetah-v5-paper", "--seeds", "4", "5"]
    cmd += ["--out", str(tmp_path), "--ledger", str(record), "-params", "n_timesteps:2000", "learning_starts:100"]
    cmd += ["num_threads:1"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=holdout.REPO)]
    time.sleep(1.0)  # the first has claimed seed 4 (its folder's claim) before the second looks
    procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=holdout.REPO))
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [err[-2000:] for _, err in outs]
    said = "".join(out for out, _ in outs)
    assert [said.count(f"seed {s}: final return") for s in (4, 5)] == [1, 1]
    assert "trained by another command" in said
    assert [r["seed"] for r in ledger.read(record / holdout.RECORD)] == [4, 5]
    for s in (4, 5):
        (run,) = holdout.seed_folder(tmp_path, "HalfCheetah-v5-paper", s).glob("ddpg/HalfCheetah-v5_*")
        assert len((run / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()) == 1


def test_the_default_entry_is_found_among_the_search_trials() -> None:
    study = optuna.create_study(direction="maximize")
    points = [*STARTING_POINTS, TUNED_POINT]
    for point in points:
        study.enqueue_trial(point)
    study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=len(points))
    # The tuned default (HalfCheetah-v5-layernorm) is the search's trial 47: batch 32 × 4 updates, decaying
    # Gaussian noise, the critic layer-normalised.
    number = holdout.default_trial(study)
    assert number == len(points) - 1 and study.trials[number].params == TUNED_POINT
    assert study.trials[number].params["update"] == "32x4" and study.trials[number].params["layer_norm"] == "critic"
    with pytest.raises(ValueError, match="no search trial"):
        holdout.default_trial(optuna.create_study())


def test_starting_points_are_enqueued_once_and_a_schedule_reaches_the_yaml() -> None:
    study = optuna.create_study(direction="maximize")
    tune.enqueue_once(study, STARTING_POINTS)
    tune.enqueue_once(study, STARTING_POINTS)  # a second worker, or the next command: nothing more
    assert len(study.get_trials(states=(optuna.trial.TrialState.WAITING,))) == len(STARTING_POINTS) == 5
    study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=2)
    first, second = study.trials[:2]
    assert first.params == DEFAULT_POINT and tune.entry_of(first.params)["learning_rate"] == 0.001
    # The schedule reaches the YAML as the zoo's lin_<rate>, which config turns into SB3's LinearSchedule.
    assert second.params["lr_schedule"] == "linear"
    assert tune.entry_of(second.params)["learning_rate"] == "lin_0.00035"
    assert "linear" not in tune.describe(first.params) and "(linear to 0)" in tune.describe(second.params)
    study.tell(study.ask(), state=optuna.trial.TrialState.FAIL)  # the third point fails: it is enqueued again
    tune.enqueue_once(study, STARTING_POINTS)
    waiting = [t.system_attrs["fixed_params"] for t in study.get_trials(states=(optuna.trial.TrialState.WAITING,))]
    assert sorted(map(str, waiting)) == sorted(map(str, STARTING_POINTS[2:]))


def test_layer_norm_joined_the_space_without_changing_earlier_trials() -> None:
    # A trial from before the choice (its parameters have no layer_norm) ran without one: same overrides as before.
    earlier = {k: v for k, v in EARLIER_TUNED_POINT.items() if k != "layer_norm"}
    assert tune.overrides(earlier) == tune.overrides(EARLIER_TUNED_POINT)
    assert "layer_norm" not in tune.overrides(earlier)["policy_kwargs"]
    (candidate,) = CANDIDATES
    entry = tune.entry_of(candidate)
    assert entry["policy_kwargs"]["layer_norm"] == "critic" and "critic layer norm" in tune.describe(candidate)
    # and everything else is trial 45's setting, the default before it
    default = tune.entry_of(EARLIER_TUNED_POINT)
    assert {**entry, "policy_kwargs": default["policy_kwargs"]} == default
    # enqueued once, also beside an earlier trial whose parameters lack the choice
    study = optuna.create_study(direction="maximize")
    study.enqueue_trial(EARLIER_TUNED_POINT)
    study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=1)
    spaces = {k: v for k, v in study.trials[0].distributions.items() if k != "layer_norm"}
    old = optuna.create_study(direction="maximize")  # a search whose trial ran before the choice existed
    old.add_trial(optuna.trial.create_trial(params=earlier, distributions=spaces, value=0.0))
    tune.enqueue_once(old, [EARLIER_TUNED_POINT, *CANDIDATES])
    waiting = [t.system_attrs["fixed_params"] for t in old.get_trials(states=(optuna.trial.TrialState.WAITING,))]
    assert waiting == CANDIDATES


def test_the_report_tables_each_round_from_the_record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    storage = f"sqlite:///{tmp_path / 'db.sqlite'}"
    study = optuna.create_study(study_name=holdout.SEARCH_STUDY, storage=storage, direction="maximize")
    # trials 0 and 1: the earlier defaults; trial 2: the default now; trial 3: the best on the tuning seeds
    for point in (*holdout.EARLIER_DEFAULTS, TUNED_POINT, STARTING_POINTS[1]):
        study.enqueue_trial(point)

    def objective(trial: optuna.Trial) -> float:
        tune.sample(trial)
        trial.set_user_attr("seeds", [1000, 1001, 1002])
        trial.set_user_attr("returns", [3000.0, 2000.0, 1000.0 * (trial.number + 1)])
        trial.set_user_attr("steps_per_s_1000", 100.0)  # 500 s
        return 1000.0

    study.optimize(objective, n_trials=4)
    tuned, paper = (cfg.entry_setting(n) for n in holdout.ENTRIES.values())
    runner_up = holdout.trial_setting(study.trials[3].params)
    first, earlier = (holdout.trial_setting(study.trials[n].params) for n in (0, 1))
    seeds = list(range(3000, 3010))

    def run(setting: dict, seed: int, value: float, round_seeds: list[int] = seeds) -> dict:
        return {
            "label": "x",
            "round": round_seeds,
            "seed": seed,
            "setting": setting,
            "command": "python -m sb3_cheetah.train",
            "mean_return": value,
            "returns": [value] * 10,
            "wall_time_s": 600.0,
            "curve": [[25000, 50000], [value / 2, value]],
            "code_version": "abc1234",
            "date": "2026-12-16",
        }

    records = [run(tuned, s, 1000.0 * (i + 1)) for i, s in enumerate(seeds)]  # 1,000 … 10,000
    records += [run(paper, s, 2000.0) for s in seeds[:9]] + [run(paper, seeds[9], 12000.0)]
    records += [run(runner_up, s, 3000.0) for s in seeds[:4]]
    earlier_finals = [1000.0, 1400.0, 1200.0, 1600.0] * 2 + [1000.0, 1400.0]  # mean 1,280
    records += [run(earlier, s, v) for s, v in zip(seeds, earlier_finals, strict=True)]
    records += [{**run(tuned, 2000, 500.0), "round": [2000]}]  # an earlier round of one seed
    # and a round before it on which trial 1 replaced trial 0, the earlier searches' choice
    first_round = list(range(1500, 1510))
    records += [run(first, s, v, first_round) for s, v in zip(first_round, earlier_finals, strict=True)]
    records += [run(earlier, s, v + 2000.0, first_round) for s, v in zip(first_round, earlier_finals, strict=True)]
    ledger.merge(tmp_path / holdout.RECORD, records, holdout.run_key, lambda r: r["seed"])
    # the sample-efficiency study's round of the default entry since (its record is the other file)
    since = cfg.entry_setting("HalfCheetah-v5")
    rounds = [run(since, s, 6000.0 + s, [9300, 9301]) for s in (9300, 9301)]
    ledger.merge(tmp_path / holdout.ROUND_RECORD, rounds, holdout.run_key, lambda r: r["seed"])
    monkeypatch.setattr(holdout, "REFERENCE_FILE", tmp_path / "holdout.yml")
    text = holdout.write_report(storage, tmp_path, tmp_path / "docs", "abc1234").read_text()

    # mean 5,500, sd 3,027.65, t(0.975, 9) = 2.2622: ± 2,166
    header = next(line for line in text.splitlines() if line.startswith("| seed | "))
    assert header.startswith(
        "| seed | tuned (HalfCheetah-v5-layernorm), search trial 2 | paper (HalfCheetah-v5-paper) | "
    )
    assert {"search trial 3", "search trial 1"} <= {c.strip() for c in header.split("|")}
    assert "| 3003 | 4,000 | 2,000 | " in text and "| 3009 | 10,000 | 12,000 | " in text
    assert "**5,500 ± 2,166** (worst 1,000; 10.0 min per run, two at a time)" in text
    assert "tuned (HalfCheetah-v5-layernorm), search trial 2: Against the targets: mean 5,500" in text
    assert "worst seed 1,000 ≥ 2,500 — not met; mean ≥ 4,800 (gymnasium's reward threshold) — met" in text
    assert "higher on 7 of 10 seeds, +2,500 on the mean" in text  # 5,500 against 3,000
    # The runner-up (3,000 on 3000–3003) against the default there (1,000 … 4,000): t = 500 / √(1,666,667 / 4),
    # 3 degrees of freedom (Welch–Satterthwaite with one constant sample), two-sided p = 0.495.
    runner_up_text = text.split("search trial 3: Against the targets")[1].split("\n")[0]
    assert (
        "Against the default on the same seeds: higher on 2 of 4 seeds, +500 on the mean (Welch's t-test p = 0.495)"
        in runner_up_text
    )
    assert "Against the paper's configuration on the same seeds: higher on 4 of 4 seeds, +1,000" in runner_up_text
    assert "Against the earlier default, search trial 1 on the same seeds: higher on 4 of 4 seeds" in runner_up_text
    # The default replaced the earlier default (1,280 on 3000–3009, sd 234.8): Welch's t = 4,220 /
    # √(3,027.65² / 10 + 234.76² / 10) = 4.394 on 9.11 degrees of freedom, two-sided p = 0.0017; trial 1 had
    # replaced trial 0 on 1500–1509 (+2,000 with the same spread: t = 19.05, p < 0.0005).
    assert (
        "The tuned setting is search trial 2: search trial 0 was the earlier searches' choice; search trial 1 replaced "
        "search trial 0 when it beat it on the fresh seeds 1500–1509: +2,000 on the mean, Welch's p = 0.000; then "
        "tuned (HalfCheetah-v5-layernorm), search trial 2 replaced search trial 1 when it beat it on the fresh seeds "
        "3000–3009: +4,220 on the mean, Welch's p = 0.002." in text
    )
    # The search's best (trial 3) does not replace the default on that evidence.
    assert "On seeds 3000–3009: +500 on the mean, p = 0.495, so not a replacement by the mean rule." in text
    assert "4 finished 50,000-step runs, 0.6 hours" in text  # 4 × 500 s
    assert "entry took 100 minutes of this 2-core CPU" in text  # 20 runs × 600 s, two at a time
    assert (tmp_path / "docs" / "tuning" / "holdout-3000.png").stat().st_size > 10_000
    reference = yaml.safe_load((tmp_path / "holdout.yml").read_text())
    # Pooled over its rounds: 500 and 1,000 … 10,000, mean 5,045, sd 3,243.9, t(0.975, 10) = 2.2281: ± 2,179.
    assert "| `HalfCheetah-v5-layernorm` | 2000, 3000–3009 | **5,045 ± 2,179** (11 seeds) | 500 to 10,000 |" in text
    # Every round's seeds of an entry place a run's final return, the other study's rounds too, under each name
    # of the setting.
    tuned_reference = reference["HalfCheetah-v5-layernorm"]
    assert tuned_reference["seeds"] == [2000, *seeds]
    assert tuned_reference["returns"][0] == 500.0 and tuned_reference["returns"][-1] == 10000.0
    for name in ("HalfCheetah-v5", "HalfCheetah-v5-crossq-delay3-wide"):
        assert reference[name]["seeds"] == [9300, 9301] and reference[name]["returns"] == [15300.0, 15301.0]
    assert reference["HalfCheetah-v5-paper"]["commit"] == "abc1234"
    # A holdout seed that a trial tuned on is refused.
    ledger.merge(tmp_path / holdout.RECORD, [run(paper, 1001, 1.0)], holdout.run_key, lambda r: r["seed"])
    with pytest.raises(ValueError, match="overlap the tuning seeds"):
        holdout.write_report(storage, tmp_path, tmp_path / "docs", "abc1234")


def test_a_default_is_replaced_on_two_rounds_that_meet_the_targets_it_misses() -> None:
    earlier, later = (holdout.trial_setting(p) for p in (EARLIER_TUNED_POINT, TUNED_POINT))

    def rounds(*pairs: tuple[list[float], list[float]]) -> dict:
        grouped = {}
        for n, (mine, theirs) in enumerate(pairs):
            seeds = tuple(range(5000 + 100 * n, 5010 + 100 * n))
            grouped[seeds] = {
                holdout.key(setting): [{"seed": s, "mean_return": v} for s, v in zip(seeds, values, strict=True)]
                for setting, values in ((later, mine), (earlier, theirs))
            }
        return grouped

    def name(setting: dict) -> str:
        return "later" if holdout.key(setting) == holdout.key(later) else "earlier"

    meets = [4100.0] * 9 + [2600.0]  # mean 3,950 ≥ 3,873, worst 2,600 ≥ 2,500
    misses = [4000.0] * 9 + [1800.0]  # mean 3,780, worst 1,800: +170 against it, Welch's p ≈ 0.53
    assert holdout.meets_targets(dict(enumerate(meets))) and not holdout.meets_targets(dict(enumerate(misses)))
    assert not holdout.meets_targets(dict(enumerate([3872.0] * 10)))  # the mean alone falls short by one
    # one such round is not enough; two are, and the text names both
    assert holdout.replaced_text(earlier, later, rounds((meets, misses)), name) is None
    text = holdout.replaced_text(earlier, later, rounds((meets, misses), (meets, misses)), name)
    assert text is not None and text.startswith("later replaced earlier when it met both must-targets")
    assert "5000–5009 and 5100–5109, where earlier did not, with a higher mean on both (+170, p = 0.53, +170" in text
    # not when the earlier default also meets them on a round, nor when it is higher on the mean there
    also = [4040.0] * 9 + [2500.0]  # mean 3,886, worst 2,500: meets both (and 3,950 is higher)
    assert holdout.replaced_text(earlier, later, rounds((meets, misses), (meets, also)), name) is None
    higher_mean = [4300.0] * 9 + [0.0]  # mean 3,870, worst 0: misses both, yet higher on the mean
    assert (
        holdout.replaced_text(earlier, later, rounds((meets, misses), (meets, [v + 81 for v in higher_mean])), name)
        is None
    )
    # a mean gain with p < 0.05 on one round is enough by itself
    text = holdout.replaced_text(earlier, later, rounds(([v + 1000 for v in misses], [v - 1000 for v in misses])), name)
    assert text is not None and "when it beat it on the fresh seeds 5000–5009: +2,000 on the mean" in text


def test_two_workers_do_not_sample_the_same_settings() -> None:
    """Seeded alike, two workers' TPE samplers drew the same random settings one after the other."""

    def first_samples(worker: int) -> list[dict]:
        sampler = optuna.samplers.TPESampler(seed=tune.sampler_seed(0, worker), n_startup_trials=10)
        study = optuna.create_study(sampler=sampler, direction="maximize")
        study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=3)
        return [t.params for t in study.trials]

    assert first_samples(0) == first_samples(0)  # one worker's search is reproducible
    zero, one = first_samples(0), first_samples(1)
    assert all(a != b for a in zero for b in one)
