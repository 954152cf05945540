"""``python -m sb3_cheetah.tune``: search DDPG's settings for HalfCheetah-v5 within 50,000 steps, over seeds.

**Search.** One Optuna study (multivariate TPE) over the settings in :func:`sample`: buffer size, batch size and
gradient steps per environment step, actor and critic learning rates, τ, γ, initial random steps, the paper's
three noises and their scale, network sizes and the init scheme. The algorithm stays DDPG: one critic, a
deterministic actor, target networks, a FIFO buffer. A trial trains its setting on every tuning seed
(``--seeds``: seeds reserved for tuning, never used to report a result) through ``python -m sb3_cheetah.train``
and its value is the mean over those seeds of the final deterministic return (10 episodes each; three seeds by
default, so that one seed that flips onto its back or one lucky seed does not decide a ranking). While a run
trains, its periodic evaluations are reported to the trial; Optuna's :class:`~optuna.pruners.MedianPruner` stops
a trial that is below the median of earlier trials at the same step (from 25,000 steps on), so compute goes to
promising settings; the settings of ``--enqueue`` run whole (designed points: an ablation's).

**Confirm.** ``--confirm K`` reruns the K best settings of the search on further tuning seeds (a second study),
so that the setting chosen rests on more seeds than one lucky pair. ``--best`` prints the setting with the
highest mean over all its tuning seeds as a ``ddpg.yml`` entry (``--best --trial N``: search trial N's setting).
Which of them becomes the default is decided on fresh seeds, outside the search (this project's own rounds:
``study/holdout.py``).

``--study`` names the search (its confirm study adds ``-confirm``); ``--enqueue FILE`` names a YAML file whose
``enqueue`` list of settings (in this search space, as a trial's parameters) runs first, each once, before TPE's
own samples (this project's search: ``--study sb3_cheetah-tune-3 --enqueue study/tuning.yml``). Finished trials
are recorded in ``--ledger`` (``docs/trials`` under the current folder), and a search resumes from it.

Storage, workers, heartbeats and resuming work as in :mod:`sb3_cheetah.sweep` (SQLite by default, the same
command with a PostgreSQL ``--storage`` on other machines joins the search; a dead worker's trial is retried).
A designed point run again takes each seed that a failed attempt at it finished from the record
(:func:`recorded_seed`), so a fresh machine with the record alone trains only the seeds that did not finish.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages import fail_stale_trials
from optuna.trial import TrialState

from sb3_cheetah import config as cfg
from sb3_cheetah import ledger, private, shipping
from sb3_cheetah.children import (
    ENV_ID,
    fresh_folder,
    interruptible,
    open_storage,
    read_curves,
    run_workers,
    store_curves,
    train_command,
    train_or_go_on,
    trial_curves,
)
from sb3_cheetah.errors import fail
from sb3_cheetah.policies import INIT_SCHEMES

SEARCH_STUDY = "sb3_cheetah-tune"  # --study; its confirm study adds "-confirm"
BASE_ENTRY = "HalfCheetah-v5-paper"
NETS = {"256-256": [256, 256], "400-300": [400, 300]}
# Batch size × gradient steps per environment step (at most 256 samples per step): small batches with 2–4 updates
# beside the one-update ones, which a first search found behind them.
UPDATES = {
    "32x1": (32, 1),
    "64x1": (64, 1),
    "128x1": (128, 1),
    "256x1": (256, 1),
    "64x2": (64, 2),
    "128x2": (128, 2),
    "32x2": (32, 2),
    "32x3": (32, 3),
    "32x4": (32, 4),
}
NOISES = ("ornstein-uhlenbeck", "gaussian", "adaptive-gaussian")
SCHEDULES = ("constant", "linear")
# Layer normalisation of the critic's hidden layers (PaperPolicy's layer_norm): a later choice, see completed().
LAYER_NORMS = ("none", "critic")


def overrides(params: dict[str, Any], space: Space | None = None) -> dict[str, Any]:
    """The ``-params`` overrides of a trial's parameters in ``space`` (default: :data:`DDPG`)."""
    space = space or DDPG
    return space.sample(optuna.trial.FixedTrial(space.completed(params)))  # type: ignore[arg-type]


def completed(params: dict[str, Any]) -> dict[str, Any]:
    """A trial's parameters with the choices that joined the space after it ran, as it ran (no layer norm), so a
    study whose first trials ran without a choice goes on with it."""
    return {"layer_norm": "none", **params}


def noise(kind: str, scale: float) -> dict[str, Any]:
    """The paper's three noises at one scale: OU θ = 1, dt = 1 with uniform increments (section 4.0.1, Table 8),
    Gaussian σ (Table 6), adaptive Gaussian from σ_max = scale to 0 over 50,000 steps (eq. 9, Table 7)."""
    if kind == "ornstein-uhlenbeck":
        return {"type": kind, "theta": 1.0, "sigma": scale, "mean": 0.0, "dt": 1.0, "increments": "uniform"}
    if kind == "gaussian":
        return {"type": kind, "sigma": scale, "mean": 0.0}
    return {"type": kind, "sigma_max": scale, "sigma_min": 0.0, "decay_period": 50_000, "mean": 0.0}


def sample(trial: optuna.Trial) -> dict[str, Any]:
    """The search space: a trial's setting as ``-params`` overrides of the paper's entry."""
    batch, steps = UPDATES[str(trial.suggest_categorical("update", list(UPDATES)))]
    kind = str(trial.suggest_categorical("noise", list(NOISES)))
    scale = trial.suggest_float("noise_scale", 0.05, 0.4, log=True)
    actor_lr = trial.suggest_float("actor_lr", 1e-4, 3e-3, log=True)
    critic_lr = trial.suggest_float("critic_lr", 1e-4, 3e-3, log=True)
    # "linear": SB3's LinearSchedule from the rate to 0 over the run (the zoo's lin_<rate>), so that the final
    # policy, the one evaluated, is not caught mid-oscillation by full-size steps.
    linear = trial.suggest_categorical("lr_schedule", list(SCHEDULES)) == "linear"
    return {
        "buffer_size": trial.suggest_categorical("buffer_size", [10_000, 25_000, 50_000]),
        "learning_starts": trial.suggest_categorical("learning_starts", [1_000, 2_500, 5_000, 10_000]),
        "batch_size": batch,
        "gradient_steps": steps,
        "learning_rate": f"lin_{actor_lr}" if linear else actor_lr,
        "critic_learning_rate": f"lin_{critic_lr}" if linear else critic_lr,
        "tau": trial.suggest_float("tau", 1e-3, 5e-2, log=True),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995]),
        "noise": noise(kind, scale),
        "policy_kwargs": {
            "net_arch": NETS[str(trial.suggest_categorical("net_arch", list(NETS)))],
            "init": trial.suggest_categorical("init", list(INIT_SCHEMES)),
            **layer_norm(str(trial.suggest_categorical("layer_norm", list(LAYER_NORMS)))),
        },
    }


def layer_norm(choice: str) -> dict[str, str]:
    """The policy keyword of a layer-norm choice; none for ``"none"``, so that the settings of the trials from
    before the choice joined the space (they ran without, see :func:`overrides`) keep their commands."""
    return {} if choice == "none" else {"layer_norm": choice}


def describe(params: dict[str, Any]) -> str:
    """A trial's setting in a few words."""
    batch, steps = UPDATES[params["update"]]
    rates = f"lr {params['actor_lr']:.1e}/{params['critic_lr']:.1e}" + (
        " (linear to 0)" if params["lr_schedule"] == "linear" else ""
    )
    return (
        f"{params['net_arch']}, batch {batch} × {steps} step(s), buffer {params['buffer_size']:,}, "
        f"random {params['learning_starts']:,}, {rates}, "
        f"τ {params['tau']:.4f}, γ {params['gamma']}, {params['noise']} {params['noise_scale']:.3f}, "
        f"init {params['init']}" + ("" if params.get("layer_norm", "none") == "none" else ", critic layer norm")
    )


def describe_params(params: dict[str, Any]) -> str:
    """A trial's parameters as ``name value`` pairs (a space without a description of its own)."""
    return ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in params.items())


# More learning per environment step (docs/sample-efficiency.md): the default entry with more updates on each step,
# n-step targets, resets, a wider critic, Adam's β1, and its rates, τ and noise searched again.
SE_UPDATES = {"32x4": (32, 4), "32x6": (32, 6), "32x8": (32, 8), "64x4": (64, 4), "64x6": (64, 6), "128x4": (128, 4)}
SE_CRITICS = {"400-300": [400, 300], "512-512": [512, 512], "1024-1024": [1024, 1024]}


def sample_efficient(trial: optuna.Trial) -> dict[str, Any]:
    """The ``sample-efficient`` space: overrides of the earlier default entry (``HalfCheetah-v5-layernorm``), whose
    other settings (buffer 50,000, 5,000 random steps, γ 0.99, the paper's init, the critic layer-normalised) stay."""
    batch, steps = SE_UPDATES[str(trial.suggest_categorical("update", list(SE_UPDATES)))]
    actor_lr = trial.suggest_float("actor_lr", 5e-5, 1e-3, log=True)
    critic_lr = trial.suggest_float("critic_lr", 3e-4, 5e-3, log=True)
    beta1 = trial.suggest_categorical("beta1", [0.9, 0.5])  # CrossQ's 0.5 for fast-moving targets
    critic = SE_CRITICS[str(trial.suggest_categorical("critic", list(SE_CRITICS)))]
    return {
        "batch_size": batch,
        "gradient_steps": steps,
        "learning_rate": f"lin_{actor_lr}",
        "critic_learning_rate": f"lin_{critic_lr}",
        "tau": trial.suggest_float("tau", 1e-3, 2e-2, log=True),
        "n_steps": trial.suggest_categorical("n_steps", [1, 2, 3, 5]),
        "reset_interval": trial.suggest_categorical("reset_interval", [0, 10_000, 15_000, 25_000]),
        "noise": noise("adaptive-gaussian", trial.suggest_float("noise_scale", 0.03, 0.2, log=True)),
        "policy_kwargs": {
            # The default's own networks and Adam are no override: its point is the default entry itself.
            **({} if critic == [400, 300] else {"net_arch": {"pi": [400, 300], "qf": critic}}),
            "layer_norm": trial.suggest_categorical("layer_norm", ["critic", "both"]),
            **({} if beta1 == 0.9 else {"optimizer_kwargs": {"betas": [beta1, 0.999]}}),
        },
    }


# CrossQ's update for DDPG (docs/sample-efficiency.md): no target networks and a batch-renormalised critic, so a
# larger batch and fewer updates a step; its batch, rates, β1, critic width and noise searched.
CROSSQ_UPDATES = {"256x1": (256, 1), "128x2": (128, 2), "256x2": (256, 2), "512x1": (512, 1)}


def crossq(trial: optuna.Trial) -> dict[str, Any]:
    """The ``crossq`` space: overrides of the earlier default entry (``HalfCheetah-v5-layernorm``) that give it
    CrossQ's update (``target_networks=False``, ``batch_norm``; Bhatt et al. 2024); its other settings (buffer
    50,000, 5,000 random steps, γ 0.99, the paper's init, the adaptive Gaussian noise) stay."""
    batch, steps = CROSSQ_UPDATES[str(trial.suggest_categorical("update", list(CROSSQ_UPDATES)))]
    actor_lr = trial.suggest_float("actor_lr", 1e-4, 3e-3, log=True)
    critic_lr = trial.suggest_float("critic_lr", 3e-4, 3e-3, log=True)
    linear = trial.suggest_categorical("lr_schedule", list(SCHEDULES)) == "linear"
    beta1 = trial.suggest_categorical("beta1", [0.5, 0.9])  # CrossQ's 0.5 first
    critic = SE_CRITICS[str(trial.suggest_categorical("critic", list(SE_CRITICS)))]
    # λ of the actor's pre-tanh penalty (PaperPolicy; SAC's first version: 1e-3): a later choice
    penalty = float(trial.suggest_categorical("pre_tanh_penalty", [0.0, 1e-3, 1e-2]))
    # τ̄ of the acting actor's Polyak average (PaperDDPG's actor_average): a later choice
    average = float(trial.suggest_categorical("actor_average", [0.0, 0.002, 0.005]))
    return {
        "batch_size": batch,
        "gradient_steps": steps,
        "learning_rate": f"lin_{actor_lr}" if linear else actor_lr,
        "critic_learning_rate": f"lin_{critic_lr}" if linear else critic_lr,
        "target_networks": False,
        "policy_delay": trial.suggest_categorical("policy_delay", [1, 2, 3]),  # CrossQ's 3; a later choice
        **({"actor_average": average} if average else {}),  # 0: the command as before the choice joined
        "noise": noise("adaptive-gaussian", trial.suggest_float("noise_scale", 0.03, 0.3, log=True)),
        "policy_kwargs": {
            "layer_norm": "none",
            "batch_norm": True,
            **({"pre_tanh_penalty": penalty} if penalty else {}),  # 0: the command as before the choice joined
            "net_arch": {"pi": [400, 300], "qf": critic},
            **({} if beta1 == 0.9 else {"optimizer_kwargs": {"betas": [beta1, 0.999]}}),
        },
    }


def crossq_completed(params: dict[str, Any]) -> dict[str, Any]:
    """A ``crossq`` trial's parameters with the choices that joined the space after it ran, as it ran (an actor
    update with each critic update, no pre-tanh penalty, the actor itself acting)."""
    return {"policy_delay": 1, "pre_tanh_penalty": 0.0, "actor_average": 0.0, **params}


@dataclass(frozen=True)
class Space:
    """A search space: the ``ddpg.yml`` entry its overrides change, how a trial samples them, how a trial's
    parameters read, and the parameters of trials from before a choice joined it (as they ran)."""

    base_entry: str
    sample: Callable[[optuna.Trial], dict[str, Any]]
    describe: Callable[[dict[str, Any]], str]
    completed: Callable[[dict[str, Any]], dict[str, Any]] = dict


DDPG = Space(BASE_ENTRY, sample, describe, completed)
SPACES = {
    "ddpg": DDPG,
    "sample-efficient": Space("HalfCheetah-v5-layernorm", sample_efficient, describe_params),
    "crossq": Space("HalfCheetah-v5-layernorm", crossq, describe_params, crossq_completed),
}


class Objective:
    """Train one setting on each tuning seed in turn; the value is the mean final return over the seeds.

    :param seeds: the tuning seeds
    :param out: folder for run folders
    :param extra: ``-params`` items applied first (e.g. ``num_threads:1``)
    :param n_timesteps: total steps of each run (50,000: the paper's budget)
    :param eval_freq: steps between periodic evaluations
    :param prune: report after each seed and let the study's pruner stop the trial
    :param space: the search space
    """

    def __init__(
        self,
        seeds: list[int],
        out: Path,
        extra: list[str],
        n_timesteps: int,
        eval_freq: int,
        prune: bool,
        space: Space = DDPG,
    ) -> None:
        self.seeds, self.out, self.extra = seeds, out, extra
        self.n_timesteps, self.eval_freq, self.prune, self.space = n_timesteps, eval_freq, prune, space

    def __call__(self, trial: optuna.Trial) -> float:
        if not self.prune and not trial.user_attrs.get("enqueued"):
            # Confirming: only the enqueued best settings run, never a fresh sample.
            raise optuna.TrialPruned("not an enqueued setting")
        params = self.space.sample(trial)
        trial.set_user_attr("setting", self.space.describe(trial.params))
        trial.set_user_attr("space", next(name for name, s in SPACES.items() if s is self.space))
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("seeds", self.seeds)
        values: list[float] = []
        for i, seed in enumerate(self.seeds):
            on_eval = self.pruning(trial, i) if self.prune and not designed(trial) else None
            folder = fresh_folder(self.out / f"trial_{trial.number}" / f"seed_{seed}")
            entry = self.space.base_entry
            cmd = train_command(entry, params, seed, folder, self.extra, self.n_timesteps, self.eval_freq)
            if on_eval is None and (done := recorded_seed(trial, seed, cmd, folder, self.space)) is not None:
                values.append(take_seed(trial, done, seed))  # finished before an interrupt, on any machine
                trial.set_user_attr("returns", values)
                continue
            # The same setting's runs of an interrupted attempt (a point run again) go on where they stopped.
            earlier = self.out.glob(f"trial_*/seed_{seed}*")
            run, final = train_or_go_on(cmd, folder, earlier, on_eval=on_eval, study=trial.study)
            trial.set_user_attr(f"command_{seed}", shipping.first_command(run, ENV_ID))
            values.append(float(final["mean_return"]))
            trial.set_user_attr("returns", values)  # final return per seed, in seed order
            trial.set_user_attr(f"run_{seed}", str(run))
            trial.set_user_attr(f"cpu_{seed}", shipping.cpu_of(run, ENV_ID))
            trial.set_user_attr(f"code_{seed}", shipping.trained_by(run, ENV_ID))  # "-dirty": not clean
            trial.set_user_attr(f"steps_per_s_{seed}", round(final["steps_per_s"], 1))
            if "time_split_s" in final:  # seconds of updates, evaluations and the rest
                trial.set_user_attr(f"time_split_{seed}", {k: round(v, 1) for k, v in final["time_split_s"].items()})
            store_curves(trial, f"curves_{seed}", read_curves(run))
        return statistics.fmean(values)

    def pruning(self, trial: optuna.Trial, index: int) -> Callable[[int, float], bool]:
        """Report the periodic evaluations of the ``index``-th seed's run; True when the pruner stops the trial.

        Steps are counted over the trial's seeds in turn (seed ``index`` starts at ``index × n_timesteps``), so the
        pruner compares each trial with the others at the same point of the same seed.
        """

        def on_eval(step: int, value: float) -> bool:
            trial.report(value, index * self.n_timesteps + step)
            return trial.should_prune()

        return on_eval


SEED_ATTRS = ("command", "run", "cpu", "code", "steps_per_s", "time_split")
"""A seed's user attributes in a trial's record (``<name>_<seed>``), beside its place in ``returns``."""


def recorded_seed(
    trial: optuna.Trial, seed: int, cmd: list[str], folder: Path, space: Space | None = None
) -> optuna.trial.FrozenTrial | None:
    """A failed earlier attempt at the trial's setting whose record holds ``seed``'s finished run of the same
    training (its first command is ``cmd`` with that attempt's folder in ``folder``'s place). A fresh machine has
    lost that attempt's folders but not its record (``docs/trials``), so a point run again trains such a seed no
    second time. The setting is compared completed by ``space`` (:func:`same_setting`): an attempt from before a
    choice joined the space lacks it in its parameters. None: none."""
    wanted = shipping.command_line(cmd)
    for other in trial.study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
        seeds, returns = other.user_attrs.get("seeds", []), other.user_attrs.get("returns", [])
        if other.number == trial.number or not same_setting(other.params, trial.params, space) or seed not in seeds:
            continue
        first, run = other.user_attrs.get(f"command_{seed}"), other.user_attrs.get(f"run_{seed}")
        if seeds.index(seed) >= len(returns) or first is None or run is None:
            continue  # the seed did not finish in that attempt
        if first.replace(f" -f {Path(run).parent.parent} ", f" -f {folder} ") == wanted:
            return other
    return None


def take_seed(trial: optuna.Trial, earlier: optuna.trial.FrozenTrial, seed: int) -> float:
    """Copy ``seed``'s record from the ``earlier`` attempt into ``trial`` (and which attempt it came from); its final
    return."""
    attrs = earlier.user_attrs
    for name in SEED_ATTRS:
        if f"{name}_{seed}" in attrs:
            trial.set_user_attr(f"{name}_{seed}", attrs[f"{name}_{seed}"])
    trial.set_user_attr(f"from_trial_{seed}", earlier.number)
    store_curves(trial, f"curves_{seed}", trial_curves(earlier, f"curves_{seed}"))
    return float(attrs["returns"][attrs["seeds"].index(seed)])


def designed(trial: optuna.Trial) -> bool:
    """Whether the trial's setting was given in advance (an ``--enqueue`` point, or the retry of one): such a trial
    runs every seed whole, never pruned, as an ablation's points must."""
    return "fixed_params" in private.trial_system_attrs(trial)


def open_search(
    storage: optuna.storages.BaseStorage, name: str, seed: int, points: list[dict[str, Any]], space: Space | None = None
) -> optuna.Study:
    """Create the search study ``name`` or load it, and enqueue the ``points`` it has not run (each once).

    :param points: settings to try before TPE's own samples (``--enqueue``); the parent of ``--workers`` enqueues
        them once, before its workers start (two workers checking at the same moment would both enqueue a point
        that failed), and its workers pass none
    :param space: the points' search space (its trials' parameters complete as it says; default: the first)
    """
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True, n_startup_trials=10)
    # Periodic evaluations (5 episodes every 5,000 steps) are noisy: no pruning before 25,000 steps of a run.
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=25_000)
    try:
        study = optuna.create_study(
            study_name=name, storage=storage, sampler=sampler, pruner=pruner, direction="maximize"
        )
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=name, storage=storage, sampler=sampler, pruner=pruner)
    if points:
        fail_stale_trials(study)  # an interrupted run's trials first, so that their retry is seen as waiting
        enqueue_once(study, points, space)
    return study


def enqueue_once(study: optuna.Study, points: list[dict[str, Any]], space: Space | None = None) -> None:
    """Enqueue each point unless a trial of the study has run, runs or waits with it (a failed one runs again, and
    goes on from the runs its attempt left: :func:`~sb3_cheetah.children.train_or_go_on`)."""
    live = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING, TrialState.WAITING)
    trials = study.get_trials(deepcopy=False, states=live)
    complete = (space or DDPG).completed
    have = [complete(t.params or t.system_attrs.get("fixed_params", {})) for t in trials]
    for written in points:  # as its trial runs: a choice the file leaves out takes its value from before it joined
        point = written | {k: v for k, v in complete(written).items() if k not in written}  # (TPE would sample it)
        if point not in have:
            study.enqueue_trial(point)


def open_confirm(
    storage: optuna.storages.BaseStorage, search: optuna.Study, top: int, space: Space | None = None
) -> optuna.Study:
    """The confirm study, with the ``top`` best completed search settings enqueued (each once), each whole.

    Whole: a choice that joined the space after a search trial ran takes its value from before it joined
    (``space.completed``). Left out of the enqueued point, Optuna's sampler would draw it, and the confirm would run
    another setting than the search trial's. A waiting point enqueued without it is given up (failed before it
    starts: never recorded) and enqueued whole; a confirm run of another setting never counts for the trial
    (:func:`same_setting`).
    """
    try:
        study = optuna.create_study(study_name=confirm_name(search.study_name), storage=storage, direction="maximize")
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=confirm_name(search.study_name), storage=storage)
    fail_stale_trials(study)
    complete = (space or DDPG).completed
    best = sorted(search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: -(t.value or 0))
    wanted = {t.number: complete(t.params) for t in best[:top]}
    live = {TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING}
    have = set()
    study_id = storage.get_study_id_from_name(study.study_name)
    for t in study.get_trials(deepcopy=False):
        number = t.user_attrs.get("search_trial")
        params = t.params or t.system_attrs.get("fixed_params", {})
        if t.state == TrialState.WAITING and number in wanted and params != wanted[number]:
            storage.set_trial_state_values(
                storage.get_trial_id_from_study_id_trial_number(study_id, t.number), TrialState.FAIL
            )
        elif t.state in live and number in wanted and complete(params) == wanted[number]:  # (ran as it was then)
            have.add(number)
    for number, point in wanted.items():
        if number not in have:
            study.enqueue_trial(point, user_attrs={"search_trial": number, "enqueued": True})
    return study


def same_setting(params: dict[str, Any], other: dict[str, Any], space: Space | None = None) -> bool:
    """Whether two trials' parameters are one setting (each completed by ``space``): a confirm attempt counts for
    its search trial only then."""
    complete = (space or DDPG).completed
    return complete(params) == complete(other)


def confirm_name(search: str) -> str:
    """The study of ``--confirm``'s reruns of search ``search``."""
    return f"{search}-confirm"


def load_points(path: str | None, space: Space | None = None) -> list[dict[str, Any]]:
    """The ``enqueue`` list of an ``--enqueue`` YAML file: settings in this search space, tried first in order."""
    if path is None:
        return []
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise cfg.ConfigError(f"enqueue={path!r} is invalid: {type(error).__name__}: a readable YAML file") from None
    points = data.get("enqueue") if isinstance(data, dict) else None
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise cfg.ConfigError(f"enqueue={path!r} is invalid: a YAML file whose 'enqueue' is a list of settings")
    for point in points:
        try:
            overrides(point, space)
        except (KeyError, ValueError, TypeError) as error:
            raise cfg.ConfigError(f"enqueue={path!r} is invalid: {point} is not a setting of this space") from error
    return points


def sampler_seed(seed: int, worker: int | None) -> int:
    """The sampler's seed in one process: distinct for each worker and machine. TPE draws its first trials at
    random from the seeded generator, so workers with the same seed sample the same settings one after another."""
    return zlib.crc32(f"{seed} {socket.gethostname()} {worker}".encode())


def counted(study: optuna.Study) -> int:
    """Trials that count towards ``--trials``: finished or running (a failed one is retried, not counted)."""
    states = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)
    return len(study.get_trials(deepcopy=False, states=states))


def best_setting(
    storage: str | optuna.storages.BaseStorage,
    name: str = SEARCH_STUDY,
    number: int | None = None,
    space: Space | None = None,
) -> tuple[dict[str, Any], list[float], int]:
    """The best setting of search ``name`` on the tuning seeds: the highest mean final return over all its tuning
    seeds (search and confirm: a confirm run of the same setting, :func:`same_setting`); with ``number``, that
    complete search trial's setting and returns."""
    try:
        search = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        raise cfg.ConfigError(f"study={name!r} is invalid: no such search in its record or database") from None
    per_trial = {
        t.number: (t.params, list(t.user_attrs["returns"]))
        for t in search.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    }
    try:
        confirm = optuna.load_study(study_name=confirm_name(name), storage=storage)
        for t in confirm.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
            params, returns = per_trial[t.user_attrs["search_trial"]]
            if same_setting(t.params, params, space):
                returns.extend(t.user_attrs["returns"])
    except KeyError:
        pass
    if number is None:
        number = max(per_trial, key=lambda n: (len(per_trial[n][1]), statistics.fmean(per_trial[n][1])))
    elif number not in per_trial:
        raise cfg.ConfigError(f"trial={number} is invalid: a complete trial of {name}")
    params, returns = per_trial[number]
    return params, returns, number


def entry_of(params: dict[str, Any], space: Space | None = None) -> dict[str, Any]:
    """A ``ddpg.yml`` entry for a trial's parameters: the space's base entry changed by the sampled overrides."""
    space = space or DDPG
    base = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), space.base_entry, cfg.DEFAULT_FILE)
    entry = cfg.merge(base, overrides(params, space))
    if entry["critic_learning_rate"] == entry["learning_rate"]:
        del entry["critic_learning_rate"]  # the critic takes learning_rate by default
    return entry


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.tune", description=__doc__.split("\n")[0])
    p.add_argument("--study", default=SEARCH_STUDY, help="the search's Optuna study (its reruns: <study>-confirm)")
    p.add_argument("--enqueue", default=None, help="a YAML file whose 'enqueue' list of settings is tried first")
    p.add_argument("--space", default="ddpg", choices=list(SPACES), help="the search space (recorded in the study)")
    p.add_argument("--trials", type=int, default=40, help="search trials in all (finished or running)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002], help="tuning seeds (never reported on)")
    p.add_argument("--confirm", type=int, default=0, help="rerun the K best settings on --seeds instead of searching")
    p.add_argument("--best", action="store_true", help="print the tuned setting as a ddpg.yml entry and exit")
    p.add_argument("--trial", type=int, default=None, help="with --best: this search trial's setting instead")
    p.add_argument("--workers", type=int, default=1, help="local worker processes")
    p.add_argument("--storage", default=None, help="Optuna storage URL (default: sqlite:///<out>/sweeps.db)")
    p.add_argument("--out", default="sweeps", help="folder for run folders and the default SQLite file")
    p.add_argument("--ledger", default="docs/trials", help="folder of the record of finished trials")
    p.add_argument("-n", "--n-timesteps", type=int, default=50_000, help="steps of each training run")
    p.add_argument("-params", "--hyperparams", nargs="+", default=[], help="key:value applied to every run first")
    p.add_argument("--eval-freq", type=int, default=5000)
    p.add_argument("--sampler-seed", type=int, default=0)
    p.add_argument("--heartbeat", type=int, default=10, help="seconds between a running trial's heartbeats")
    p.add_argument("--grace", type=int, default=60, help="seconds without heartbeat before a trial counts as dead")
    p.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)  # the index of a child of --workers
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for key in ("trials", "workers", "heartbeat", "grace", "n_timesteps"):
        if getattr(args, key) < 1:
            return fail(f"{key}={getattr(args, key)} is invalid: an integer >= 1")
    space = SPACES[args.space]
    try:
        points = load_points(args.enqueue, space)
        out, url, storage = open_storage(args)
    except cfg.ConfigError as error:
        return fail(str(error))
    record = Path(args.ledger)
    if args.best:
        try:  # from what is recorded: a fresh machine has the record, not the database
            ledger.sync(storage, record, [args.study, confirm_name(args.study)])
            params, returns, number = best_setting(storage, args.study, args.trial, SPACES[args.space])
        except cfg.ConfigError as error:
            return fail(str(error))
        print(f"# search trial {number}: final returns {[round(r) for r in returns]} on the tuning seeds")
        print(yaml.safe_dump(entry_of(params, space), sort_keys=False, default_flow_style=None), end="")
        return 0

    if args.worker is None:  # what is recorded is done: a fresh machine goes on from the committed record
        ledger.sync(storage, record, [args.study, confirm_name(args.study)])
    seed = sampler_seed(args.sampler_seed, args.worker)
    search = open_search(storage, args.study, seed, points if args.worker is None else [], space)
    # A trial another worker has just begun has its parameters but not yet its space: not counted
    began = [
        t for t in search.get_trials(deepcopy=False) if t.params and (t.state.is_finished() or "space" in t.user_attrs)
    ]
    spaces = {t.user_attrs.get("space", "ddpg") for t in began}
    if spaces - {args.space}:
        return fail(f"space={args.space!r} is invalid: {args.study}'s trials searched {', '.join(sorted(spaces))}")
    study = open_confirm(storage, search, args.confirm, space) if args.confirm else search
    if args.workers > 1 and args.worker is None:
        child = [*(argv if argv is not None else sys.argv[1:]), "--workers", "1", "--worker"]
        return run_workers([[sys.executable, "-m", "sb3_cheetah.tune", *child, str(i)] for i in range(args.workers)])
    folder = out / "tune" / ("confirm" if args.confirm else "search")
    prune = not args.confirm
    objective = Objective(args.seeds, folder, args.hyperparams, args.n_timesteps, args.eval_freq, prune, space)
    while True:
        fail_stale_trials(study)  # a dead worker's trial: failed, then enqueued again by the retry callback
        waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        if args.confirm and not waiting:
            break
        if not args.confirm and counted(study) >= args.trials:
            break
        try:
            study.optimize(objective, n_trials=1, catch=(RuntimeError,))
        finally:  # an interrupted trial too: the seeds it finished reach the record, for a fresh machine
            ledger.save(study, record)
    done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    print(f"{study.study_name}: {done} trials complete ({url})")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(interruptible(main))
