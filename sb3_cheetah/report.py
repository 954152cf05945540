"""``python -m sb3_cheetah.report``: finished sweeps → ``docs/reproduction.md``, a PNG per table, CSV and JSON.

Per table: the paper's single-run value | our mean ± 95% confidence interval (Student t over seeds) | the
per-seed values | the number of runs. Figures: our mean with its CI as error bars and the paper's value marked;
learning curves (episode return, actor loss, critic loss against steps: mean and min–max band over seeds) for the
best row of each noise table, like the paper's Figures 3–4.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState
from scipy import stats

from sb3_cheetah import shipping
from sb3_cheetah.curves import aggregate
from sb3_cheetah.errors import fail
from sb3_cheetah.sweep import EXPERIMENTS_FILE, STUDY_PREFIX, Table, load_tables, trial_curves

NOISE_TABLES = ("ou", "gaussian", "adaptive")
CURVE_PANELS = (("rollout/episode_return", "episode return"), ("train/actor_loss", "actor loss"),
                ("train/critic_loss", "critic loss"))  # fmt: skip


@dataclass
class RowResult:
    label: str
    paper: float | None
    values: list[float]  # final mean return of each seed, in seed order
    seeds: list[int]
    curves: list[dict[str, list[list[float]]]]

    @property
    def mean(self) -> float:
        return statistics.fmean(self.values) if self.values else math.nan

    @property
    def ci95(self) -> float:
        """Half-width of the 95% Student-t confidence interval of the mean (nan below two seeds)."""
        n = len(self.values)
        if n < 2:
            return math.nan
        return float(stats.t.ppf(0.975, n - 1) * statistics.stdev(self.values) / math.sqrt(n))


def collect(storage: str, table: Table) -> list[RowResult] | None:
    """The completed trials of a table's study, one value per row × seed (None when there is no study)."""
    try:
        study = optuna.load_study(study_name=STUDY_PREFIX + table.name, storage=storage)
    except KeyError:
        return None
    done: dict[tuple[str, int], optuna.trial.FrozenTrial] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        done.setdefault((trial.params["row"], int(trial.params["seed"])), trial)
    results = []
    for row in table.rows:
        trials = sorted(((seed, t) for (label, seed), t in done.items() if label == row.label), key=lambda x: x[0])
        values = [float(t.value or 0.0) for _, t in trials]
        curves = [trial_curves(t) for _, t in trials]
        results.append(RowResult(row.label, row.paper, values, [s for s, _ in trials], curves))
    return results


def fmt(x: float | None, digits: int = 0) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:,.{digits}f}"


def markdown_table(table: Table, rows: list[RowResult]) -> str:
    lines = [f"### {table.title}", "", "| setting | paper (v2, 1 run) | ours: mean ± 95% CI | per seed | runs |",
             "|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        ours = "not run" if not r.values else f"{fmt(r.mean)} ± {fmt(r.ci95)}"
        per_seed = ", ".join(f"{v:,.0f}" for v in r.values) or "–"
        lines.append(f"| {r.label} | {fmt(r.paper)} | {ours} | {per_seed} | {len(r.values)} |")
    return "\n".join(lines)


def plot_table(table: Table, rows: list[RowResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(rows) + 2), 3.6))
    means = [r.mean for r in rows]
    errs = [0.0 if math.isnan(r.ci95) else r.ci95 for r in rows]
    ax.errorbar(x, means, yerr=errs, fmt="o", capsize=4, label="ours (HalfCheetah-v5): mean ± 95% CI")
    for i, r in enumerate(rows):
        ax.scatter([i] * len(r.values), r.values, s=10, color="gray", alpha=0.6, zorder=1)
    papers = [math.nan if r.paper is None else r.paper for r in rows]
    ax.scatter(x, papers, marker="*", s=90, color="crimson", label="paper (HalfCheetah-v2, single run)", zorder=3)
    ax.set_xticks(x, [r.label for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("final return")
    ax.set_title(table.title, fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_curves(best: list[tuple[str, RowResult]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(CURVE_PANELS), 1, figsize=(7, 7.5), sharex=True)
    for name, row in best:
        for ax, (tag, ylabel) in zip(axes, CURVE_PANELS, strict=True):
            band = aggregate([c.get(tag, []) for c in row.curves])
            if band is None:
                continue
            (line,) = ax.plot(band.steps, band.mean, label=f"{name}: {row.label} ({len(row.values)} seeds)")
            ax.fill_between(band.steps, band.low, band.high, alpha=0.2, color=line.get_color())
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[-1].set_xlabel("environment steps")
    axes[0].legend(fontsize=7)
    axes[0].set_title("Best setting of each noise: mean and min–max over seeds (cf. the paper's Figure 4)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(storage: str, out: Path, tables: dict[str, Table], names: list[str], notes: str = "") -> Path:
    """Write ``reproduction.md`` (+ PNGs, CSV, JSON under ``reproduction/``) into ``out``; returns the .md."""
    figures = out / "reproduction"
    figures.mkdir(parents=True, exist_ok=True)
    sections: list[str] = []
    summary: dict[str, list[dict[str, Any]]] = {}
    best: list[tuple[str, RowResult]] = []
    for name in names:
        rows = collect(storage, tables[name])
        if rows is None or not any(r.values for r in rows):
            sections.append(f"### {tables[name].title}\n\nNot run.")
            continue
        plot_table(tables[name], rows, figures / f"{name}.png")
        sections.append(markdown_table(tables[name], rows) + f"\n\n![{name}](reproduction/{name}.png)")
        summary[name] = [{"label": r.label, "paper": r.paper, "mean": r.mean, "ci95": r.ci95, "seeds": r.seeds,
                          "values": r.values} for r in rows]  # fmt: skip
        if name in NOISE_TABLES:
            ran = [r for r in rows if r.values]
            best.append((name, max(ran, key=lambda r: r.mean)))
    if best:
        plot_curves(best, figures / "curves.png")
        sections.append("### Learning curves\n\n![curves](reproduction/curves.png)")
    with (figures / "summary.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["table", "setting", "paper", "mean", "ci95", "n", "values"])
        for name, rows_ in summary.items():
            for r in rows_:
                writer.writerow([name, r["label"], r["paper"], r["mean"], r["ci95"], len(r["values"]),
                                 " ".join(f"{v:.2f}" for v in r["values"])])  # fmt: skip
    (figures / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True))
    md = out / "reproduction.md"
    header = ("# Reproduction of the paper's tables\n\nGenerated by `python -m sb3_cheetah.report` from the sweeps "
              "in the Optuna storage. Paper values are single runs on HalfCheetah-v2; ours are the final "
              "deterministic return (mean of 10 episodes) of each seed on HalfCheetah-v5.\n")  # fmt: skip
    md.write_text(header + (f"\n{notes}\n" if notes else "") + "\n" + "\n\n".join(sections) + "\n")
    return md


def ship_best(storage: str, table: Table, label: str, models_dir: Path) -> Path:
    """Ship the best seed's final model of a row (weights only) with its configuration and provenance."""
    study = optuna.load_study(study_name=STUDY_PREFIX + table.name, storage=storage)
    trials = [t for t in study.get_trials(states=(TrialState.COMPLETE,)) if t.params["row"] == label]
    best = max(trials, key=lambda t: float(t.value or -math.inf))
    run = Path(best.user_attrs["run"])
    provenance = {"table": table.name, "row": label, "seed": best.params["seed"], "final_mean_return": best.value,
                  "final_returns": best.user_attrs["returns"], "command": best.user_attrs["command"],
                  "seeds_of_this_row": {int(t.params["seed"]): t.value for t in trials}}  # fmt: skip
    return shipping.ship(run, run.name.rsplit("_", 1)[0], provenance, models_dir)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_cheetah.report", description=__doc__.split("\n")[0])
    parser.add_argument("--storage", default="sqlite:///sweeps/sweeps.db")
    parser.add_argument("--out", default="docs", help="folder for reproduction.md and reproduction/")
    parser.add_argument("--experiments", default=str(EXPERIMENTS_FILE))
    parser.add_argument("--table", action="append", help="tables to include (default: all)")
    parser.add_argument("--notes", default=None, help="a Markdown file inserted after the header")
    parser.add_argument("--ship", nargs=2, metavar=("TABLE", "ROW"), default=None,
                        help="also copy the best seed's model of TABLE/ROW into sb3_cheetah/models/")  # fmt: skip
    args = parser.parse_args(argv)
    _, tables = load_tables(Path(args.experiments))
    names = args.table or list(tables)
    unknown = [n for n in names if n not in tables]
    if unknown:
        fail(f"table={unknown[0]!r} is invalid: one of {', '.join(tables)}")
    notes = Path(args.notes).read_text() if args.notes else ""
    print(write_report(args.storage, Path(args.out), tables, names, notes))
    if args.ship:
        table, row = args.ship
        if table not in tables or row not in [r.label for r in tables[table].rows]:
            fail(f"ship={args.ship!r} is invalid: a table and one of its row labels")
        print(ship_best(args.storage, tables[table], row, shipping.MODELS_DIR))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
