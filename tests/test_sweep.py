"""Sweeps through Optuna: a real PostgreSQL server shared by two workers (one killed), SQLite resume, report."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import optuna
import pytest
import yaml
from optuna.trial import TrialState, create_trial

from sb3_cheetah import ledger, shipping
from sb3_cheetah.children import RECEIVED, interruptible, storage_for, trial_curves
from sb3_cheetah.experiments import STUDY_PREFIX, Row, Table, load_tables, override
from sb3_cheetah.report import write_report
from sb3_cheetah.sweep import Objective, point_states, work

TINY = """
base: HalfCheetah-v5-paper
tables:
  tiny:
    title: "Tiny: gamma"
    rows:
      - {label: "0.9", params: {gamma: 0.9}, paper: 1555}
      - {label: "0.99", params: {gamma: 0.99}, paper: 3873}
"""
INTERRUPTED = "interrupted: the finished runs are recorded; the same command goes on from them"
# One episode and a bit per run (so a log dump holds losses), learning from step 900, the paper's one update a step;
# a final evaluation of two episodes.
BUDGET = ["-n", "1100", "-params", "learning_starts:900", "--eval-freq", "0", "--final-eval-episodes", "2"]


def sweep_cmd(tmp: Path, storage: str, *extra: str) -> list[str]:
    experiments = tmp / "experiments.yml"
    experiments.write_text(TINY)
    return [
        sys.executable,
        "-m",
        "sb3_cheetah.sweep",
        "--experiments",
        str(experiments),
        "--table",
        "tiny",
        "--seeds",
        "2",
        "--storage",
        storage,
        "--out",
        str(tmp / "sweeps"),
        "--heartbeat",
        "1",
        "--grace",
        "3",
        *BUDGET,
        *extra,
    ]


def trials_of(storage: str) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name=STUDY_PREFIX + "tiny", storage=storage).get_trials()


def wait_for(predicate, timeout: float = 240.0) -> None:
    deadline = time.time() + timeout
    while not predicate():
        assert time.time() < deadline, "timed out"
        time.sleep(0.3)


def completes_per_point(trials) -> dict[tuple[str, int], int]:
    counts: dict[tuple[str, int], int] = {}
    for t in trials:
        if t.state == TrialState.COMPLETE:
            key = (t.params["row"], t.params["seed"])
            counts[key] = counts.get(key, 0) + 1
    return counts


@pytest.mark.slow
def test_postgres_two_workers_one_killed(tmp_path: Path, postgres_url: str) -> None:
    # one seed a row (the later --seeds wins): two points, one for each worker; trials long enough to outlast the
    # grace period
    cmd = sweep_cmd(tmp_path, postgres_url, "-n", "2500", "--seeds", "1")
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The first worker creates the study; the second joins once it exists, then the first dies mid-trial.
    wait_for(lambda: any(t.state == TrialState.RUNNING for t in _safe_trials(postgres_url)))
    second = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    first.send_signal(signal.SIGKILL)
    first.wait()
    done_at_kill = sum(t.state == TrialState.COMPLETE for t in trials_of(postgres_url))
    # The second worker notices the dead one's trial while it trains its own (within grace + one poll), not only
    # when its own trial ends: nothing has completed since the kill when the failure appears.
    wait_for(lambda: any(t.state == TrialState.FAIL for t in trials_of(postgres_url)), timeout=60)
    assert sum(t.state == TrialState.COMPLETE for t in trials_of(postgres_url)) == done_at_kill
    _, err = second.communicate(timeout=600)
    assert second.returncode == 0, err
    trials = trials_of(postgres_url)
    assert completes_per_point(trials) == {("0.9", 0): 1, ("0.99", 0): 1}
    failed = [t for t in trials if t.state == TrialState.FAIL]
    assert len(failed) >= 1  # the killed worker's trial, failed by heartbeat and retried
    assert not any(t.state == TrialState.RUNNING for t in trials)
    for t in trials:
        if t.state == TrialState.COMPLETE:
            assert len(t.user_attrs["returns"]) == 2  # rounded to 0.1 for reading in the dashboard
            assert t.value == pytest.approx(statistics.fmean(t.user_attrs["returns"]), abs=0.05)
            assert {"rollout/episode_return", "train/critic_loss"} <= set(trial_curves(t))
    _, tables = load_tables(tmp_path / "experiments.yml")
    md = write_report(postgres_url, tmp_path / "docs", tables, ["tiny"]).read_text()
    assert "| 0.9 | 1,555 |" in md and "| 0.99 | 3,873 |" in md
    assert (tmp_path / "docs" / "reproduction" / "tiny.png").stat().st_size > 1000


def _safe_trials(storage: str) -> list[optuna.trial.FrozenTrial]:
    try:
        return trials_of(storage)
    except KeyError:  # study not created yet
        return []


POPPER = """
import sys, time, optuna
from sb3_cheetah.children import storage_for
optuna.logging.set_verbosity(optuna.logging.WARNING)
study = optuna.load_study(study_name="s", storage=storage_for(sys.argv[1]))
while time.time() < float(sys.argv[2]):
    pass
while (trial := study.ask()).number < int(sys.argv[3]):
    print(trial.suggest_int("x", 0, 1000), flush=True)
    study.tell(trial, 0.0)
study.tell(trial, state=optuna.trial.TrialState.FAIL)
"""


def test_sqlite_hands_each_waiting_trial_to_one_process(tmp_path: Path) -> None:
    # Three processes popping enqueued trials at the same moment, as a sweep's or a confirm's workers do when they
    # start: each trial once (SQLite would let two read one as waiting and both run it: 6-8 of 60 were popped
    # twice so before the storage began its transactions IMMEDIATE)
    url, n = f"sqlite:///{tmp_path / 'race.db'}", 60
    study = optuna.create_study(study_name="s", storage=storage_for(url))
    for x in range(n):
        study.enqueue_trial({"x": x})
    start = time.time() + 8  # every process started and connected first
    procs = [
        subprocess.Popen([sys.executable, "-c", POPPER, url, str(start), str(n)], stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    popped = [int(x) for proc in procs for x in proc.communicate(timeout=120)[0].split()]
    assert all(proc.returncode == 0 for proc in procs)
    assert sorted(popped) == list(range(n))


@pytest.mark.slow
def test_sqlite_sweep_resumes_after_interrupt(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'sweeps.db'}"
    cmd = sweep_cmd(tmp_path, storage, "--ledger", str(tmp_path / "trials"), "--seeds", "1")  # two points
    # Started as a shell script's background job is (``sweep ... &``): with SIGINT ignored. It must stop anyway.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ignore_sigint)

    def mid_sweep() -> bool:  # the second point running, the first finished
        states = [t.state for t in _safe_trials(storage)]
        return TrialState.RUNNING in states and states.count(TrialState.COMPLETE) == 1

    wait_for(mid_sweep)
    proc.send_signal(signal.SIGINT)  # Ctrl-C mid-trial
    _, err = proc.communicate(timeout=60)
    # One line to end on (Optuna's own warning about the failed trial comes before it), status 130.
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == INTERRUPTED
    before = {t.number: t for t in trials_of(storage) if t.state == TrialState.COMPLETE}
    assert len(before) == 1

    result = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stderr
    trials = trials_of(storage)
    assert completes_per_point(trials) == {("0.9", 0): 1, ("0.99", 0): 1}
    for number, trial in before.items():  # finished runs were kept, not rerun
        assert trials[number].state == TrialState.COMPLETE and trials[number].value == trial.value
    assert "tiny: 2 of 2" in result.stdout
    dashboard_shows_readable_trials(storage, trials)

    # A fresh machine: the database is gone, the committed record is there. Nothing trains again.
    values = {(t.params["row"], t.params["seed"]): t.value for t in trials if t.state == TrialState.COMPLETE}
    runs = sorted((tmp_path / "sweeps" / "runs").rglob("final_eval.json"))
    (tmp_path / "sweeps.db").unlink()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert "tiny: 2 of 2" in again.stdout
    assert sorted((tmp_path / "sweeps" / "runs").rglob("final_eval.json")) == runs
    restored = [t for t in trials_of(storage) if t.state == TrialState.COMPLETE]
    assert {(t.params["row"], t.params["seed"]): t.value for t in restored} == values
    assert all(trial_curves(t)["rollout/episode_return"] for t in restored)

    # One point known only by its final return (as the runs recovered from a report): --rerun-recovered trains it
    # again, on a fresh storage, and the report shows the rerun and that it gave the same number.
    path = tmp_path / "trials" / f"{STUDY_PREFIX}tiny.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    (first,) = [r for r in records if r["state"] == "COMPLETE" and r["params"] == {"row": "0.9", "seed": 0}]
    first["user_attrs"] = {"recovered": "from a report", "final_return": round(first["value"], 1)}
    first["system_attrs"] = {}
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    plain = [
        *sweep_cmd(tmp_path, f"sqlite:///{tmp_path / 'plain.db'}", "--ledger", str(tmp_path / "trials")),
        "--seeds",
        "1",
    ]
    assert subprocess.run(plain, capture_output=True, timeout=120).returncode == 0  # restored: counts as done
    refused = subprocess.run([*plain, "--rerun-recovered"], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "holds recovered runs" in refused.stderr  # that storage already has it
    assert len(list((tmp_path / "sweeps" / "runs").rglob("final_eval.json"))) == len(runs)
    fresh = f"sqlite:///{tmp_path / 'fresh.db'}"
    rerun = subprocess.run(
        [*sweep_cmd(tmp_path, fresh, "--ledger", str(tmp_path / "trials"), "--seeds", "1"), "--rerun-recovered"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    assert len(list((tmp_path / "sweeps" / "runs").rglob("final_eval.json"))) == len(runs) + 1
    _, tables = load_tables(tmp_path / "experiments.yml")
    ledger.sync(fresh, tmp_path / "trials", [STUDY_PREFIX + "tiny"])  # as `report` does: the record merged first
    md = write_report(fresh, tmp_path / "docs", tables, ["tiny"]).read_text()
    assert "1 recovered runs were trained again: 1 gave the same final return" in md
    assert "known only by their final return" not in md  # the rerun, with its curves, replaced it


def ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class SignalsItself:
    """An object whose finaliser sends this process SIGINT: the handler then runs inside ``__del__``, where Python
    prints and drops the KeyboardInterrupt it raises (as inside SQLAlchemy's pool finalisers during a sweep)."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.1)  # the handler runs here, inside the finaliser


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the dropped interrupt, reported
def test_a_signal_whose_interrupt_was_dropped_still_stops_with_130(capsys: pytest.CaptureFixture[str]) -> None:
    later: list[str] = []

    def main() -> int:
        SignalsItself()  # collected at once: SIGINT lands in its finaliser and its KeyboardInterrupt is dropped
        later.append("went on")
        return 0

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert interruptible(main) == 130
    finally:
        RECEIVED.clear()
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    assert later == ["went on"]  # the interrupt was indeed dropped where it was raised
    assert capsys.readouterr().err.strip().splitlines() == [INTERRUPTED]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_stopping_the_parent_stops_two_workers_and_their_trainings(tmp_path: Path, sig: signal.Signals) -> None:
    """``kill`` (or ``kill -9``) of a two-worker sweep: each worker's running trial is marked failed (not left
    running for the heartbeat to notice), and no worker or training process is left behind. SIGTERM: the one
    line, status 143."""
    storage = f"sqlite:///{tmp_path / 'sweeps.db'}"
    proc = subprocess.Popen(
        [*sweep_cmd(tmp_path, storage, "-n", "20000"), "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(lambda: [t.state for t in _safe_trials(storage)].count(TrialState.RUNNING) == 2)
        wait_for(lambda: len(set(processes_under(tmp_path)) - {proc.pid}) == 4)  # two workers, two trainings
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        if sig == signal.SIGTERM:
            assert proc.returncode == 143, err
            assert err.strip().splitlines()[-1] == INTERRUPTED
        else:
            assert proc.returncode == -signal.SIGKILL
        wait_for(lambda: not processes_under(tmp_path), timeout=60)
        # Each worker marks its trial failed on its way out; on a slow CPU the database may show it a moment later.
        wait_for(lambda: [t.state.name for t in _safe_trials(storage)].count("RUNNING") == 0, timeout=60)
        assert sorted(t.state.name for t in trials_of(storage)) == ["FAIL", "FAIL", "WAITING", "WAITING"]
    finally:  # a failed assertion must not leave trainings running for the rest of the suite
        for pid in processes_under(tmp_path):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def processes_under(folder: Path) -> list[int]:
    """Pids of the processes whose command line names ``folder`` (a sweep's workers and trainings)."""
    pids = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if str(folder) in cmdline.read_bytes().decode(errors="replace"):
                pids.append(int(cmdline.parent.name))
        except OSError:
            continue
    return pids


def dashboard_shows_readable_trials(storage: str, trials: list[optuna.trial.FrozenTrial]) -> None:
    """optuna-dashboard's HTTP API serves the study: each trial's label, final return and per-episode returns,
    and no learning-curve blobs among the attributes it lists (they stay in the database for the report)."""
    port = free_port()
    dashboard = str(Path(sys.executable).parent / "optuna-dashboard")  # the command pip installed
    server = subprocess.Popen(
        [dashboard, storage, "--host", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        base = f"http://127.0.0.1:{port}/api/studies"
        wait_for(lambda: _get(base) is not None, timeout=60)
        (study,) = [s for s in _get(base)["study_summaries"] if s["study_name"] == STUDY_PREFIX + "tiny"]
        served = _get(f"{base}/{study['study_id']}?after=0")["trials"]
    finally:
        server.terminate()
        server.wait(timeout=30)
    complete = {t.number: t for t in trials if t.state == TrialState.COMPLETE}
    shown = {t["number"]: {a["key"]: a["value"] for a in t["user_attrs"]} for t in served if t["number"] in complete}
    assert set(shown) == set(complete)
    for number, attrs in shown.items():
        trial = complete[number]
        assert attrs["label"] == f"Tiny: gamma: {trial.params['row']}"
        assert float(attrs["final_return"]) == pytest.approx(trial.value, abs=0.05)
        assert len(json.loads(attrs["returns"])) == 2 and "curves" not in attrs
        assert sum(len(v) for v in attrs.values()) < 2000  # readable, not blobs
        assert trial.system_attrs["curves"]["rollout/episode_return"]  # the report's curves are still there


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str) -> dict | None:
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(url, timeout=5) as response:
            return json.loads(response.read())
    except (urllib.error.URLError, ConnectionError):
        return None


def test_report_numbers_equal_their_per_seed_values(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'r.db'}"
    study = optuna.create_study(study_name=STUDY_PREFIX + "t", storage=storage, direction="maximize")
    values = {"a": [100.0, 250.0, 175.0], "b": [-20.0, 40.0]}
    dist = {
        "row": optuna.distributions.CategoricalDistribution(["a", "b"]),
        "seed": optuna.distributions.CategoricalDistribution([0, 1, 2]),
    }
    for label, vals in values.items():
        for seed, v in enumerate(vals):
            curve = [[1000.0 * i, v * i / 3] for i in range(1, 4)]
            study.add_trial(
                create_trial(
                    params={"row": label, "seed": seed},
                    distributions=dist,
                    value=v,
                    user_attrs={"curves": {"rollout/episode_return": curve}},
                )
            )
    table = Table("t", "Test table", (Row("a", {}, 3873.0), Row("b", {}, None), Row("c", {}, 5.0)))
    md = write_report(storage, tmp_path, {"t": table}, ["t"]).read_text()
    summary = json.loads((tmp_path / "reproduction" / "summary.json").read_text())["t"]
    # By hand: a = 100, 250, 175: mean 175, s = 75, t(0.975, 2) = 4.3027 -> 4.3027 · 75 / √3 = 186.31;
    # b = -20, 40: mean 10, s = 42.426, t(0.975, 1) = 12.706 -> 12.706 · 42.426 / √2 = 381.19.
    for row, mean, ci in zip(summary[:2], (175.0, 10.0), (186.31, 381.19), strict=True):
        assert row["values"] == values[row["label"]]
        assert row["mean"] == pytest.approx(mean) and row["ci95"] == pytest.approx(ci, abs=0.01)
        assert f"| {row['label']} |" in md and f"{mean:,.0f} ± {ci:,.0f}" in md
    # IQM of three values is their mean (nothing is trimmed); no best configuration here, so no P(beats best).
    assert "| a | 3,873 | 175 ± 186 | 175 [" in md and "] | – | 100, 250, 175 | 3 | – |" in md
    assert "| c | 5 | not run | – | – | – | 0 | – |" in md
    assert (tmp_path / "reproduction" / "t.png").is_file()


def test_a_worker_moves_on_while_another_runs_a_tables_last_point() -> None:
    # The table's one point runs in another worker (asked, not told): with wait=False this worker returns at once,
    # to run other tables meanwhile; with wait=True it waits for that point (until it ends or goes stale).
    study = optuna.create_study()
    study.enqueue_trial({"row": "a", "seed": 0}, user_attrs={"enqueued": True})
    running = study.ask()

    def never(trial: optuna.Trial) -> float:
        raise AssertionError("nothing is waiting: nothing should run here")

    threads = {w: threading.Thread(target=work, args=(study, never, 0.01, w), daemon=True) for w in (False, True)}
    for thread in threads.values():
        thread.start()
    threads[False].join(timeout=5)
    assert not threads[False].is_alive()
    assert threads[True].is_alive()  # still waiting for the other worker's point
    study.tell(running, 1.0)
    threads[True].join(timeout=5)
    assert not threads[True].is_alive()


def test_an_override_is_one_line_that_reads_back_as_its_value() -> None:
    noise = {"type": "adaptive-gaussian", "sigma_max": 0.052461683612986525, "sigma_min": 0.0, "decay_period": 50000}
    item = override("noise", {**noise, "mean": 0.0})
    assert "\n" not in item and len(item) > 80  # PyYAML's default width would break a line this long
    key, value = item.split(":", 1)
    assert key == "noise" and yaml.safe_load(value) == {**noise, "mean": 0.0}


def test_trained_by_reads_one_version_per_start(tmp_path: Path) -> None:
    starts = tmp_path / "HalfCheetah-v5" / "starts.txt"
    starts.parent.mkdir()
    # an earlier version's start whose command held a newline, then two starts of one version and a resume
    starts.write_text("d44692c\tpython -m sb3_cheetah.train -params noise:{a: 1,\n  b: 2}\n1545a7d\tx\n1545a7d\tx\n")
    assert shipping.trained_by(tmp_path, "HalfCheetah-v5") == ["d44692c", "1545a7d"]


@pytest.mark.slow
def test_a_command_runs_its_own_points_and_puts_back_the_others(tmp_path: Path) -> None:
    # A stopped command (or another machine's, on a shared storage) left a point of another row waiting, first in
    # the queue: a command for row 0.9 alone trains its point and hands the other back, untrained and unrecorded.
    experiments = tmp_path / "experiments.yml"
    experiments.write_text(TINY)
    base, tables = load_tables(experiments)
    study = optuna.create_study(study_name=STUDY_PREFIX + "tiny", direction="maximize")
    for row in ("0.99", "0.9"):
        study.enqueue_trial({"row": row, "seed": 0}, user_attrs={"enqueued": True})
    ours = {("0.9", 0)}
    runs_folder, extra = tmp_path / "runs", ["learning_starts:900"]
    objective = Objective(tables["tiny"], [0], base, runs_folder, extra, 1100, 0, 2, points=ours)
    work(study, objective, poll=0.1, record=tmp_path / "trials", points=ours)
    states = point_states(study)
    assert states[("0.9", 0)] == [TrialState.COMPLETE]
    assert sorted(states[("0.99", 0)], key=str) == sorted([TrialState.PRUNED, TrialState.WAITING], key=str)
    runs = [p.relative_to(runs_folder).parts[:2] for p in runs_folder.rglob("final_eval.json")]
    assert runs == [("tiny", "0.9")]
    records = ledger.read(tmp_path / "trials" / f"{STUDY_PREFIX}tiny.jsonl")
    assert [(r["state"], r["params"]["row"]) for r in records] == [("COMPLETE", "0.9")]
