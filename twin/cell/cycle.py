"""One pick cycle: capture -> plan -> the strategy (pick, judge, maybe check and recover) ->
record.

The cycle only talks to a ``CellDriver`` and a ``LiftJudge`` (through ``CellOps``), so the same
code runs the twin and the real cell; what it does with a plan is the ``PickStrategy`` it is
given. Every cycle ends in exactly one typed outcome.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence

import numpy.typing as npt

from drivers.base import CellDriver
from drivers.errors import DriverError
from planner.errors import PlannerError
from planner.grasp.grasps import PlanResult
from planner.types import DepthFrame, Transform
from twin.cell.cycle_config import CycleConfig
from twin.cell.judges import LiftJudge
from twin.cell.observer import CycleObserver
from twin.cell.ops import CellOps, MotionCheck, Ranker
from twin.cell.outcome import CycleResult, cycle_result
from twin.cell.plain import PlainPicking
from twin.cell.strategy import PickStrategy

log = logging.getLogger(__name__)


class PickCycle:
    """Runs pick cycles on a driver, each judged by a lift judge, with one strategy.

    Args:
        driver: the cell (sim or real).
        judge: judges each lift.
        cfg: cycle settings.
        home: (7,) [torso, J0..J5] observe pose of the arm [rad].
        drop: (4, 4) TCP pose over the output tray.
        strategy: what a cycle does with its plan (default: ``PlainPicking``, no camera
            check; ``VerifiedPicking`` for the checked and recovered picks).
        ranker: re-orders the planner's candidates (None: the planner's order).
        motion_check: vetoes a planned pick (collision, speed); its grasp counts as unreachable.
        observers: told every step of every cycle, in order.
    """

    def __init__(self, driver: CellDriver, judge: LiftJudge, cfg: CycleConfig,
                 home: npt.ArrayLike, drop: Transform, *, strategy: PickStrategy | None = None,
                 ranker: Ranker | None = None, motion_check: MotionCheck | None = None,
                 observers: Sequence[CycleObserver] = ()) -> None:
        self.ops = CellOps(driver, judge, cfg, home, drop, ranker=ranker,
                           motion_check=motion_check, observers=observers)
        self.strategy: PickStrategy = strategy or PlainPicking()

    @property
    def driver(self) -> CellDriver:
        """The cell."""
        return self.ops.driver

    @property
    def judge(self) -> LiftJudge:
        """The lift judge."""
        return self.ops.judge

    @property
    def cfg(self) -> CycleConfig:
        """The cycle settings."""
        return self.ops.cfg

    def run_once(self, cycle: int) -> CycleResult:
        """One full cycle; never raises for robot or planning trouble (typed outcome instead)."""
        ops = self.ops
        for o in ops.observers:
            o.on_cycle_start(cycle)
        ops.judge.start_cycle()
        result = self._run_once(cycle)
        delivered = ops.judge.delivered(ops.cfg.arm)
        if delivered is not None:
            result = self.strategy.delivered(result, delivered)
        for o in ops.observers:
            o.on_outcome(result)
        return result

    def interrupted(self, cycle: int) -> CycleResult:
        """The operator stopped the run mid-cycle: hold the robot, close the cycle as a fault."""
        try:
            self.ops.driver.stop()
        except DriverError as e:
            log.warning("stop after the interrupt failed: %s", e)
        result = cycle_result(cycle, time.perf_counter(), {}, "fault",
                              "interrupted by the operator")
        self.ops.event(f"cycle {cycle}: interrupted by the operator; robot stopped")
        for o in self.ops.observers:
            o.on_outcome(result)
        return result

    def _run_once(self, cycle: int) -> CycleResult:
        t_cycle = time.perf_counter()
        timings = {"capture_ms": 0.0, "plan_ms": 0.0}
        try:
            t0 = time.perf_counter()
            frame = self.ops.capture()
            timings["capture_ms"] = (time.perf_counter() - t0) * 1e3
            result = self.ops.plan(frame, timings)
            if result.reason == "bin_empty" and frame.roi is None:
                # without the bin's ROI the floor around the bin set the floor estimate: a
                # full bin can read as empty, so the run must not end as "bin empty"
                result = dataclasses.replace(result, reason="bin_empty_unverified")
        except PlannerError as e:
            return cycle_result(cycle, t_cycle, timings, "no_grasp", f"invalid_frame: {e}")
        except DriverError as e:
            return cycle_result(cycle, t_cycle, timings, "fault", f"capture failed: {e}")
        return self.strategy.run(self.ops, cycle, frame, result, timings, t_cycle)

    def pick_from(self, result: PlanResult, cycle: int = 0, *, frame: DepthFrame | None = None,
                  probe: bool = False) -> CycleResult:
        """The plain pick of ``result``'s first reachable grasp (``PlainPicking.pick_from``);
        ``probe`` stops after the judged lift (twin datasets, never a real cell)."""
        return PlainPicking().pick_from(self.ops, result, cycle, frame=frame, probe=probe)
