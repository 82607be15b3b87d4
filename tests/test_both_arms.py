"""Both arms at once: the lockstep of the arm threads, the bin claim, the camera's view zone,
the one-arm driver's refusals, and a short two-arm run of the twin."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest

from drivers.errors import TrajectoryRejectedError
from planner.errors import UnreachableError
from planner.layout import load_cell_layout
from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.motion.view_zone import BinViewZone, arm_points, in_view_zone
from planner.nextage import JOINT_NAMES, arm_pose
from twin.cell.both_arms import ArmCycles, SharedRun
from twin.cell.cycle_config import CycleConfig
from twin.cell.joints import arm_q7
from twin.cell.outcome import CycleResult, cycle_result
from twin.cell.poses import observe_pose, observe_pose_full
from twin.cell.registry import run_pick
from twin.cell.run_config import PickRunConfig
from twin.sim.census import part_census
from twin.sim.lockstep import ArmSimDriver, BinClaim, Lockstep
from twin.sim.world import TwinWorld

ROOT = Path(__file__).resolve().parents[1]
BOTH_ARMS_CELL = ROOT / "config" / "cell-both-arms.toml"


def test_lockstep_steps_once_for_all_arms_and_never_runs_two_at_once() -> None:
    world = TwinWorld([])
    lock = Lockstep(world, ("larm", "rarm"))
    running, order, overlap = [0], [], []

    def arm(me: str, steps: int) -> None:
        lock.enter(me)
        try:
            for _ in range(steps):
                running[0] += 1
                overlap.append(running[0])
                order.append((me, lock.steps))
                running[0] -= 1
                lock.step(me)
        finally:
            lock.leave(me)

    t0 = float(world.data.time)
    threads = [threading.Thread(target=arm, args=(a, n)) for a, n in (("larm", 5), ("rarm", 3))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    assert lock.steps == 5  # the longer arm's steps: the arms' steps overlap
    assert float(world.data.time) == pytest.approx(t0 + 5 * world.model.opt.timestep)
    assert max(overlap) == 1  # one arm's code at a time
    # a fixed order: in each step the left arm's turn comes first
    assert order[:6] == [("larm", 0), ("rarm", 0), ("larm", 1), ("rarm", 1), ("larm", 2),
                         ("rarm", 2)]


def test_lockstep_refuses_a_step_out_of_turn_and_bad_members() -> None:
    world = TwinWorld([])
    with pytest.raises(ValueError, match="distinct"):
        Lockstep(world, ("larm", "larm"))
    lock = Lockstep(world, ("larm", "rarm"))
    with pytest.raises(RuntimeError, match="out of turn"):
        lock.step("rarm")


def test_the_bin_claim_goes_to_the_arms_in_the_order_they_asked() -> None:
    claim = BinClaim()
    assert claim.free_for("larm")
    assert not claim.free_for("rarm")  # queued
    assert claim.free_for("larm")  # still the owner's
    claim.release("rarm")  # not its to give: no-op
    assert claim.owner == "larm"
    claim.release("larm")
    assert not claim.free_for("larm")  # rarm asked first
    assert claim.free_for("rarm")
    assert claim.owner == "rarm" and claim.queue == ["larm"]


def test_the_view_zone_holds_the_bin_and_not_the_waiting_hands() -> None:
    layout = load_cell_layout(BOTH_ARMS_CELL)
    zone = BinViewZone.of(layout)
    b = layout.bin
    floor = b.floor_z
    centre = [b.center_xy[0], b.center_xy[1], floor + 0.02]
    corner = [b.center_xy[0] + b.inner_half[0], b.center_xy[1] + b.inner_half[1], b.rim_z]
    beyond = [corner[0] + zone.margin + 0.01, corner[1], b.rim_z]
    camera = list(layout.camera_position)
    assert zone.contains([centre, corner, beyond, camera]).tolist() == [True, True, False, False]
    for arm in ("larm", "rarm"):
        assert not in_view_zone(zone, arm, observe_pose(arm, layout))[0]
        place = layout.staging[arm].place_xy
        q = solve_grasp_ik(arm, top_down_grasp_pose(np.array([*place, floor + 0.04]), 0.0),
                           arm_pose("factory", arm), use_torso=False).q
        assert not in_view_zone(zone, arm, q)[0], f"{arm}'s hand at its staging spot"
        over = solve_grasp_ik(arm, top_down_grasp_pose(np.array(centre[:2] + [floor + 0.1]),
                                                       0.0), observe_pose(arm, layout),
                              use_torso=False).q
        assert in_view_zone(zone, arm, over)[0]
    assert arm_points("larm", observe_pose("larm", layout)).shape[0] == 1


def _driver(world: TwinWorld, arm: str) -> ArmSimDriver:
    lock = Lockstep(world, (arm,))
    return ArmSimDriver(world, arm, lock, BinClaim(), BinViewZone.of(world.layout))  # type: ignore[arg-type]


def test_one_arms_driver_keeps_the_shared_torso_and_its_own_hand() -> None:
    world = TwinWorld([])
    world.set_robot_pose(observe_pose_full())
    drv = _driver(world, "larm")
    drv.lockstep.enter("larm")
    with drv:
        start = arm_q7(drv.read_joints(), "larm")
        turned = start + np.r_[0.05, np.zeros(6)]
        segment = plan_segment(start, turned, arm_limits("larm"))
        with pytest.raises(TrajectoryRejectedError, match="shared torso"):
            drv.execute(list(split_groups(segment, "larm").values()))
        with pytest.raises(ValueError, match="rarm"):
            drv.gripper("rarm", "close")
        q_right = drv.read_joints().position[[JOINT_NAMES.index("RARM_JOINT1")]]
        moved = start + np.r_[0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]
        drv.execute(list(split_groups(plan_segment(start, moved, arm_limits("larm")),
                                      "larm").values()))
        assert abs(arm_q7(drv.read_joints(), "larm")[1] - moved[1]) < 3e-3
        # the right arm is not this driver's: it holds where it was
        assert drv.read_joints().position[JOINT_NAMES.index("RARM_JOINT1")] == pytest.approx(
            q_right[0], abs=2e-3)
        drv.alone = True  # working alone, the arm may turn the torso
        back = arm_q7(drv.read_joints(), "larm")
        report = drv.execute(list(split_groups(
            plan_segment(back, back + np.r_[0.05, np.zeros(6)], arm_limits("larm")),
            "larm").values()))
        assert report.max_tracking_error < 5e-3
    drv.lockstep.leave("larm")


def test_both_arms_refused_on_the_real_robot() -> None:
    with pytest.raises(ValueError, match="twin only"):
        PickRunConfig(driver="nextage", both_arms=True)


@pytest.mark.slow
def test_a_two_arm_run_delivers_with_both_arms_overlapped_and_repeats(tmp_path: Path) -> None:
    layout = load_cell_layout(BOTH_ARMS_CELL)
    summaries = []
    for k in range(2):
        cfg = PickRunConfig(both_arms=True, cycles=4, count=4, seed=3, logs=tmp_path / str(k),
                            layout=layout)
        report = run_pick(cfg)
        assert report.exit_code == 0 and report.summary is not None
        assert report.run_dir is not None
        summaries.append(json.loads((report.run_dir / "summary.json").read_text()))
        for arm in ("larm", "rarm"):
            assert list((report.run_dir / arm).glob("cycle_*.rrd")), f"{arm} recorded nothing"
    first, again = summaries
    assert set(first["arm_of_cycle"].values()) == {"larm", "rarm"}
    assert first["counts"]["fault"] == 0
    delivered = first["counts"]["success"] + first["counts"]["success_after_retry"]
    assert delivered >= 2
    # the arms' cycles overlap: the run took less robot time than its cycles added up
    assert first["makespan_s"] < sum(c["sim_s"] for c in first["cycles"]) - 3.0
    assert first["parts_at_end"]["escaped"] == 0
    # the same run again: the lockstep's fixed order makes it repeatable
    assert again["cycles"] == first["cycles"] or [
        (c["outcome"], c["sim_s"]) for c in again["cycles"]] == [
        (c["outcome"], c["sim_s"]) for c in first["cycles"]]
    assert again["makespan_s"] == first["makespan_s"]


def test_the_census_finds_each_part_where_it_was_put() -> None:
    world = TwinWorld(["c", "c", "c", "c"])
    layout = world.layout
    tray = layout.trays["rarm"]
    spot = layout.staging["larm"].place_xy
    top = layout.table.top_z
    places = [(*layout.bin.center_xy, layout.bin.floor_z + 0.02),
              (*tray.center_xy, tray.floor_z + 0.02),
              (*spot, top + 0.01),
              (0.9, 0.0, 0.05)]  # beyond the table, on the floor
    for i, pos in enumerate(places):
        world.set_part_pose(i, pos, [1.0, 0.0, 0.0, 0.0])
    census = part_census(world)
    assert census.as_dict() == {"in_bin": 1, "in_trays": 1, "at_staging": 1, "escaped": 1,
                                "on_floor": 1}


class _Ops:
    def __init__(self) -> None:
        self.cfg = CycleConfig(use_torso=False)
        self.events: list[str] = []
        self.reach_further = None

    def event(self, text: str) -> None:
        self.events.append(text)


class _Cycle:
    """A pick cycle that answers from a script: (outcome, robot s) per run; it records the
    torso setting each run saw and may ask for a wider reach mid-run."""

    def __init__(self, script: list[tuple[str, float]], ask: bool = False) -> None:
        self.ops = _Ops()
        self.script, self.ask = list(script), ask
        self.seen: list[bool] = []

    def run_once(self, n: int) -> CycleResult:
        if self.ask and self.ops.reach_further is not None:
            assert self.ops.reach_further()
        self.seen.append(self.ops.cfg.use_torso)
        outcome, sim_s = self.script.pop(0)
        return cycle_result(n, 0.0, {}, outcome, "scripted", sim_s=sim_s)  # type: ignore[arg-type]

    def interrupted(self, n: int) -> CycleResult:
        return cycle_result(n, 0.0, {}, "fault", "interrupted")


class _Driver:
    def __init__(self, arm: str) -> None:
        self.arm, self.alone, self.released = arm, False, 0

    def hold_while(self, condition) -> None:  # type: ignore[no-untyped-def]
        assert not condition(), "would hold forever: nobody else steps in this test"

    def release_bin(self) -> None:
        self.released += 1


def _arm_cycles(cycle: _Cycle, shared: SharedRun) -> ArmCycles:
    return ArmCycles(cycle, _Driver("larm"), shared)  # type: ignore[arg-type]


def test_a_cycle_out_of_straight_reach_runs_again_alone_with_the_torso() -> None:
    shared = SharedRun(max_cycles=10, active={"larm"})  # the other arm's loop has ended
    cycle = _Cycle([("unreachable", 0.0), ("success", 9.0)])
    arm = _arm_cycles(cycle, shared)
    result = arm.run_once(0)
    assert result.outcome == "success"
    assert cycle.seen == [False, True]  # straight first, then with the torso
    assert cycle.ops.cfg.use_torso is False and shared.alone is None  # back to straight
    assert shared.alone_cycles == 1 and shared.moves == 1
    assert arm.driver.released == 2  # the bin given back after each try


def test_an_unreachable_cycle_that_moved_is_not_run_again() -> None:
    shared = SharedRun(max_cycles=10, active={"larm"})
    cycle = _Cycle([("unreachable", 4.2)])  # it laid a part down before
    assert _arm_cycles(cycle, shared).run_once(0).outcome == "unreachable"
    assert cycle.seen == [False] and shared.alone_cycles == 0


def test_a_staging_pick_out_of_reach_widens_it_for_the_rest_of_the_cycle() -> None:
    shared = SharedRun(max_cycles=10, active={"larm"})
    cycle = _Cycle([("success_after_retry", 20.0), ("success", 9.0)], ask=True)
    arm = _arm_cycles(cycle, shared)
    arm.run_once(0)
    assert cycle.seen == [True] and shared.alone_cycles == 1
    assert cycle.ops.cfg.use_torso is False and shared.alone is None
    cycle.ask = False
    arm.run_once(1)
    assert cycle.seen == [True, False]  # the next cycle starts straight again


def test_a_fault_stops_the_cell_before_the_other_arm_goes_on() -> None:
    """An arm's fault stops the run at once (one stop of the cell, not one per arm). The other
    arm, waiting at home for that arm's cycle, is told to stop instead of planning on a chest
    the fault may have left turned: its cycle that found nothing in reach is neither run again
    nor run alone, and a staging pick gets no torso."""
    shared = SharedRun(max_cycles=10, active={"larm"})
    arm = _arm_cycles(_Cycle([("fault", 3.0)]), shared)
    assert arm.run_once(0).outcome == "fault"
    assert shared.stop == "larm stopped: fault in cycle 0: scripted"
    assert arm.ready() == shared.stop  # run_picks' stop_when: no next cycle

    class FaultWhileHeld(_Driver):  # the other arm moves and faults while this one waits
        def hold_while(self, condition) -> None:  # type: ignore[no-untyped-def]
            shared.moves += 1
            shared.stop = "larm stopped: fault in cycle 1: scripted"
            super().hold_while(condition)

    shared = SharedRun(max_cycles=10, active={"larm", "rarm"})
    waiting = _Cycle([("unreachable", 0.0)])
    other = ArmCycles(waiting, FaultWhileHeld("rarm"), shared)  # type: ignore[arg-type]
    assert other.run_once(1).outcome == "unreachable"
    assert waiting.seen == [False] and shared.alone_cycles == 0 and shared.alone is None
    assert other._reach_further() is False


def test_without_a_fault_the_run_goes_on() -> None:
    shared = SharedRun(max_cycles=10, active={"larm"})
    arm = _arm_cycles(_Cycle([("success", 9.0)]), shared)
    assert arm.run_once(0).outcome == "success"
    assert shared.stop is None and arm.ready() is None


def test_the_small_bin_study_layout_is_in_straight_reach_of_one_hand_or_the_other() -> None:
    """config/cell-both-arms-small-bin.toml claims no cycle need run alone for reach: each
    point of its bin floor (4 cm grid, 2 cm in from the walls) has a top-down grasp of the
    left or the right hand at some yaw with the torso straight; the two-arm cell's does not."""

    def unreached(layout_file: Path) -> int:
        layout = load_cell_layout(layout_file)
        b = layout.bin
        (cx, cy), (hx, hy) = b.center_xy, b.inner_half
        xs = np.arange(cx - hx + 0.02, cx + hx - 0.019, 0.04)
        ys = np.arange(cy - hy + 0.02, cy + hy - 0.019, 0.04)
        missed = 0
        for x in xs:
            for y in ys:
                missed += not any(
                    _reaches(arm, np.array([x, y, b.floor_z + 0.02]), observe_pose(arm, layout))
                    for arm in ("larm", "rarm"))
        return missed

    assert unreached(ROOT / "config" / "cell-both-arms-small-bin.toml") == 0
    assert unreached(BOTH_ARMS_CELL) > 0


def _reaches(arm: str, at: np.ndarray, seed: np.ndarray) -> bool:
    """A top-down grasp of ``arm`` at ``at`` has an IK solution at some yaw, torso straight."""
    for yaw in (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4):
        try:
            solve_grasp_ik(arm, top_down_grasp_pose(at, yaw), seed, use_torso=False)
            return True
        except UnreachableError:
            pass
    return False
