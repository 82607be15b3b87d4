"""A pick run of the twin with both arms at once (``twin pick --arm both``).

Each arm runs its own pick cycle, unchanged, in its own thread (``twin.sim.lockstep``): one arm
looks at the bin and picks while the other carries its part to its own tray, lays it down at
its own staging spot or goes home. The shared torso stays straight. The run's robot time is
its makespan: from the first cycle's start to the last one's end, overlap counted once.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

from planner.layout import ARMS
from planner.motion.view_zone import BinViewZone
from planner.nextage import ArmName
from planner.presets import preset
from planner.verify.mass_book import PartMassBook
from twin.cell.attempts import AttemptLog
from twin.cell.cycle import PickCycle
from twin.cell.driver_factories import sim_driver
from twin.cell.mass_file import save_masses, with_saved_masses
from twin.cell.observer import CycleObserver
from twin.cell.ops import Ranker
from twin.cell.outcome import CycleResult
from twin.cell.poses import observe_pose_full
from twin.cell.run import (
    INTERRUPTED,
    RunReport,
    RunSummary,
    move_to,
    new_run_dir,
    run_picks,
)
from twin.cell.run_config import PickRunConfig
from twin.cell.sim_setup import (
    arm_cycle,
    finish,
    masses_refusal,
    pour,
    refusal,
)
from twin.cell.telemetry import RunRecorder
from twin.sim.camera import CameraConfig
from twin.sim.lockstep import ArmSimDriver, BinClaim, Lockstep

log = logging.getLogger(__name__)


@dataclass(slots=True)
class SharedRun:
    """What the two arms' loops share: the cycle numbers, and why the run stops.

    Attributes:
        max_cycles: cycles of the whole run (both arms).
        started: cycles started so far (the next cycle's number).
        stop: the reason every arm stops before its next cycle (None: go on).
        interrupt: the operator pressed Ctrl-C: each arm stops where it is.
        arm_of: cycle number -> the arm that ran it.
        alone: the arm that works alone now, or waits to (the other holds still at home).
        idle: arms holding still at home between two cycles, for the arm working alone.
        active: arms whose loop still runs.
        alone_cycles: cycles run alone, with the torso (wholly, or from a staging pick on).
        stuck: arms that found nothing in reach with the torso straight, since the last cycle
            that moved.
        moves: cycles that moved the robot so far (the pile may have changed).
    """

    max_cycles: int
    started: int = 0
    stop: str | None = None
    interrupt: bool = False
    arm_of: dict[int, str] = field(default_factory=dict)
    alone: str | None = None
    idle: set[str] = field(default_factory=set)
    active: set[str] = field(default_factory=lambda: set(ARMS))
    alone_cycles: int = 0
    stuck: set[str] = field(default_factory=set)
    moves: int = 0

    def stop_when(self) -> str | None:
        """The reason to stop before the next cycle, if any."""
        if self.stop is None and self.started >= self.max_cycles:
            return f"{self.max_cycles} cycles done"
        return self.stop


class ArmCycles:
    """One arm's share of a two-arm run, as ``run_picks`` runs it: each cycle takes the
    run's next number, and gives the bin back when it ends.

    A cycle that found no grasp the arm reaches with the torso straight, and moved nothing,
    first waits, at home, for the other arm's next cycle (it may reach that part, or change the
    pile), and runs again. When both arms find nothing in reach, it runs again alone: the
    other arm holds still at home, and this arm may turn the torso (its hand reaches about
    12 cm further). The other arm's hand turns with the chest meanwhile, up at its observe
    pose, away from the bin; every cycle ends at the observe pose with the torso straight.
    """

    def __init__(self, cycle: PickCycle, driver: ArmSimDriver, shared: SharedRun) -> None:
        self.cycle, self.driver, self.shared = cycle, driver, shared
        self.current = 0  # the run's number of this arm's cycle
        self._straight = cycle.ops.cfg  # the cycle's settings with the torso straight
        cycle.ops.reach_further = self._reach_further

    def run_once(self, cycle: int) -> CycleResult:
        """The arm's next cycle (numbered in the run)."""
        n = self.current = self.shared.started
        self.shared.started += 1
        self.shared.arm_of[n] = self.driver.arm
        self._wait_while_the_other_works_alone()
        result = self._run(n)
        # the stop is read after each wait: the other arm may have stopped the cell meanwhile
        if self._out_of_reach(result) and self._other_cycle_moved() and not self.shared.stop:
            result = self._run(n)
        if self._out_of_reach(result) and not self.shared.stop:
            self.cycle.ops.event(f"cycle {n}: nothing in reach with the torso straight "
                                 f"({result.reason}); again, alone, with the torso")
            self._go_alone()
            if self.shared.stop:  # the other arm stopped the cell while this one waited
                self._back_to_straight()
            else:
                result = self._run(n)
        return result

    @staticmethod
    def _out_of_reach(result: CycleResult) -> bool:
        return result.outcome == "unreachable" and result.sim_s == 0.0

    def ready(self) -> str | None:
        """Before a cycle (``run_picks``' ``stop_when``): wait while the other arm works alone,
        then the reason to stop, if any. A fault of the arm that worked alone stops the run
        here, before this arm plans on a chest that fault may have left turned."""
        self._wait_while_the_other_works_alone()
        return self.shared.stop_when()

    def _run(self, n: int) -> CycleResult:
        result: CycleResult | None = None
        try:
            result = self.cycle.run_once(n)
        finally:
            self.driver.release_bin()
            if result is not None and result.outcome == "fault" and self.shared.stop is None:
                # before the other arm may go on: one stop of the cell, not one per arm
                self.shared.stop = f"{self.driver.arm} stopped: fault in cycle {n}: {result.reason}"
            self._back_to_straight()
        if result.sim_s > 0.0:
            self.shared.moves += 1
            self.shared.stuck.clear()
        return result

    def _other_cycle_moved(self) -> bool:
        """Hold still at home until the other arm ran a cycle that moved (True), or it also
        found nothing in reach, or its loop ended, or the run stops (False)."""
        me, shared = self.driver.arm, self.shared
        moves = shared.moves
        shared.stuck.add(me)
        shared.idle.add(me)  # holding still at home: an arm working alone may go on
        try:
            self.driver.hold_while(lambda: shared.moves == moves and not shared.stop and any(
                a in shared.active and a not in shared.stuck for a in set(ARMS) - {me}))
        finally:
            shared.idle.discard(me)
        shared.stuck.discard(me)
        return shared.moves != moves

    def _wait_while_the_other_works_alone(self) -> None:
        me, shared = self.driver.arm, self.shared
        if shared.alone in (None, me):
            return
        shared.idle.add(me)
        try:
            self.driver.hold_while(lambda: shared.alone not in (None, me))
        finally:
            shared.idle.discard(me)

    def _reach_further(self) -> bool:
        """Mid-cycle, at home (a staging pick out of the straight torso's reach): give the
        bin back, wait until the other arm holds still, and turn the torso for the rest of
        this cycle (False, not widened: the run is stopping)."""
        self.driver.release_bin()
        if self.shared.stop:
            return False
        self._go_alone()
        return True

    def _go_alone(self) -> None:
        me, shared = self.driver.arm, self.shared
        self._wait_while_the_other_works_alone()  # it asked first
        shared.alone = me
        others = set(ARMS) - {me}
        self.driver.hold_while(lambda: not all(a in shared.idle or a not in shared.active
                                               for a in others))
        self.cycle.ops.cfg = dataclasses.replace(self._straight, use_torso=True)
        self.driver.alone = True
        shared.alone_cycles += 1

    def _back_to_straight(self) -> None:
        if self.driver.alone:
            self.driver.alone = False
            self.cycle.ops.cfg = self._straight
            self.shared.alone = None

    def interrupted(self, cycle: int) -> CycleResult:
        """The operator stopped the run: hold this arm, close its cycle as a fault."""
        self.driver.release_bin()
        return self.cycle.interrupted(self.current)


def run_sim_both(cfg: PickRunConfig, ranker: Ranker | None = None,
                 observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Pick cycles on a fresh twin pile with both arms at once; every cycle recorded under
    ``<run>/<arm>/``, one summary for the run."""
    pile = pour(cfg)
    world = pile.world
    run_id, run_dir = new_run_dir(cfg, pile.label, cfg.method, f"s{cfg.seed}", "both")
    extra = {"driver": "sim", "arms": "both", "verify": cfg.verify,
             "cell": cfg.layout.to_dict(), "parts": pile.parts}
    with sim_driver(world, CameraConfig(noise=pile.noise, noise_seed=cfg.seed)) as base:
        move_to(base, observe_pose_full(cfg.layout))
        refused = refusal(base.capture(), cfg, ARMS, run_dir, **extra)
        if refused is not None:
            return refused
    refused = masses_refusal(pile, cfg, ARMS, run_dir, **extra)
    if refused is not None:
        return refused
    lockstep, claim = Lockstep(world, ARMS), BinClaim()
    zone = BinViewZone.of(cfg.layout)
    shared = SharedRun(cfg.cycles)
    summaries: dict[str, RunSummary] = {}
    drivers: dict[str, ArmSimDriver] = {}
    books: dict[str, PartMassBook | None] = {}
    errors: list[BaseException] = []
    t_start = float(world.data.time)

    def arm_loop(arm: ArmName, seed: int) -> None:
        lockstep.enter(arm)
        try:
            arm_dir = run_dir / arm
            arm_dir.mkdir()
            recorder = RunRecorder(arm_dir, f"{run_id}-{arm}", world, arm, stream=cfg.stream)
            driver = ArmSimDriver(world, arm, lockstep, claim, zone,
                                  CameraConfig(noise=pile.noise, noise_seed=seed),
                                  on_step=recorder.sample_bodies,
                                  interrupted=lambda: shared.interrupt)
            drivers[arm] = driver
            attempts = ((AttemptLog(arm_dir, preset(cfg.preset), cfg.method),) if cfg.verify
                        else ())
            with driver:  # its renderer is made (and used) in this thread
                cycle = with_saved_masses(arm_cycle(pile, driver, cfg, arm, ranker,
                                                    (recorder, *attempts, *observers),
                                                    both_arms=True), cfg, arm)
                books[arm] = cycle.ops.masses
                cycles = ArmCycles(cycle, driver, shared)
                summary = run_picks(cycles, cfg.cycles, cfg.max_failures, stop_when=cycles.ready)
            summaries[arm] = summary
            # a fault's stop is set in ArmCycles._run; this catches the one of an interrupt
            if shared.stop is None and summary.results and summary.results[-1].outcome == "fault":
                shared.stop = f"{arm} stopped: {summary.stop_reason}"
        except BaseException as e:  # re-raised in the main thread
            log.error("%s: %r", arm, e, exc_info=not isinstance(e, KeyboardInterrupt))
            errors.append(e)
            shared.stop = f"{arm} failed: {e!r}"
        finally:
            claim.release(arm)
            shared.active.discard(arm)
            if shared.alone == arm:
                shared.alone = None
            lockstep.leave(arm)

    threads = [threading.Thread(target=arm_loop, args=(arm, cfg.seed + i), name=f"twin-{arm}")
               for i, arm in enumerate(ARMS)]
    for t in threads:
        t.start()
    try:
        for t in threads:
            while t.is_alive():
                t.join(timeout=0.2)
    except KeyboardInterrupt:
        shared.interrupt = True
        for t in threads:
            t.join()
    if errors and not isinstance(errors[0], KeyboardInterrupt):
        raise errors[0]
    save_masses(cfg, books)
    summary = merge_summaries(summaries, float(world.data.time) - t_start, shared)
    return finish(run_dir, summary, pile, **extra, method=cfg.method, preset=cfg.preset,
                  arm_of_cycle=shared.arm_of, cycles_alone=shared.alone_cycles,
                  waited_s={arm: d.waited_s for arm, d in drivers.items()},
                  waits={arm: d.waits for arm, d in drivers.items()},
                  stale_picks={arm: d.stale_picks for arm, d in drivers.items()},
                  min_arm_gap_m=(None if math.isinf(lockstep.min_arm_gap)
                                 else lockstep.min_arm_gap))

def merge_summaries(summaries: dict[str, RunSummary], makespan: float, shared: SharedRun
                    ) -> RunSummary:
    """One summary of both arms' cycles, in the run's cycle order, with the makespan [s]."""
    results = sorted((r for s in summaries.values() for r in s.results), key=lambda r: r.cycle)
    if shared.interrupt:
        reason = INTERRUPTED
    else:
        reason = "; ".join(f"{arm}: {s.stop_reason}" for arm, s in sorted(summaries.items()))
    # one arm may stop for parts it cannot pick that the other then picks: an operator is
    # needed only when neither emptied the bin, and a fault already counts the visit
    emptied = any(s.stop_reason == "bin empty" for s in summaries.values())
    faulted = any(r.outcome == "fault" for r in results)
    waiting = not (emptied or faulted) and any(s.stopped_for_operator
                                               for s in summaries.values())
    return RunSummary(results=tuple(results), stop_reason=reason, makespan_s=makespan,
                      stopped_for_operator=waiting)
