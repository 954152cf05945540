"""Training callbacks: per-episode TensorBoard scalars and hparams, clean interrupts."""

from __future__ import annotations

import signal
from types import FrameType
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import HParam, TensorBoardOutputFormat
from tensorboard.compat.proto.event_pb2 import Event, SessionLog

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
    :param resumed_at: the checkpoint step a resumed run continues from: a TensorBoard session restart just after
        it makes readers drop the older events after that step (made after the checkpoint, before the stop) and
        keep those of the step itself (its evaluation and episode came before the checkpoint)
    """

    def __init__(self, hparams: dict[str, Any] | None = None, resumed_at: int | None = None) -> None:
        super().__init__()
        self.hparams = hparams or {}
        self.resumed_at = resumed_at

    def _on_training_start(self) -> None:
        writer = tensorboard_writer(self)
        if self.resumed_at is not None and writer is not None:
            restart = Event(step=self.resumed_at + 1, session_log=SessionLog(status=SessionLog.START))
            writer._get_file_writer().add_event(restart)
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
