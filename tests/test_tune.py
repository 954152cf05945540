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
    if name == "sample-efficient":  # its base entry, changed by the new options only where sampled
        default = cfg.resolve(
            cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), tune.SPACES[name].base_entry, cfg.DEFAULT_FILE)
        )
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


def test_a_worker_starting_beside_a_trial_just_begun_goes_on_in_its_space(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'db.sqlite'}"
    space = tune.SPACES["sample-efficient"]
    study = optuna.create_study(study_name="s", storage=storage, direction="maximize")
    trial = study.ask()
    space.sample(trial)
    trial.set_user_attr("space", "sample-efficient")
    study.tell(trial, 1.0)
    space.sample(study.ask())  # another worker's trial, its parameters sampled and its space not yet set
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--study", "s", "--storage", storage, "--trials", "1"]
    done = subprocess.run(
        [*cmd, "--space", "sample-efficient", "--ledger", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_the_ablations_first_point_is_the_default_entry_itself() -> None:
    space = tune.SPACES["sample-efficient"]
    points = tune.load_points(str(START), space)
    assert len(points) == 8 and points[1] == {**points[0], "n_steps": 3}
    default = cfg.entry_setting(space.base_entry)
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


def retry_trains(
    tmp_path: Path, monkeypatch, space: tune.Space, point: dict, joined: str | None = None
) -> optuna.Study:
    """An earlier attempt at ``point`` that finished seed 5 and was interrupted in seed 6 on a machine that is gone
    with its folders (its parameters without the choice ``joined``: it predates that choice); the point run again
    for 2,000 steps (the same training) trains seed 6 only, for 3,000 (another) both. The study, for its record."""
    study = optuna.create_study(direction="maximize")
    study.enqueue_trial(point)
    earlier = study.ask()
    params = space.sample(earlier)
    folder = tmp_path / "gone" / "trial_0" / "seed_5"
    cmd = tune.train_command(space.base_entry, params, 5, folder, ["num_threads:1"], 2000, 500)
    attrs = {"seeds": [5, 6], "returns": [1234.5], "command_5": shipping.command_line(cmd), "code_5": ["abc1234"]}
    attrs |= {"run_5": str(folder / "ddpg" / "HalfCheetah-v5_1"), "cpu_5": [machine.cpu_kind()], "steps_per_s_5": 300.0}
    study.tell(earlier, state=optuna.trial.TrialState.FAIL)
    kept = {k: v for k, v in earlier.params.items() if k != joined}
    study = optuna.create_study(direction="maximize")  # the record as a fresh machine reads it
    study.add_trial(
        optuna.trial.create_trial(
            state=optuna.trial.TrialState.FAIL,
            params=kept,
            distributions={k: earlier.distributions[k] for k in kept},
            user_attrs=attrs,
            system_attrs={"curves_5": {"eval/mean_reward": [[500.0, 1.0]]}},
        )
    )
    trained: list[str] = []

    def train(cmd: list[str], *args: object, **kwargs: object) -> None:
        trained.append(cmd[cmd.index("--seed") + 1])
        raise RuntimeError("trained")  # what is asserted: which seeds would train

    monkeypatch.setattr(tune, "train_or_go_on", train)
    for steps, expected in ((2000, ["6"]), (3000, ["5"])):  # the same training; another (a longer run)
        trained.clear()
        study.enqueue_trial(point)
        study.optimize(
            tune.Objective([5, 6], tmp_path / "new", ["num_threads:1"], steps, 500, True, space),
            1,
            catch=(RuntimeError,),
        )
        assert trained == expected
    retry = study.trials[1].user_attrs
    assert retry["returns"] == [1234.5] and retry["from_trial_5"] == 0
    assert {k: retry[k] for k in attrs if k.endswith("_5")} == {k: v for k, v in attrs.items() if k.endswith("_5")}
    assert study.trials[1].system_attrs["curves_5"] == {"eval/mean_reward": [[500.0, 1.0]]}
    assert "from_trial_5" not in study.trials[2].user_attrs
    return study


def test_a_point_run_again_on_a_fresh_machine_takes_the_seeds_its_record_finished(tmp_path: Path, monkeypatch) -> None:
    """Its record alone lets the retry take the seed it finished and train the other only."""
    space = tune.SPACES["sample-efficient"]
    retry_trains(tmp_path, monkeypatch, space, tune.load_points(str(START), space)[0])


def test_an_attempt_from_before_a_choice_joined_gives_its_finished_seeds(tmp_path: Path, monkeypatch) -> None:
    """A confirm attempt recorded before ``actor_average`` joined the crossq space lacks it among its parameters;
    its setting is the same (the choice at its earlier value, 0), so its finished seed is not trained again."""
    space = tune.SPACES["crossq"]
    point = space.completed(tune.load_points(str(START.with_name("crossq.yml")), space)[7])  # as --confirm enqueues it
    study = retry_trains(tmp_path, monkeypatch, space, point, joined="actor_average")
    assert "actor_average" not in study.trials[0].params and study.trials[1].params["actor_average"] == 0.0


@pytest.mark.slow
def test_an_interrupted_search_goes_on_from_the_runs_it_left_and_records_each_run(tmp_path: Path) -> None:
    """Ctrl-C mid-run of a trial's second seed: the training checkpoints the step it came at. The same command runs
    the point again: the finished seed is kept, the stopped one resumed (its second start in its folder), nothing
    trains twice; the record states each run's CPU kind, code version and time split."""
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--space", "sample-efficient", "--study", "t", "--trials", "1"]
    cmd += ["--seeds", "5", "6", "-n", "1200", "--eval-freq", "500", "--out", str(tmp_path), "--ledger", str(tmp_path)]
    default = tmp_path / "start.yml"  # the ablation's first point alone
    default.write_text(yaml.safe_dump({"enqueue": yaml.safe_load(START.read_text())["enqueue"][:1]}))
    cmd += ["--enqueue", str(default), "-params", "learning_starts:100", "num_threads:1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    search = tmp_path / "tune" / "search"
    while not list(search.glob("trial_0/seed_6/ddpg/*/evaluations.npz")) and time.monotonic() < deadline:
        assert proc.poll() is None, "the search ended before it was interrupted"
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err[-2000:]
    (five,) = search.glob("trial_0/seed_5/ddpg/HalfCheetah-v5_*")
    (six,) = search.glob("trial_0/seed_6/ddpg/HalfCheetah-v5_*")
    assert checkpoints.checkpoint_steps(six) and not (six / "final_eval.json").exists()
    (failed,) = ledger.read(tmp_path / "t.jsonl")  # the interrupted trial, with the seed it finished
    assert failed["state"] == "FAIL" and len(failed["user_attrs"]["returns"]) == 1
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    (record,) = [r for r in ledger.read(tmp_path / "t.jsonl") if r["state"] == "COMPLETE"]
    attrs = record["user_attrs"]
    assert record["number"] == 1 and not (search / "trial_1").exists()  # the point again, no seed trained again
    assert [Path(attrs["run_5"]), Path(attrs["run_6"])] == [five, six]
    starts = [len((run / "HalfCheetah-v5" / "starts.txt").read_text().splitlines()) for run in (five, six)]
    assert starts == [1, 2]  # seed 5 kept as it was, seed 6 resumed
    finals = [json.loads((run / "final_eval.json").read_text())["mean_return"] for run in (five, six)]
    assert attrs["returns"] == finals and record["value"] == pytest.approx(sum(finals) / 2)
    for seed in (5, 6):
        assert attrs[f"cpu_{seed}"] == [machine.cpu_kind()] and attrs[f"code_{seed}"] == [shipping.code_version()]
        assert set(attrs[f"time_split_{seed}"]) == {"updates", "evaluations", "rest"}


def test_the_crossq_searchs_first_point_is_crossqs_update_on_the_default_entry() -> None:
    space = tune.SPACES["crossq"]
    points = tune.load_points(str(START.with_name("crossq.yml")), space)
    assert len(points) == 13 and points[1] == {**points[0], "lr_schedule": "linear"}
    assert points[11] == {**points[7], "critic": "512-512"} and points[12] == {**points[3], "critic": "512-512"}
    wide = cfg.resolve(tune.entry_of(points[12], space))["policy_kwargs"]["net_arch"]
    assert wide == {"pi": [400, 300], "qf": [512, 512]}
    assert points[7] == {**points[3], "pre_tanh_penalty": 1e-3} and points[8] == {**points[7], "lr_schedule": "linear"}
    assert [points[k] == {**points[7], "actor_average": v} for k, v in ((9, 0.005), (10, 0.002))] == [True, True]
    averaged = cfg.resolve(tune.entry_of(points[9], space))
    assert averaged["actor_average"] == 0.005 and "actor_average" not in tune.overrides(points[7], space)
    assert points[5] == {**points[2], "pre_tanh_penalty": 1e-3} and points[6] == {**points[4], "pre_tanh_penalty": 1e-3}
    penalised = cfg.resolve(tune.entry_of(points[5], space))["policy_kwargs"]
    assert (
        penalised["pre_tanh_penalty"] == 1e-3
        and "pre_tanh_penalty" not in tune.overrides(points[2], space)["policy_kwargs"]
    )
    assert points[3] == {**points[0], "policy_delay": 3}
    resolved = cfg.resolve(tune.entry_of(points[0], space))
    assert resolved["policy_delay"] == 1 and cfg.resolve(tune.entry_of(points[3], space))["policy_delay"] == 3
    default = cfg.entry_setting(space.base_entry)
    rates = cfg.resolve(tune.entry_of(points[4], space))
    assert (rates["learning_rate"], rates["critic_learning_rate"]) == (
        default["learning_rate"], default["critic_learning_rate"]
    )  # fmt: skip
    default = cfg.entry_setting(space.base_entry)
    assert resolved["target_networks"] is False and resolved["batch_size"] == 256 and resolved["gradient_steps"] == 1
    policy = resolved["policy_kwargs"]
    assert policy["batch_norm"] is True and policy["layer_norm"] == "none"
    assert policy["optimizer_kwargs"] == {"betas": (0.5, 0.999)} or policy["optimizer_kwargs"] == {
        "betas": [0.5, 0.999]
    }
    assert resolved["buffer_size"] == default["buffer_size"] and resolved["noise"] == default["noise"]


def test_a_point_that_ran_before_a_choice_joined_its_space_is_not_enqueued_again() -> None:
    """The crossq search's first point ran before ``policy_delay``, ``pre_tanh_penalty`` and ``actor_average`` were
    choices; its designed point states the first (1, as it ran) and leaves the others out (0, as it ran): the
    search enqueues the points it has not run, not that one, each with every choice stated."""
    space = tune.SPACES["crossq"]
    points = tune.load_points(str(START.with_name("crossq.yml")), space)
    study = optuna.create_study(direction="maximize")
    study.enqueue_trial(points[0])
    asked = study.ask()
    space.sample(asked)
    later = ("policy_delay", "pre_tanh_penalty", "actor_average")  # choices that joined the space after it ran
    as_it_ran = {k: v for k, v in asked.params.items() if k not in later}
    distributions = {k: v for k, v in asked.distributions.items() if k not in later}
    study.tell(asked, state=optuna.trial.TrialState.FAIL)
    study.add_trial(optuna.trial.create_trial(params=as_it_ran, distributions=distributions, value=5000.0))
    tune.enqueue_once(study, points, space)
    waiting = study.get_trials(states=(optuna.trial.TrialState.WAITING,))
    assert [t.system_attrs["fixed_params"] for t in waiting] == [space.completed(p) for p in points[1:]]
    penalties = [t.system_attrs["fixed_params"]["pre_tanh_penalty"] for t in waiting]
    assert penalties == [
        0.0,
        0.0,
        0.0,
        0.0,
        1e-3,
        1e-3,
        1e-3,
        1e-3,
        1e-3,
        1e-3,
        1e-3,
        0.0,
    ]  # stated for every point, none left to TPE
    averages = [t.system_attrs["fixed_params"]["actor_average"] for t in waiting]
    assert averages == [0.0] * 8 + [0.005, 0.002, 0.0, 0.0]


def test_a_confirm_run_from_before_a_choice_joined_still_counts() -> None:
    """A confirm run that finished before ``actor_average`` joined the crossq space ran with the actor acting (0):
    it is the search trial's setting, so the confirm does not enqueue that trial again."""
    space = tune.SPACES["crossq"]
    storage = optuna.storages.InMemoryStorage()
    search = optuna.create_study(study_name="s", storage=storage, direction="maximize")
    old = {"update": "256x1", "policy_delay": 3, "pre_tanh_penalty": 1e-3}
    distributions = {
        "update": optuna.distributions.CategoricalDistribution(["256x1", "128x2"]),
        "policy_delay": optuna.distributions.CategoricalDistribution([1, 2, 3]),
        "pre_tanh_penalty": optuna.distributions.CategoricalDistribution([0.0, 1e-3, 1e-2]),
    }
    search.add_trial(optuna.trial.create_trial(params=old, distributions=distributions, value=5000.0,
                                               user_attrs={"returns": [5000.0]}))  # fmt: skip
    confirm = optuna.create_study(study_name=tune.confirm_name("s"), storage=storage, direction="maximize")
    confirm.add_trial(optuna.trial.create_trial(params=old, distributions=distributions, value=6000.0,
                                                user_attrs={"search_trial": 0, "returns": [6000.0]}))  # fmt: skip
    tune.open_confirm(storage, search, 1, space)
    assert [t.state for t in confirm.get_trials()] == [optuna.trial.TrialState.COMPLETE]
    assert tune.best_setting(storage, "s", space=space)[1] == [5000.0, 6000.0]


@pytest.mark.parametrize(
    ("entry", "trial"),
    [
        ("HalfCheetah-v5-crossq", 11),
        ("HalfCheetah-v5-crossq-delay3", 12),
        ("HalfCheetah-v5-crossq-delay3-wide", 24),
        ("HalfCheetah-v5", 24),  # the default since the third round
    ],
)
def test_the_crossq_entries_are_their_search_trials_read_from_the_record_on_a_fresh_machine(
    tmp_path: Path, entry: str, trial: int
) -> None:
    """Each crossq entry is the crossq search's trial its comment names, as ``--best --trial N`` prints it from the
    committed record alone (no database yet: the record is read first)."""
    ledger_dir = Path(__file__).parent.parent / "docs" / "trials"
    record = tmp_path / "trials"
    record.mkdir()
    (record / "sb3_cheetah-tune-crossq.jsonl").write_bytes((ledger_dir / "sb3_cheetah-tune-crossq.jsonl").read_bytes())
    cmd = [sys.executable, "-m", "sb3_cheetah.tune", "--space", "crossq", "--study", "sb3_cheetah-tune-crossq"]
    done = subprocess.run(
        [*cmd, "--best", "--trial", str(trial), "--out", str(tmp_path / "out"), "--ledger", str(record)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    shipped = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), entry, cfg.DEFAULT_FILE)
    assert cfg.resolve(yaml.safe_load(done.stdout)) == cfg.resolve(shipped)
    missing = subprocess.run([*cmd[:-1], "nope", "--best", "--out", str(tmp_path / "o2"), "--ledger", str(record)],
                             capture_output=True, text=True)  # fmt: skip
    assert missing.returncode == 2 and missing.stderr.strip() == (
        "error: study='nope' is invalid: no such search in its record or database"
    )


def test_a_confirm_runs_the_search_trials_setting_whole() -> None:
    """A search trial from before the penalty and policy-delay choices joined the crossq space: its confirm point is
    enqueued with their earlier values (left out, the sampler would draw them); a point enqueued without them
    (as before this was fixed) is given up before it runs, and a confirm run of another setting never counts."""
    space = tune.SPACES["crossq"]
    storage = optuna.storages.InMemoryStorage()
    search = optuna.create_study(study_name="s", storage=storage, direction="maximize")
    old = {"update": "256x1", "actor_lr": 1e-3}
    distributions = {
        "update": optuna.distributions.CategoricalDistribution(["256x1", "128x2"]),
        "actor_lr": optuna.distributions.FloatDistribution(1e-5, 1e-2, log=True),
    }
    search.add_trial(optuna.trial.create_trial(params=old, distributions=distributions, value=5000.0,
                                               user_attrs={"returns": [5000.0]}))  # fmt: skip
    confirm = optuna.create_study(study_name=tune.confirm_name("s"), storage=storage, direction="maximize")
    confirm.enqueue_trial(old, user_attrs={"search_trial": 0, "enqueued": True})  # as before: not whole
    tune.open_confirm(storage, search, 1, space)
    whole = {**old, "policy_delay": 1, "pre_tanh_penalty": 0.0, "actor_average": 0.0}
    states = [(t.state, t.system_attrs["fixed_params"]) for t in confirm.get_trials()]
    assert states == [(optuna.trial.TrialState.FAIL, old), (optuna.trial.TrialState.WAITING, whole)]
    assert confirm.get_trials()[0].datetime_start is None  # given up before it ran: never recorded
    tune.open_confirm(storage, search, 1, space)
    assert len(confirm.get_trials()) == 2  # enqueued once
    drawn = {**whole, "pre_tanh_penalty": 1e-3}
    confirm.add_trial(optuna.trial.create_trial(
        params=drawn, value=7000.0, user_attrs={"search_trial": 0, "returns": [7000.0]},
        distributions={**distributions, "policy_delay": optuna.distributions.CategoricalDistribution([1, 2, 3]),
                       "pre_tanh_penalty": optuna.distributions.CategoricalDistribution([0.0, 1e-3, 1e-2]),
                       "actor_average": optuna.distributions.CategoricalDistribution([0.0, 0.002, 0.005])},
    ))  # fmt: skip
    assert tune.best_setting(storage, "s", space=space)[1] == [5000.0]  # the other setting's 7,000 left out
    assert not tune.same_setting(old, drawn, space) and tune.same_setting(old, whole, space)
