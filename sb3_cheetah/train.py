"""``python -m sb3_cheetah.train --algo ddpg``: train the paper's agent with the RL Zoo's machinery.

The zoo's :class:`~rl_zoo3.exp_manager.ExperimentManager` does the run folder (``logs/ddpg/<env>_<n>/``), the
environments (``make_vec_env`` with Monitor files), evaluation (``EvalCallback``: ``evaluations.npz``,
``best_model.zip``), the progress bar and Optuna. :class:`PaperExperimentManager` changes only what differs:
hyperparameters are validated YAML (no ``eval``), ``ddpg`` means :class:`~sb3_cheetah.algorithm.PaperDDPG`,
TensorBoard is on by default, checkpoints are atomic and resumable, and SIGINT/SIGTERM stop cleanly.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import os
import shutil
import sys
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from rl_zoo3 import exp_manager as zoo_exp_manager
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import get_latest_run_id
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.utils import set_random_seed

from sb3_cheetah import checkpoints, files, shipping
from sb3_cheetah import config as cfg
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.buffers import available_memory_bytes
from sb3_cheetah.callbacks import FINAL_METRIC, EpisodeLogCallback, InterruptFlag, tensorboard_writer
from sb3_cheetah.checkpoints import PairedCheckpointCallback
from sb3_cheetah.errors import fail
from sb3_cheetah.video import VideoCallback

ALGOS: dict[str, type[PaperDDPG]] = {"ddpg": PaperDDPG}
"""Registry of ``--algo`` names; the zoo's ``ddpg`` becomes :class:`PaperDDPG` while a run is set up."""

DEFAULT_ENV = "HalfCheetah-v5"


class UsageError(Exception):
    """Bad command-line input: one line, exit status 2."""


@contextlib.contextmanager
def zoo_uses_our_algos() -> Iterator[None]:
    """Make the zoo's module-level ``ALGOS`` (used by its setup and Optuna objective) resolve ``ddpg`` to ours."""
    saved = zoo_exp_manager.ALGOS
    zoo_exp_manager.ALGOS = {**saved, **ALGOS}
    try:
        yield
    finally:
        zoo_exp_manager.ALGOS = saved


class PaperExperimentManager(ExperimentManager):
    """The zoo's experiment manager with validated hyperparameters and resumable, interruptible runs.

    :param resolved: the resolved configuration (:func:`sb3_cheetah.config.resolve`), validated before this exists
    :param resume_dir: an existing run folder to continue in, instead of a new ``<env>_<n>``
    :param interrupt: signal flag shared with the checkpoint callback
    :param kwargs: the zoo's ``ExperimentManager`` arguments
    """

    def __init__(
        self,
        *args: Any,
        resolved: dict[str, Any],
        resume_dir: Path | None = None,
        interrupt: InterruptFlag,
        entry: str,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.resolved = resolved
        self.entry = entry
        self.interrupt = interrupt
        self.resume_dir = resume_dir
        if resume_dir is not None:
            self.save_path = str(resume_dir)
            self.params_path = f"{self.save_path}/{self.env_name}"
        if self.tensorboard_log is None:  # TensorBoard by default: inside the run folder
            self.tensorboard_log = self.save_path
        self.checkpoint: PairedCheckpointCallback | None = None
        self.resumed_at: int | None = None
        self.evaluate_only = False  # a resume of a trained run whose final evaluation was interrupted
        self.uuid_str = kwargs.get("uuid_str", "")

    def create_log_folder(self) -> None:
        if self.resume_dir is None:
            self.claim_run_folder()
        os.makedirs(self.params_path, exist_ok=True)

    def claim_run_folder(self) -> None:
        """Create the run folder exclusively, taking the next number while another run has just taken it: the
        zoo numbers folders by listing them, so two runs started at once in one log folder could share one."""
        os.makedirs(self.log_path, exist_ok=True)
        number = int(Path(self.save_path).name.removesuffix(self.uuid_str).rsplit("_", 1)[1])
        while True:
            try:
                os.mkdir(self.save_path)
                return
            except FileExistsError:
                number = max(number + 1, get_latest_run_id(self.log_path, self.env_name) + 1)
                old, self.save_path = (
                    self.save_path,
                    os.path.join(self.log_path, f"{self.env_name}_{number}{self.uuid_str}"),
                )
                self.params_path = f"{self.save_path}/{self.env_name}"
                if self.tensorboard_log == old:
                    self.tensorboard_log = self.save_path

    # -- hyperparameters: already validated; only turn them into objects
    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        return dict(self.resolved), dict(self.resolved)

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> tuple[dict[str, Any], None, list, None]:
        # No env wrapper, callbacks or VecEnv wrapper from the entry: config.py refuses the zoo's keys for them.
        self.n_envs = hyperparams["n_envs"]
        self.n_timesteps = hyperparams["n_timesteps"]
        self.env_kwargs = hyperparams.get("env_kwargs") or self.env_kwargs
        return hyperparams, None, [], None

    def _preprocess_action_noise(self, hyperparams: dict[str, Any], saved: dict[str, Any], env: Any) -> dict[str, Any]:
        self.n_actions = env.action_space.shape[0]
        kwargs = cfg.model_kwargs(hyperparams, self.n_actions)
        if self.optimize_hyperparameters:
            # The zoo's sampler sets one learning_rate for the model: without a critic rate of its own,
            # PaperDDPG gives it to the critic too (else the critic would keep the entry's rate).
            kwargs["critic_learning_rate"] = None
        return kwargs

    def create_callbacks(self) -> None:
        # The zoo's checkpoints skip the buffer and are not atomic: ours replace them (and also serve interrupts).
        save_freq, self.save_freq = self.save_freq, 0
        super().create_callbacks()
        self.save_freq = save_freq
        # Steps between checkpoints, in callback calls (one per vectorised step), as SB3 advises: at least 1.
        calls = max(save_freq // self.n_envs, 1) if save_freq > 0 else -1
        self.checkpoint = PairedCheckpointCallback(calls, self.save_path, self.interrupt)
        for i, cb in enumerate(self.callbacks):  # the zoo's evaluation, with files written whole or not at all
            if type(cb) is EvalCallback:
                self.callbacks[i] = AtomicEvalCallback(
                    cb.eval_env,
                    Path(self.save_path),
                    callback_on_new_best=cb.callback_on_new_best,
                    n_eval_episodes=cb.n_eval_episodes,
                    eval_freq=cb.eval_freq,
                    deterministic=cb.deterministic,
                    verbose=cb.verbose,
                )
        self.callbacks += [EpisodeLogCallback(flat_hparams(self.resolved), self.resumed_at), self.checkpoint]
        video_freq = getattr(self.args, "video_freq", -1)
        if video_freq > 0:
            folder = Path(self.save_path) / "videos"
            every = max(video_freq // self.n_envs, 1)
            self.callbacks.append(VideoCallback(every, self.env_name.gym_id, folder, self.args.video_length, self.seed))

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        # Plain YAML (the zoo dumps OrderedDicts, which yaml.safe_load cannot read back).
        params = Path(self.params_path)
        files.atomic_text(params / "config.yml", yaml.safe_dump(dict(saved_hyperparams), sort_keys=True))
        # The zoo's enjoy reads env_kwargs from args.yml.
        args = {"env_kwargs": saved_hyperparams.get("env_kwargs") or None, **dict(sorted(vars(self.args).items()))}
        files.atomic_text(params / "args.yml", yaml.safe_dump(args, sort_keys=True))
        files.atomic_text(params / "command.txt", shipping.command_line())
        shipping.record_start(params)

    def save_trained_model(self, model: PaperDDPG) -> None:  # type: ignore[override]
        """The zoo's final save, written to a temporary name and renamed (a full disk keeps what was there)."""
        print(f"Saving to {self.save_path}")
        files.atomic_save(model.save, Path(self.save_path, f"{self.env_name}.zip"))
        if self.save_replay_buffer:
            files.atomic_save(model.save_replay_buffer, Path(self.save_path, "replay_buffer.pkl"))

    def setup_experiment(self) -> tuple[PaperDDPG, dict[str, Any]] | None:
        if self.resume_dir is None:
            with zoo_uses_our_algos():
                return super().setup_experiment()  # type: ignore[return-value]
        run = self.resume_dir
        hyperparams, _, _, _ = self._preprocess_hyperparams(dict(self.resolved))
        trained = self.trained_model(run)
        if trained is not None:
            return trained, self.resolved

        def load(model_zip: Path, buffer_pkl: Path) -> PaperDDPG:
            model = PaperDDPG.load(model_zip, device=self.device, tensorboard_log=self.tensorboard_log)
            try:
                model.load_replay_buffer(buffer_pkl)
            except Exception as error:
                raise checkpoints.DamagedBuffer(f"{type(error).__name__}: {error}") from None
            return model

        # Read a checkpoint back before anything in the run folder is touched.
        try:
            model, self.resumed_at = checkpoints.load_intact(run, load)
        except FileNotFoundError as error:
            raise UsageError(str(error)) from None
        if self.n_timesteps <= self.resumed_at:
            raise UsageError(
                f"n_timesteps={self.n_timesteps} is invalid with --resume: more than the checkpoint's {self.resumed_at}"
            )
        try:
            evaluations = checkpoints.continue_history(run, self.resumed_at, self.n_envs)
        except ValueError as error:
            raise UsageError(f"resume={str(run)!r} is invalid: {error}") from None
        self.record_total(Path(self.params_path))
        self.monitor_kwargs = {**self.monitor_kwargs, "override_existing": False}  # one monitor log for the run
        self.create_callbacks()
        checkpoints.restore_callbacks(self.callbacks, self.resumed_at, self.n_envs, evaluations)
        env = self.create_envs(self.n_envs)
        self._hyperparams = self._preprocess_action_noise(hyperparams, {}, env)
        model.set_env(env)
        shipping.record_start(Path(self.params_path))
        print(
            f"Resuming {checkpoints.model_path(run, self.resumed_at)} at step {self.resumed_at} of {self.n_timesteps}"
        )
        return model, self.resolved

    def trained_model(self, run: Path) -> PaperDDPG | None:
        """The run's final model when it is trained but not evaluated (the final evaluation was interrupted): the
        resume then runs the final evaluation only."""
        final = run / f"{self.env_name}.zip"
        if not final.is_file():
            return None
        if (run / "final_eval.json").is_file():
            raise UsageError(f"resume={str(run)!r} is invalid: the run is complete (its final_eval.json is there)")
        model = PaperDDPG.load(final, device=self.device)
        if model.num_timesteps < self.n_timesteps:
            return None  # a final model of a shorter total (-n grew): training goes on from the checkpoint
        self.resumed_at, self.evaluate_only = model.num_timesteps, True
        shipping.record_start(Path(self.params_path))
        print(f"Resuming {final}: trained to step {model.num_timesteps}, the final evaluation only")
        return model

    def record_total(self, params: Path) -> None:
        """A resume with a new ``-n``: the run's files say its new total, so that a later resume keeps it."""
        config = cfg.load_file(params / "config.yml", "resume")
        if config.get("n_timesteps") != self.n_timesteps:
            config["n_timesteps"] = self.n_timesteps
            files.atomic_text(params / "config.yml", yaml.safe_dump(config, sort_keys=True))
            args = saved_args(params.parent)
            args["n_timesteps"] = self.n_timesteps
            files.atomic_text(params / "args.yml", yaml.safe_dump(args, sort_keys=True))

    def learn(self, model: PaperDDPG) -> None:  # type: ignore[override]
        remaining = self.n_timesteps - model.num_timesteps if self.resume_dir else self.n_timesteps
        log_interval = self.log_interval if self.log_interval > 0 else 1  # one TensorBoard point per episode
        model.learn(
            remaining,
            callback=self.callbacks,
            log_interval=log_interval,
            reset_num_timesteps=self.resume_dir is None,
            progress_bar=False,
        )


class AtomicEvalCallback(EvalCallback):
    """SB3's evaluation callback, whose ``evaluations.npz`` and ``best_model.zip`` are written in a staging folder
    of the run and renamed into place: a full disk or a kill mid-write leaves the previous files whole.

    :param run: the run folder (where both files go)
    :param kwargs: ``EvalCallback``'s other arguments
    """

    def __init__(self, eval_env: Any, run: Path, **kwargs: Any) -> None:
        self.run, self.staging = run, run / checkpoints.STAGING
        self.seconds = 0.0  # spent evaluating (the run's time split)
        super().__init__(eval_env, best_model_save_path=str(self.staging), log_path=str(self.staging), **kwargs)

    def _on_step(self) -> bool:
        start = time.perf_counter()
        try:
            going_on = super()._on_step()
        except BaseException:  # a partial file never goes into place, nor stays behind
            for staged in self.staging.glob("*"):
                staged.unlink(missing_ok=True)
            raise
        finally:
            self.seconds += time.perf_counter() - start
        for name in ("evaluations.npz", "best_model.zip"):
            if (self.staging / name).is_file():
                os.replace(self.staging / name, self.run / name)
        return going_on


def flat_hparams(config: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A resolved configuration flattened to ``a.b`` keys with scalar values (what TensorBoard hparams take)."""
    out: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_hparams(value, f"{name}."))
        elif isinstance(value, (bool, int, float, str)):
            out[name] = value
        else:
            out[name] = str(value)
    return out


def saved_args(run: Path) -> dict[str, Any]:
    """The command-line arguments a run was started with (its ``<env>/args.yml``)."""
    found = sorted(run.glob("*/args.yml"))
    if not found:
        raise UsageError(f"resume={str(run)!r} is invalid: not a run folder (no <env>/args.yml in it)")
    try:
        data = cfg.read_yaml(found[0], "resume", "the run's arguments")
    except cfg.ConfigError as error:
        raise UsageError(str(error)) from None
    if not isinstance(data, dict):
        raise UsageError(f"resume={str(run)!r} is invalid: {found[0]} is not a mapping of arguments")
    defaults = vars(build_parser().parse_args([]))
    for key, value in data.items():
        default = defaults.get(key)
        if default is None or value is None:
            continue
        kind = float if isinstance(default, float) else type(default)
        ok = isinstance(value, list) and all(isinstance(v, str) for v in value) if kind is list else None
        ok = ok if ok is not None else isinstance(value, kind) and not (kind is int and isinstance(value, bool))
        if kind is float and isinstance(value, int):
            ok = True
        if not ok:
            raise UsageError(
                f"resume={str(run)!r} is invalid: {found[0]} has {key}={value!r}, not a {kind.__name__} "
                f"({written_by(run)})"
            )
    return data


def written_by(run: Path) -> str:
    """Which code version made a run, for a message about its files."""
    versions = [v for env in run.iterdir() if env.is_dir() for v in shipping.trained_by(run, env.name)]
    return f"written by code version {versions[0]}" if versions else "written by an older version or edited"


RESUME_FLAGS = {"resume", "n_timesteps", "num_threads", "verbose", "progress"}
"""What a resume may change: the total steps (a longer run, as users expect of ``-n``), threads and output."""


def without_threads(value: Any) -> Any:
    """A ``-params`` list without its ``num_threads`` items (which a resume may change); any other value as it is."""
    if isinstance(value, list):
        return [h for h in value if not (isinstance(h, str) and h.startswith("num_threads:"))]
    return value


def given_flags(argv: Sequence[str] | None) -> set[str]:
    """The settings named on the command line (not left at their defaults)."""
    parser = build_parser()
    unset = object()  # argparse fills in a default only where the namespace has no value yet
    namespace = argparse.Namespace(**dict.fromkeys(vars(parser.parse_args([])), unset))
    return {k for k, v in vars(parser.parse_args(argv, namespace=namespace)).items() if v is not unset}


# ---------------------------------------------------------------- command line
class OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        fail(message)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m sb3_cheetah.train", description=__doc__.split("\n")[0])
    p.add_argument("--algo", default="ddpg", choices=list(ALGOS), help="RL algorithm (ddpg = PaperDDPG)")
    p.add_argument("--env", default=DEFAULT_ENV, help="environment id (default: HalfCheetah-v5)")
    p.add_argument("--entry", default=None, help="entry of the hyperparameter file (default: the env id)")
    p.add_argument("-tb", "--tensorboard-log", default="", help="TensorBoard folder (default: inside the run folder)")
    p.add_argument("-i", "--trained-agent", default="", help="a .zip model to continue training from")
    p.add_argument("--resume", default=None, help="a run folder to resume from its latest checkpoint")
    p.add_argument("-n", "--n-timesteps", type=int, default=-1, help="overwrite the number of timesteps")
    p.add_argument(
        "--num-threads", type=int, default=-1, help="threads of the update (-1: the package's choice, see threads.py)"
    )
    p.add_argument("--log-interval", type=int, default=-1, help="episodes between log dumps (default 1)")
    p.add_argument("--eval-freq", type=int, default=5000, help="evaluate every n steps (≤ 0: never)")
    p.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation")
    p.add_argument("--final-eval-episodes", type=int, default=10, help="episodes of the final evaluation")
    p.add_argument("--n-eval-envs", type=int, default=1)
    p.add_argument("--video-freq", type=int, default=-1, help="a video of one episode every n steps (≤ 0: never)")
    p.add_argument("--video-length", type=int, default=1000, help="steps per training video")
    p.add_argument("--save-freq", type=int, default=-1, help="checkpoint every n steps (≤ 0: only on interrupt)")
    p.add_argument("--save-replay-buffer", action="store_true", help="save the replay buffer with the final model")
    p.add_argument("-f", "--log-folder", default="logs", help="log folder")
    p.add_argument("--seed", type=int, default=-1, help="random seed (-1: random)")
    p.add_argument("--vec-env", default="dummy", choices=["dummy", "subproc"])
    p.add_argument("--device", default="auto", help="auto, cpu, cuda, cuda:N")
    p.add_argument("-optimize", "--optimize-hyperparameters", "--optimize", action="store_true")
    p.add_argument("--n-trials", type=int, default=500)
    p.add_argument("--n-jobs", type=int, default=1)
    p.add_argument("--sampler", default="tpe", choices=["random", "tpe", "auto"])
    p.add_argument("--pruner", default="median", choices=["halving", "median", "none"])
    p.add_argument("--n-startup-trials", type=int, default=10)
    p.add_argument("--n-evaluations", type=int, default=None)
    p.add_argument("--storage", default=None, help="Optuna storage URL for distributed optimisation")
    p.add_argument("--study-name", default=None)
    p.add_argument("--verbose", type=int, default=1)
    p.add_argument("-params", "--hyperparams", nargs="+", default=[], help="override: key:value (YAML values)")
    p.add_argument("-conf", "--conf-file", default=None, help="hyperparameter YAML (default: the packaged ddpg.yml)")
    p.add_argument("-uuid", "--uuid", action="store_true", help="add a unique id to the run folder")
    p.add_argument("-P", "--progress", action="store_true", help="progress bar (default: on in a terminal)")
    return p


def check_args(args: argparse.Namespace) -> None:
    """Command-line checks that need no file: raise :class:`UsageError` with one line."""
    positive = {
        "eval_episodes": args.eval_episodes,
        "final_eval_episodes": args.final_eval_episodes,
        "video_length": args.video_length,
        "n_eval_envs": args.n_eval_envs,
        "n_trials": args.n_trials,
        "n_jobs": args.n_jobs,
    }
    for key, value in positive.items():
        if value < 1:
            raise UsageError(f"{key}={value} is invalid: an integer >= 1")
    if args.n_timesteps == 0 or args.n_timesteps < -1:
        raise UsageError(f"n_timesteps={args.n_timesteps} is invalid: an integer >= 1 (or -1: from the file)")
    if args.env not in gym.registry:
        raise UsageError(f"env={args.env!r} is invalid: not a registered gymnasium environment id")
    if args.trained_agent and not (args.trained_agent.endswith(".zip") and os.path.isfile(args.trained_agent)):
        raise UsageError(f"trained_agent={args.trained_agent!r} is invalid: must be an existing .zip file")
    if args.device not in ("auto", "cpu", "cuda", "mps") and not args.device.startswith("cuda:"):
        raise UsageError(f"device={args.device!r} is invalid: auto, cpu, cuda, cuda:N or mps")
    if args.device.startswith("cuda") and not th.cuda.is_available():
        raise UsageError(f"device={args.device!r} is invalid here: torch sees no CUDA GPU (auto or cpu)")
    if args.device == "mps" and not th.backends.mps.is_available():
        raise UsageError(f"device={args.device!r} is invalid here: torch sees no MPS device (auto or cpu)")
    if not -1 <= args.seed < 2**32:
        raise UsageError(f"seed={args.seed} is invalid: 0 .. 2**32 - 1, or -1 (a random seed)")
    if args.resume is not None:
        run = Path(args.resume)
        if not checkpoints.checkpoint_steps(run) and not (run / f"{args.env}.zip").is_file():
            raise UsageError(f"resume={args.resume!r} is invalid: no rl_model_<steps>_steps.zip checkpoint in it")


def resolve_config(args: argparse.Namespace) -> dict[str, Any]:
    """The effective configuration, from the run being resumed or from the hyperparameter file."""
    overrides = dict(cfg.parse_override(item) for item in args.hyperparams)
    n_timesteps = args.n_timesteps if args.n_timesteps > 0 else None
    if args.resume is not None:
        saved = cfg.load_file(Path(args.resume) / args.env / "config.yml", "resume")
        try:
            return cfg.resolve(saved, overrides, n_timesteps)
        except (cfg.ConfigError, KeyError, TypeError) as error:
            raise UsageError(
                f"resume={args.resume!r} is invalid: this version cannot read its config.yml ({error}; "
                f"{written_by(Path(args.resume))}): continue it with the version that started it"
            ) from None
    path = Path(args.conf_file) if args.conf_file else cfg.DEFAULT_FILE
    entry = cfg.select_entry(cfg.load_file(path), args.entry or args.env, path, "entry" if args.entry else "env")
    config = cfg.resolve(entry, overrides, n_timesteps)
    kwargs = config.get("env_kwargs") or {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(args.env, **kwargs)
    except Exception as error:  # the environment's own constructor: missing packages, unknown keywords, files
        reason = (str(error).splitlines() or [""])[0][:160]
        raise UsageError(
            f"env={args.env!r} with env_kwargs={kwargs!r} is invalid: it could not be built ({type(error).__name__}: "
            f"{reason})"
        ) from None
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise UsageError(
            f"env={args.env!r} is invalid: DDPG needs a continuous (Box) action space, not "
            f"{type(env.action_space).__name__}"
        )
    obs_dim = int(np.prod(env.observation_space.shape or (1,)))
    n_actions = int(np.prod(env.action_space.shape or (1,)))
    env.close()
    cfg.check_against_env(config, obs_dim, n_actions, available_memory_bytes())
    return config


class Interrupted(Exception):
    """A signal arrived during the final evaluation."""


def summarize(model: PaperDDPG, manager: PaperExperimentManager, episodes: int, seconds: float, steps: int) -> None:
    """Final deterministic evaluation, written to ``final_eval.json`` and TensorBoard, and printed.

    :raises Interrupted: when a signal arrives meanwhile (checked at every step)
    """

    def stop_on_signal(*_: Any) -> None:
        if manager.interrupt.signum is not None:
            raise Interrupted

    eval_env = manager.create_envs(1, eval_env=True)
    try:
        episodes_out = evaluate_policy(
            model,
            eval_env,
            n_eval_episodes=episodes,
            deterministic=True,
            return_episode_rewards=True,
            callback=stop_on_signal,
        )
    finally:
        eval_env.close()
    returns = [float(r) for r in episodes_out[0]]  # type: ignore[union-attr]
    lengths = [int(n) for n in episodes_out[1]]  # type: ignore[union-attr]
    mean, std = float(np.mean(returns)), float(np.std(returns))
    summary = {
        "mean_return": mean,
        "std_return": std,
        "returns": returns,
        "lengths": lengths,
        "num_timesteps": model.num_timesteps,
        "wall_time_s": seconds,
        "steps_per_s": steps / max(seconds, 1e-9),
        "time_split_s": time_split(model, manager, seconds),
    }
    files.atomic_text(Path(manager.save_path, "final_eval.json"), json.dumps(summary, indent=2))
    for cb in manager.callbacks:
        if isinstance(cb, EpisodeLogCallback):
            writer = tensorboard_writer(cb)
            if writer is not None:
                writer.add_scalar(FINAL_METRIC, mean, model.num_timesteps)
                writer.flush()
    tb = manager.tensorboard_log
    print(
        f"Final return {mean:.1f} ± {std:.1f} (sd over {episodes} episodes), seed {manager.seed}"
        f"{best_periodic(manager)} | "
        f"{model.num_timesteps} steps in {seconds:.0f} s ({summary['steps_per_s']:.0f} steps/s)\n"
        f"{where_it_stands(manager, mean)}"
        f"Model: {manager.save_path}/{manager.env_name}.zip\nTensorBoard: tensorboard --logdir {tb}"
    )


def time_split(model: PaperDDPG, manager: PaperExperimentManager, seconds: float) -> dict[str, float]:
    """Where the training's ``seconds`` went: gradient updates, periodic evaluations, and the rest (environment
    steps, action selection, the buffer, checkpoints and logs)."""
    updates = getattr(model, "update_seconds", 0.0)
    evaluations = sum(cb.seconds for cb in manager.callbacks if isinstance(cb, AtomicEvalCallback))
    return {"updates": updates, "evaluations": evaluations, "rest": seconds - updates - evaluations}


def best_periodic(manager: PaperExperimentManager) -> str:
    """ ", best periodic evaluation X at step N" from the evaluation callback's history (empty without one)."""
    for cb in manager.callbacks:
        if isinstance(cb, EvalCallback) and cb.evaluations_results:
            means = [float(np.mean(r)) for r in cb.evaluations_results]
            best = int(np.argmax(means))
            return f"; best periodic evaluation {means[best]:.1f} at step {cb.evaluations_timesteps[best]}"
    return ""


def where_it_stands(manager: PaperExperimentManager, final: float) -> str:
    """How the final return compares with the documented seeds of the same entry (a line, or empty).

    Only for a run of a documented entry as documented: the packaged file, no ``-params`` other than
    ``num_threads``, the same total steps.
    """
    reference = cfg.reference_returns(manager.entry)
    args = manager.args
    changed = [h for h in args.hyperparams if not h.startswith("num_threads:")] or args.conf_file
    if reference is None or changed or reference["n_timesteps"] != manager.n_timesteps:
        return ""
    returns = sorted(reference["returns"])
    if final < returns[0]:
        verdict = "below all of them"
    elif final > returns[-1]:
        verdict = "above all of them"
    else:
        verdict = f"above {sum(r < final for r in returns)} of them"
    return (
        f"The {len(returns)} documented seeds of {manager.entry} ({reference['n_timesteps']:,} steps) ended at "
        f"{returns[0]:,.0f} to {returns[-1]:,.0f} (mean {np.mean(returns):,.0f}): this run is {verdict}.\n"
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.resume is not None:  # the run continues as it was started: only a new total, threads, output
            if not Path(args.resume).is_dir():
                raise UsageError(f"resume={args.resume!r} is invalid: not a run folder")
            saved = saved_args(Path(args.resume))
            refused = [
                f"{key}={getattr(args, key)!r}"
                for key in sorted(given_flags(argv) - RESUME_FLAGS)
                if key in saved and without_threads(getattr(args, key)) != without_threads(saved[key])
            ]
            if refused:  # a flag equal to the run's own (the first command repeated with --resume) is no change
                raise UsageError(
                    f"{refused[0]} is invalid with --resume: a resumed run keeps the settings it started with (it "
                    "may change -n, its new total, --num-threads, -params num_threads:N, --verbose and -P)"
                )
            threads = [h for h in args.hyperparams if h.startswith("num_threads:")]
            keep = given_flags(argv) & RESUME_FLAGS
            vars(args).update({k: v for k, v in saved.items() if k not in keep})
            saved_threads = [h for h in args.hyperparams if h not in without_threads(args.hyperparams)]
            args.hyperparams = without_threads(args.hyperparams) + (threads or saved_threads)
        check_args(args)
        resolved = resolve_config(args)
    except (UsageError, cfg.ConfigError) as error:
        fail(str(error))
    if args.video_freq > 0:
        os.environ.setdefault("MUJOCO_GL", "egl")  # off-screen rendering for the training videos
    if args.seed < 0:
        args.seed = int(np.random.SeedSequence().generate_state(1)[0])
    set_random_seed(args.seed)
    if args.num_threads > 0:
        resolved["num_threads"] = args.num_threads
    interrupt = InterruptFlag().install()
    entry = args.entry or args.env
    manager = PaperExperimentManager(
        args,
        args.algo,
        args.env,
        args.log_folder,
        tensorboard_log=args.tensorboard_log,
        n_timesteps=resolved["n_timesteps"],
        eval_freq=args.eval_freq,
        n_eval_episodes=args.eval_episodes,
        save_freq=args.save_freq,
        trained_agent=args.trained_agent,
        optimize_hyperparameters=args.optimize_hyperparameters,
        storage=args.storage,
        study_name=args.study_name,
        n_trials=args.n_trials,
        n_jobs=args.n_jobs,
        sampler=args.sampler,
        pruner=args.pruner,
        n_startup_trials=args.n_startup_trials,
        n_evaluations=args.n_evaluations,
        uuid_str=f"_{os.urandom(4).hex()}" if args.uuid else "",
        seed=args.seed,
        log_interval=args.log_interval,
        save_replay_buffer=args.save_replay_buffer,
        verbose=args.verbose,
        vec_env_type=args.vec_env,
        n_eval_envs=args.n_eval_envs,
        device=args.device,
        config=None,
        show_progress=args.progress or sys.stdout.isatty(),
        resolved=resolved,
        resume_dir=Path(args.resume) if args.resume else None,
        interrupt=interrupt,
        entry=entry,
    )
    return run(manager, args)


def setup(manager: PaperExperimentManager) -> tuple[PaperDDPG, dict[str, Any]] | None:
    """Build env and model; a failure before the first step is one line, exit 2, and no new run folder."""
    log_folder = Path(manager.log_folder)
    new_folders = [f for f in (log_folder, log_folder / manager.algo) if not f.exists()]
    try:
        return manager.setup_experiment()
    except UsageError as error:
        fail(str(error))
    except Exception as error:  # anything the checks could not foresee (the env's own constructor, torch, ...)
        if manager.resume_dir is None:
            shutil.rmtree(manager.save_path, ignore_errors=True)
            for folder in reversed(new_folders):  # the log folders this run created, if nothing else is in them
                with contextlib.suppress(OSError):
                    folder.rmdir()
        reason = (str(error).splitlines() or [""])[0][:200]
        fail(f"the run could not be built: {type(error).__name__}: {reason}")


FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)  # no space: the disk, a file size limit, a quota


def run(manager: PaperExperimentManager, args: argparse.Namespace) -> int:
    results = setup(manager)
    if results is None:
        with zoo_uses_our_algos():
            manager.hyperparameters_optimization()
        return 0
    model, _ = results
    try:
        return train_and_evaluate(manager, model, args)
    except OSError as error:
        if error.errno not in FULL:
            raise
        print(
            f"error: {error.strerror} writing {error.filename or 'a file'}: every file written before is whole; free "
            f"space and go on with: python -m sb3_cheetah.train --resume {manager.save_path}",
            file=sys.stderr,
        )
        return 1


def train_and_evaluate(manager: PaperExperimentManager, model: PaperDDPG, args: argparse.Namespace) -> int:
    """Train, save and evaluate; a signal in any phase leaves a checkpoint of the step it came at or the trained
    model, and a resume command that goes on from there."""
    start_steps, start = model.num_timesteps if args.resume else 0, time.perf_counter()
    interrupt = manager.interrupt
    resume = f"python -m sb3_cheetah.train --resume {manager.save_path}"
    if not manager.evaluate_only:
        try:
            manager.learn(model)
        finally:
            for cb in manager.callbacks:
                if isinstance(cb, EvalCallback):
                    cb.eval_env.close()
        if interrupt.signum is not None and model.num_timesteps < manager.n_timesteps:
            assert manager.checkpoint is not None
            steps = manager.checkpoint.last_steps
            where = manager.checkpoint.last_checkpoint
            print(f"Interrupted at step {steps}: checkpoint {where}. Resume with: {resume}", file=sys.stderr)
            return interrupt.exit_code
        manager.save_trained_model(model)  # also when a signal came after the last step (a periodic evaluation)
    seconds = time.perf_counter() - start
    if interrupt.signum is None:
        with contextlib.suppress(Interrupted):
            summarize(model, manager, args.final_eval_episodes, seconds, model.num_timesteps - start_steps)
    if interrupt.signum is not None:
        print(
            f"Interrupted after training: the trained model is {manager.save_path}/{manager.env_name}.zip; the final "
            f"evaluation runs with: {resume}",
            file=sys.stderr,
        )
        return interrupt.exit_code
    interrupt.restore()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
