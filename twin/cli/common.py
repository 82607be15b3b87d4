"""What several subcommands share: argument types, the pile arguments and the run table."""

from __future__ import annotations

import argparse
import logging
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from drivers.errors import DriverError
from planner.errors import PlannerError
from planner.nextage import ArmName
from planner.presets import DEFAULT_PRESET, PRESET_NAMES
from twin.cell.run import RunSummary
from twin.errors import TwinError, UsageError
from twin.scale.engine import ENGINES, EngineConfig, check_engine

ARMS: dict[str, ArmName] = {"left": "larm", "right": "rarm"}
log = logging.getLogger(__name__)


@contextmanager
def usage() -> Iterator[None]:
    """Turn what goes wrong while the arguments are read into settings (a bad value, a file
    that cannot be used, an option without its extra) into a ``UsageError`` (exit 2).

    Only around reading the arguments: the same exception types raised later, while the
    command runs, are failures or bugs, not usage errors.
    """
    try:
        yield
    except UsageError:
        raise
    except (ValueError, TwinError, PlannerError, DriverError, FileNotFoundError,
            ImportError) as e:
        raise UsageError(str(e)) from e


def seed_range(text: str) -> range:
    """Parse "A:B" (half-open, 0 <= A < B) or "N" (0..N-1, N >= 1) into a range of seeds."""
    try:
        if ":" in text:
            a, b = (int(x) for x in text.split(":"))
            seeds = range(a, b)
        else:
            seeds = range(int(text))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"seeds must be N or A:B, got {text!r}") from e
    if seeds.start < 0 or len(seeds) == 0:
        raise argparse.ArgumentTypeError(
            f"seeds {text!r} select no seed: N >= 1, or A:B with 0 <= A < B")
    return seeds


def _int_at_least(text: str, low: int) -> int:
    """``text`` as an integer >= ``low``, or an argparse error naming the bound."""
    try:
        value = int(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from e
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def count_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def cap_workers(workers: int) -> int:
    """``--workers`` capped at the CPUs this process may use, with a warning."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    if workers > cpus:
        log.warning("--workers %d is more than the %d CPU(s) available: using %d",
                    workers, cpus, cpus)
        return cpus
    return workers


def add_preset_arg(p: argparse.ArgumentParser) -> None:
    """``--preset``: the planner configuration (``planner.presets``)."""
    p.add_argument("--preset", choices=PRESET_NAMES, default=DEFAULT_PRESET,
                   help="planner preset: metric (this project's entanglement map) or paper "
                        f"(the authors' pipeline: 250 px image, LSD, relative windows; "
                        f"default {DEFAULT_PRESET}; docs/algorithm.md)")


def add_engine_args(p: argparse.ArgumentParser, unit: str) -> None:
    """``--engine``, ``--address`` and ``--workers`` of a command that runs seeded jobs."""
    p.add_argument("--engine", choices=ENGINES, default="local",
                   help=f"where the jobs (one per {unit}) run: local processes (default) or "
                        "Ray (needs the scale extra)")
    p.add_argument("--address", default=None,
                   help="--engine ray: the cluster, 'auto' (the one this machine joined with "
                        "`ray start`) or host:port or ray://host:port; default: join the local "
                        "Ray instance or start one")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="local: parallel processes (default 1); ray: jobs in flight (default: "
                        "the cluster's CPUs)")


def engine_config(args: argparse.Namespace) -> EngineConfig:
    """The engine of ``add_engine_args``; local workers capped at this machine's CPUs.

    Raises:
        UsageError: ``--address`` without ``--engine ray``, or ``--engine ray`` without Ray
            installed (names the extra).
    """
    workers = args.workers
    if args.engine == "local":
        workers = cap_workers(workers or 1)
    with usage():
        cfg = EngineConfig(engine=args.engine, workers=workers, address=args.address)
        check_engine(cfg)
    return cfg


def writable_folder(folder: Path, flag: str) -> None:
    """Make ``folder`` and prove it takes a file, or fail in one line naming ``flag``.

    Raises:
        ValueError: ``folder`` is a file, lies under one, or cannot be written (read-only,
            no permission, a full disk).
    """
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{flag} {folder}: is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"{flag} {folder}: cannot write there ({e.strerror or e})") from None


def add_pile_args(p: argparse.ArgumentParser) -> None:
    """``--parts``, ``--count`` and ``--seed`` of a twin pile."""
    p.add_argument("--parts", nargs="+", default=["mixed"], metavar="KIND_OR_FILE",
                   help="pile kind: c, s or mixed (default mixed), or one or more part files "
                        "(.json, models/parts/README.md) or shipped parts (u_hook, spring), "
                        "poured together in turn")
    p.add_argument("--count", type=int, default=10, help="parts in the pile (default 10)")
    p.add_argument("--seed", type=int, default=0, help="pile seed, >= 0 (default 0)")
    add_physics_jitter_arg(p)


def add_physics_jitter_arg(p: argparse.ArgumentParser) -> None:
    """``--physics-jitter``: perturb the twin's physics per pile (``twin.sim.jitter``)."""
    p.add_argument("--physics-jitter", action="store_true",
                   help="perturb each pile's physics, drawn from its seed: part friction "
                        "+-30 %%, part mass +-20 %%, gripper pad friction +-30 %%")


def print_summary(summary: RunSummary, header: str) -> None:
    """The end-of-run table."""
    print(f"\n{header}")
    print(f"{'outcome':20} {'cycles':>6}")
    for outcome, n in summary.counts.items():
        print(f"{outcome:20} {n:6d}")
    print(f"{'picks':20} {summary.picks:6d}")
    print(f"{'success rate':20} {summary.success_rate:6.0%}  (one part delivered / picks and "
          "faults)")
    if summary.lost_singles:
        print(f"{'singles not in tray':20} {summary.lost_singles:6d}  (counted one, but the twin "
              "found no new part in the tray: not counted as delivered)")
    between = summary.cycles_between_stops
    print(f"{'operator stops':20} {summary.operator_stops:6d}  (faults and stops with parts "
          "left; mean cycles between: "
          f"{'none in ' + str(len(summary.results)) if math.isinf(between) else f'{between:.1f}'})")
    per_part = summary.robot_s_per_single
    if per_part is not None:
        whose = ("the makespan (both arms at once, overlap counted once)"
                 if summary.makespan_s is not None else "all cycles' robot time")
        print(f"{'robot time per part':20} {per_part:6.1f} s  ({3600 / per_part:.0f} parts/h; "
              f"{whose} over the single-part cycles)")
    tries = [r.tries for r in summary.results if r.tries]
    if tries:  # every cycle that tried a grasp, faulted ones included (issue 23.15)
        print(f"{'tries per cycle':20} {sum(tries) / len(tries):6.2f}  (grasp attempts per cycle "
              "that tried one, faults included, mean)")

    def med(attr: str, unit: str, digits: int) -> str:  # no planned cycle (interrupted): n/a
        value = summary.median(attr)
        return f"{'n/a':>6} {unit}" if math.isnan(value) else f"{value:6.{digits}f} {unit}"

    print(f"median plan          {med('plan_ms', 'ms', 1)}   motion planning "
          f"{med('motion_ms', 'ms', 1)}   capture {med('capture_ms', 'ms', 1)}")
    print(f"median cycle         {med('cycle_s', 's', 2)} wall, {med('sim_s', 's', 2)} robot "
          "motion")
    print(f"stopped: {summary.stop_reason}")
