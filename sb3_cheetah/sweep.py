"""``python -m sb3_cheetah.sweep``: rerun the paper's tables over seeds, on one machine or many, through Optuna.

Each table of ``hyperparams/experiments.yml`` is one Optuna study whose grid, ``row × seed``, is an
:class:`optuna.samplers.GridSampler` search space; each grid point is one trial, which trains through
``python -m sb3_cheetah.train`` in a child process and records the final deterministic return (10 episodes),
its learning curves and its run folder as trial attributes.

Exactly-once: the process that creates a study enqueues every grid point once; workers only pop enqueued
trials, which the storage hands out atomically. A worker that dies mid-trial stops its heartbeat; after the
grace period another worker (checking every ``poll`` seconds, also while its own trial trains) or the next
``sweep`` command marks that trial failed and Optuna's :class:`~optuna.storages.RetryHeartbeatStaleTrialCallback`
enqueues it again, up to three times per point. Points left failed by an
interrupt (Ctrl-C) are re-enqueued when ``sweep`` starts again, so a finished row × seed is never rerun and an
interrupted one is. Any machine that runs the same command with the same ``--storage`` (e.g. a PostgreSQL URL)
joins the sweep. Finished points are also recorded in the committed ``docs/trials/`` (:mod:`sb3_cheetah.ledger`),
so a sweep on a fresh machine, with an empty database, trains only what is not recorded there.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback, fail_stale_trials
from optuna.trial import TrialState

from sb3_cheetah import config as cfg
from sb3_cheetah import ledger, shipping
from sb3_cheetah.config import HYPERPARAMS_DIR, ConfigError
from sb3_cheetah.curves import read_scalars
from sb3_cheetah.errors import fail

EXPERIMENTS_FILE = HYPERPARAMS_DIR / "experiments.yml"
STUDY_PREFIX = "sb3_cheetah-"
BEST = "best"  # the table of the paper's best configuration (experiments.yml), whose runs other tables share
# Environment steps per second of one run, two runs with one torch thread each on a 2-core machine, random steps
# and evaluations included (docs/benchmarks.md): what --plan's CPU-hours assume unless --rate says otherwise.
PLAN_STEPS_PER_S = 250.0
# Heartbeats, stale-trial retries and fail_stale_trials are marked experimental by Optuna; we rely on them on purpose.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
CURVE_TAGS = ("rollout/episode_return", "train/actor_loss", "train/critic_loss", "eval/mean_reward")
MAX_CURVE_POINTS = 200
RECEIVED: list[int] = []  # the signals :func:`interruptible`'s handler has seen, in the order they came


@dataclass(frozen=True)
class Row:
    """One row of a paper table: a label, the settings it changes, and the paper's reported reward."""

    label: str
    params: dict[str, Any]
    paper: float | None


@dataclass(frozen=True)
class Table:
    name: str
    title: str
    rows: tuple[Row, ...]

    def row(self, label: str) -> Row:
        return next(r for r in self.rows if r.label == label)


def load_tables(path: Path = EXPERIMENTS_FILE) -> tuple[str, dict[str, Table]]:
    """The base entry and the tables of an experiments file (plain YAML, no code).

    :raises ConfigError: naming the file, when it is missing, unreadable or not of that shape
    """
    data = cfg.read_yaml(path, "experiments", "a YAML file with base and tables")
    try:
        tables = {}
        for name, spec in data["tables"].items():
            rows = tuple(Row(str(r["label"]), r.get("params", {}), r.get("paper")) for r in spec["rows"])
            tables[name] = Table(name, spec["title"], rows)
        return str(data["base"]), tables
    except (KeyError, TypeError, AttributeError) as error:
        raise ConfigError(
            f"experiments={str(path)!r} is invalid: needs base and tables of titled rows with labels ({error!r})"
        ) from None


def effective(base: str, params: dict[str, Any]) -> dict[str, Any]:
    """The resolved configuration of a row: the base entry of ``ddpg.yml`` changed by the row's settings."""
    return cfg.resolve(cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), base, cfg.DEFAULT_FILE), params)


def shared_rows(base: str, tables: dict[str, Table]) -> dict[str, str]:
    """Table name → the label of its row that is the base configuration itself (the paper's best).

    Those rows are one setting: they are run once, in the ``best`` table's study (with more seeds), and every
    table shows those runs, instead of each table running its own copy.
    """
    target = effective(base, {})
    return {
        name: row.label
        for name, table in tables.items()
        for row in table.rows
        if name != BEST and effective(base, row.params) == target
    }


def storage_for(url: str, heartbeat: int = 10, grace: int = 60) -> RDBStorage:
    """The Optuna storage at ``url``, connected.

    :raises ConfigError: naming the URL, when it is not a database URL or its database cannot be reached
    """
    try:
        return RDBStorage(
            url,
            heartbeat_interval=heartbeat,
            grace_period=grace,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=3),
            engine_kwargs={"pool_pre_ping": True},
        )
    except Exception as error:  # SQLAlchemy's: a bad URL, a missing driver or folder, a server that does not answer
        reason = (str(error).splitlines() or [""])[0][:160]
        raise ConfigError(
            f"storage={url!r} is invalid: not a database Optuna can open ({type(error).__name__}: {reason}); e.g. "
            "sqlite:///sweeps/sweeps.db or postgresql+psycopg2://user:pw@host/db"
        ) from None


def grid(table: Table, seeds: list[int]) -> dict[str, list[Any]]:
    return {"row": [r.label for r in table.rows], "seed": seeds}


def study_name(table: str, round_name: str | None = None) -> str:
    """The Optuna study (and ledger file) of a table: ``sb3_cheetah-<table>``, or ``sb3_cheetah-<round>-<table>``
    for a round of runs kept apart from the first sweep (``--round``, e.g. the verdicts' sequential seeds)."""
    return STUDY_PREFIX + (f"{round_name}-{table}" if round_name else table)


def open_study(
    storage: RDBStorage, table: Table, seeds: list[int], rows: list[str] | None = None, name: str | None = None
) -> optuna.Study:
    """Create the table's study and enqueue every grid point once, or load it and enqueue what is missing.

    Missing: a point with no trial at all (``--seeds`` grew, or ``rows`` named more rows), or whose trials all
    failed (an interrupt). ``rows`` limits the enqueued rows (the grid itself is always the whole table, so later
    sweeps of other rows share the study). Run by one process per ``sweep`` command, before its workers start.
    """
    space = grid(table, seeds)
    sampler = optuna.samplers.GridSampler(space, seed=0)
    name = name or study_name(table.name)
    try:
        study = optuna.create_study(study_name=name, storage=storage, sampler=sampler, direction="maximize")
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=name, storage=storage, sampler=sampler)
    fail_stale_trials(study)
    by_point: dict[tuple[str, int], set[TrialState]] = {}
    for trial in study.get_trials(deepcopy=False):
        params = trial.system_attrs.get("fixed_params", trial.params)
        if "row" in params:
            by_point.setdefault((params["row"], params["seed"]), set()).add(trial.state)
    live = {TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING}
    for row in space["row"] if rows is None else rows:
        for seed in space["seed"]:
            if not by_point.get((row, seed), set()) & live:
                study.enqueue_trial({"row": row, "seed": seed}, user_attrs={"enqueued": True})
    return study


def point_states(study: optuna.Study) -> dict[tuple[str, int], list[TrialState]]:
    out: dict[tuple[str, int], list[TrialState]] = {}
    for trial in study.get_trials(deepcopy=False):
        params = trial.system_attrs.get("fixed_params", trial.params)
        if "row" in params:
            out.setdefault((params["row"], params["seed"]), []).append(trial.state)
    return out


def die_with_parent(signum: int = signal.SIGKILL) -> None:
    """In a child process: get ``signum`` when the parent dies, so no orphan keeps training (Linux)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6").prctl(1, signum)  # PR_SET_PDEATHSIG


def stop_with_parent() -> None:
    """In a worker: its own session (a Ctrl-C at the terminal reaches the parent only, which passes it on), and
    SIGTERM when the parent dies however it dies (a closed terminal's SIGHUP, SIGKILL), so the worker still marks
    its running trial failed and ends its training."""
    os.setsid()
    die_with_parent(signal.SIGTERM)


def store_curves(trial: optuna.Trial, key: str, curves: dict[str, list[list[float]]]) -> None:
    """Keep a run's learning curves with its trial, in the database but out of the user attributes that
    optuna-dashboard lists (they are thousands of numbers): in the trial's system attributes."""
    trial.study._storage.set_trial_system_attr(trial._trial_id, key, curves)


def trial_curves(trial: optuna.trial.FrozenTrial, key: str = "curves") -> dict[str, list[list[float]]]:
    """The curves :func:`store_curves` kept (or, from older studies, a user attribute)."""
    return trial.system_attrs.get(key) or trial.user_attrs.get(key) or {}


def read_curves(run: Path) -> dict[str, list[list[float]]]:
    """Learning curves of a run from its TensorBoard events, thinned to at most ``MAX_CURVE_POINTS`` each."""
    curves: dict[str, list[list[float]]] = {}
    for tag, points in read_scalars(run, CURVE_TAGS).items():
        stride = max(1, len(points) // MAX_CURVE_POINTS)
        curves[tag] = [[float(step), float(value)] for step, value in points[::stride]]
    return curves


def override(key: str, value: Any) -> str:
    """One ``-params`` item for a setting (the value as inline YAML)."""
    # One line, however long: the argument is also written into logs a line per command.
    flow = yaml.safe_dump(value, default_flow_style=True, width=float("inf"))
    return f"{key}:{flow.strip().removesuffix('...').strip()}"


def train_command(
    entry: str,
    params: dict[str, Any],
    seed: int,
    folder: Path,
    extra: list[str],
    n_timesteps: int,
    eval_freq: int,
    final_eval_episodes: int = 10,
) -> list[str]:
    """The ``python -m sb3_cheetah.train`` command of one run: ``entry`` changed by ``params`` (after ``extra``)."""
    items = [override(k, v) for k, v in params.items() if not (n_timesteps > 0 and k == "n_timesteps")]
    cmd = [sys.executable, "-m", "sb3_cheetah.train", *shlex.split("--algo ddpg --env HalfCheetah-v5 --entry"), entry]
    cmd += ["-f", str(folder), "--seed", str(seed), "--verbose", "0", "--eval-freq", str(eval_freq)]
    cmd += ["--final-eval-episodes", str(final_eval_episodes)]
    if n_timesteps > 0:
        cmd += ["-n", str(n_timesteps)]
    if extra or items:
        cmd += ["-params", *extra, *items]
    return cmd


def train_run(
    cmd: list[str],
    folder: Path,
    on_eval: Callable[[int, float], bool] | None = None,
    poll: float = 5.0,
    study: optuna.Study | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Run one training command in a child process; its run folder and ``final_eval.json``.

    :param on_eval: called with (step, mean return) of each new periodic evaluation while the child trains (read
        from its ``evaluations.npz``); returning True stops the child and raises :class:`optuna.TrialPruned`
    :param study: while the child trains, the trials of other workers whose heartbeat stopped for longer than
        the grace period are failed (and so enqueued again) every ``poll`` seconds, not only between trials
    :raises RuntimeError: when training fails (the trial is then marked failed, with the error's tail)
    """
    with tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, text=True, preexec_fn=die_with_parent)
        seen = 0
        while child.poll() is None:
            time.sleep(poll)
            stop_if_signalled()
            if study is not None:
                fail_stale_trials(study)
            if on_eval is None:
                continue
            for step, value in periodic_evaluations(folder)[seen:]:
                seen += 1
                if on_eval(step, value):
                    child.kill()
                    child.wait()
                    raise optuna.TrialPruned(f"stopped at step {step} (evaluation {value:.0f})")
        if child.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"training failed ({child.returncode}): {err.read().strip()[-500:]}")
    (run,) = folder.glob("ddpg/HalfCheetah-v5_*")
    return run, json.loads((run / "final_eval.json").read_text())


def train_each(seeds: list[int], workers: int, job: Callable[[int], tuple[list[str], Path] | None], label: str) -> int:
    """Run ``job(seed)``'s training command (in its folder) for each seed, ``workers`` at a time; a seed whose job
    is None has nothing left to do. Prints each final return; returns the number of seeds that failed."""

    def one(seed: int) -> bool:
        todo = job(seed)
        if todo is None:
            return True
        cmd, folder = todo
        try:
            _, final = train_run(cmd, folder)
        except RuntimeError as error:
            print(f"{label} seed {seed}: {error}")
            return False
        print(f"{label} seed {seed}: final return {final['mean_return']:.1f} ({final['wall_time_s']:.0f} s)")
        return True

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return sum(not ok for ok in pool.map(one, seeds))


def fresh_folder(folder: Path) -> Path:
    """``folder``, or ``folder-2``, ``-3``, ... when it exists: trial numbers repeat in a storage restored from the
    record (a new database numbers its trials anew), and a run must not land beside another's."""
    k = 1
    found = folder
    while found.exists():
        k += 1
        found = folder.with_name(f"{folder.name}-{k}")
    return found


def periodic_evaluations(folder: Path) -> list[tuple[int, float]]:
    """(step, mean return) of the periodic evaluations a training run under ``folder`` has written so far."""
    for npz in folder.glob("ddpg/HalfCheetah-v5_*/evaluations.npz"):
        with contextlib.suppress(OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile), np.load(npz) as data:
            return [(int(t), float(np.mean(r))) for t, r in zip(data["timesteps"], data["results"], strict=True)]
    return []


class Objective:
    """Train one row × seed through the training CLI and return its final mean return.

    :param table: the table
    :param seeds: the seeds of each row (the grid's seed axis)
    :param base: the entry of ``ddpg.yml`` every row starts from
    :param out: folder for run folders
    :param extra: ``-params`` items applied to every row first (e.g. a smaller budget for a smoke sweep)
    :param n_timesteps: overrides every row's total steps when > 0
    :param eval_freq: evaluation frequency passed to the training CLI
    :param final_eval_episodes: episodes of each run's final evaluation (the study's records: 10)
    """

    def __init__(
        self,
        table: Table,
        seeds: list[int],
        base: str,
        out: Path,
        extra: list[str],
        n_timesteps: int,
        eval_freq: int,
        final_eval_episodes: int = 10,
        in_round: bool = False,
    ) -> None:
        self.table, self.seeds, self.base, self.out = table, seeds, base, out
        self.in_round = in_round
        self.extra, self.n_timesteps, self.eval_freq = extra, n_timesteps, eval_freq
        self.final_eval_episodes = final_eval_episodes

    def command(self, row: Row, seed: int, folder: Path) -> list[str]:
        n, freq, episodes = self.n_timesteps, self.eval_freq, self.final_eval_episodes
        return train_command(self.base, row.params, seed, folder, self.extra, n, freq, episodes)

    def __call__(self, trial: optuna.Trial) -> float:
        if not trial.user_attrs.get("enqueued"):
            # Only enqueued points run: a grid point drawn by the sampler could duplicate a running one.
            raise optuna.TrialPruned("not an enqueued grid point")
        label = trial.suggest_categorical("row", [r.label for r in self.table.rows])
        # A round adds seeds in batches: its seed axis is any integer (a categorical's choices cannot grow).
        seed = (
            trial.suggest_int("seed", 0, 2**31 - 1) if self.in_round else trial.suggest_categorical("seed", self.seeds)
        )
        row = self.table.row(str(label))
        slug = "".join(c if c.isalnum() or c in "-." else "_" for c in row.label)
        folder = fresh_folder(self.out / self.table.name / slug / f"seed_{seed}" / f"trial_{trial.number}")
        cmd = self.command(row, int(seed), folder)
        trial.set_user_attr("command", shipping.command_line(cmd))
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("code", shipping.code_version())
        run, final = train_run(cmd, folder, study=trial.study)
        trial.set_user_attr("cpu", shipping.cpu_of(run, run.name.rsplit("_", 1)[0]))  # the kinds that trained it
        trial.set_user_attr("label", f"{self.table.title}: {row.label}")
        trial.set_user_attr("final_return", round(float(final["mean_return"]), 1))
        trial.set_user_attr("returns", [round(r, 1) for r in final["returns"]])  # the 10 final episodes
        trial.set_user_attr("steps_per_s", round(final["steps_per_s"], 1))
        trial.set_user_attr("run", str(run))
        store_curves(trial, "curves", read_curves(run))
        return float(final["mean_return"])


def work(study: optuna.Study, objective: Objective, poll: float, wait: bool = True, record: Path | None = None) -> None:
    """Run enqueued points of ``study`` until every point has completed, or none is left to run.

    :param wait: when the only points left are running in other workers, wait for them to finish or go stale
        (a stale one is enqueued again and run here); False: return, so that this worker can go on to another
        table meanwhile
    :param record: the ledger folder each finished point is saved to as it lands (None: none)
    """
    while True:
        stop_if_signalled()
        fail_stale_trials(study)  # a dead worker's trial: failed, then re-enqueued by the retry callback
        states = point_states(study)
        pending = [s for s in states.values() if TrialState.COMPLETE not in s]
        if not pending:
            return
        if not any(TrialState.WAITING in s for s in pending):
            if not wait or not any(TrialState.RUNNING in s for s in pending):
                return  # what is left failed (its error is in the trial); the next sweep command retries it
            time.sleep(poll)  # the rest are running elsewhere: wait for them to finish or go stale
            continue
        study.optimize(objective, n_trials=1, catch=(RuntimeError,))
        if record is not None:
            ledger.save(study, record)


def interruptible(main: Callable[[], int]) -> int:
    """Run a sweep or search command; on Ctrl-C (SIGINT) or SIGTERM, one line instead of a traceback and exit
    status 128 + the signal's number (130, 143). Nothing is lost: each finished run is in the database and the
    record as it lands, and the interrupted one is marked failed and runs again when the same command goes on (a
    sampled search trial is sampled anew).

    Both signals are handled even where the command started with them ignored: a shell starts a background job
    (``sweep ... &`` in a script) with SIGINT ignored, and ``kill -INT`` must still stop it as Ctrl-C does."""

    def stop(signum: int, frame: object) -> None:
        RECEIVED.append(signum)
        raise KeyboardInterrupt

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)
    try:
        status = main()
        stop_if_signalled()  # the handler's KeyboardInterrupt was swallowed and ``main`` went on to its end
        return status
    except KeyboardInterrupt:
        print("interrupted: the finished runs are recorded; the same command goes on from them", file=sys.stderr)
        return 128 + (RECEIVED[0] if RECEIVED else signal.SIGINT)


def stop_if_signalled() -> None:
    """Raise KeyboardInterrupt when :func:`interruptible`'s handler has seen a signal. Called where a sweep waits
    (between trials, while a child trains): the handler's own KeyboardInterrupt can land inside a finaliser or a
    weakref callback (SQLAlchemy's connection pool has both), where Python prints and drops it, and the sweep would
    otherwise go on to its end and exit 0."""
    if RECEIVED:
        raise KeyboardInterrupt


def run_workers(cmds: list[list[str]]) -> int:
    """Run worker commands side by side until all end; their highest exit status. A signal this process stops on
    is passed on to every worker once (:func:`stop_with_parent`: a worker interrupted twice could be stopped while
    it marks its trial failed), then it waits for them."""
    procs = [subprocess.Popen(cmd, preexec_fn=stop_with_parent) for cmd in cmds]
    try:
        return max(p.wait() for p in procs)
    except KeyboardInterrupt:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in procs:
            proc.wait()
        raise


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.sweep", description=__doc__.split("\n")[0])
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--table", action="append", help="a table of experiments.yml (repeatable)")
    which.add_argument("--tables", choices=["all"], help="every table")
    p.add_argument("--seeds", type=int, default=3, help="seeds per row (first-seed .. first-seed + N-1)")
    p.add_argument("--first-seed", type=int, default=0, help="the first seed of each row (with --round)")
    p.add_argument(
        "--round",
        default=None,
        help="run the rows in studies of their own, sb3_cheetah-<ROUND>-<table> (a later round of seeds, e.g. the "
        "verdicts' sequential plan); seeds can be added to a round batch by batch",
    )
    p.add_argument("--best-seeds", type=int, default=5, help="seeds of the paper's best configuration (shared rows)")
    p.add_argument("--plan", action="store_true", help="print the runs and their cost, start nothing")
    p.add_argument("--rate", type=float, default=PLAN_STEPS_PER_S, help="steps/s of one run, for --plan")
    p.add_argument("--rows", nargs="+", default=None, help="run only these rows (labels) of a single table")
    p.add_argument("--workers", type=int, default=1, help="local worker processes")
    p.add_argument("--storage", default=None, help="Optuna storage URL (default: sqlite:///<out>/sweeps.db)")
    p.add_argument("--out", default="sweeps", help="folder for run folders and the default SQLite file")
    p.add_argument("--experiments", default=str(EXPERIMENTS_FILE), help="experiments YAML")
    p.add_argument(
        "--ledger",
        default=None,
        help="folder of the committed record of finished runs (default: docs/trials of this checkout for the "
        "project's own experiments file, none for another file)",
    )
    p.add_argument(
        "--rerun-recovered",
        action="store_true",
        help="train again the recorded runs known only by their final return (the report then shows the rerun, "
        "with its curves, and whether it gave the same number)",
    )
    p.add_argument("-n", "--n-timesteps", type=int, default=-1, help="override every row's total steps")
    p.add_argument("-params", "--hyperparams", nargs="+", default=[], help="key:value applied to every row first")
    p.add_argument("--eval-freq", type=int, default=5000)
    p.add_argument("--final-eval-episodes", type=int, default=10, help="episodes of each run's final evaluation")
    p.add_argument("--heartbeat", type=int, default=10, help="seconds between a running trial's heartbeats")
    p.add_argument("--grace", type=int, default=60, help="seconds without heartbeat before a trial counts as dead")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # a child of --workers
    return p


def open_storage(args: argparse.Namespace) -> tuple[Path, str, RDBStorage]:
    """Check ``-params``, make the output folder and open the study storage (SQLite in it by default).

    :raises ConfigError: for a bad ``-params`` item or storage (before anything is created)
    """
    for item in args.hyperparams:
        cfg.parse_override(item)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out = Path(args.out)
    given = storage_for(args.storage, args.heartbeat, args.grace) if args.storage else None  # before any folder
    out.mkdir(parents=True, exist_ok=True)
    url = args.storage or f"sqlite:///{out / 'sweeps.db'}"
    return out, url, given or storage_for(url, args.heartbeat, args.grace)


Work = list[tuple[str, list[str], list[int]]]  # (table, rows to run, seeds)


def holds_recovered(storage: RDBStorage, name: str) -> bool:
    """Whether a study already holds recovered runs (then they count as done: a rerun needs a fresh storage)."""
    try:
        trials = optuna.load_study(study_name=name, storage=storage).get_trials(deepcopy=False)
    except KeyError:
        return False
    return any("recovered" in t.user_attrs for t in trials)


def ledger_folder(args: argparse.Namespace) -> Path | None:
    """Where finished runs are recorded: ``--ledger``, else the checkout's own record for its own experiments."""
    if args.ledger:
        return Path(args.ledger)
    return ledger.LEDGER_DIR if Path(args.experiments).resolve() == EXPERIMENTS_FILE.resolve() else None


def plan(base: str, tables: dict[str, Table], work_list: Work, args: argparse.Namespace) -> str:
    """The runs a sweep command makes (after sharing the best configuration) and what they cost."""
    lines = ["| table | rows | seeds | runs | environment steps |", "|---|---|---|---|---|"]
    runs = steps = 0
    for name, rows, seed_list in work_list:
        row_steps = (effective(base, tables[name].row(r).params)["n_timesteps"] for r in rows)
        budgets = [args.n_timesteps if args.n_timesteps > 0 else n for n in row_steps]
        seeds = len(seed_list)
        runs, steps = runs + seeds * len(rows), steps + seeds * sum(budgets)
        lines.append(f"| {name} | {len(rows)} | {seeds} | {seeds * len(rows)} | {seeds * sum(budgets):,} |")
    hours = steps / args.rate / 3600
    lines += [
        "",
        f"{runs} runs, {steps:,} environment steps: about {hours:.1f} CPU-hours at {args.rate:.0f} steps/s per run "
        f"(one torch thread each). On one 2-core machine with --workers 2: about {hours / 2:.1f} hours. Split "
        "over machines by running the same command with the same PostgreSQL --storage on each "
        f"(M machines × W workers: about {hours:.1f} / (M·W) hours).",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        base, tables = load_tables(Path(args.experiments))
    except ConfigError as error:
        return fail(str(error))
    names = list(tables) if args.tables == "all" else args.table
    for key in ("seeds", "best_seeds", "workers", "heartbeat", "grace", "final_eval_episodes"):
        if getattr(args, key) < 1:
            return fail(f"{key}={getattr(args, key)} is invalid: an integer >= 1")
    if args.n_timesteps == 0 or args.n_timesteps < -1:
        return fail(f"n_timesteps={args.n_timesteps} is invalid: an integer >= 1 (or -1: each row's own)")
    if not args.rate > 0:
        return fail(f"rate={args.rate} is invalid: steps per second of one run, > 0")
    if args.first_seed < 0 or (args.first_seed and not args.round):
        return fail(f"first-seed={args.first_seed} is invalid: an integer >= 0, with --round")
    if args.round is not None and not args.round.replace("_", "").isalnum():
        return fail(f"round={args.round!r} is invalid: letters, digits and _")
    seeds_of = lambda n: list(range(args.first_seed, args.first_seed + n))  # noqa: E731
    unknown = [n for n in names if n not in tables]
    if unknown:
        return fail(f"table={unknown[0]!r} is invalid: one of {', '.join(tables)}")
    if args.rows is not None:
        labels = [r.label for r in tables[names[0]].rows]
        bad = [r for r in args.rows if r not in labels]
        if len(names) != 1 or bad:
            what = f"rows={bad[0]!r}" if bad else f"rows={args.rows!r}"
            return fail(f"{what} is invalid: rows of one table, one of {', '.join(map(repr, labels))}")
    try:  # without a best table in the file, every row runs in its own table
        shared = shared_rows(base, tables) if BEST in tables else {}
    except ConfigError as error:
        return fail(str(error))
    # (table, rows to run, seeds): a table's row that is the best configuration runs in the best table instead.
    work_list: Work = []
    for name in names:
        rows = args.rows if args.rows is not None else [r.label for r in tables[name].rows]
        if (name == BEST or shared.get(name) in rows) and BEST not in [w[0] for w in work_list]:
            work_list.insert(
                0, (BEST, [r.label for r in tables[BEST].rows], seeds_of(max(args.seeds, args.best_seeds)))
            )
        if name != BEST:
            work_list.append((name, [r for r in rows if r != shared.get(name)], seeds_of(args.seeds)))
    if args.plan:
        print(plan(base, tables, work_list, args))
        return 0
    try:
        out, url, storage = open_storage(args)
    except ConfigError as error:
        return fail(str(error))

    record = ledger_folder(args)
    if not args.worker:
        for name, rows, seeds in work_list:  # create or repair once, before any worker starts
            if record is not None:  # what is recorded is done: it does not train again
                if args.rerun_recovered and holds_recovered(storage, study_name(name, args.round)):
                    return fail(
                        f"storage={url!r} is invalid with --rerun-recovered: it holds recovered runs of {name} "
                        "(they count as done there); a fresh --storage"
                    )
                keep = (lambda r: not ledger.recovered(r)) if args.rerun_recovered else None
                ledger.sync(storage, record, [study_name(name, args.round)], keep)
            open_study(storage, tables[name], seeds, rows, study_name(name, args.round))
    if args.workers > 1 and not args.worker:
        child = [a for a in (argv if argv is not None else sys.argv[1:]) if a != "--worker"]
        cmd = [sys.executable, "-m", "sb3_cheetah.sweep", *child, "--workers", "1", "--worker"]
        return run_workers([cmd] * args.workers)
    status = 0
    studies = []
    for name, _, seeds in work_list:
        table = tables[name]
        sampler = optuna.samplers.GridSampler(grid(table, seeds), seed=0)
        study = optuna.load_study(study_name=study_name(name, args.round), storage=storage, sampler=sampler)
        objective = Objective(
            table,
            seeds,
            base,
            out / "runs" / args.round if args.round else out / "runs",
            args.hyperparams,
            args.n_timesteps,
            args.eval_freq,
            args.final_eval_episodes,
            in_round=args.round is not None,
        )
        studies.append((name, study, objective))
    # First every table's waiting points (a worker does not idle while another finishes a table's last run),
    # then, table by table, wait for what runs elsewhere: a dead worker's point comes back and runs here.
    for _, study, objective in studies:
        work(study, objective, poll=min(args.heartbeat, 5), wait=False, record=record)
    for name, study, objective in studies:
        work(study, objective, poll=min(args.heartbeat, 5), record=record)
        states = point_states(study)
        done = sum(TrialState.COMPLETE in s for s in states.values())
        print(f"{name}: {done} of {len(states)} row x seed runs complete ({url})")
        if done < len(states):
            status = 1
    return status


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(interruptible(main))
