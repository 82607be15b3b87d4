"""Command line: ``twin pick`` (the main job), ``twin plan``, ``twin bench``, ``twin pile``,
``twin tangle``, ``twin dataset``, ``twin train``, ``twin learn``."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from drivers.errors import DriverError
from planner.errors import PlannerError
from twin.errors import TwinError, UsageError
from twin.versions import drift_warning, version_lines

log = logging.getLogger("twin")
PROJECT_LOGGERS = ("twin", "drivers", "planner")
LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


class _NotOurs(logging.Filter):
    """Drops records of our loggers (their own handler printed them already)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.name.split(".", 1)[0] not in PROJECT_LOGGERS


_NOT_OURS = _NotOurs()


def configure_logging(verbose: bool = False) -> None:
    """Our own loggers get one stderr handler each, at INFO (DEBUG with ``-v``).

    ``logging.basicConfig`` is not enough: absl/dm_control configure the root logger at import
    (a stderr handler, level WARNING), after which basicConfig does nothing and every INFO line
    of ours was dropped. Our records still propagate (log capture, e.g. pytest's caplog, keeps
    working), but the plain console handlers already on the root skip them, so no line prints
    twice. Calling this again (several ``main()`` calls in one process) replaces our handler
    instead of adding one.
    """
    level = logging.DEBUG if verbose else logging.INFO
    for name in PROJECT_LOGGERS:
        logger = logging.getLogger(name)
        for h in [h for h in logger.handlers if getattr(h, "_twin_cli", False)]:
            logger.removeHandler(h)
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter(LOG_FORMAT))
        handler._twin_cli = True  # type: ignore[attr-defined]
        logger.addHandler(handler)
        logger.setLevel(level)
    for h in logging.getLogger().handlers:
        # console printers only (basicConfig's); capture handlers are subclasses and keep all
        if type(h) is logging.StreamHandler and _NOT_OURS not in h.filters:
            h.addFilter(_NOT_OURS)


class _PrintVersions(argparse.Action):
    """``--version``: one line per package, unwrapped (argparse's own action rewraps them)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(version_lines())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The argparse tree of all subcommands."""
    parser = argparse.ArgumentParser(prog="twin", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("--version", action=_PrintVersions, nargs=0,
                        help="this package's version and those of the packages that change "
                        "results (physics, vision, trajectories, recording)")
    sub = parser.add_subparsers(dest="command", required=True)

    from twin.cli import bench, dataset, learn, pick, pile, plan, train

    pick.add_parser(sub)
    plan.add_parser(sub)
    bench.add_parser(sub)
    pile.add_parser(sub)
    dataset.add_parser(sub)
    train.add_parser(sub)
    learn.add_parser(sub)
    return parser


EXIT_FAILED = 1  # the command ran and failed: a typed failure, or a bug (traceback printed)
EXIT_USAGE = 2  # the command line was wrong (argparse's code too); nothing ran


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``twin`` command.

    Exit codes: what the subcommand returns; 2 for a usage error only (bad arguments, bad
    option values, unusable input files: ``UsageError``); 1 for a typed failure while running
    (``TwinError``, ``PlannerError``, ``DriverError``: one line) and for any other exception,
    whose traceback is printed, since it is a bug and must not read as a usage error; 130
    for Ctrl-C.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format=LOG_FORMAT)  # third-party lines
    configure_logging(args.verbose)
    warning = drift_warning()
    if warning is not None:
        log.warning("%s", warning)
    try:
        return int(args.run(args) or 0)
    except UsageError as e:
        log.error("%s", e)
        return EXIT_USAGE
    except (TwinError, PlannerError, DriverError) as e:
        log.error("%s", e)
        return EXIT_FAILED
    except KeyboardInterrupt:  # before the cycles started (a pick run handles its own)
        log.error("interrupted")
        return 130
    except Exception:
        log.exception("unexpected error (a bug: please report it with this traceback)")
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
