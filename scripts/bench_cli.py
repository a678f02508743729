#!/usr/bin/env python
"""End-to-end wall times of everyday commands, against the same commands on a baseline commit.

Each command runs as a user runs it (``python -m fracctl ...``, a fresh process, warm compile
cache: one untimed run first), alternately from this checkout and from ``--baseline`` (a commit
extracted with ``git archive``; default: the last commit before the speed work), so a busy
machine slows both alike.  Targets:

* ``fracctl simulate paper-sim2`` (figures, signals, report) under 1.5 s;
* ``fracctl robust paper-sim2 --samples 40`` (local processes, figures) under 5 s;
* ``fracctl --help`` (start-up: imports only) for reference.

Usage::

    python scripts/bench_cli.py [--repeat 3] [--baseline REV] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _baseline import DEFAULT_REV, ROOT, checkout, load_average, time_command  # noqa: E402

TARGETS = {"simulate": 1.5, "robust": 5.0, "help": None}


def command(name: str, out: Path) -> list[str]:
    """The command line of ``name`` writing into ``out`` (a fresh directory per run: a robust
    study directory cannot be reused)."""
    return {
        "simulate": ["simulate", "paper-sim2", "--out", str(out)],
        "robust": ["robust", "paper-sim2", "--samples", "40", "--out", str(out)],
        "help": ["--help"],
    }[name]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per command and tree")
    ap.add_argument("--baseline", default=DEFAULT_REV, help="baseline commit (default %(default)s)")
    ap.add_argument("--only", choices=sorted(TARGETS), action="append",
                    help="run only these commands (repeatable)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    base_tree = checkout(args.baseline)
    trees = {"now": ROOT, "baseline": base_tree}
    res: dict = {"baseline_rev": args.baseline, "load_average_start": load_average(), "rows": {}}
    say(f"baseline {args.baseline} from {base_tree}; load average {res['load_average_start']}")
    with tempfile.TemporaryDirectory() as tmp:
        runs = iter(range(10**6))

        def fresh(name: str) -> list[str]:
            return command(name, Path(tmp) / f"{name}-{next(runs)}")

        for name in TARGETS:
            if args.only and name not in args.only:
                continue
            row: dict = {"command": "fracctl " + " ".join(command(name, Path("DIR")))}
            for tree in trees.values():  # warm the compile cache of each tree
                time_command(tree, fresh(name), repeat=1)
            times: dict[str, list[float]] = {k: [] for k in trees}
            for _ in range(args.repeat):  # alternate: both see the same load
                for key, tree in trees.items():
                    times[key] += time_command(tree, fresh(name), repeat=1)["all_s"]
            for key in trees:
                row[f"{key}_s"] = sorted(times[key])[len(times[key]) // 2]
                row[f"{key}_all_s"] = times[key]
            row["speedup"] = row["baseline_s"] / row["now_s"]
            row["target_s"] = TARGETS[name]
            row["met"] = None if TARGETS[name] is None else row["now_s"] < TARGETS[name]
            res["rows"][name] = row
            tgt = "" if row["target_s"] is None else (
                f"target < {row['target_s']:g} s: {'met' if row['met'] else 'NOT met'}")
            say(f"{row['command']:<44} now {row['now_s']:6.2f} s  baseline "
                f"{row['baseline_s']:6.2f} s  ({row['speedup']:.1f}x)  {tgt}")
    res["load_average_end"] = load_average()
    say(f"load average at the end {res['load_average_end']}")
    if args.json:
        print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
