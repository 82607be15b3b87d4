"""The unattended-cell goals from ``twin bench --verified-only`` runs: operator stops, robot time
per delivered part, false accepts, per condition, and paired comparisons between conditions.

Run: python benchmarks/unattended.py "clean=logs/u/clean" "noise=logs/u/noise" \\
         "jitter=logs/u/jitter" ... [--pair clean:camera-only] [--out logs/u/goals.md]

Each argument is ``CONDITION=DIR``, the ``picks.csv`` of one ``twin bench --out DIR`` run (or,
for a run still going or stopped early, the trials finished in its ``jobs.jsonl``), or
``CONDITION=DIR:METHOD`` for one method's rows of a run of several (``learned``,
``topology-rerank``: the method column, without ``+verify``). For every
condition (its camera-checked rows):

* cycles, operator stops (``fault`` cycles) and the mean cycles between them;
* robot time per delivered single part: the robot time of every cycle (failed ones included)
  over the cycles that put exactly one part in the tray; parts per hour from it. One arm works
  at a time in this cell, so the sum is the makespan;
* delivered-single rate and first-try single rate, with Wilson intervals;
* false accepts (more than one part in the tray) over deliveries, with the Wilson interval, and
  how many singles went by the wrist load alone;
* the sum of deliveries and false accepts over all conditions given (the 0.5 % goal).

``--pair A:B`` compares two conditions run on the same seeds pick by pick (delivered single or
not): wins, losses and the two-sided sign test.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from table1 import read_rows  # noqa: E402

from twin.bench.bench import PickRow, is_single, row_from_dict, sign_test, wilson  # noqa: E402
from twin.bench.report import verify_counts  # noqa: E402

GOAL_STOPS_PER = 200  # at most one operator stop per this many cycles
GOAL_ROBOT_S = 10.0  # robot time per delivered single part [s]
GOAL_FALSE = 0.005  # false accepts per delivery


def run_rows(folder: Path) -> list[PickRow]:
    """The rows of a bench folder: its ``picks.csv``, else its journal's finished trials."""
    if (folder / "picks.csv").exists():
        return read_rows(folder / "picks.csv")
    rows: list[PickRow] = []
    for line in (folder / "jobs.jsonl").read_text().splitlines():
        if line.strip():
            rows += [row_from_dict(v) for v in json.loads(line)["value"]]
    return rows


def _rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} ({k / n:.1%}, 95 % {lo:.1%}-{hi:.1%})" if n else "0/0"


def condition_row(name: str, rows: list[PickRow]) -> dict[str, str]:
    """The goals figures of one condition's camera-checked rows."""
    c = verify_counts(rows)
    n, per_part = c.cycles, c.robot_s_per_single
    return {
        "condition": name,
        "cycles": str(n),
        "operator stops": f"{c.stops}",
        "mean cycles between stops": f"{n / c.stops:.0f}" if c.stops else f"> {n}",
        "robot s per delivered single": f"{per_part:.1f}",
        "parts/h": f"{3600 / per_part:.0f}" if c.singles and per_part > 0 else "-",
        "delivered single": _rate(c.singles, n),
        "first-try single": _rate(c.first_try, n),
        "false accepts / deliveries": _rate(c.false_accepts, c.deliveries),
        "by load alone": f"{c.by_load}",
        "mean tries": f"{c.tries / n:.2f}" if n else "-",
    }


def paired(a: list[PickRow], b: list[PickRow]) -> tuple[int, int, int]:
    """(wins of a, wins of b, pairs) over the picks both ran (same seed, trial, pick)."""
    key = {(r.seed, r.trial, r.pick): is_single(r) for r in b}
    pairs = [(is_single(r), key[(r.seed, r.trial, r.pick)]) for r in a
             if (r.seed, r.trial, r.pick) in key]
    return (sum(x and not y for x, y in pairs), sum(y and not x for x, y in pairs), len(pairs))


def main(argv: list[str] | None = None) -> int:
    """Print (and optionally write) the goals table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", metavar="CONDITION=DIR")
    p.add_argument("--pair", action="append", default=[], metavar="A:B")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    by: dict[str, list[PickRow]] = {}
    for spec in args.runs:
        name, sep, where = spec.partition("=")
        if not sep:
            p.error(f"expected CONDITION=DIR[:METHOD], got {spec!r}")
        folder, _, method = where.partition(":")
        rows = [r for r in run_rows(Path(folder))
                if r.verify and (not method or r.method == method)]
        if not rows:
            p.error(f"{where}: no camera-checked rows")
        by.setdefault(name, []).extend(rows)
    table = [condition_row(k, v) for k, v in by.items()]
    cols = list(table[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(r[c] for c in cols) + " |" for r in table]
    all_rows = [r for v in by.values() for r in v]
    deliveries = sum(r.delivered > 0 for r in all_rows)
    false = sum(r.delivered > 1 for r in all_rows)
    lines += ["", f"All conditions: false accepts {_rate(false, deliveries)} "
              f"(goal <= {GOAL_FALSE:.1%}); operator stops "
              f"{sum(r.outcome == 'fault' for r in all_rows)} in {len(all_rows)} cycles (goal "
              f"<= 1 per {GOAL_STOPS_PER}); goal robot time <= {GOAL_ROBOT_S:.0f} s per part."]
    for spec in args.pair:
        a, sep, b = spec.partition(":")
        if not sep or a not in by or b not in by:
            p.error(f"--pair {spec!r}: two condition names given above")
        win, loss, n = paired(by[a], by[b])
        lines.append(f"- {a} vs {b}, delivered single per pick: {a} better in {win}, {b} better "
                     f"in {loss} of {n} paired picks (two-sided sign test p = "
                     f"{sign_test(win, loss):.3f})")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is not None:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
