"""The search tool's spaces: every sampled setting is a valid entry of the space's base entry, and a study keeps
the space it was started with."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import yaml

from sb3_cheetah import checkpoints, ledger, machine, shipping, tune
from sb3_cheetah import config as cfg

START = Path(__file__).parent.parent / "study" / "sample_efficiency" / "start.yml"  # the ablation's points


@pytest.mark.parametrize("name", list(tune.SPACES))
def test_every_sample_of_a_space_is_an_entry_the_schema_accepts(name: str) -> None:
    space = tune.SPACES[name]
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(30):
        trial = study.ask()
        space.sample(trial)
        entry = tune.entry_of(trial.params, space)
        resolved = cfg.resolve(entry)  # raises ConfigError on anything the schema refuses
        assert space.describe(trial.params)
        study.tell(trial, 0.0)
    if name == "sample-efficient":  # the default entry, changed by the new options only where sampled
        default = cfg.resolve(cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), "HalfCheetah-v5", cfg.DEFAULT_FILE))
        assert resolved["buffer_size"] == default["buffer_size"] and resolved["gamma"] == default["gamma"]
        assert {t.params["n_steps"] for t in study.trials} == {1, 2, 3, 5}


def test_a_study_refuses_another_space(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'db.sqlite'}"
    study = optuna.create_study(study_name="s", storage=storage, direction="maximize")
    trial = study.ask()
    tune.sample(trial)
    study.tell(trial, 1.0)
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--study", "s", "--storage", storage, "--space"]
    done = subprocess.run([*cmd, "sample-efficient", "--ledger", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip().splitlines()[-1].endswith("s's trials searched ddpg")


def test_the_ablations_first_point_is_the_default_entry_itself() -> None:
    space = tune.SPACES["sample-efficient"]
    points = tune.load_points(str(START), space)
    assert len(points) == 8 and points[1] == {**points[0], "n_steps": 3}
    default = cfg.entry_setting("HalfCheetah-v5")
    assert cfg.setting_key(cfg.canonical(cfg.resolve(tune.entry_of(points[0], space)))) == cfg.setting_key(default)
    wider = cfg.resolve(tune.entry_of(points[5], space))["policy_kwargs"]["net_arch"]
    assert wider == {"pi": [400, 300], "qf": [512, 512]}


def test_an_enqueued_point_and_its_retry_run_whole_and_a_sample_may_be_pruned() -> None:
    study = tune.open_search(optuna.storages.InMemoryStorage(), "s", 0, [{"update": "32x4"}])
    enqueued = study.ask()
    assert tune.designed(enqueued)
    study.tell(enqueued, state=optuna.trial.TrialState.FAIL)
    optuna.storages.RetryFailedTrialCallback()(study, study.trials[0])  # what a dead worker's trial gets
    assert tune.designed(study.ask())
    assert not tune.designed(study.ask())  # TPE's own sample


@pytest.mark.slow
def test_a_trials_record_states_each_runs_cpu_kind_and_code_version(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--space", "sample-efficient", "--study", "t", "--trials", "1"]
    cmd += ["--seeds", "5", "-n", "600", "--eval-freq", "300", "--out", str(tmp_path), "--ledger", str(tmp_path)]
    done = subprocess.run([*cmd, "-params", "learning_starts:100"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    (record,) = ledger.read(tmp_path / "t.jsonl")
    attrs = record["user_attrs"]
    assert record["state"] == "COMPLETE" and len(attrs["returns"]) == 1
    assert attrs["cpu_5"] == [machine.cpu_kind()]
    assert attrs["code_5"] == [shipping.code_version()]


@pytest.mark.slow
def test_a_point_run_again_goes_on_from_the_runs_its_interrupted_attempt_left(tmp_path: Path, monkeypatch) -> None:
    """A finished seed is kept, an interrupted one resumed (here: trained, not yet evaluated), nothing trained twice;
    the attempt is the stopped one of an interrupted search, enqueued again when the same command goes on."""
    monkeypatch.chdir(tmp_path)
    space = tune.SPACES["sample-efficient"]
    storage, (point, *_) = optuna.storages.InMemoryStorage(), tune.load_points(str(START), space)
    study = tune.open_search(storage, "s", 0, [point])
    objective = tune.Objective([5, 6], Path("out"), ["learning_starts:100"], 600, 300, True, space)
    first = study.ask()
    objective(first)
    study.tell(first, state=optuna.trial.TrialState.FAIL)  # as an interrupted trial is
    (attempt,) = study.get_trials(states=[optuna.trial.TrialState.FAIL])
    six = Path(attempt.user_attrs["run_6"])
    returns = json.loads((six / "final_eval.json").read_text())["returns"]
    (six / "final_eval.json").unlink()  # seed 6 stopped after its training, before its final evaluation
    study = tune.open_search(storage, "s", 0, [point])  # the same command again
    again = study.ask()
    assert again.number == 1 and tune.designed(again)
    value = objective(again)
    assert value == pytest.approx((attempt.user_attrs["returns"][0] + sum(returns) / len(returns)) / 2)
    assert not Path("out/trial_1").exists()  # no seed trained again
    assert json.loads((six / "final_eval.json").read_text())["returns"] == returns  # the same model, evaluated
    assert len((six / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()) == 2  # its start and the resume


@pytest.mark.slow
def test_an_interrupted_search_goes_on_from_the_step_its_training_stopped_at(tmp_path: Path) -> None:
    """Ctrl-C mid-run: the training checkpoints the step it came at; the same command resumes that run (its second
    start in the same folder) instead of training the seed again."""
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--space", "sample-efficient", "--study", "t", "--trials", "1"]
    cmd += ["--seeds", "5", "-n", "4000", "--eval-freq", "500", "--out", str(tmp_path), "--ledger", str(tmp_path)]
    default = tmp_path / "start.yml"  # the ablation's first point alone
    default.write_text(yaml.safe_dump({"enqueue": yaml.safe_load(START.read_text())["enqueue"][:1]}))
    cmd += ["--enqueue", str(default), "-params", "learning_starts:100", "num_threads:1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    search = tmp_path / "tune" / "search"
    while not list(search.glob("trial_0/seed_5/ddpg/*/evaluations.npz")) and time.monotonic() < deadline:
        assert proc.poll() is None, "the search ended before it was interrupted"
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err[-2000:]
    (run,) = search.glob("trial_0/seed_5/ddpg/HalfCheetah-v5_*")
    assert checkpoints.checkpoint_steps(run) and not (run / "final_eval.json").exists()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    record = next(r for r in ledger.read(tmp_path / "t.jsonl") if r["state"] == "COMPLETE")
    assert Path(record["user_attrs"]["run_5"]) == run and (run / "final_eval.json").is_file()
    assert len((run / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()) == 2
