"""Checkpoints that are whole or absent, and a resume that continues the run's history instead of restarting it.

A checkpoint of step N is the pair ``rl_model_replay_buffer_N_steps.pkl`` + ``rl_model_N_steps.zip`` (SB3's and
the zoo's names; the zip holds model, optimizers, the noise with its generator state and the step counter). Both
are written to a temporary name and renamed, the buffer first: the model's rename is the commit, so a kill at any
moment leaves either the whole pair or the previous checkpoint. The pair is taken at the start of a rollout (after
the previous step's transition is stored and its gradient steps are done), so model and buffer are of one step.

Resuming reads a checkpoint back before touching anything: the newest pair that loads is used (a damaged newer one
is named and skipped), then the run's logs are cut back to that step (``*.monitor.csv`` rows, ``evaluations.npz``
entries; TensorBoard hides later events through a session restart at that step) and continued.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

from sb3_cheetah.callbacks import InterruptFlag
from sb3_cheetah.files import TMP_MARK, atomic_save, atomic_text

PREFIX = "rl_model"
_MODEL = re.compile(rf"^{PREFIX}_(\d+)_steps\.zip$")
STAGING = ".staging"  # the run's folder for files written whole before they are renamed into place
KEEP_BUFFERS = 2  # the newest checkpoint's buffer and the one before, in case the newest turns out damaged


class DamagedBuffer(Exception):
    """A checkpoint's replay buffer does not load (its model did)."""


def model_path(run: Path, steps: int) -> Path:
    return run / f"{PREFIX}_{steps}_steps.zip"


def buffer_path(run: Path, steps: int) -> Path:
    return run / f"{PREFIX}_replay_buffer_{steps}_steps.pkl"


def remove_partial_writes(run: Path) -> None:
    """Delete the temporary files of writes that were killed."""
    for tmp in [*run.glob(f".*{TMP_MARK}*"), *run.glob(f"{STAGING}/*")]:
        tmp.unlink(missing_ok=True)


def checkpoint_steps(run: Path) -> list[int]:
    """Steps of the committed checkpoints (model zip present), newest first."""
    found = (_MODEL.match(p.name) for p in run.iterdir()) if run.is_dir() else iter(())
    return sorted((int(m.group(1)) for m in found if m), reverse=True)


class PairedCheckpointCallback(CheckpointCallback):
    """SB3's checkpoint callback, saving model + replay buffer of one step atomically, and on interrupt.

    Every ``save_freq`` calls a save is due; it is made at the next rollout start, when the due step's transition
    is in the buffer and its gradient steps are done. On SIGINT/SIGTERM the same happens, then training stops.

    :param save_freq: calls between checkpoints (≤ 0: only on interrupt)
    :param save_path: the run folder
    :param interrupt: the flag set by the signal handler
    :param verbose: 1 prints each checkpoint
    """

    def __init__(self, save_freq: int, save_path: str | Path, interrupt: InterruptFlag, verbose: int = 0) -> None:
        super().__init__(save_freq, str(save_path), name_prefix=PREFIX, save_replay_buffer=True, verbose=verbose)
        self.interrupt = interrupt
        self.due = False
        self.stop = False
        self.last_checkpoint: Path | None = None
        self.last_steps: int | None = None

    def _on_step(self) -> bool:
        if self.stop:  # interrupted: the checkpoint was taken at this rollout's start
            return False
        if self.save_freq > 0 and self.n_calls % self.save_freq == 0:
            self.due = True
        return True

    def _on_rollout_start(self) -> None:
        if self.interrupt.signum is not None:
            self.save()
            self.stop = True
        elif self.due:
            self.save()

    def save(self) -> Path:
        run, steps = Path(self.save_path), self.num_timesteps
        atomic_save(self.model.save_replay_buffer, buffer_path(run, steps))  # type: ignore[attr-defined]
        atomic_save(self.model.save, model_path(run, steps))
        for old in checkpoint_steps(run)[KEEP_BUFFERS:]:
            buffer_path(run, old).unlink(missing_ok=True)
        self.due, self.last_checkpoint, self.last_steps = False, model_path(run, steps), steps
        if self.verbose:
            print(f"Saved checkpoint {self.last_checkpoint}")
        return self.last_checkpoint


def load_intact(run: Path, load: Callable[[Path, Path], Any]) -> tuple[Any, int]:
    """The newest checkpoint of ``run`` that loads: ``(load(model_zip, buffer_pkl), steps)``.

    A checkpoint that fails to load (truncated or empty zip, truncated buffer, missing buffer) is named in one
    line on stderr and the next older one is tried.

    :raises FileNotFoundError: with a one-line message when no checkpoint is intact
    """
    tried = []
    for steps in checkpoint_steps(run):
        zip_path, pkl = model_path(run, steps), buffer_path(run, steps)
        try:
            if not pkl.is_file():
                raise FileNotFoundError(f"no {pkl.name}")
            loaded = load(zip_path, pkl)
        except Exception as error:  # any unreadable file: say which and fall back to the older checkpoint
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            # the file that failed: the loader names the buffer in its error when the buffer is what failed
            damaged = pkl.name if isinstance(error, DamagedBuffer) or not pkl.is_file() else zip_path.name
            print(f"checkpoint {damaged} is damaged ({reason[:120]}): trying an older one", file=sys.stderr)
            tried.append(damaged)
            continue
        return loaded, steps
    what = f"all checkpoints are damaged ({', '.join(tried)})" if tried else "no rl_model_<steps>_steps.zip in it"
    raise FileNotFoundError(f"resume={str(run)!r} is invalid: {what}")


RESUMES = "resumes.json"
"""In the run folder: each resume's checkpoint step and the rows each monitor file kept then. The monitor files
count steps only through their episodes' lengths, and the episode a stop cut short is in none of them: from the
second resume on, the cut needs the steps the earlier resumes started at."""


def _resumes(run: Path) -> list[dict[str, Any]]:
    path = run / RESUMES
    try:
        found = json.loads(path.read_text()) if path.is_file() else []
    except (OSError, ValueError) as error:
        raise ValueError(f"{path} is damaged ({type(error).__name__}): delete it to cut by episode lengths") from None
    return found if isinstance(found, list) else []


def kept_rows(lines: list[str], steps: int, restarts: dict[int, int]) -> int:
    """How many episodes (data rows after the two header lines) of a monitor file ended by env step ``steps``;
    ``restarts``: row index → the env step a resume started that row's episode at."""
    column = next(csv.reader([lines[1]])).index("l")
    total = 0
    for i, line in enumerate(lines[2:]):
        total = restarts.get(i, total) + int(float(next(csv.reader([line]))[column]))
        if total > steps:
            return i
    return len(lines) - 2


def trim_monitors(run: Path, steps: int, n_envs: int) -> None:
    """Keep each ``<i>.monitor.csv``'s episodes that ended by checkpoint step ``steps`` (per env: steps / n_envs),
    and record this resume in :data:`RESUMES` (dropping the records of resumes later than it)."""
    per_env = steps // n_envs
    resumes = [r for r in _resumes(run) if r["step"] <= steps]
    rows: dict[str, int] = {}
    for env_index in range(n_envs):
        path = run / f"{env_index}.monitor.csv"
        if not path.is_file():
            continue
        lines = path.read_text().splitlines(keepends=True)
        if len(lines) < 2 or not lines[0].startswith("#"):
            continue
        restarts = {r["rows"][str(env_index)]: r["step"] // n_envs for r in resumes if str(env_index) in r["rows"]}
        kept = kept_rows(lines, per_env, restarts)
        rows[str(env_index)] = kept
        atomic_text(path, "".join(lines[: 2 + kept]))
    atomic_text(run / RESUMES, json.dumps([*resumes, {"step": steps, "rows": rows}], indent=1))


def read_evaluations(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of ``evaluations.npz`` (None when there is none); a damaged file is a ValueError naming it."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    except Exception as error:  # a truncated or foreign file: numpy and zipfile raise several kinds
        raise ValueError(f"{path} is damaged ({type(error).__name__}): restore or delete it to resume") from None


def continue_history(run: Path, steps: int, n_envs: int) -> dict[str, np.ndarray] | None:
    """Cut the run's logs back to checkpoint step ``steps``; the kept periodic evaluations. Every file is read
    before any is changed, so a damaged one stops the resume with nothing cut.

    :raises ValueError: naming a damaged file
    """
    remove_partial_writes(run)
    evaluations = read_evaluations(run / "evaluations.npz")
    _resumes(run)  # readable, before the monitors are cut
    trim_monitors(run, steps, n_envs)
    if evaluations is None:
        return None
    keep = evaluations["timesteps"] <= steps
    kept: dict[str, Any] = {k: v[keep] for k, v in evaluations.items()}
    atomic_save(lambda tmp: np.savez(tmp, **kept), run / "evaluations.npz")
    return kept


def restore_callbacks(callbacks: list[Any], steps: int, n_envs: int, evaluations: dict[str, np.ndarray] | None) -> None:
    """Callbacks continue where the checkpoint was: call counters (so periodic work keeps its step grid) and the
    evaluation callback's history and best mean reward (so ``best_model.zip`` is replaced only by a better one)."""
    for callback in callbacks:
        callback.n_calls = steps // n_envs
        if isinstance(callback, EvalCallback) and evaluations is not None and len(evaluations["timesteps"]):
            callback.evaluations_timesteps = [int(t) for t in evaluations["timesteps"]]
            callback.evaluations_results = [list(r) for r in evaluations["results"]]
            callback.evaluations_length = [list(n) for n in evaluations["ep_lengths"]]
            callback.best_mean_reward = float(np.max(np.mean(evaluations["results"], axis=1)))
