"""``python -m sb3_cheetah.sweep``: rerun the paper's tables over seeds, on one machine or many, through Optuna.

Each table of ``hyperparams/experiments.yml`` is one Optuna study whose grid, ``row × seed``, is an
:class:`optuna.samplers.GridSampler` search space; each grid point is one trial, which trains through
``python -m sb3_cheetah.train`` in a child process and records the final deterministic return (10 episodes),
its learning curves and its run folder as trial attributes.

Exactly-once: the process that creates a study enqueues every grid point once; workers only pop enqueued trials,
which the storage hands out atomically (PostgreSQL locks the trial's row; on SQLite every transaction takes the
database's write lock first: :func:`~sb3_cheetah.children.serialize`). A worker that dies mid-trial stops its
heartbeat; after the grace period another worker (checking every ``poll`` seconds, also while its own trial trains)
or the next ``sweep`` command marks that trial failed and Optuna's
:class:`~optuna.storages.RetryHeartbeatStaleTrialCallback` enqueues it again, up to three times per point. Points
left failed by an interrupt (Ctrl-C) are re-enqueued when ``sweep`` starts again, so a finished row × seed is never
rerun and an interrupted one is. Any machine that runs the same command with the same ``--storage`` (e.g. a
PostgreSQL URL) joins the sweep. Finished points are also recorded in the committed ``docs/trials/``
(:mod:`sb3_cheetah.ledger`), so a sweep on a fresh machine, with an empty database, trains only what is not recorded
there."""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RDBStorage, fail_stale_trials
from optuna.trial import TrialState

from sb3_cheetah import ledger, shipping
from sb3_cheetah.children import (
    ENV_ID,
    fresh_folder,
    interruptible,
    open_storage,
    read_curves,
    run_workers,
    stop_if_signalled,
    store_curves,
    train_command,
    train_or_go_on,
)
from sb3_cheetah.config import ConfigError
from sb3_cheetah.errors import fail
from sb3_cheetah.experiments import (
    BEST,
    EXPERIMENTS_FILE,
    Row,
    Table,
    effective,
    ledger_folder,
    load_tables,
    shared_rows,
    study_name,
)

# Heartbeats, stale-trial retries and fail_stale_trials are marked experimental by Optuna; we rely on them on purpose.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def grid(table: Table, seeds: list[int]) -> dict[str, list[Any]]:
    return {"row": [r.label for r in table.rows], "seed": seeds}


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


def point_states(
    study: optuna.Study, points: set[tuple[str, int]] | None = None
) -> dict[tuple[str, int], list[TrialState]]:
    """The states of each grid point's trials (``points``: only those)."""
    out: dict[tuple[str, int], list[TrialState]] = {}
    for trial in study.get_trials(deepcopy=False):
        params = trial.system_attrs.get("fixed_params", trial.params)
        if "row" in params and (points is None or (params["row"], params["seed"]) in points):
            out.setdefault((params["row"], params["seed"]), []).append(trial.state)
    return out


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
    :param points: the (row, seed) points this command runs (None: every point of the study). A waiting point of
        another command (other rows, or another machine's block of seeds on a shared storage) goes back to the end
        of the queue untrained: Optuna hands out the oldest waiting trial, whoever enqueued it.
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
        points: set[tuple[str, int]] | None = None,
    ) -> None:
        self.table, self.seeds, self.base, self.out = table, seeds, base, out
        self.points = points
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
        if self.points is not None and (label, seed) not in self.points:
            trial.study.enqueue_trial({"row": label, "seed": seed}, user_attrs={"enqueued": True})
            trial.set_user_attr(ledger.PUT_BACK, True)  # not a run: never recorded
            raise optuna.TrialPruned("another command's point, put back in the queue")
        row = self.table.row(str(label))
        slug = "".join(c if c.isalnum() or c in "-." else "_" for c in row.label)
        point = self.out / self.table.name / slug / f"seed_{seed}"
        folder = fresh_folder(point / f"trial_{trial.number}")
        cmd = self.command(row, int(seed), folder)
        trial.set_user_attr("host", socket.gethostname())
        # An interrupted attempt at the point (its earlier trials' folders) goes on where it stopped.
        run, final = train_or_go_on(cmd, folder, point.glob("trial_*"), study=trial.study, finished=False)
        trial.set_user_attr("command", shipping.first_command(run, ENV_ID))
        trial.set_user_attr("code", "+".join(shipping.trained_by(run, ENV_ID)))  # the versions that trained it
        trial.set_user_attr("cpu", shipping.cpu_of(run, run.name.rsplit("_", 1)[0]))  # the kinds that trained it
        trial.set_user_attr("label", f"{self.table.title}: {row.label}")
        trial.set_user_attr("final_return", round(float(final["mean_return"]), 1))
        trial.set_user_attr("returns", [round(r, 1) for r in final["returns"]])  # the 10 final episodes
        trial.set_user_attr("steps_per_s", round(final["steps_per_s"], 1))
        trial.set_user_attr("run", str(run))
        store_curves(trial, "curves", read_curves(run))
        return float(final["mean_return"])


def work(
    study: optuna.Study,
    objective: Callable[[optuna.Trial], float],
    poll: float,
    wait: bool = True,
    record: Path | None = None,
    points: set[tuple[str, int]] | None = None,
) -> None:
    """Run enqueued points of ``study`` until every point has completed, or none is left to run.

    :param wait: when the only points left are running in other workers, wait for them to finish or go stale
        (a stale one is enqueued again and run here); False: return, so that this worker can go on to another
        table meanwhile
    :param record: the ledger folder each finished point is saved to as it lands (None: none)
    :param points: the points that count (None: all of the study's), as :class:`Objective`'s
    """
    while True:
        stop_if_signalled()
        fail_stale_trials(study)  # a dead worker's trial: failed, then re-enqueued by the retry callback
        states = point_states(study, points)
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
    p.add_argument(
        "--rate", type=float, default=None, help="steps/s of one run, for --plan (default: the recorded runs' median)"
    )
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


Work = list[tuple[str, list[str], list[int]]]  # (table, rows to run, seeds)


def holds_recovered(storage: RDBStorage, name: str) -> bool:
    """Whether a study already holds recovered runs (then they count as done: a rerun needs a fresh storage)."""
    try:
        trials = optuna.load_study(study_name=name, storage=storage).get_trials(deepcopy=False)
    except KeyError:
        return False
    return any("recovered" in t.user_attrs for t in trials)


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
    studies = [study_name(name, args.round) for name, _, _ in work_list]
    rate, source = (args.rate, "") if args.rate else recorded_rate(ledger_folder(args), studies)
    if rate is None:
        return "\n".join([*lines, "", f"{runs} runs, {steps:,} environment steps ({source}: --rate R gives the cost)."])
    hours = steps / rate / 3600
    lines += [
        "",
        f"{runs} runs, {steps:,} environment steps: about {hours:.1f} CPU-hours at {rate:.0f} steps/s per run{source} "
        f"(one torch thread each). On one 2-core machine with --workers 2: about {hours / 2:.1f} hours. Split "
        "over machines by running the same command with the same PostgreSQL --storage on each "
        f"(M machines × W workers: about {hours:.1f} / (M·W) hours).",
    ]
    return "\n".join(lines)


def recorded_rate(folder: Path | None, studies: list[str]) -> tuple[float | None, str]:
    """The median steps/s of the runs of ``studies`` recorded in ``folder`` (whole runs: random steps and
    evaluations included), and where it comes from; None where no record has one."""
    if folder is None:
        return None, "no record folder"
    records = [r for name in studies for r in ledger.read(folder / f"{name}.jsonl")]
    rates = [r["user_attrs"]["steps_per_s"] for r in records if "steps_per_s" in r["user_attrs"]]
    if not rates:
        return None, "no run of these tables is recorded with its rate"
    return statistics.median(rates), f" (the median of their {len(rates)} runs recorded in {folder})"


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
    if args.rate is not None and not args.rate > 0:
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
    for name, rows, seeds in work_list:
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
            points={(row, seed) for row in rows for seed in seeds},
        )
        studies.append((name, study, objective))
    # First every table's waiting points (a worker does not idle while another finishes a table's last run),
    # then, table by table, wait for what runs elsewhere: a dead worker's point comes back and runs here.
    for _, study, objective in studies:
        work(study, objective, poll=min(args.heartbeat, 5), wait=False, record=record, points=objective.points)
    for name, study, objective in studies:
        work(study, objective, poll=min(args.heartbeat, 5), record=record, points=objective.points)
        states = point_states(study, objective.points)
        done = sum(TrialState.COMPLETE in s for s in states.values())
        print(f"{name}: {done} of {len(states)} row x seed runs complete ({url})")
        if done < len(states):
            status = 1
    return status


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(interruptible(main))
