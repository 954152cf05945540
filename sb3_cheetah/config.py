"""Hyperparameter files: zoo-shaped YAML, validated before anything is created, turned into ``PaperDDPG`` kwargs.

A file maps env ids (or any entry name, e.g. ``HalfCheetah-v5-zoo``) to an entry. Entries are plain data read
with :func:`yaml.safe_load`; names (noise, optimizer, init) are looked up in explicit registries and nothing is
ever evaluated, so a hyperparameter file cannot run code. Every error is a :class:`ConfigError` whose message is
one line naming the key, the value and what is allowed.
"""

from __future__ import annotations

import copy
import inspect
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.noise import ActionNoise

from sb3_cheetah.noise import INCREMENTS, NOISE_CLASSES, AdaptiveGaussianNoise, GaussianNoise, OrnsteinUhlenbeckNoise
from sb3_cheetah.policies import INIT_SCHEMES, OPTIMIZERS

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
DEFAULT_FILE = HYPERPARAMS_DIR / "ddpg.yml"
REFERENCE_FILE = HYPERPARAMS_DIR / "holdout.yml"


def reference_returns(entry: str) -> dict[str, Any] | None:
    """The documented holdout returns of an entry of ``ddpg.yml`` (``holdout.yml``: seeds, returns, steps)."""
    if not REFERENCE_FILE.is_file():
        return None
    data = yaml.safe_load(REFERENCE_FILE.read_text()) or {}
    found = data.get(entry)
    return found if isinstance(found, dict) and found.get("returns") else None


class ConfigError(ValueError):
    """A bad setting: ``str(error)`` is the one line shown to the user."""


# ---------------------------------------------------------------- checks on one value
Check = Callable[[str, Any], Any]


def _fail(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"{key}={value!r} is invalid: {allowed}")


def integer(low: int) -> Check:
    def check(key: str, value: Any) -> int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        if isinstance(value, float) and value.is_integer():  # YAML 1e4 is a float
            value, ok = int(value), True
        if not ok or value < low:
            raise _fail(key, value, f"an integer >= {low}")
        return int(value)

    return check


def number(low: float, high: float, low_open: bool = False, high_open: bool = False) -> Check:
    def check(key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise _fail(key, value, "a number")
        too_low = value <= low if low_open else value < low
        too_high = value >= high if high_open else value > high
        if too_low or too_high:
            interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
            raise _fail(key, value, f"a number in {interval}")
        return float(value)

    return check


def number_or_list(low: float) -> Check:
    """A number ≥ low, or a list of them (one per action dimension)."""

    def check(key: str, value: Any) -> float | list[float]:
        if isinstance(value, list):
            return [number(low, math.inf)(key, v) for v in value]
        return number(low, math.inf)(key, value)

    return check


def boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _fail(key, value, "true or false")
    return value


def choice(*allowed: str) -> Check:
    def check(key: str, value: Any) -> str:
        if value not in allowed:
            raise _fail(key, value, f"one of {', '.join(allowed)}")
        return str(value)

    return check


def learning_rate(key: str, value: Any) -> float | str:
    """A positive number, or the zoo's ``lin_<initial>`` linear schedule."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            initial = float(value[4:])
        except ValueError:
            raise _fail(key, value, "a number > 0 or 'lin_<number>'") from None
        number(0, math.inf, low_open=True)(key, initial)
        return value
    return number(0, math.inf, low_open=True)(key, value)


def train_freq(key: str, value: Any) -> int | list[Any]:
    if isinstance(value, list):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise _fail(key, value, "an integer >= 1 or [n, 'step' | 'episode']")
        return [integer(1)(key, value[0]), value[1]]
    return integer(1)(key, value)


def gradient_steps(key: str, value: Any) -> int:
    steps = integer(-1)(key, value)
    if steps == 0:
        raise _fail(key, value, "an integer >= 1, or -1 (as many as env steps)")
    return steps


def net_arch(key: str, value: Any) -> list[int] | dict[str, list[int]]:
    def sizes(k: str, v: Any) -> list[int]:
        if not isinstance(v, list) or not v:
            raise _fail(k, v, "a non-empty list of layer sizes, e.g. [400, 300]")
        return [integer(1)(k, size) for size in v]

    if isinstance(value, dict):
        unknown = set(value) - {"pi", "qf"}
        if unknown or not value:
            raise _fail(key, value, "a list of sizes or a mapping with keys pi and qf")
        return {k: sizes(f"{key}.{k}", v) for k, v in value.items()}
    return sizes(key, value)


def mapping(schema: dict[str, Check]) -> Callable[[str, Any], dict[str, Any]]:
    def check(key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise _fail(key, value, f"a mapping with keys {', '.join(schema)}")
        return validate_mapping(value, schema, key)

    return check


# rl_zoo3 keys that name Python objects or image pipelines. They are refused rather than dropped: the zoo builds
# them from strings, which this package never turns into code.
ZOO_KEYS_REFUSED = {
    "env_wrapper": "the zoo imports wrappers by name; wrap the environment in Python and use PaperDDPG directly",
    "callback": "the zoo imports callbacks by name; pass callback= to PaperDDPG.learn in Python",
    "vec_env_wrapper": "the zoo imports wrappers by name; wrap the VecEnv in Python and use PaperDDPG directly",
    "frame_stack": "frame stacking is for image observations; HalfCheetah's are states",
    "normalize": "VecNormalize runs through SB3 in Python (PaperDDPG supports it); the CLI trains on raw observations",
}


def validate_mapping(values: dict[str, Any], schema: dict[str, Check], prefix: str = "") -> dict[str, Any]:
    """Check each key of ``values`` against ``schema``; an unknown key is an error."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if not prefix and key in ZOO_KEYS_REFUSED:
            raise ConfigError(f"{name}={value!r} is not supported: {ZOO_KEYS_REFUSED[key]}")
        if key not in schema:
            raise ConfigError(f"{name}={value!r} is not a known setting: allowed keys are {', '.join(schema)}")
        out[key] = schema[key](name, value)
    return out


# ---------------------------------------------------------------- the schema of one entry
NOISE_SCHEMAS: dict[str, dict[str, Check]] = {
    "ornstein-uhlenbeck": {
        "mu": number_or_list(-math.inf),
        "sigma": number_or_list(0.0),
        "theta": number(0, math.inf),
        "dt": number(0, math.inf, low_open=True),
        "initial": number_or_list(-math.inf),
        "increments": choice(*INCREMENTS),
    },
    "gaussian": {"mu": number_or_list(-math.inf), "sigma": number_or_list(0.0)},
    "adaptive-gaussian": {
        "mu": number_or_list(-math.inf),
        "sigma_max": number(0, math.inf),
        "sigma_min": number(0, math.inf),
        "decay_period": integer(1),
    },
}
assert set(NOISE_SCHEMAS) == set(NOISE_CLASSES)

# What a noise mapping leaves out: the constructors' defaults (sb3_cheetah.noise), so YAML and Python users get the
# same noise from the same words. The paper's OU (uniform increments, section 4.0.1) is stated where it is used.
NOISE_DEFAULTS: dict[str, dict[str, Any]] = {
    "ornstein-uhlenbeck": {"mu": 0.0, "sigma": 0.1, "theta": 1.0, "dt": 1.0, "initial": 0.0, "increments": "gaussian"},
    "gaussian": {"mu": 0.0, "sigma": 0.1},
    "adaptive-gaussian": {"mu": 0.0, "sigma_max": 0.2, "sigma_min": 0.0, "decay_period": 50_000},
}


def noise_spec(key: str, value: Any) -> dict[str, Any] | None:
    if value is None or value == "none":
        return None
    if not isinstance(value, dict) or "type" not in value:
        raise _fail(key, value, f"null or a mapping with 'type' one of {', '.join(NOISE_SCHEMAS)}")
    kind = choice(*NOISE_SCHEMAS)(f"{key}.type", value["type"])
    params = validate_mapping({k: v for k, v in value.items() if k != "type"}, NOISE_SCHEMAS[kind], key)
    spec = {"type": kind, **NOISE_DEFAULTS[kind], **params}
    if kind == "adaptive-gaussian" and spec["sigma_min"] > spec["sigma_max"]:
        raise ConfigError(
            f"{key}.sigma_min={spec['sigma_min']!r} is invalid: must be <= {key}.sigma_max={spec['sigma_max']!r}"
        )
    return spec


OPTIMIZER_SCHEMA: dict[str, Check] = {
    "type": choice(*OPTIMIZERS),
    "actor_lr": learning_rate,
    "critic_lr": learning_rate,
    "kwargs": lambda key, value: optimizer_kwargs(key, value),
}
# Keywords of the torch optimizers that are not hyperparameters (set by us, or implementation switches).
NOT_HYPERPARAMETERS = ("params", "lr", "foreach", "maximize", "capturable", "differentiable", "fused")


def optimizer_kwargs(key: str, value: Any) -> dict[str, Any]:
    """Extra optimizer keywords: a mapping of numbers, booleans or pairs (checked per optimizer in resolve)."""
    if not isinstance(value, dict):
        raise _fail(key, value, "a mapping of optimizer keywords, e.g. {weight_decay: 0.0001}")
    for k, v in value.items():
        pair = isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)
        if not (isinstance(v, (bool, int, float)) or pair):
            raise _fail(f"{key}.{k}", v, "a number, true/false or a pair of numbers")
    return dict(value)


def optimizer_keywords(name: str) -> list[str]:
    """The hyperparameter keywords the torch optimizer registered as ``name`` takes (from its signature)."""
    params = inspect.signature(OPTIMIZERS[name]).parameters
    return [p for p in params if p not in NOT_HYPERPARAMETERS]


INIT_SCHEMA: dict[str, Check] = {
    "type": choice(*INIT_SCHEMES),
    "final_layer_bound": number(0, math.inf, low_open=True),
}
BUFFER_SCHEMA: dict[str, Check] = {"size": integer(1), "timeout_as_terminal": boolean}
POLICY_KWARGS_SCHEMA: dict[str, Check] = {"net_arch": net_arch}

ENTRY_SCHEMA: dict[str, Check] = {
    "n_timesteps": integer(1),
    "policy": choice("MlpPolicy"),
    "n_envs": integer(1),
    "learning_starts": integer(0),
    "buffer": mapping(BUFFER_SCHEMA),
    "buffer_size": integer(1),  # the zoo's flat key, same as buffer.size
    "batch_size": integer(1),
    "gamma": number(0, 1),
    "tau": number(0, 1, low_open=True),
    "train_freq": train_freq,
    "gradient_steps": gradient_steps,
    "learning_rate": learning_rate,  # the zoo's key: both networks, unless optimizer says otherwise
    "optimizer": mapping(OPTIMIZER_SCHEMA),
    "noise": noise_spec,
    "noise_type": choice("normal", "ornstein-uhlenbeck"),  # the zoo's keys
    "noise_std": number(0, math.inf),
    "init": mapping(INIT_SCHEMA),
    "policy_kwargs": mapping(POLICY_KWARGS_SCHEMA),
    "fast": boolean,
    "num_threads": integer(1),
    "env_kwargs": lambda key, value: mapping({})(key, value) if value else {},
}

# The paper's best configuration (section 6): what an entry does not say.
PAPER_DEFAULTS: dict[str, Any] = {
    "policy": "MlpPolicy",
    "n_envs": 1,
    "learning_starts": 10_000,
    "buffer": {"size": 10_000, "timeout_as_terminal": False},
    "batch_size": 32,
    "gamma": 0.99,
    "tau": 0.005,
    "train_freq": 1,
    "gradient_steps": 1,
    "optimizer": {"type": "adam", "actor_lr": 1e-3, "critic_lr": 1e-3},
    "noise": {
        "type": "ornstein-uhlenbeck",
        **{"mu": 0.0, "sigma": 0.1, "theta": 1.0, "dt": 1.0, "initial": 0.0, "increments": "uniform"},
    },
    "init": {"type": "paper", "final_layer_bound": 3e-3},
    "policy_kwargs": {"net_arch": [400, 300]},
    "fast": True,
}


MERGED_MAPPINGS = ("buffer", "optimizer", "init", "policy_kwargs")


def merge(entry: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``entry`` updated by ``-params`` overrides.

    Overrides of ``buffer``, ``optimizer``, ``init`` and ``policy_kwargs`` update those mappings key by key;
    ``noise`` is replaced whole. An override also replaces what it aliases in the entry, so
    ``-params noise_type:normal noise_std:0.1`` beats the entry's ``noise`` and ``buffer_size:5000`` its
    ``buffer.size``.
    """
    merged = dict(entry)
    if "noise_type" in overrides or "noise_std" in overrides:
        merged.pop("noise", None)
    if "noise" in overrides:
        merged.pop("noise_type", None)
        merged.pop("noise_std", None)
    if "buffer_size" in overrides and isinstance(merged.get("buffer"), dict):
        merged["buffer"] = {k: v for k, v in merged["buffer"].items() if k != "size"}
    if isinstance(overrides.get("buffer"), dict) and "size" in overrides["buffer"]:
        merged.pop("buffer_size", None)
    for key, value in overrides.items():
        if key in MERGED_MAPPINGS and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def load_file(path: str | Path) -> dict[str, Any]:
    """Read a hyperparameter file with ``yaml.safe_load``; a missing or non-YAML file is a :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"conf_file={str(path)!r} is invalid: no such file (a YAML file keyed by env id)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise ConfigError(f"conf_file={str(path)!r} is invalid: not YAML{line}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"conf_file={str(path)!r} is invalid: must be a mapping from env id to hyperparameters")
    return data


def select_entry(data: dict[str, Any], name: str, path: str | Path) -> dict[str, Any]:
    if name in data:
        entry = data[name]
    elif "default" in data:
        entry = data["default"]
    else:
        entries = ", ".join(str(k) for k in data)
        raise ConfigError(f"env={name!r} is invalid: {path} has no entry for it (entries: {entries})")
    if not isinstance(entry, dict):
        raise ConfigError(f"{name}={entry!r} is invalid: an entry must be a mapping of hyperparameters")
    return copy.deepcopy(entry)


def resolve(
    entry: dict[str, Any], overrides: dict[str, Any] | None = None, n_timesteps: int | None = None
) -> dict[str, Any]:
    """Validate an entry (plus ``-params`` overrides and ``-n``) and fill in the paper's defaults.

    The result is the effective configuration written to ``config.yml``: every setting explicit, the zoo's
    aliases (``buffer_size``, ``learning_rate``, ``noise_type``/``noise_std``) folded into our mappings.
    """
    raw = merge(entry, overrides or {})
    checked = validate_mapping(raw, ENTRY_SCHEMA)
    if n_timesteps is not None:
        checked["n_timesteps"] = integer(1)("n_timesteps", n_timesteps)
    if "n_timesteps" not in checked:
        raise ConfigError("n_timesteps is missing: give it in the entry or with -n")

    config: dict[str, Any] = copy.deepcopy(PAPER_DEFAULTS)
    for key in ("buffer", "optimizer", "init", "policy_kwargs"):
        config[key].update(checked.pop(key, {}))
    if "buffer_size" in checked:
        if "size" in raw.get("buffer", {}):
            raise ConfigError(f"buffer_size={raw['buffer_size']!r} is invalid: give either buffer_size or buffer.size")
        config["buffer"]["size"] = checked.pop("buffer_size")
    if "learning_rate" in checked:
        lr = checked.pop("learning_rate")
        for k in ("actor_lr", "critic_lr"):
            if k not in raw.get("optimizer", {}):
                config["optimizer"][k] = lr
    if "noise_type" in checked or "noise_std" in checked:
        if "noise" in raw:
            raise ConfigError(f"noise_type={raw.get('noise_type')!r} is invalid: give either noise or noise_type")
        checked["noise"] = zoo_noise(checked.pop("noise_type", None), checked.pop("noise_std", None))
    config.update(checked)
    _check_relations(config)
    return config


def zoo_noise(noise_type: str | None, noise_std: float | None) -> dict[str, Any]:
    """The zoo's ``noise_type``/``noise_std`` as our mapping (SB3's noises: OU θ = 0.15, dt = 0.01, Gaussian ΔW)."""
    if noise_type is None or noise_std is None:
        missing = "noise_std" if noise_std is None else "noise_type"
        raise ConfigError(f"{missing} is missing: noise_type and noise_std go together")
    if noise_type == "normal":
        return {"type": "gaussian", "mu": 0.0, "sigma": noise_std}
    return {"type": "ornstein-uhlenbeck", "mu": 0.0, "sigma": noise_std, "theta": 0.15, "dt": 0.01, "initial": 0.0,
            "increments": "gaussian"}  # fmt: skip


def _check_relations(config: dict[str, Any]) -> None:
    optimizer = config["optimizer"]
    allowed = optimizer_keywords(optimizer["type"])
    for k, v in optimizer.get("kwargs", {}).items():
        if k not in allowed:
            raise ConfigError(f"optimizer.kwargs.{k}={v!r} is invalid: {optimizer['type']} takes {', '.join(allowed)}")
    size, batch = config["buffer"]["size"], config["batch_size"]
    if batch > size:
        raise ConfigError(f"batch_size={batch} is invalid: must be <= buffer size ({size})")
    if config["learning_starts"] > config["n_timesteps"]:
        raise ConfigError(
            f"learning_starts={config['learning_starts']} is invalid: must be <= n_timesteps ({config['n_timesteps']})"
        )


def check_against_env(config: dict[str, Any], obs_dim: int, n_actions: int, available: int | None) -> None:
    """Checks that need the environment's sizes: noise vectors per action dimension, memory of buffer + networks.

    :param available: bytes of memory available (None: not known, not checked)
    """
    noise = config["noise"] or {}
    for key in ("mu", "sigma", "initial"):
        value = noise.get(key)
        if isinstance(value, list) and len(value) != n_actions:
            raise _fail(f"noise.{key}", value, f"a number or a list of {n_actions} numbers (one per action dimension)")
    arch = config["policy_kwargs"]["net_arch"]
    pi, qf = (arch["pi"], arch["qf"]) if isinstance(arch, dict) else (arch, arch)

    def weights(sizes: list[int]) -> int:
        return sum((a + 1) * b for a, b in itertools.pairwise(sizes))

    # Online and target weights, gradients and two optimizer moments: five float32 copies of each network.
    networks = 5 * 4 * (weights([obs_dim, *pi, n_actions]) + weights([obs_dim + n_actions, *qf, 1]))
    buffer = 4 * (2 * obs_dim + n_actions + 3) * config["buffer"]["size"]
    if available is not None and networks + buffer > available:
        raise ConfigError(
            f"buffer.size={config['buffer']['size']} with policy_kwargs.net_arch={arch} is invalid: needs "
            f"{(networks + buffer) / 2**30:.2f} GiB (buffer {buffer / 2**30:.2f}, networks {networks / 2**30:.2f}) "
            f"but {available / 2**30:.2f} GiB of memory is available"
        )


# ---------------------------------------------------------------- from configuration to objects
def make_noise(spec: dict[str, Any] | None, n_actions: int) -> ActionNoise | None:
    """Build the noise of a resolved ``noise`` mapping for ``n_actions`` dimensions (seeded later by the model)."""
    if spec is None:
        return None
    shape = (n_actions,)
    kind = spec["type"]
    if kind == "ornstein-uhlenbeck":
        return OrnsteinUhlenbeckNoise(
            mean=np.asarray(spec["mu"]), sigma=np.asarray(spec["sigma"]), theta=spec["theta"], dt=spec["dt"],
            initial_noise=np.asarray(spec["initial"]), increments=spec["increments"], shape=shape,
        )  # fmt: skip
    if kind == "gaussian":
        return GaussianNoise(mean=np.asarray(spec["mu"]), sigma=np.asarray(spec["sigma"]), shape=shape)
    return AdaptiveGaussianNoise(
        sigma_max=spec["sigma_max"], sigma_min=spec["sigma_min"], decay_period=spec["decay_period"],
        mean=np.asarray(spec["mu"]), shape=shape,
    )  # fmt: skip


def schedule(value: float | str) -> float | Callable[[float], float]:
    """A learning rate: constant, or the zoo's ``lin_<initial>`` (linear in the remaining progress)."""
    if isinstance(value, str):
        initial = float(value[4:])
        return lambda progress_remaining: progress_remaining * initial
    return value


def model_kwargs(config: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """``PaperDDPG`` keyword arguments for a resolved configuration."""
    optimizer = config["optimizer"]
    policy_kwargs = {
        "net_arch": config["policy_kwargs"]["net_arch"],
        "init": config["init"]["type"],
        "final_layer_bound": config["init"]["final_layer_bound"],
        "optimizer_kwargs": dict(optimizer.get("kwargs", {})),
    }
    train_freq = config["train_freq"]
    return {
        "policy": config["policy"],
        "learning_rate": schedule(optimizer["actor_lr"]),
        "critic_learning_rate": schedule(optimizer["critic_lr"]),
        "optimizer": optimizer["type"],
        "buffer_size": config["buffer"]["size"],
        "replay_buffer_kwargs": {"timeout_as_terminal": config["buffer"]["timeout_as_terminal"]},
        "learning_starts": config["learning_starts"],
        "batch_size": config["batch_size"],
        "tau": config["tau"],
        "gamma": config["gamma"],
        "train_freq": tuple(train_freq) if isinstance(train_freq, list) else train_freq,
        "gradient_steps": config["gradient_steps"],
        "action_noise": make_noise(config["noise"], n_actions),
        "policy_kwargs": policy_kwargs,
        "fast": config["fast"],
        "num_threads": config.get("num_threads"),
    }


def parse_override(text: str) -> tuple[str, Any]:
    """One ``-params key:value`` item, the value read as YAML (``0.1``, ``[400, 300]``, ``{type: gaussian}``)."""
    key, sep, value = text.partition(":")
    if not sep or not key:
        raise ConfigError(f"hyperparams={text!r} is invalid: expected key:value")
    try:
        return key, yaml.safe_load(value)
    except yaml.YAMLError:
        raise ConfigError(f"{key}={value!r} is invalid: not a YAML value") from None
