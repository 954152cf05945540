"""Hyperparameter files: zoo-shaped YAML whose keys are ``PaperDDPG``'s keyword arguments, checked by one schema.

A file maps env ids (or any entry name, e.g. ``HalfCheetah-v5-paper``) to an entry, as rl_zoo3's
``hyperparams/ddpg.yml`` does. An entry's keys are the keyword names of :class:`~sb3_cheetah.PaperDDPG`
(``buffer_size``, ``learning_rate``, ``critic_learning_rate``, ``optimizer``, ``replay_buffer_kwargs``,
``policy_kwargs`` with ``net_arch``, ``init``, ``final_layer_bound``, ``layer_norm``, ``batch_norm``,
``pre_tanh_penalty``, ``optimizer_kwargs``),
plus the zoo's ``n_timesteps``, ``n_envs``, ``env_kwargs`` and ``noise_type``/``noise_std``. ``noise`` is a
mapping whose ``type`` picks a class from :data:`~sb3_cheetah.noise.NOISE_CLASSES` and whose other keys are that
class's keyword arguments. A setting an entry leaves out gets the constructor's default: the schema reads its
defaults from the constructors' signatures, so there is one default per setting.

The schema is a set of pydantic models (strict types, ``extra="forbid"``): a well-kept library already does the
type and range checks, the discriminated union for ``noise.type`` and the error locations, where a hand-written
checker would be a second validation library to maintain. Every error becomes a :class:`ConfigError` whose
message is one line naming the YAML key, the value and what is allowed. Files are read with
:func:`yaml.safe_load` and names are looked up in explicit registries: nothing is ever evaluated.
"""

from __future__ import annotations

import copy
import functools
import inspect
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PlainValidator, ValidationError
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.utils import LinearSchedule

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.buffers import FIFOReplayBuffer
from sb3_cheetah.noise import NOISE_CLASSES, AdaptiveGaussianNoise, GaussianNoise, Increments, OrnsteinUhlenbeckNoise
from sb3_cheetah.policies import OPTIMIZERS, InitScheme, LayerNormChoice, PaperPolicy

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
DEFAULT_FILE = HYPERPARAMS_DIR / "ddpg.yml"
REFERENCE_FILE = HYPERPARAMS_DIR / "holdout.yml"


class ConfigError(ValueError):
    """A bad setting: ``str(error)`` is the one line shown to the user."""


def reference_returns(entry: str) -> dict[str, Any] | None:
    """The documented holdout returns of an entry of ``ddpg.yml`` (``holdout.yml``: seeds, returns, steps)."""
    if not REFERENCE_FILE.is_file():
        return None
    data = yaml.safe_load(REFERENCE_FILE.read_text()) or {}
    found = data.get(entry)
    return found if isinstance(found, dict) and found.get("returns") else None


# ---------------------------------------------------------------- the schema
def default(function: Callable[..., Any], name: str) -> Any:
    """The default of keyword ``name`` in ``function``'s signature: the schema's defaults are the constructors'."""
    return inspect.signature(function).parameters[name].default


ALGORITHM = PaperDDPG.__init__
Strict = ConfigDict(extra="forbid", strict=True)
PositiveInt = Annotated[int, Field(ge=1)]
Number = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
LINEAR = re.compile(r"lin_(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _rate(value: Any) -> float | str:
    """A learning rate: a number > 0, or the zoo's linear schedule ``lin_<initial>`` (to 0 at the end)."""
    if isinstance(value, str) and LINEAR.fullmatch(value):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < float("inf"):
        return float(value)
    raise ValueError("a number > 0 or 'lin_<number>'")


Rate = Annotated[float | str, PlainValidator(_rate)]


class OUNoiseSpec(BaseModel):
    """:class:`~sb3_cheetah.noise.OrnsteinUhlenbeckNoise`'s keywords (a list: one value per action dimension)."""

    model_config = Strict
    type: Literal["ornstein-uhlenbeck"]
    mean: Number | list[Number] = default(OrnsteinUhlenbeckNoise, "mean")
    sigma: NonNegative | list[NonNegative] = default(OrnsteinUhlenbeckNoise, "sigma")
    theta: NonNegative = default(OrnsteinUhlenbeckNoise, "theta")
    dt: Positive = default(OrnsteinUhlenbeckNoise, "dt")
    initial_noise: Number | list[Number] | None = default(OrnsteinUhlenbeckNoise, "initial_noise")
    increments: Increments = default(OrnsteinUhlenbeckNoise, "increments")


class GaussianNoiseSpec(BaseModel):
    """:class:`~sb3_cheetah.noise.GaussianNoise`'s keywords."""

    model_config = Strict
    type: Literal["gaussian"]
    mean: Number | list[Number] = default(GaussianNoise, "mean")
    sigma: NonNegative | list[NonNegative] = default(GaussianNoise, "sigma")


class AdaptiveNoiseSpec(BaseModel):
    """:class:`~sb3_cheetah.noise.AdaptiveGaussianNoise`'s keywords."""

    model_config = Strict
    type: Literal["adaptive-gaussian"]
    sigma_max: NonNegative = default(AdaptiveGaussianNoise, "sigma_max")
    sigma_min: NonNegative = default(AdaptiveGaussianNoise, "sigma_min")
    decay_period: PositiveInt = default(AdaptiveGaussianNoise, "decay_period")
    mean: Number | list[Number] = default(AdaptiveGaussianNoise, "mean")


NoiseSpec = Annotated[OUNoiseSpec | GaussianNoiseSpec | AdaptiveNoiseSpec, Field(discriminator="type")]
NOISE_SPECS: dict[str, type[BaseModel]] = {
    "ornstein-uhlenbeck": OUNoiseSpec,
    "gaussian": GaussianNoiseSpec,
    "adaptive-gaussian": AdaptiveNoiseSpec,
}


class NetArch(BaseModel):
    """Separate sizes for the actor (``pi``) and the critic (``qf``)."""

    model_config = Strict
    pi: Annotated[list[PositiveInt], Field(min_length=1)]
    qf: Annotated[list[PositiveInt], Field(min_length=1)]


class PolicyKwargs(BaseModel):
    """:class:`~sb3_cheetah.policies.PaperPolicy`'s keywords."""

    model_config = Strict
    net_arch: Annotated[list[PositiveInt], Field(min_length=1)] | NetArch | None = None
    init: InitScheme = default(PaperPolicy.__init__, "init")
    final_layer_bound: Positive = default(PaperPolicy.__init__, "final_layer_bound")
    layer_norm: LayerNormChoice = default(PaperPolicy.__init__, "layer_norm")
    batch_norm: bool = default(PaperPolicy.__init__, "batch_norm")
    pre_tanh_penalty: NonNegative = default(PaperPolicy.__init__, "pre_tanh_penalty")
    # Adam's betas as YAML writes them: a list of two numbers (YAML has no tuples).
    optimizer_kwargs: dict[str, bool | Number | Annotated[tuple[Number, Number], Field(strict=False)]] | None = None


class BufferKwargs(BaseModel):
    """:class:`~sb3_cheetah.buffers.FIFOReplayBuffer`'s keywords."""

    model_config = Strict
    timeout_as_terminal: bool = default(FIFOReplayBuffer.__init__, "timeout_as_terminal")


class Entry(BaseModel):
    """One entry: :class:`~sb3_cheetah.PaperDDPG`'s keywords and the zoo's run keys."""

    model_config = Strict
    n_timesteps: PositiveInt | None = None
    n_envs: PositiveInt = 1
    env_kwargs: dict[str, Any] = {}  # the zoo's enjoy updates its own with it
    policy: Literal["MlpPolicy"] = default(ALGORITHM, "policy")
    learning_rate: Rate = default(ALGORITHM, "learning_rate")
    critic_learning_rate: Rate | None = default(ALGORITHM, "critic_learning_rate")
    optimizer: Literal[tuple(OPTIMIZERS)] = default(ALGORITHM, "optimizer")  # type: ignore[valid-type]
    buffer_size: PositiveInt = default(ALGORITHM, "buffer_size")
    replay_buffer_kwargs: BufferKwargs = BufferKwargs()
    optimize_memory_usage: bool = default(ALGORITHM, "optimize_memory_usage")
    learning_starts: Annotated[int, Field(ge=0)] = default(ALGORITHM, "learning_starts")
    batch_size: PositiveInt = default(ALGORITHM, "batch_size")
    tau: Annotated[float, Field(gt=0, le=1)] = default(ALGORITHM, "tau")
    gamma: Annotated[float, Field(ge=0, le=1)] = default(ALGORITHM, "gamma")
    # A list is accepted for the pair (YAML has no tuples); gradient_steps -1: as many as environment steps.
    train_freq: PositiveInt | Annotated[tuple[PositiveInt, Literal["step", "episode"]], Field(strict=False)] = default(
        ALGORITHM, "train_freq"
    )
    gradient_steps: Annotated[int, Field(ge=1)] | Literal[-1] = default(ALGORITHM, "gradient_steps")
    noise: NoiseSpec | None = None
    noise_type: Literal["normal", "ornstein-uhlenbeck"] | None = None  # the zoo's keys, turned into noise
    noise_std: NonNegative | None = None
    policy_kwargs: PolicyKwargs = PolicyKwargs()
    fast: bool = default(ALGORITHM, "fast")
    num_threads: PositiveInt | None = default(ALGORITHM, "num_threads")
    n_steps: PositiveInt = default(ALGORITHM, "n_steps")
    reset_interval: Annotated[int, Field(ge=0)] = default(ALGORITHM, "reset_interval")
    target_networks: bool = default(ALGORITHM, "target_networks")
    policy_delay: PositiveInt = default(ALGORITHM, "policy_delay")
    actor_average: Annotated[float, Field(ge=0, le=1)] = default(ALGORITHM, "actor_average")


# Where an unknown key is reported, the keys allowed there.
SECTIONS: dict[str, type[BaseModel]] = {
    "": Entry,
    "policy_kwargs": PolicyKwargs,
    "replay_buffer_kwargs": BufferKwargs,
    "policy_kwargs.net_arch": NetArch,
}

# rl_zoo3 keys that name Python objects or image pipelines. They are refused rather than dropped: the zoo builds
# them from strings, which this package never turns into code.
ZOO_KEYS_REFUSED = {
    "env_wrapper": "the zoo imports wrappers by name; wrap the environment in Python and use PaperDDPG directly",
    "callback": "the zoo imports callbacks by name; pass callback= to PaperDDPG.learn in Python",
    "vec_env_wrapper": "the zoo imports wrappers by name; wrap the VecEnv in Python and use PaperDDPG directly",
    "frame_stack": "frame stacking is for image observations; HalfCheetah's are states",
    "normalize": "VecNormalize runs through SB3 in Python (PaperDDPG supports it); the CLI trains on raw observations",
}


def one_line(error: ValidationError, data: dict[str, Any]) -> ConfigError:
    """pydantic's first error as ``key=value is invalid: what is allowed`` (the key as written in the YAML)."""
    errors = error.errors(include_url=False)
    # A union reports one error per member: the one that got deepest into the value says most (a list's item).
    first = max(errors, key=lambda e: len(_data_path(e["loc"], data)[0]))
    path, node = _data_path(first["loc"], data)
    key = _key(path)
    if first["type"] == "extra_forbidden":
        parent = _key(path[:-1])
        section = NOISE_SPECS[data["noise"]["type"]] if parent == "noise" else SECTIONS[parent]
        allowed = ", ".join(name for name in section.model_fields if name != "type")
        return ConfigError(f"{key}={node!r} is not a known setting: allowed keys are {allowed}")
    if first["type"] in ("union_tag_invalid", "union_tag_not_found"):  # the noise's type
        tags = ", ".join(NOISE_SPECS)
        if first["type"] == "union_tag_not_found":
            return ConfigError(f"{key}.type is missing: one of {tags}")
        return ConfigError(f"{key}.type={first['ctx']['tag']!r} is invalid: must be one of {tags}")
    # The members that failed at the same place: say them all.
    reasons = [_reason(e) for e in errors if _data_path(e["loc"], data)[0] == path]
    return ConfigError(f"{key}={node!r} is invalid: must be {' or '.join(dict.fromkeys(reasons))}")


def _data_path(loc: tuple[int | str, ...], data: Any) -> tuple[list[int | str], Any]:
    """The part of a pydantic error location that indexes the data (no union member names), and the value there."""
    path: list[int | str] = []
    for part in loc:
        if (isinstance(data, dict) and part in data) or (isinstance(data, list) and isinstance(part, int)):
            data = data[part]  # type: ignore[index]
            path.append(part)
    return path, data


def _key(path: list[int | str]) -> str:
    """``['noise', 'sigma', 1]`` as ``noise.sigma[1]``."""
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).removeprefix(".")


def _reason(error: Any) -> str:
    """pydantic's message as what is allowed ("Input should be a valid integer" -> "a valid integer")."""
    if error["type"] == "missing":
        return f"a mapping with {error['loc'][-1]}"
    message = str(error["msg"])
    for prefix in ("Input should be ", "Value error, "):
        message = message.removeprefix(prefix)
    return message


def validate(raw: dict[str, Any]) -> Entry:
    """Check an entry against the schema (refusing the zoo's keys that name Python objects)."""
    for key, value in raw.items():
        if key in ZOO_KEYS_REFUSED:
            raise ConfigError(f"{key}={value!r} is not supported: {ZOO_KEYS_REFUSED[key]}")
    try:
        return Entry.model_validate(raw)
    except ValidationError as error:
        raise one_line(error, raw) from None


# ---------------------------------------------------------------- entries, overrides and their meaning
MERGED_MAPPINGS = ("replay_buffer_kwargs", "policy_kwargs")


def merge(entry: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``entry`` updated by ``-params`` overrides.

    ``policy_kwargs`` and ``replay_buffer_kwargs`` are updated key by key; ``noise`` is replaced whole, and the
    zoo's ``noise_type``/``noise_std`` replace an entry's ``noise`` (and the other way round).
    """
    merged = dict(entry)
    if {"noise_type", "noise_std"} & set(overrides):
        merged.pop("noise", None)
    if "noise" in overrides:
        merged.pop("noise_type", None)
        merged.pop("noise_std", None)
    for key, value in overrides.items():
        if key in MERGED_MAPPINGS and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def zoo_noise(noise_type: str, noise_std: float) -> dict[str, Any]:
    """The zoo's ``noise_type``/``noise_std`` as a ``noise`` mapping: SB3's noises (OU θ 0.15, dt 0.01)."""
    if noise_type == "normal":
        return {"type": "gaussian", "mean": 0.0, "sigma": noise_std}
    return {"type": "ornstein-uhlenbeck", "mean": 0.0, "sigma": noise_std, "theta": 0.15, "dt": 0.01}


def resolve(
    entry: dict[str, Any], overrides: dict[str, Any] | None = None, n_timesteps: int | None = None
) -> dict[str, Any]:
    """Validate an entry (plus ``-params`` overrides and ``-n``) and fill in the constructors' defaults.

    The result is the effective configuration written to ``config.yml``: every setting explicit, the zoo's
    ``noise_type``/``noise_std`` turned into ``noise``.
    """
    raw = merge(entry, overrides or {})
    if n_timesteps is not None:
        raw["n_timesteps"] = n_timesteps
    checked = validate(raw)
    if checked.n_timesteps is None:
        raise ConfigError("n_timesteps is missing: give it in the entry or with -n")
    if (checked.noise_type is None) != (checked.noise_std is None):
        missing = "noise_std" if checked.noise_std is None else "noise_type"
        raise ConfigError(f"{missing} is missing: noise_type and noise_std go together")
    if checked.noise_type is not None and checked.noise_std is not None:
        if "noise" in raw:
            raise ConfigError(f"noise_type={checked.noise_type!r} is invalid: give either noise or noise_type")
        checked.noise = validate({"noise": zoo_noise(checked.noise_type, checked.noise_std)}).noise
    config = checked.model_dump(exclude={"noise_type", "noise_std"})
    if isinstance(config["train_freq"], tuple):  # plain YAML in config.yml
        config["train_freq"] = list(config["train_freq"])
    _check_relations(config)
    return config


def optimizer_keywords(name: str) -> list[str]:
    """The hyperparameter keywords the torch optimizer registered as ``name`` takes (from its signature)."""
    switches = ("params", "lr", "foreach", "maximize", "capturable", "differentiable", "fused")
    return [p for p in inspect.signature(OPTIMIZERS[name]).parameters if p not in switches]


def _check_relations(config: dict[str, Any]) -> None:
    """Checks between settings, which no single value's type can say."""
    allowed = optimizer_keywords(config["optimizer"])
    for k, v in (config["policy_kwargs"]["optimizer_kwargs"] or {}).items():
        if k not in allowed:
            takes = f"{config['optimizer']} takes {', '.join(allowed)}"
            raise ConfigError(f"policy_kwargs.optimizer_kwargs.{k}={v!r} is invalid: {takes}")
    keywords = (
        *("optimizer", "batch_size", "buffer_size", "n_steps", "reset_interval"),
        *("policy_delay", "actor_average", "target_networks"),
    )
    policy = config["policy_kwargs"]
    try:
        PaperDDPG.check_keywords(*(config[k] for k in keywords))
        names = ("init", "final_layer_bound", "layer_norm", "batch_norm", "pre_tanh_penalty")
        PaperPolicy.check_keywords(*(policy[k] for k in names))
    except ValueError as error:
        setting, reason = str(error).split(": ", 1)
        raise ConfigError(f"{setting} is invalid: {reason}") from None
    # learn()'s total and the constructor's learning_starts: no constructor sees both.
    if config["learning_starts"] > config["n_timesteps"]:
        raise ConfigError(
            f"learning_starts={config['learning_starts']} is invalid: must be <= n_timesteps ({config['n_timesteps']})"
        )
    # What the noise's constructor checks between its keywords (sigma_min <= sigma_max) it says once, here too:
    # built with one action dimension (or the lists' length), before any environment exists.
    noise = config["noise"]
    sizes = {len(v) for v in (noise or {}).values() if isinstance(v, list)}
    if noise is not None and len(sizes) <= 1:  # lists of different lengths: check_against_env names them
        try:
            make_noise(noise, sizes.pop() if sizes else 1)
        except ValueError as error:
            raise ConfigError(f"noise.{error}") from None


def check_against_env(config: dict[str, Any], obs_dim: int, n_actions: int, available: int | None) -> None:
    """Checks that need the environment's sizes: noise vectors per action dimension, memory of buffer + networks.

    :param available: bytes of memory available (None: not known, not checked)
    """
    noise = config["noise"] or {}
    for key in ("mean", "sigma", "initial_noise"):
        value = noise.get(key)
        if isinstance(value, list) and len(value) != n_actions:
            allowed = f"a number or a list of {n_actions} numbers (one per action dimension)"
            raise ConfigError(f"noise.{key}={value!r} is invalid: {allowed}")
    arch = config["policy_kwargs"]["net_arch"]
    networks = PaperPolicy.bytes_needed(obs_dim, n_actions, arch)
    size = config["buffer_size"]
    buffer = FIFOReplayBuffer.bytes_needed(size, obs_dim, n_actions, config["n_envs"], config["optimize_memory_usage"])
    if available is not None and networks + buffer > available:
        raise ConfigError(
            f"buffer_size={size} with policy_kwargs.net_arch={arch or [400, 300]} is invalid: needs "
            f"{(networks + buffer) / 2**30:.2f} GiB (buffer {buffer / 2**30:.2f}, networks {networks / 2**30:.2f}) "
            f"but {available / 2**30:.2f} GiB of memory is available"
        )


# ---------------------------------------------------------------- from configuration to objects
def make_noise(spec: dict[str, Any] | None, n_actions: int) -> ActionNoise | None:
    """The noise of a resolved ``noise`` mapping for ``n_actions`` dimensions (seeded later by the model)."""
    if spec is None:
        return None
    vectors = ("mean", "sigma", "initial_noise")  # a number, or one per action dimension
    kwargs: dict[str, Any] = {k: np.asarray(v) if k in vectors and v is not None else v for k, v in spec.items()}
    noise_class: Callable[..., ActionNoise] = NOISE_CLASSES[kwargs.pop("type")]
    return noise_class(**kwargs, shape=(n_actions,))


def schedule(value: float | str) -> float | Callable[[float], float]:
    """A learning rate: constant, or the zoo's ``lin_<initial>``, SB3's linear schedule from it to 0."""
    if isinstance(value, str):
        return LinearSchedule(start=float(value.removeprefix("lin_")), end=0.0, end_fraction=1.0)
    return value


def model_kwargs(config: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """``PaperDDPG`` keyword arguments for a resolved configuration: its keys, less the zoo's run keys."""
    kwargs = {k: v for k, v in config.items() if k not in ("n_timesteps", "n_envs", "env_kwargs", "noise")}
    kwargs["learning_rate"] = schedule(config["learning_rate"])
    if config["critic_learning_rate"] is not None:
        kwargs["critic_learning_rate"] = schedule(config["critic_learning_rate"])
    train_freq = config["train_freq"]
    kwargs["train_freq"] = tuple(train_freq) if isinstance(train_freq, list) else train_freq
    policy_kwargs = {k: v for k, v in config["policy_kwargs"].items() if v is not None}
    net_arch = policy_kwargs.get("net_arch")
    policy_kwargs["optimizer_kwargs"] = dict(config["policy_kwargs"]["optimizer_kwargs"] or {})
    if isinstance(net_arch, dict):
        policy_kwargs["net_arch"] = dict(net_arch)
    kwargs["policy_kwargs"] = policy_kwargs
    kwargs["replay_buffer_kwargs"] = dict(config["replay_buffer_kwargs"])
    kwargs["action_noise"] = make_noise(config["noise"], n_actions)
    return kwargs


# ---------------------------------------------------------------- files and -params
def read_yaml(path: str | Path, setting: str, what: str) -> Any:
    """A YAML file's data with ``yaml.safe_load``; a missing, unreadable or non-YAML file is a :class:`ConfigError`
    naming ``setting`` (the flag that named the file) and ``what`` the file should be."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{setting}={str(path)!r} is invalid: no such file ({what})")
    try:
        return copy.deepcopy(_parse_yaml(path.read_text()))  # a copy: callers change what they get
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{setting}={str(path)!r} is invalid: not readable text ({type(error).__name__})") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise ConfigError(f"{setting}={str(path)!r} is invalid: not YAML{line} ({what})") from None


@functools.lru_cache(maxsize=64)
def _parse_yaml(text: str) -> Any:
    """``yaml.safe_load`` of a file's text, parsed once per text: PyYAML's pure-Python parser takes tens of
    milliseconds for ``ddpg.yml``, which a report or a plan reads again for every row it resolves."""
    return yaml.safe_load(text)


def load_file(path: str | Path, setting: str = "conf_file") -> dict[str, Any]:
    """Read a hyperparameter file (a mapping from env id to hyperparameters); anything else is a
    :class:`ConfigError`."""
    data = read_yaml(path, setting, "a YAML file keyed by env id")
    if not isinstance(data, dict):
        raise ConfigError(f"{setting}={str(path)!r} is invalid: must be a mapping from env id to hyperparameters")
    return data


def select_entry(data: dict[str, Any], name: str, path: str | Path, setting: str = "env") -> dict[str, Any]:
    """The entry ``name`` of a loaded file (or its ``default`` entry), as a copy; ``setting`` names the flag that
    gave ``name`` in the error (``env`` or ``entry``)."""
    if name in data:
        entry = data[name]
    elif "default" in data:
        entry = data["default"]
    else:
        entries = ", ".join(str(k) for k in data)
        raise ConfigError(f"{setting}={name!r} is invalid: {path} has no entry for it (entries: {entries})")
    if not isinstance(entry, dict):
        raise ConfigError(f"{name}={entry!r} is invalid: an entry must be a mapping of hyperparameters")
    return copy.deepcopy(entry)


def parse_override(text: str) -> tuple[str, Any]:
    """One ``-params key:value`` item, the value read as YAML (``0.1``, ``[400, 300]``, ``{type: gaussian}``)."""
    key, sep, value = text.partition(":")
    if not sep or not key:
        raise ConfigError(f"hyperparams={text!r} is invalid: expected key:value")
    try:
        return key, yaml.safe_load(value)
    except yaml.YAMLError:
        raise ConfigError(f"{key}={value!r} is invalid: not a YAML value") from None


# ---------------------------------------------------------------- settings as records keep them
LATER_SETTINGS: dict[tuple[str, ...], Any] = {
    ("policy_kwargs", "layer_norm"): "none",
    ("n_steps",): 1,
    ("reset_interval",): 0,
    ("policy_kwargs", "batch_norm"): False,
    ("target_networks",): True,
    ("policy_delay",): 1,
    ("policy_kwargs", "pre_tanh_penalty"): 0.0,
    ("actor_average",): 0.0,
}
"""Settings that joined the schema after runs were recorded, with the value those runs trained with (the
constructor's default, then and now): a recorded configuration without one is the same setting as one that states
it."""


def canonical(config: dict[str, Any]) -> dict[str, Any]:
    """A resolved configuration as the setting it trains: without the thread count (it changes no number), with
    the critic's learning rate spelled out (unset, it is the actor's) and the :data:`LATER_SETTINGS` it lacks."""
    setting = {k: v for k, v in config.items() if k != "num_threads"}
    if setting.get("critic_learning_rate") is None:
        setting["critic_learning_rate"] = setting["learning_rate"]
    for path, value in LATER_SETTINGS.items():
        if len(path) == 1:
            setting.setdefault(path[0], value)
        elif isinstance(setting.get(path[0]), dict) and path[1] not in setting[path[0]]:
            setting[path[0]] = {**setting[path[0]], path[1]: value}
    return setting


def entry_setting(name: str) -> dict[str, Any]:
    """The setting an entry of the packaged ``ddpg.yml`` trains, as :func:`canonical` writes it."""
    return canonical(resolve(select_entry(load_file(DEFAULT_FILE), name, DEFAULT_FILE)))


def setting_key(setting: dict[str, Any]) -> str:
    """One string per setting (records are grouped and matched by it; a record from before a setting joined the
    schema matches one that states that setting's value then)."""
    return json.dumps(canonical(setting), sort_keys=True)
