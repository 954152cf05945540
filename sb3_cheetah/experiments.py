"""The experiments file (``hyperparams/experiments.yml``): tables of rows, each a change of one base entry, and
the Optuna study each table is run in. Read by ``sweep`` (which runs the rows) and ``report`` (which judges them)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sb3_cheetah import config as cfg
from sb3_cheetah.config import HYPERPARAMS_DIR, ConfigError

EXPERIMENTS_FILE = HYPERPARAMS_DIR / "experiments.yml"


LEDGER = Path("docs") / "trials"  # the default record of the packaged experiments' runs, under the current folder
STUDY_PREFIX = "sb3_cheetah-"


BEST = "best"  # the table of the paper's best configuration (experiments.yml), whose runs other tables share


@dataclass(frozen=True)
class Row:
    """One row of a paper table: a label, the settings it changes, and the paper's reported reward."""

    label: str
    params: dict[str, Any]
    paper: float | None


@dataclass(frozen=True)
class Table:
    name: str
    title: str
    rows: tuple[Row, ...]

    def row(self, label: str) -> Row:
        return next(r for r in self.rows if r.label == label)


def load_tables(path: Path = EXPERIMENTS_FILE) -> tuple[str, dict[str, Table]]:
    """The base entry and the tables of an experiments file (plain YAML, no code).

    :raises ConfigError: naming the file, when it is missing, unreadable or not of that shape
    """
    data = cfg.read_yaml(path, "experiments", "a YAML file with base and tables")
    try:
        tables = {}
        for name, spec in data["tables"].items():
            rows = tuple(Row(str(r["label"]), r.get("params", {}), r.get("paper")) for r in spec["rows"])
            tables[name] = Table(name, spec["title"], rows)
        return str(data["base"]), tables
    except (KeyError, TypeError, AttributeError) as error:
        raise ConfigError(
            f"experiments={str(path)!r} is invalid: needs base and tables of titled rows with labels ({error!r})"
        ) from None


def effective(base: str, params: dict[str, Any]) -> dict[str, Any]:
    """The resolved configuration of a row: the base entry of ``ddpg.yml`` changed by the row's settings."""
    return cfg.resolve(cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), base, cfg.DEFAULT_FILE), params)


def shared_rows(base: str, tables: dict[str, Table]) -> dict[str, str]:
    """Table name → the label of its row that is the base configuration itself (the paper's best).

    Those rows are one setting: they are run once, in the ``best`` table's study (with more seeds), and every
    table shows those runs, instead of each table running its own copy.
    """
    target = effective(base, {})
    return {
        name: row.label
        for name, table in tables.items()
        for row in table.rows
        if name != BEST and effective(base, row.params) == target
    }


def study_name(table: str, round_name: str | None = None) -> str:
    """The Optuna study (and ledger file) of a table: ``sb3_cheetah-<table>``, or ``sb3_cheetah-<round>-<table>``
    for a round of runs kept apart from the first sweep (``--round``, e.g. the verdicts' sequential seeds)."""
    return STUDY_PREFIX + (f"{round_name}-{table}" if round_name else table)


def override(key: str, value: Any) -> str:
    """One ``-params`` item for a setting (the value as inline YAML)."""
    # One line, however long: the argument is also written into logs a line per command.
    flow = yaml.safe_dump(value, default_flow_style=True, width=float("inf"))
    return f"{key}:{flow.strip().removesuffix('...').strip()}"


def ledger_folder(args: argparse.Namespace) -> Path | None:
    """Where finished runs are recorded: ``--ledger``; else, for the packaged experiments file, ``docs/trials``
    under the current folder (this checkout's committed record when run from its root, as a sweep's database is
    ``sweeps/`` there); else none."""
    if args.ledger:
        return Path(args.ledger)
    return LEDGER if Path(args.experiments).resolve() == EXPERIMENTS_FILE.resolve() else None
