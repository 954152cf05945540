"""Run the verdicts' sequential plan (``plan.yml``) on this machine's block: every planned row up to ``--seeds``
seeds of the block of this CPU kind (amendment 2, README.md: the AMD EPYC 25/1 runs seeds 100 on, the Intel Xeon
6/106 200 on).

    python study/verdicts/run.py --seeds 5      # 5 seeds a row in this block (100-104 on the AMD EPYC 25/1)
    python study/verdicts/run.py --undecided    # the next chunk each comparison of an undecided claim needs
    python study/verdicts/run.py --seeds 10 --table gamma --row 0.9   # or rows by hand

Each table is one ``python -m sb3_cheetah.sweep --round verdicts`` command with two workers (one torch thread
each); it resumes at trial level, so the same command goes on after an interrupt. Extra arguments after ``--``
go to every sweep command (e.g. ``--storage postgresql://...`` to share the look between machines).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import optuna
import yaml

from sb3_cheetah import ledger, machine
from sb3_cheetah.children import RECEIVED, interruptible
from sb3_cheetah.errors import fail
from sb3_cheetah.experiments import EXPERIMENTS_FILE, Table, effective, load_tables, study_name
from sb3_cheetah.report import (
    DEFAULT_STORAGE,
    NOT_RUN,
    RoundRuns,
    Run,
    evidence,
    judge,
    read_plan,
    round_runs,
    shared_chunks,
)
from sb3_cheetah.verdict import OPEN

PLAN = Path(__file__).with_name("plan.yml")


def planned_row(ref: list[str], base: str, tables: dict[str, Table], planned: dict[str, list[str]]) -> tuple[str, str]:
    """The planned (table, row) that runs a claim's row: itself, or the planned row of the same setting (the best
    configuration runs in the ``best`` table alone)."""
    setting = effective(base, tables[ref[0]].row(ref[1]).params)
    for table, rows in planned.items():
        for row in rows:
            if effective(base, tables[table].row(row).params) == setting:
                return table, row
    raise ValueError(f"row={ref!r} is invalid: no planned row of plan.yml has its setting")


def recorded_runs(plan: dict[str, Any], storage: str, record: Path) -> RoundRuns:
    """The round's runs so far, from the record (synced into ``storage``, on any checkout)."""
    _, tables = load_tables(EXPERIMENTS_FILE)
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # not a line per study it opens
    Path(storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    ledger.sync(storage, record, [study_name(t, plan["round"]) for t in tables])
    return round_runs(storage, tables, plan["round"])


def block_seed(plan: dict[str, Any], dry: bool) -> int:
    """The first seed of this machine's block (amendment 2, README.md): each CPU kind runs seeds of its own. A kind
    with no block is refused (its runs would not count), unless only the cost is shown."""
    kind, blocks = machine.kind_text(), plan.get("blocks") or {}
    if kind in blocks:
        return int(blocks[kind])
    if not dry:
        fail(
            f"cpu={kind!r} is invalid: the plan has blocks for {', '.join(map(repr, blocks))}; give this kind a "
            "block of seeds of its own in study/verdicts/plan.yml, committed before its first run"
        )
    return int(plan["first_seed"])


def next_chunks(plan: dict[str, Any], runs: RoundRuns, kind: str, first_seed: int) -> list[tuple[str, int, list[str]]]:
    """What the undecided claims need next on this kind's block (the README's step 2): (table, seeds a row in the
    block, planned rows), fewest seeds first, else in the plan's order. Each comparison of an undecided claim short
    of its next look gets one more complete chunk on this block: the other row's chunk where one row has it already,
    else the next chunk of both; never beyond the block's seeds or the plan's looks."""
    base, tables = load_tables(EXPERIMENTS_FILE)
    claims = yaml.safe_load(EXPERIMENTS_FILE.read_text()).get("claims", [])
    rules, of = read_plan(PLAN), evidence(base, tables, runs)

    def chunks_here(row: list[Run]) -> int:
        seeds, count = {r.seed for r in row if r.kind == kind}, 0
        while count < rules.rule.all_looks and all(
            first_seed + count * rules.batch + i in seeds for i in range(rules.batch)
        ):
            count += 1
        return count

    need: dict[tuple[str, str], int] = {}
    for judged in judge(claims, base, tables, runs, rules):
        # amendment 3 (README.md): the claims it names go on to the later looks, the others stop at the first ones
        looks = rules.rule.all_looks if judged.claim["claim"] in rules.extended else rules.rule.looks
        if judged.found not in (OPEN, NOT_RUN) or judged.look >= looks:
            continue
        ran = [of(*r) for r in judged.refs]
        for ref, row in zip(judged.refs[1:], ran[1:], strict=True):
            if len(shared_chunks(ran[0], row, rules)) > judged.look:
                continue  # this comparison has its next look's chunk: another one is behind
            # the first chunk here that one of the two rows lacks (the other row's, where it has it already)
            target = min(chunks_here(ran[0]), chunks_here(row)) + 1
            if target > looks:
                continue
            for r in (judged.refs[0], ref):
                key = planned_row(r, base, tables, plan["rows"])
                need[key] = max(need.get(key, 0), target)
    groups: list[tuple[str, int, list[str]]] = []
    for table, rows in plan["rows"].items():
        for count in sorted({c for (t, _), c in need.items() if t == table}):
            groups.append((table, count * rules.batch, [r for r in rows if need.get((table, r)) == count]))
    # every comparison's next look before any comparison's look after it (the plan's order within a look)
    return sorted(groups, key=lambda group: group[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, help="seeds a row in this kind's block after this run (5, 10, ... 40)")
    parser.add_argument("--table", action="append", help="only these tables (default: every planned table)")
    parser.add_argument("--row", action="append", help="only these rows of a single --table")
    parser.add_argument(
        "--undecided",
        action="store_true",
        help="the next chunk that each comparison of an undecided claim needs on this kind's block (no --seeds)",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("rest", nargs="*", help="more sweep arguments (after --)")
    args = parser.parse_args()
    plan = yaml.safe_load(PLAN.read_text())
    if args.undecided and (args.table or args.row or args.seeds):
        parser.error("undecided=True is invalid with --seeds, --table or --row: it chooses the runs itself")
    cap = read_plan(PLAN).rule.all_looks * plan["batch"]  # 20, 40 with amendment 3's later looks
    if not args.undecided and (args.seeds is None or args.seeds % plan["batch"] or not 0 < args.seeds <= cap):
        parser.error(f"seeds={args.seeds} is invalid: a multiple of {plan['batch']} up to {cap}")
    runs = recorded_runs(plan, DEFAULT_STORAGE, Path("docs/trials"))
    first_seed = block_seed(plan, "--plan" in args.rest)
    if args.undecided:
        groups = next_chunks(plan, runs, machine.kind_text(), first_seed)
    else:
        tables = args.table or list(plan["rows"])
        groups = [(t, args.seeds, args.row if args.row else plan["rows"][t]) for t in tables]
    for table, seeds, rows in groups:
        cmd = [sys.executable, "-m", "sb3_cheetah.sweep", "--round", plan["round"], "--table", table]
        cmd += ["--first-seed", str(first_seed), "--seeds", str(seeds), "--best-seeds", str(seeds)]
        cmd += ["--workers", str(args.workers), "-params", "num_threads:1", *args.rest]
        if table != "best":
            cmd += ["--rows", *rows]
        print(" ".join(cmd[1:]), flush=True)
        status = sweep(cmd)
        if status:
            return status
    return 0


def sweep(cmd: list[str]) -> int:
    """Run one sweep command to its end. On Ctrl-C or SIGTERM the signal goes to the sweep once (it runs in a session
    of its own, so a terminal's Ctrl-C reaches it through this process only), which records what finished, stops
    with a checkpoint and says so in one line; then this command exits with the sweep's status (130, 143)."""
    child = subprocess.Popen(cmd, start_new_session=True)
    try:
        return child.wait()
    except KeyboardInterrupt:
        signum = RECEIVED[-1] if RECEIVED else signal.SIGINT
        child.send_signal(signum)
        raise SystemExit(child.wait() or 128 + signum) from None  # the sweep's line said it: not a second one


if __name__ == "__main__":
    raise SystemExit(interruptible(main))
