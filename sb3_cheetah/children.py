"""Runs of ``python -m sb3_cheetah.train`` as child processes, and what the study tools keep of them: the command,
the run folder, the final evaluation and the learning curves (as Optuna trial attributes), the Optuna storage
they are recorded in, and clean stops on signals. Shared by ``sweep``, ``tune`` and the study scripts."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import sqlalchemy
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback, fail_stale_trials

from sb3_cheetah import checkpoints, shipping
from sb3_cheetah import config as cfg
from sb3_cheetah.config import ConfigError
from sb3_cheetah.curves import read_scalars
from sb3_cheetah.experiments import override
from sb3_cheetah.private import quiet_interrupted_trials, set_trial_system_attr

# Heartbeats, stale-trial retries and fail_stale_trials are marked experimental by Optuna; we rely on them on purpose.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

ENV_ID = "HalfCheetah-v5"  # what every training command of the sweeps and searches runs
CURVE_TAGS = ("rollout/episode_return", "train/actor_loss", "train/critic_loss", "eval/mean_reward")


MAX_CURVE_POINTS = 200


RECEIVED: list[int] = []  # the signals :func:`interruptible`'s handler has seen, in the order they came


def storage_for(url: str, heartbeat: int = 10, grace: int = 60) -> RDBStorage:
    """The Optuna storage at ``url``, connected.

    :raises ConfigError: naming the URL, when it is not a database URL or its database cannot be reached
    """
    sqlite = url.startswith("sqlite")
    try:
        storage = RDBStorage(
            url,
            heartbeat_interval=heartbeat,
            grace_period=grace,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=3),
            # SQLite: a process waits this long for another's write lock (a merge of the record takes seconds)
            engine_kwargs={"pool_pre_ping": True, **({"connect_args": {"timeout": 120}} if sqlite else {})},
        )
    except Exception as error:  # SQLAlchemy's: a bad URL, a missing driver or folder, a server that does not answer
        reason = (str(error).splitlines() or [""])[0][:160]
        raise ConfigError(
            f"storage={url!r} is invalid: not a database Optuna can open ({type(error).__name__}: {reason}); e.g. "
            "sqlite:///sweeps/sweeps.db or postgresql+psycopg2://user:pw@host/db"
        ) from None
    if sqlite:
        serialize(storage.engine)
    return storage


def serialize(engine: sqlalchemy.engine.Engine) -> None:
    """Make every transaction on a SQLite engine take the database's write lock at its start (``BEGIN
    IMMEDIATE``). SQLite takes it only at a transaction's first write, and ignores the ``SELECT ... FOR UPDATE``
    with which Optuna hands out a waiting trial, so two workers could both read a trial as waiting and both mark
    it running: two trainings of one point in one folder. PostgreSQL locks the row and needs none of this."""

    @sqlalchemy.event.listens_for(engine, "connect")
    def _connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # the driver begins no transaction of its own: _begin does

    @sqlalchemy.event.listens_for(engine, "begin")
    def _begin(connection: sqlalchemy.engine.Connection) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    engine.dispose()  # the connections opened before the listeners: new ones get them


def open_storage(args: argparse.Namespace) -> tuple[Path, str, RDBStorage]:
    """Check ``-params``, make the output folder and open the study storage (SQLite in it by default).

    :raises ConfigError: for a bad ``-params`` item or storage (before anything is created)
    """
    for item in args.hyperparams:
        cfg.parse_override(item)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    quiet_interrupted_trials()  # a Ctrl-C ends with one line a trial, not a traceback each
    out = Path(args.out)
    given = storage_for(args.storage, args.heartbeat, args.grace) if args.storage else None  # before any folder
    out.mkdir(parents=True, exist_ok=True)
    url = args.storage or f"sqlite:///{out / 'sweeps.db'}"
    return out, url, given or storage_for(url, args.heartbeat, args.grace)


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
    set_trial_system_attr(trial, key, curves)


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


CHECKPOINT_WAIT = 120.0
"""Seconds an interrupted training gets to write its checkpoint (model and buffer) before it is killed."""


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
        try:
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
        except KeyboardInterrupt:
            # The training stops as a run started by hand does on Ctrl-C: with a checkpoint of the step it came
            # at, from which a trial run again goes on (tune's earlier_run). Then this process stops.
            child.send_signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.wait(timeout=CHECKPOINT_WAIT)
            if child.poll() is None:
                child.kill()
                child.wait()
            raise
        if child.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"training failed ({child.returncode}): {err.read().strip()[-500:]}")
    (run,) = folder.glob(f"ddpg/{ENV_ID}_*")
    return run, json.loads((run / "final_eval.json").read_text())


def earlier_run(folders: Iterable[Path], cmd: list[str], folder: Path, finished: bool = True) -> Path | None:
    """The run of the same training that an interrupted attempt left in one of ``folders``, where it can go on:
    stopped with a checkpoint (a signal's) or after its training, or (``finished``) finished. The same training:
    its first command is ``cmd`` (whose ``-f`` folder is ``folder``) with that attempt's folder in its place.
    None: none."""
    wanted = shipping.command_line(cmd)
    for other in folders:
        runs = sorted(other.glob(f"ddpg/{ENV_ID}_*"))
        first = shipping.first_command(runs[0], ENV_ID) if len(runs) == 1 else None
        if first is None or first.replace(f" -f {other} ", f" -f {folder} ") != wanted:
            continue
        run = runs[0]
        if (run / "final_eval.json").is_file():
            if finished:
                return run
        elif checkpoints.checkpoint_steps(run) or (run / f"{ENV_ID}.zip").is_file():
            return run
    return None


def train_or_go_on(
    cmd: list[str],
    folder: Path,
    earlier: Iterable[Path],
    on_eval: Callable[[int, float], bool] | None = None,
    study: optuna.Study | None = None,
    finished: bool = True,
) -> tuple[Path, dict[str, Any]]:
    """:func:`train_run` of ``cmd`` in ``folder``, unless an interrupted attempt at the same training left its run
    in one of the ``earlier`` folders (:func:`earlier_run`): then that run, resumed from where it stopped (``python
    -m sb3_cheetah.train --resume``), or (``finished``: a search trial's seeds) as it finished, so a trial run
    again trains nothing twice. A sweep's point runs once per trial: a finished run of it is another trial's
    (``--rerun-recovered`` trains it again on purpose), so a sweep passes ``finished=False``."""
    run = earlier_run(earlier, cmd, folder, finished)
    if run is None:
        return train_run(cmd, folder, on_eval=on_eval, study=study)
    if not (run / "final_eval.json").is_file():
        resume = [sys.executable, "-m", "sb3_cheetah.train", "--resume", str(run)]
        return train_run(resume, run.parent.parent, on_eval=on_eval, study=study)
    if on_eval is not None and any(on_eval(step, value) for step, value in periodic_evaluations(run.parent.parent)):
        raise optuna.TrialPruned("below the median (a run finished before an interrupt)")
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


def interruptible(main: Callable[[], int]) -> int:
    """Run a sweep or search command; on Ctrl-C (SIGINT) or SIGTERM, one line instead of a traceback and exit
    status 128 + the signal's number (130, 143). Nothing is lost: each finished run is in the database and the
    record as it lands, the training that was going on stops with a checkpoint of its step (:func:`train_run`),
    and the interrupted trial is marked failed and runs again when the same command goes on (a sampled search
    trial is sampled anew; an enqueued point of ``tune`` goes on from its attempt's runs).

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
