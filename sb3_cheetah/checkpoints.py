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
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

from sb3_cheetah.callbacks import InterruptFlag

PREFIX = "rl_model"
_MODEL = re.compile(rf"^{PREFIX}_(\d+)_steps\.zip$")
TMP_MARK = ".tmp"
KEEP_BUFFERS = 2  # the newest checkpoint's buffer and the one before, in case the newest turns out damaged


def model_path(run: Path, steps: int) -> Path:
    return run / f"{PREFIX}_{steps}_steps.zip"


def buffer_path(run: Path, steps: int) -> Path:
    return run / f"{PREFIX}_replay_buffer_{steps}_steps.pkl"


def atomic_save(save: Callable[[Path], Any], path: Path) -> None:
    """Write with ``save(tmp)`` then rename over ``path``: a kill mid-write leaves no partial ``path``."""
    tmp = path.with_name(f".{path.stem}{TMP_MARK}{path.suffix}")
    save(tmp)
    os.replace(tmp, path)


def remove_partial_writes(run: Path) -> None:
    """Delete the temporary files of writes that were killed."""
    for tmp in run.glob(f".*{TMP_MARK}*"):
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
        self.due, self.last_checkpoint = False, model_path(run, steps)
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
            print(f"checkpoint {zip_path.name} is damaged ({reason[:120]}): trying an older one", file=sys.stderr)
            tried.append(zip_path.name)
            continue
        return loaded, steps
    what = f"all checkpoints are damaged ({', '.join(tried)})" if tried else "no rl_model_<steps>_steps.zip in it"
    raise FileNotFoundError(f"resume={str(run)!r} is invalid: {what}")


def trim_monitor(path: Path, steps: int) -> None:
    """Keep the header and the episodes of a ``monitor.csv`` that ended by environment step ``steps``."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) < 2 or not lines[0].startswith("#"):
        return
    column = next(csv.reader([lines[1]])).index("l")
    kept, total = lines[:2], 0
    for line in lines[2:]:
        total += int(float(next(csv.reader([line]))[column]))
        if total > steps:
            break
        kept.append(line)
    atomic_save(lambda tmp: tmp.write_text("".join(kept)), path)


def trim_evaluations(path: Path, steps: int) -> dict[str, np.ndarray] | None:
    """Keep the periodic evaluations of ``evaluations.npz`` made by step ``steps``; the kept arrays."""
    if not path.is_file():
        return None
    with np.load(path) as data:
        keep = data["timesteps"] <= steps
        arrays = {k: data[k][keep] for k in data.files}
    atomic_save(lambda tmp: np.savez(tmp, **arrays), path)
    return arrays


def continue_history(run: Path, steps: int, n_envs: int) -> dict[str, np.ndarray] | None:
    """Cut the run's logs back to checkpoint step ``steps``; the kept periodic evaluations."""
    remove_partial_writes(run)
    for env_index in range(n_envs):
        trim_monitor(run / f"{env_index}.monitor.csv", steps // n_envs)
    return trim_evaluations(run / "evaluations.npz", steps)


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
