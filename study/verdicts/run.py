"""Run one look of the verdicts' sequential plan (``plan.yml``): every planned row up to ``--seeds`` seeds.

    python study/verdicts/run.py --seeds 5      # the first look: 5 seeds a row (100-104)
    python study/verdicts/run.py --seeds 10 --table gamma --row 0.9   # a later look, for an undecided row

Each table is one ``python -m sb3_cheetah.sweep --round verdicts`` command with two workers (one torch thread
each); it resumes at trial level, so the same command goes on after an interrupt. Extra arguments after ``--``
go to every sweep command (e.g. ``--storage postgresql://...`` to share the look between machines).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import yaml

PLAN = Path(__file__).with_name("plan.yml")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, required=True, help="seeds a row after this look (5, 10, 15 or 20)")
    parser.add_argument("--table", action="append", help="only these tables (default: every planned table)")
    parser.add_argument("--row", action="append", help="only these rows of a single --table")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("rest", nargs="*", help="more sweep arguments (after --)")
    args = parser.parse_args()
    plan = yaml.safe_load(PLAN.read_text())
    if args.seeds % plan["batch"] or not 0 < args.seeds <= plan["cap"]:
        parser.error(f"seeds={args.seeds} is invalid: a multiple of {plan['batch']} up to {plan['cap']}")
    tables = args.table or list(plan["rows"])
    for table in tables:
        rows = args.row if args.row else plan["rows"][table]
        cmd = [sys.executable, "-m", "sb3_cheetah.sweep", "--round", plan["round"], "--table", table]
        cmd += ["--first-seed", str(plan["first_seed"]), "--seeds", str(args.seeds), "--best-seeds", str(args.seeds)]
        cmd += ["--workers", str(args.workers), "-params", "num_threads:1", *args.rest]
        if table != "best":
            cmd += ["--rows", *rows]
        print(" ".join(cmd[1:]), flush=True)
        status = subprocess.call(cmd)
        if status:
            return status
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
