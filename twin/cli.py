"""Command line: ``twin pick`` (the main job), ``twin plan``, ``twin bench``, ``twin pile``,
``twin tangle``, ``twin dataset``, ``twin train``."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from drivers.errors import DriverError
from planner.errors import PlannerError
from twin.errors import TwinError

log = logging.getLogger("twin")


def _seed_range(text: str) -> range:
    """Parse "A:B" (half-open) or "N" (0..N-1) into a range of seeds."""
    try:
        if ":" in text:
            a, b = (int(x) for x in text.split(":"))
            return range(a, b)
        return range(int(text))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"seeds must be N or A:B, got {text!r}") from e


def _add_pile_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--parts", default="mixed", help="pile kind: c, s or mixed (default mixed)")
    p.add_argument("--count", type=int, default=10, help="parts in the pile (default 10)")
    p.add_argument("--seed", type=int, default=0, help="pile seed, >= 0 (default 0)")


def build_parser() -> argparse.ArgumentParser:
    """The argparse tree of all subcommands."""
    parser = argparse.ArgumentParser(prog="twin", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    from twin import bench_cli, dataset_cli, pick_cli, pile_cli, plan_cli, train_cli

    pick_cli.add_parser(sub, _add_pile_args)
    plan_cli.add_parser(sub)
    bench_cli.add_parser(sub)
    pile_cli.add_parser(sub, _add_pile_args, _seed_range)
    dataset_cli.add_parser(sub)
    train_cli.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``twin`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args) or 0)
    except (TwinError, PlannerError, DriverError, ValueError, KeyError, FileNotFoundError,
            ImportError) as e:
        log.error("%s", e)
        return 2


if __name__ == "__main__":
    sys.exit(main())
