"""The committed record of finished trials: one JSON-lines file per Optuna study, which outlives the database.

A sweep's or a search's database (``sweeps/sweeps.db``) lives on the machine that ran it and stays out of git;
its finished trials are also written to ``docs/trials/<study>.jsonl``, which is committed. :func:`sync` makes the
two hold the same trials: it adds to the database the recorded trials it lacks (with their values, attributes,
learning curves and reports) and writes the database's finished trials into the files. So a fresh checkout on a
new machine resumes a sweep where the record ends (nothing recorded is trained again), and regenerates the
report, from the committed files alone.

A trial is known by its parameters and start time; files only grow (a merge under a file lock, written
atomically), so two workers saving at once lose nothing.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Callable, Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import optuna
from optuna.distributions import distribution_to_json, json_to_distribution
from optuna.trial import FrozenTrial, TrialState

from sb3_cheetah.errors import fail

FINISHED = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)
PUT_BACK = "put_back"  # a user attribute: a waiting point another command had enqueued, handed back untrained


def _key(record: dict[str, Any]) -> str:
    return json.dumps([record["params"], record["datetime_start"]], sort_keys=True)


def to_record(trial: FrozenTrial) -> dict[str, Any]:
    """A finished trial as plain JSON: everything :func:`from_record` needs to add it to another study."""
    return {
        "number": trial.number,
        "state": trial.state.name,
        "value": trial.value,
        "params": trial.params,
        "distributions": {k: json.loads(distribution_to_json(d)) for k, d in trial.distributions.items()},
        "user_attrs": trial.user_attrs,
        "system_attrs": trial.system_attrs,
        "intermediate_values": {str(k): v for k, v in trial.intermediate_values.items()},
        "datetime_start": trial.datetime_start.isoformat() if trial.datetime_start else None,
        "datetime_complete": trial.datetime_complete.isoformat() if trial.datetime_complete else None,
    }


def from_record(record: dict[str, Any]) -> FrozenTrial:
    trial = optuna.trial.create_trial(
        state=TrialState[record["state"]],
        value=record["value"],
        params=record["params"],
        distributions={k: json_to_distribution(json.dumps(d)) for k, d in record["distributions"].items()},
        user_attrs=record["user_attrs"],
        system_attrs=record["system_attrs"],
        intermediate_values={int(k): v for k, v in record["intermediate_values"].items()},
    )
    # Keep the original times: they identify the trial (see _key) and date the run.
    for name in ("datetime_start", "datetime_complete"):
        if record[name]:
            setattr(trial, name, datetime.fromisoformat(record[name]))
    return trial


def read(path: Path) -> list[dict[str, Any]]:
    """The records of one file, in the order written (empty when there is none); a line that is not a JSON
    object (a merge conflict's markers, a cut write) stops the command in one line, exit 2."""
    if not path.is_file():
        return []
    records = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            record = None
        if not isinstance(record, dict):  # (the holdout's and the 1M runs' records are runs, not trials)
            fail(f"record={str(path)!r} is invalid: line {number} is not a JSON record (merge markers?)")
        records.append(record)
    return records


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def merge(
    path: Path,
    new: list[dict[str, Any]],
    key: Callable[[dict[str, Any]], str],
    order: Callable[[dict[str, Any]], Any],
) -> Path:
    """Add to the JSON-lines file ``path`` the records it lacks (by ``key``; a recorded one keeps its first record),
    under a file lock and written atomically, ordered by ``order``."""
    with _locked(path.parent):
        records = {key(r): r for r in read(path)}
        for record in new:
            records.setdefault(key(record), record)
        lines = [json.dumps(r, sort_keys=True) for r in sorted(records.values(), key=order)]
        tmp = path.with_suffix(".tmp")
        tmp.write_text("".join(line + "\n" for line in lines))
        os.replace(tmp, path)  # a reader never sees half a file
    return path


def save(study: optuna.Study, folder: Path) -> Path:
    """Merge the study's finished trials into ``folder/<study name>.jsonl`` (ordered by start time)."""
    # A trial failed before it started (a waiting one given up) ran nothing and has no start time to know it by.
    finished = study.get_trials(deepcopy=False, states=FINISHED)
    # Neither is a run: a stand-in for a trial the record lacks, a point handed back to the command that enqueued it.
    trials = [
        to_record(t)
        for t in finished
        if t.datetime_start is not None and "unrecorded" not in t.system_attrs and PUT_BACK not in t.user_attrs
    ]
    return merge(folder / f"{study.study_name}.jsonl", trials, _key, lambda r: r["datetime_start"])


def recovered(record: dict[str, Any]) -> bool:
    """A run known only by the final return a report listed (its database lost): no curves, no episode returns."""
    return "recovered" in record["user_attrs"]


def restore(
    storage: str | optuna.storages.BaseStorage,
    folder: Path,
    name: str,
    include: Callable[[dict[str, Any]], bool] | None = None,
) -> int:
    """Add to study ``name`` (created, maximizing, when missing) the recorded trials it lacks; how many were added.

    Added in the recorded order, so a study restored into an empty database numbers its trials as the original.

    :param include: restore only the records it accepts (e.g. not the :func:`recovered` ones, to run them again)
    """
    records = [r for r in read(folder / f"{name}.jsonl") if include is None or include(r)]
    if not records:
        return 0
    try:  # not create_study(load_if_exists=True): it logs a line for every study that exists
        study = optuna.create_study(study_name=name, storage=storage, direction="maximize")
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=name, storage=storage)
    have = {_key(to_record(t)) for t in study.get_trials(deepcopy=False, states=FINISHED)}
    missing = [r for r in records if _key(r) not in have]
    for record in sorted(missing, key=lambda r: r["number"]):
        while len(study.get_trials(deepcopy=False)) < record["number"]:
            study.add_trial(_unrecorded())  # a trial that never finished: the next ones keep their numbers
        study.add_trial(from_record(record))
    return len(missing)


def _unrecorded() -> FrozenTrial:
    """A stand-in for a trial the record lacks (it never finished: interrupted, then given up), so that a study
    restored into an empty database numbers its trials as the original did. Failed, it is counted as not
    finished; marked, it is never recorded (:func:`save`)."""
    return optuna.trial.create_trial(state=TrialState.FAIL, system_attrs={"unrecorded": True})


def sync(
    storage: str | optuna.storages.BaseStorage,
    folder: Path,
    names: list[str],
    include: Callable[[dict[str, Any]], bool] | None = None,
) -> None:
    """Make the database and the record hold the same finished trials, for each named study (``include``: as in
    :func:`restore`; the record keeps what it leaves out)."""
    for name in names:
        restore(storage, folder, name, include)
        with contextlib.suppress(KeyError):  # no such study in either: nothing to record
            save(optuna.load_study(study_name=name, storage=storage), folder)
