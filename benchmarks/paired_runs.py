"""Pair two ``twin bench`` runs made on the same seeds, pick by pick: one method's rows from each.

Run: python benchmarks/paired_runs.py NAME=DIR:METHOD NAME=DIR:METHOD

Each side is the ``picks.csv`` of a ``twin bench --out DIR`` run (or its journal) and a method
name of that run (``learned``, ``learned+verify``, ...). Picks pair on (seed, trial, pick), which
with ``--protocol repour`` is the same pile state for both. Prints each side's exactly-one rate
(first try for unchecked rows, delivered for checked ones) with its Wilson interval, the wins
and losses, and the two-sided sign test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from unattended import paired, run_rows  # noqa: E402

from twin.bench.bench import PickRow, is_single, sign_test, wilson  # noqa: E402


def side(spec: str) -> tuple[str, list[PickRow]]:
    """``NAME=DIR:METHOD`` -> (name, that method's rows)."""
    name, sep, rest = spec.partition("=")
    folder, sep2, method = rest.rpartition(":")
    if not (sep and sep2 and name and method):
        raise SystemExit(f"expected NAME=DIR:METHOD, got {spec!r}")
    rows = [r for r in run_rows(Path(folder))
            if r.method == method.removesuffix("+verify")
            and r.verify == method.endswith("+verify")]
    if not rows:
        raise SystemExit(f"{folder}: no rows of method {method!r}")
    return name, rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", metavar="NAME=DIR:METHOD")
    p.add_argument("b", metavar="NAME=DIR:METHOD")
    args = p.parse_args(argv)
    (na, a), (nb, b) = side(args.a), side(args.b)
    for name, rows in ((na, a), (nb, b)):
        k, n = sum(map(is_single, rows)), len(rows)
        lo, hi = wilson(k, n)
        print(f"{name}: {k}/{n} ({k / n:.1%}, 95 % {lo:.1%}-{hi:.1%})")
    win, loss, n = paired(a, b)
    print(f"{na} vs {nb}: +{win} / -{loss} of {n} paired picks "
          f"(two-sided sign test p = {sign_test(win, loss):.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
