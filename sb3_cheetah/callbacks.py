"""Training callbacks: per-episode TensorBoard scalars and hparams, atomic checkpoints, clean interrupts."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from types import FrameType
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import HParam, TensorBoardOutputFormat

FINAL_METRIC = "eval/final_mean_reward"


def tensorboard_writer(callback: BaseCallback) -> Any | None:
    """The ``SummaryWriter`` behind the model's logger, or None when TensorBoard is off."""
    for output in callback.logger.output_formats:
        if isinstance(output, TensorBoardOutputFormat):
            return output.writer
    return None


class EpisodeLogCallback(BaseCallback):
    """Writes each finished episode's return as ``rollout/episode_return`` at its environment step, and the
    run's hyperparameters once as TensorBoard hparams (metric: ``eval/final_mean_reward``, written at the end).

    SB3's logger keeps only the last value of a key per dump, so per-episode values go to the writer directly.

    :param hparams: flat mapping of the hyperparameters to show in TensorBoard's HPARAMS tab
    """

    def __init__(self, hparams: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.hparams = hparams or {}

    def _on_training_start(self) -> None:
        if self.hparams and self.model.num_timesteps == 0:
            self.logger.record(
                "hparams", HParam(self.hparams, {FINAL_METRIC: 0.0}), exclude=("stdout", "log", "json", "csv")
            )

    def _on_step(self) -> bool:
        writer = tensorboard_writer(self)
        if writer is not None:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    writer.add_scalar("rollout/episode_return", info["episode"]["r"], self.num_timesteps)
        return True


def atomic_save(save: Any, path: Path) -> None:
    """Write with ``save(tmp)`` then rename over ``path``: a kill mid-write leaves the previous file whole."""
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    save(tmp)
    os.replace(tmp, path)


class InterruptFlag:
    """SIGINT/SIGTERM handler that only records the signal; training stops at the next step boundary."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def install(self) -> InterruptFlag:
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """Shell convention: 128 + signal number (130 for Ctrl-C, 143 for SIGTERM)."""
        return 128 + (self.signum or 0)


class CheckpointCallback(BaseCallback):
    """Every ``save_freq`` steps, and when interrupted, save what a resume needs, each file atomically.

    ``rl_model_<steps>_steps.zip`` (the zoo's name: model, optimizer state, noise and its generator, step counter)
    and, with ``save_replay_buffer``, ``replay_buffer.pkl`` (the name the zoo's ``-i`` and our ``--resume`` load).
    On an interrupt it saves, then stops training.

    :param save_freq: steps between checkpoints (≤ 0: only on interrupt)
    :param save_path: the run folder
    :param interrupt: the flag set by the signal handler
    :param save_replay_buffer: also save the replay buffer
    """

    def __init__(
        self, save_freq: int, save_path: str | Path, interrupt: InterruptFlag, save_replay_buffer: bool = True
    ) -> None:
        super().__init__()
        self.save_freq = save_freq
        self.save_path = Path(save_path)
        self.interrupt = interrupt
        self.save_replay_buffer = save_replay_buffer
        self.last_checkpoint: Path | None = None

    def _on_step(self) -> bool:
        if self.save_freq > 0 and self.n_calls % self.save_freq == 0:
            self.save()
        if self.interrupt.signum is not None:
            self.save()
            return False
        return True

    def save(self) -> Path:
        path = self.save_path / f"rl_model_{self.num_timesteps}_steps.zip"
        if self.save_replay_buffer:
            atomic_save(self.model.save_replay_buffer, self.save_path / "replay_buffer.pkl")  # type: ignore[attr-defined]
        atomic_save(self.model.save, path)
        self.last_checkpoint = path
        if self.verbose:
            print(f"Saved checkpoint {path}")
        return path
