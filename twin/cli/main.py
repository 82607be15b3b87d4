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


def build_parser() -> argparse.ArgumentParser:
    """The argparse tree of all subcommands."""
    parser = argparse.ArgumentParser(prog="twin", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    from twin.cli import bench, dataset, pick, pile, plan, train

    pick.add_parser(sub)
    plan.add_parser(sub)
    bench.add_parser(sub)
    pile.add_parser(sub)
    dataset.add_parser(sub)
    train.add_parser(sub)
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
