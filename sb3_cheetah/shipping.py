"""Trained models shipped inside the package (``sb3_cheetah/models/``): weights, configuration and provenance."""

from __future__ import annotations

import functools
import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from sb3_cheetah import files, machine

MODELS_DIR = Path(__file__).parent / "models"


CODE_PATHS = ("sb3_cheetah", "hyperparams", "pyproject.toml")  # what a run executes; not docs, tests or results


ROOT = Path(__file__).parent.parent  # the checkout the package runs from


def _git(*args: str, root: Path = ROOT) -> str:
    done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else ""


def code_version(root: Path = ROOT) -> str:
    """The last git commit (short) that changed the package's code, hyperparameters or requirements, with
    ``-dirty`` when they have uncommitted changes; outside a git checkout (an installed wheel) the package's version,
    without running git. A commit that adds only results or docs is not a new code version."""
    if not (root / ".git").exists():  # an installed package (a wheel in site-packages): its version, and no git
        try:
            return f"sb3_cheetah {importlib.metadata.version('sb3_cheetah')}"
        except importlib.metadata.PackageNotFoundError:
            return "unknown"
    commit = code_commit("HEAD", root)
    if commit == "HEAD":
        return "unknown"
    changed = _git("status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS, root=root)
    return f"{commit}-dirty" if changed else commit


@functools.cache
def code_commit(version: str, root: Path = ROOT) -> str:
    """The code version that a recorded version (a commit, maybe ``-dirty``) ran: the last commit at or before it
    that changed the code (older records name the checkout's commit, which may have changed only results); a
    version this checkout does not know stays as it is."""
    commit, dirty = version.removesuffix("-dirty"), version.endswith("-dirty")
    found = _git("log", "-1", "--format=%h", commit, "--", *CODE_PATHS, root=root)
    return (found or commit) + ("-dirty" if dirty else "")


def command_line(argv: list[str] | None = None) -> str:
    """The command that started this process (or ``argv``) as a record shows it: ``python -m ...`` on one line, not
    the interpreter's path on the machine that ran it (a record must read the same wherever it is checked out)."""
    argv = list(argv if argv is not None else getattr(sys, "orig_argv", sys.argv))
    if argv and (argv[0] == sys.executable or Path(argv[0]).name.startswith("python")):
        argv[0] = "python"
    # one line per start: an argument holding a newline (a YAML value) must not split it
    return " ".join(argv).replace("\n", " ")


def record_start(params: Path) -> None:
    """Append this start (or resume) of a run to its ``<env>/starts.txt``: code version, command and CPU kind
    (:mod:`sb3_cheetah.machine`, as JSON), tab-separated."""
    command = command_line()
    with (params / "starts.txt").open("a") as f:
        f.write(f"{code_version()}\t{command}\t{json.dumps(machine.cpu_kind(), sort_keys=True)}\n")


def _starts(run: Path, env_id: str) -> list[str]:
    starts = run / env_id / "starts.txt"
    # A line without a tab continues the command of the line before it (written so by earlier versions).
    return [line for line in (starts.read_text().splitlines() if starts.is_file() else []) if "\t" in line]


def trained_by(run: Path, env_id: str) -> list[str]:
    """The code versions that trained a run, in order (from its ``starts.txt``; empty for older runs)."""
    return list(dict.fromkeys(line.split("\t", 1)[0] for line in _starts(run, env_id)))


def first_command(run: Path, env_id: str) -> str | None:
    """The command that started a run (its first start; None for runs recorded before the starts were)."""
    starts = _starts(run, env_id)
    return starts[0].split("\t")[1] if starts else None


def cpu_of(run: Path, env_id: str) -> list[machine.CpuKind]:
    """The CPU kinds that trained a run, in order (empty for runs recorded before the kind was)."""
    kinds: dict[str, machine.CpuKind] = {}
    for line in _starts(run, env_id):
        last = line.rsplit("\t", 1)[-1]
        if last.startswith("{"):
            kinds.setdefault(last, json.loads(last))
    return list(kinds.values())


def ship(run: Path, name: str, provenance: dict[str, Any], models: Path) -> Path:
    """Copy a run's final model to ``<models>/<name>.zip`` and its configuration and provenance to ``<name>.yml``.

    The optimizers' moments are dropped: replaying needs the weights only, and the file is half the size (training
    on from it restarts Adam's statistics).

    :param run: a run folder of ``python -m sb3_cheetah.train`` (``<env>.zip`` and ``<env>/config.yml`` inside)
    :param name: the shipped model's name (an entry of ``hyperparams/ddpg.yml``, which ``enjoy --entry`` plays)
    :param provenance: what the model is and how it was made (seed, returns, command, code version)
    """
    from sb3_cheetah.algorithm import PaperDDPG

    env_id = run.name.rsplit("_", 1)[0]
    model = PaperDDPG.load(run / f"{env_id}.zip", device="cpu")
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        optimizer.state.clear()
    model.tensorboard_log = None  # the folder it trained in, on the machine that trained it
    models.mkdir(parents=True, exist_ok=True)
    target = models / f"{name}.zip"
    files.atomic_save(model.save, target)
    config = yaml.safe_load((run / env_id / "config.yml").read_text())
    provenance = {
        **provenance,
        "trained_by_code_versions": trained_by(run, env_id) or provenance.get("trained_by"),
        "cpu": cpu_of(run, env_id),
    }
    files.atomic_text(target.with_suffix(".yml"), yaml.safe_dump({"config": config, "provenance": provenance}))
    return target
