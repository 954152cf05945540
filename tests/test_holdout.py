"""Holdout runs: an entry trained on fresh seeds, a finished seed kept, the default entry matched to its trial."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest

from sb3_cheetah import holdout, tune

TINY = ["n_timesteps:5000", "learning_starts:4000", "num_threads:1"]  # one periodic evaluation, at 5,000


@pytest.mark.slow
def test_run_trains_each_seed_once(tmp_path: Path) -> None:
    assert holdout.run_holdout("paper", [4, 5], 2, tmp_path, TINY) == 0
    results = holdout.holdout_results(tmp_path, "paper")
    assert sorted(results) == [4, 5] and all(len(r["returns"]) == 10 for r in results.values())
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


def test_the_default_entry_is_found_among_the_search_trials() -> None:
    study = optuna.create_study(direction="maximize")
    for point in tune.STARTING_POINTS:
        study.enqueue_trial(point)
    study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=len(tune.STARTING_POINTS))
    # The default (HalfCheetah-v5) is the Gaussian starting point with batch 64 and two updates per step.
    number = holdout.default_trial(study)
    assert study.trials[number].params["update"] == "64x2" and study.trials[number].params["noise"] == "gaussian"
    with pytest.raises(ValueError, match="no search trial"):
        holdout.default_trial(optuna.create_study())


def test_starting_points_are_enqueued_once_and_a_schedule_reaches_the_yaml() -> None:
    study = optuna.create_study(direction="maximize")
    tune.enqueue_once(study, tune.STARTING_POINTS)
    tune.enqueue_once(study, tune.STARTING_POINTS)  # a second worker, or the next command: nothing more
    assert len(study.get_trials(states=(optuna.trial.TrialState.WAITING,))) == len(tune.STARTING_POINTS) == 5
    study.optimize(lambda trial: (tune.sample(trial), 0.0)[1], n_trials=2)
    first, second = study.trials[:2]
    assert first.params == tune.DEFAULT_POINT and tune.entry_of(first.params)["learning_rate"] == 0.001
    # The schedule reaches the YAML as the zoo's lin_<rate>, which config turns into SB3's LinearSchedule.
    assert second.params["lr_schedule"] == "linear"
    assert tune.entry_of(second.params)["learning_rate"] == "lin_0.00035"
    assert "linear" not in tune.describe(first.params) and "(linear to 0)" in tune.describe(second.params)
    study.tell(study.ask(), state=optuna.trial.TrialState.FAIL)  # the third point fails: it is enqueued again
    tune.enqueue_once(study, tune.STARTING_POINTS)
    waiting = [t.system_attrs["fixed_params"] for t in study.get_trials(states=(optuna.trial.TrialState.WAITING,))]
    assert sorted(map(str, waiting)) == sorted(map(str, tune.STARTING_POINTS[2:]))
