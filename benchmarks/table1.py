"""Table I of both planner presets from several ``twin bench`` runs, paired against graspability.

Run: python benchmarks/table1.py "repour, clean=logs/t1/repour_metric" \\
         "repour, clean=logs/t1/repour_paper" ... [--out logs/t1/table1.md]

Each argument is ``CONDITION=DIR``: the ``picks.csv`` of a ``twin bench --out DIR`` run and the
name of the condition it belongs to (protocol and noise; a CSV does not say whether the run had
``--noise``). Runs of one condition are merged:

* topology-type methods are labelled with their preset, ``topology (metric)`` and
  ``topology (paper)``, so one table compares both presets;
* graspability does not depend on the preset (it never computes segments or E), so its picks
  may come from one run; when two runs of a condition both hold the same graspability pick, the
  outcomes must agree (the twin is deterministic per seed), else the script stops.

For each condition: exactly-one rates per pile with Wilson intervals, and each method's paired
picks against graspability (same pile state: every pick under ``repour``, each trial's first
pick under ``redrop``) with the two-sided sign test (``scipy.stats.binomtest``), as
``twin bench`` reports a single run.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
from pathlib import Path

from twin.bench.bench import PickRow, row_from_dict
from twin.bench.report import markdown_table

ALIASES = {"cycle_wall_s": ("cycle_wall_s", "cycle_s")}  # older CSVs name it cycle_s


def read_rows(path: Path) -> list[PickRow]:
    """The rows of a ``picks.csv`` (columns added since, missing here, take their defaults)."""
    out: list[PickRow] = []
    with path.open(newline="") as f:
        for raw in csv.DictReader(f):
            kw: dict[str, object] = {}
            for fld in dataclasses.fields(PickRow):
                name = next((a for a in ALIASES.get(fld.name, (fld.name,)) if a in raw), None)
                if name is None:
                    continue
                kind = fld.type if isinstance(fld.type, str) else fld.type.__name__
                value = raw[name]
                kw[fld.name] = int(value) if kind == "int" else (
                    float(value) if kind == "float" else (
                        value == "True" if kind == "bool" else value))
            out.append(row_from_dict(kw))  # older CSVs: "+verify" in the method column
    return out


def label(row: PickRow) -> PickRow:
    """The row with its method labelled by preset (graspability stays as it is)."""
    if row.method == "graspability":
        return row
    return dataclasses.replace(row, method=f"{row.method} ({row.preset})")


def merge(runs: list[list[PickRow]]) -> list[PickRow]:
    """One condition's rows; duplicate graspability picks must agree and are kept once.

    Raises:
        ValueError: two runs disagree on the same graspability pick.
    """
    seen: dict[tuple[object, ...], PickRow] = {}
    rows: list[PickRow] = []
    for run in runs:
        for r in map(label, run):
            key = (r.method, r.pile, r.seed, r.trial, r.pick)
            if key in seen:
                if seen[key].outcome != r.outcome:
                    raise ValueError(f"runs disagree on {key}: {seen[key].outcome} vs {r.outcome}")
                continue
            seen[key] = r
            rows.append(r)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="CONDITION=DIR")
    ap.add_argument("--out", type=Path, default=None, help="also write the tables here")
    args = ap.parse_args()
    conditions: dict[str, list[list[PickRow]]] = {}
    for item in args.runs:
        cond, sep, folder = item.rpartition("=")
        if not sep or not cond:
            ap.error(f"expected CONDITION=DIR, got {item!r}")
        csv_path = Path(folder) / "picks.csv"
        if not csv_path.is_file():
            ap.error(f"{csv_path}: no such file")
        conditions.setdefault(cond, []).append(read_rows(csv_path))
    parts = []
    for cond, runs in conditions.items():
        try:
            rows = merge(runs)
        except ValueError as e:
            print(f"error: {cond}: {e}", file=sys.stderr)
            return 1
        methods = list(dict.fromkeys(r.method for r in rows))
        methods.sort(key=lambda m: m != "graspability")  # the baseline first: pairs against it
        piles = list(dict.fromkeys(r.pile for r in rows))
        parts.append(markdown_table(rows, piles, methods, cond))
    text = "\n".join(parts)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
