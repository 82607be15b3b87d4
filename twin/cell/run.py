"""A pick run: move to the observe pose, cycles until the bin is empty or a stop rule, and
what the run leaves behind (its folder, summary and exit code)."""

from __future__ import annotations

import json
import logging
import math
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, cast

import numpy as np

from drivers.base import CellDriver
from planner.motion.pick import PickPlan
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.nextage import ArmName
from twin.cell.joints import arm_q7
from twin.cell.ops import MotionCheck
from twin.cell.outcome import OUTCOMES, CycleResult
from twin.cell.run_config import PickRunConfig
from twin.errors import RecordingError
from twin.versions import software_versions

log = logging.getLogger(__name__)

# cycles where a pick was executed, and those that delivered exactly one part
PICK_OUTCOMES = ("success", "success_after_retry", "multi_pick", "multi_delivered",
                 "returned_to_bin", "empty_grasp")
SINGLE_OUTCOMES = ("success", "success_after_retry")
# cycles that count against the success rate: every pick, and every fault (an operator stop)
ATTEMPT_OUTCOMES = (*PICK_OUTCOMES, "fault")


def delivered_single(result: CycleResult) -> bool:
    """The cycle put exactly one part in the output tray: its outcome says one, and where an
    oracle counted the tray (the twin), it found one new part there. A part that left the hand
    or bounced out of the tray after a single's verdict is no delivery (on a real cell, with no
    oracle, the verdict is all there is)."""
    return result.outcome in SINGLE_OUTCOMES and result.delivered in (None, 1)


@dataclass(frozen=True, slots=True)
class RunSummary:
    """Outcome counts and timings of a run.

    Attributes:
        results: every cycle, in order.
        stop_reason: why the run ended.
        makespan_s: robot time [s] from the first cycle's start to the last one's end, when
            arms worked at once (their cycles overlap); None: one arm, the cycles' sum.
        stopped_for_operator: the run stopped, with parts left in the bin, where the cell
            cannot go on by itself (failed cycles in a row, no grasp): an operator stop
            besides the faults.
    """

    results: tuple[CycleResult, ...]
    stop_reason: str
    makespan_s: float | None = None
    stopped_for_operator: bool = False

    @property
    def counts(self) -> dict[str, int]:
        """Cycles per outcome (all outcomes listed, zeros included)."""
        c = Counter(r.outcome for r in self.results)
        return {o: c.get(o, 0) for o in OUTCOMES}

    @property
    def picks(self) -> int:
        """Cycles in which the robot actually picked."""
        return sum(self.counts[o] for o in PICK_OUTCOMES)

    @property
    def success_rate(self) -> float:
        """Exactly-one-part cycles over executed picks and faults."""
        return success_rate(self.results)

    @property
    def operator_stops(self) -> int:
        """Times a person must come to the cell: cycles that ended in a fault, and a stop
        with parts left that the cell cannot pick (``stopped_for_operator``)."""
        return self.counts["fault"] + int(self.stopped_for_operator)

    @property
    def cycles_between_stops(self) -> float:
        """Mean cycles between operator stops (inf: none in this run)."""
        return mean_cycles_between_stops(len(self.results), self.operator_stops)

    @property
    def singles(self) -> int:
        """Cycles that delivered exactly one part (``delivered_single``)."""
        return sum(delivered_single(r) for r in self.results)

    @property
    def lost_singles(self) -> int:
        """Cycles whose outcome said one part, which the oracle did not find in the tray."""
        return sum(r.outcome in SINGLE_OUTCOMES and not delivered_single(r)
                   for r in self.results)

    @property
    def robot_s_per_single(self) -> float | None:
        """Robot time [s] of the whole run per cycle that delivered one part (None: none);
        with both arms at once, the makespan (overlapping cycles count once)."""
        singles = self.singles
        total = (self.makespan_s if self.makespan_s is not None
                 else sum(r.sim_s for r in self.results))
        return total / singles if singles else None

    def median(self, attr: str) -> float:
        """Median of a CycleResult timing field over cycles that planned (NaN if none)."""
        vals = [getattr(r, attr) for r in self.results if r.planned or attr == "cycle_s"]
        return float(np.median(vals)) if vals else float("nan")


def success_rate(results: Iterable[CycleResult]) -> float:
    """Exactly-one-part cycles (``delivered_single``) over executed picks and faulted cycles (a
    fault's cycle is a failed one, not a pick left out); 0 when there is none."""
    picks = [r for r in results if r.outcome in ATTEMPT_OUTCOMES]
    return sum(delivered_single(r) for r in picks) / len(picks) if picks else 0.0


def mean_cycles_between_stops(cycles: int, stops: int) -> float:
    """``cycles`` over ``stops`` (inf when ``stops`` is 0)."""
    return cycles / stops if stops else math.inf


INTERRUPTED = "interrupted"  # the stop reason of a run ended by Ctrl-C

SUMMARY_FIELDS = ("cycle", "outcome", "reason", "n_lifted", "grasp_rank", "tries", "verdict",
                  "delivered", "capture_ms", "plan_ms", "motion_ms", "execute_s", "sim_s",
                  "cycle_s")


def write_summary(run_dir: Path, summary: RunSummary, **extra: object) -> Path:
    """Write ``<run_dir>/summary.json``: versions, counts, success rate, stop reason, cycles."""
    path = run_dir / "summary.json"
    try:  # a full disk: the table still prints; say that the file is missing
        run_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({
            **extra, "versions": software_versions(), "counts": summary.counts,
            "success_rate": summary.success_rate, "operator_stops": summary.operator_stops,
            "cycles_between_operator_stops": (None if math.isinf(summary.cycles_between_stops)
                                              else summary.cycles_between_stops),
            "singles": summary.singles, "singles_not_in_tray": summary.lost_singles,
            "robot_s_per_single": summary.robot_s_per_single, "makespan_s": summary.makespan_s,
            "stop_reason": summary.stop_reason,
            "cycles": [{k: getattr(r, k) for k in SUMMARY_FIELDS} for r in summary.results]},
            indent=1, default=float))
    except OSError as e:
        log.error("summary not written: %s (%s)", path, e.strerror or e)
    return path


def move_to(driver: CellDriver, q_target: np.ndarray,
            arms: Iterable[ArmName] = ("larm", "rarm"),
            speed_scale: float = 0.5, *, check: MotionCheck | None = None,
            sync: Callable[[], None] | None = None) -> str | None:
    """Joint-space move of each arm (torso included) to its entry of ``q_target`` (15,).

    ``check`` vetoes a planned move (its one phase is named "observe"); ``sync`` runs before
    each arm's move is planned and after the last one (the real cell's twin follows the robot).

    Returns:
        None when every arm arrived, else the reason the next move was not sent.
    """
    from planner.nextage import GROUPS, JOINT_NAMES

    for arm in arms:
        if sync is not None:
            sync()
        names = GROUPS["torso"] + GROUPS[arm]
        goal = np.array([q_target[JOINT_NAMES.index(n)] for n in names])
        start = arm_q7(driver.read_joints(), arm)
        segment = plan_segment(start, goal, arm_limits(arm), speed_scale=speed_scale)
        problem = check(PickPlan(arm=arm, phases={"observe": segment}, ik={})) if check else None
        if problem:
            return f"of {arm} collides ({problem})"
        driver.execute(list(split_groups(segment, arm).values()))
    if sync is not None:
        sync()
    return None


class CtrlC:
    """Remembers a Ctrl-C for the run loop, even when the KeyboardInterrupt it raises is lost.

    A native call that checks for signals while it waits (a rerun flush can) may swallow the
    KeyboardInterrupt; the run then finishes the cycle and stops after it. Only the main thread
    can own the handler; elsewhere this does nothing.
    """

    def __init__(self) -> None:
        self.seen = False
        self._installed = False
        self._previous = signal.getsignal(signal.SIGINT)

    def __enter__(self) -> CtrlC:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def _handle(self, signum: int, frame: object) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def __exit__(self, *exc: object) -> None:
        if self._installed and self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


class Cycles(Protocol):
    """What ``run_picks`` runs: a ``PickCycle``, or one arm's share of a two-arm run."""

    def run_once(self, cycle: int) -> CycleResult:
        """One full cycle, ending in a typed outcome."""

    def interrupted(self, cycle: int) -> CycleResult:
        """Hold the robot and close the cycle as a fault."""


def run_picks(cycle: Cycles, max_cycles: int, max_failures: int = 3,
              stop_when: Callable[[], str | None] | None = None) -> RunSummary:
    """Run cycles until the bin is empty, ``max_cycles`` ran, ``max_failures`` failed in a row,
    a fault (no automatic resume after a fault), or no grasp is found (nothing moved, so the
    next cycle would see the same scene).

    Ctrl-C (KeyboardInterrupt) stops the robot, ends the current cycle as a ``fault``
    "interrupted by the operator" (its recording is closed like any other) and returns with
    ``stop_reason == INTERRUPTED``, so the caller still writes the summary.

    ``stop_when``, if given, is asked before each cycle; a reason it returns ends the run
    (the other arm of a two-arm run stopped, or the run's cycles are used up).
    """
    with CtrlC() as ctrl_c:
        return _run_picks(cycle, max_cycles, max_failures, ctrl_c, stop_when)


def _run_picks(cycle: Cycles, max_cycles: int, max_failures: int, ctrl_c: CtrlC,
               stop_when: Callable[[], str | None] | None = None) -> RunSummary:
    results: list[CycleResult] = []
    failures = 0
    stop = f"{max_cycles} cycles done"
    for i in range(max_cycles):
        reason = stop_when() if stop_when is not None else None
        if reason is not None:
            stop = reason
            break
        try:
            r = cycle.run_once(i)
        except KeyboardInterrupt:
            results.append(cycle.interrupted(i))
            return RunSummary(results=tuple(results), stop_reason=INTERRUPTED)
        except RecordingError as e:  # the cycle ended; its file could not be written
            results.append(cast(CycleResult, e.result))
            return RunSummary(results=tuple(results), stop_reason=f"recording failed: {e}")
        results.append(r)
        if ctrl_c.seen:  # the interrupt was lost inside the cycle, which ran to its end
            results.append(cycle.interrupted(i + 1))
            return RunSummary(results=tuple(results), stop_reason=INTERRUPTED)
        if r.outcome == "fault":
            stop = f"fault in cycle {i}: {r.reason} (no automatic resume)"
            break
        if r.outcome == "no_grasp" and r.reason == "bin_empty":
            stop = "bin empty"
            break
        if r.outcome == "no_grasp":  # nothing moved, so the next frame would say the same
            stop = f"no grasp ({r.reason}): the scene needs an operator (parts may remain)"
            return RunSummary(results=tuple(results), stop_reason=stop,
                              stopped_for_operator=True)
        failures = 0 if r.outcome in SINGLE_OUTCOMES else failures + 1
        if failures >= max_failures:
            stop = f"{failures} failed cycles in a row: the cell needs an operator"
            return RunSummary(results=tuple(results), stop_reason=stop,
                              stopped_for_operator=True)
    return RunSummary(results=tuple(results), stop_reason=stop)


@dataclass(frozen=True, slots=True)
class RunReport:
    """What a run left behind.

    Attributes:
        summary: outcome counts and every cycle (None if the run never started cycling).
        run_dir: folder of the recordings and ``summary.json`` (None if none was made).
        exit_code: 0 ok, 1 a fault, 2 refused before moving.
    """

    summary: RunSummary | None
    run_dir: Path | None
    exit_code: int


def new_run_dir(cfg: PickRunConfig, *parts: str) -> tuple[str, Path]:
    """A fresh run folder ``<logs>/<date>-<time>_<driver>_<parts...>[_<n>]``, created here.

    The folder is made with ``exist_ok=False``, which is atomic: two runs started in the same
    second get two folders (the second gets a ``_2`` suffix), never one shared folder.

    Returns:
        (run id, the new folder).
    """
    base = "_".join((time.strftime("%Y%m%d-%H%M%S"), cfg.driver, *parts))
    cfg.logs.mkdir(parents=True, exist_ok=True)
    for n in range(1, 1000):
        run_id = base if n == 1 else f"{base}_{n}"
        try:
            (cfg.logs / run_id).mkdir()
        except FileExistsError:
            continue
        return run_id, cfg.logs / run_id
    raise FileExistsError(f"{cfg.logs}: 999 run folders named {base}* already exist")
