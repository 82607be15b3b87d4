"""Verified picks in the twin: the camera check at the staging spot and the recovery steps.

The oracle only measures here: the cycle decides from the camera check alone.
"""

import dataclasses

import numpy as np
import pytest
from forced_pick import forced_grasp, run_forced

from drivers.errors import DriverError
from planner.nextage import JOINT_BY_NAME
from planner.types import DepthFrame
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.observer import CycleObserverBase
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.run import move_to, run_picks, write_summary
from twin.cell.twin_wiring import OracleJudge
from twin.cell.verified import VerifiedCycle, VerifiedPicking
from twin.sim.collision import CellCollisionChecker
from twin.sim.driver import SimDriver
from twin.sim.fixtures import interlocked_c_pair, isolated_part
from twin.sim.pile import settle
from twin.sim.world import BIN_FLOOR_Z, TwinWorld

pytestmark = pytest.mark.slow


class Log(CycleObserverBase):
    """Every check, recovery step and executed phase of a run."""

    def __init__(self):
        self.checks, self.steps, self.phases = [], [], []

    def on_check(self, check):
        self.checks.append(check)

    def on_recovery(self, step):
        self.steps.append(step.action)

    def on_executed(self, phase, planned, report):
        self.phases.append((phase, planned))


def _cell(world, log, driver=None, cfg=None):
    """A connected driver at the observe pose and a verified cycle on the left arm (``cfg``:
    its settings, default graspability on the left staging spot)."""
    drv = driver or SimDriver(world)
    drv.connect()
    move_to(drv, observe_pose_full())
    cfg = cfg or CycleConfig(method="graspability", staging=staging_config("larm"))
    cycle = PickCycle(drv, OracleJudge(world), cfg, observe_pose("larm"), drop_pose("larm"),
                      strategy=VerifiedPicking(),
                      motion_check=CellCollisionChecker(world).check, observers=(log,))
    return drv, cycle


def _laid_check(world, arrange):
    """The camera check of parts that ``arrange`` lays on the staging spot, as a cycle would."""
    log = Log()
    drv, cycle = _cell(world, log)
    verified = VerifiedCycle(cycle.ops)
    before = drv.capture()
    arrange()
    check = verified.check("laid", before, drv.capture())
    drv.disconnect()
    return check


def test_the_interlocked_pair_on_the_staging_spot_is_counted_as_several():
    world = TwinWorld(["c", "c"])
    place = staging_config("larm").place_xy

    def arrange():
        interlocked_c_pair(world, center_xy=place)
        settle(world, 1.5)  # the pair drops onto the table, b still threaded through a
        assert np.all(np.abs(world.part_positions()[:, 1] - place[1]) < 0.09)

    assert _laid_check(world, arrange).verdict == "several"


@pytest.mark.parametrize("kind", ["s", "c"])
def test_one_part_on_the_staging_spot_is_counted_as_one(kind):
    world = TwinWorld([kind, "c"])

    def arrange():
        isolated_part(world, 0, xy=staging_config("larm").place_xy, yaw=0.7)
        world.set_part_pose(0, world.part_positions()[0] - [0, 0, 0.008], [1, 0, 0, 0])
        settle(world, 0.5)  # lying flat on the table (the fixture puts it on the bin floor)

    assert _laid_check(world, arrange).verdict == "one"


def test_nothing_on_the_staging_spot_is_counted_as_none():
    world = TwinWorld(["c"])
    assert _laid_check(world, lambda: settle(world, 0.2)).verdict == "none"


def test_a_staging_pick_that_closes_on_nothing_goes_home_without_the_transfer():
    """A re-pick from the staging spot whose fingers close on bare table: the finger gap says
    empty at the lift, so the hand goes home instead of carrying nothing over the tray, and
    the check that follows still counts the part lying there."""
    world = TwinWorld(["s", "c"])

    class Events(Log):
        def __init__(self):
            super().__init__()
            self.events = []

        def on_event(self, text):
            self.events.append(text)

    log = Events()
    drv, cycle = _cell(world, log)
    verified = VerifiedCycle(cycle.ops)
    before = drv.capture()
    place = staging_config("larm").place_xy
    isolated_part(world, 0, xy=place, yaw=0.7)
    world.set_part_pose(0, world.part_positions()[0] - [0, 0, 0.008], [1, 0, 0, 0])
    settle(world, 0.5)
    check = verified.check("laid", before, drv.capture())
    assert check.verdict == "one"
    verified.ops.staging_reference = before
    at = world.part_positions()[0].copy()
    bare = forced_grasp([place[0] - 0.055, place[1] + 0.03, world.layout.table.top_z + 0.003])
    verified._staging_grasps = lambda frame, chk: [bare]  # the planner's pick, scripted
    log.phases.clear()
    obs = verified._repick_one(check, 1)
    drv.disconnect()
    assert "staging pick: nothing in the hand at the lift; home" in log.events, log.events
    assert "transfer" not in [p for p, _ in log.phases], log.phases
    assert obs.verdict == "one" and not world.parts_in_tray("larm").any()
    assert np.linalg.norm(world.part_positions()[0][:2] - at[:2]) < 0.02  # left where it lay


def test_a_forced_pick_of_the_interlocked_pair_never_delivers_two():
    world = TwinWorld(["c", "c"])
    interlocked_c_pair(world)
    settle(world, 1.5)
    log = Log()
    drv, cycle = _cell(world, log)
    a_centre = world.part_positions()[0] + world.cell.part_shapes[0].data_origin
    r = run_forced(cycle, forced_grasp([a_centre[0] - 0.040, a_centre[1], BIN_FLOOR_Z + 0.003]))
    drv.disconnect()
    assert [c.stage for c in log.checks][:2] == ["start", "laid"]
    assert r.delivered <= 1 and world.parts_in_tray("larm").sum() <= 1, r


@pytest.mark.parametrize("kind", ["s", "c"])
def test_an_isolated_part_is_counted_as_one_and_delivered(kind):
    world = TwinWorld([kind, "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    log = Log()
    drv, cycle = _cell(world, log)
    r = cycle.run_once(0)
    drv.disconnect()
    assert r.outcome == "success", r
    assert [c.verdict for c in log.checks if c.stage == "laid"] == ["one"]
    assert r.tries == 1 and r.verdict == "one" and r.delivered == 1
    assert world.parts_in_tray("larm")[0]


def test_an_empty_grasp_is_caught_by_the_finger_gap_and_retried():
    """Fingers closed on nothing: no lay-down, no camera check for that try; the next one."""
    world = TwinWorld(["c", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    log = Log()
    drv, cycle = _cell(world, log)
    r = run_forced(cycle, forced_grasp([0.60, -0.10, BIN_FLOOR_Z + 0.003]))  # empty floor
    drv.disconnect()
    laid = [c.verdict for c in log.checks if c.stage == "laid"]
    assert log.steps[0] == "retry" and len(laid) < r.tries
    assert r.tries >= 2 and r.outcome in ("success_after_retry", "empty_grasp"), r


def test_every_motion_of_a_recovery_sequence_stays_in_the_limits():
    """A scripted multi-pick: while the hand lays its part down, a second part lands beside
    it; the check counts several, and the spot is cleared a pick at a time: a part goes back
    into the bin, and the part left alone is counted and re-picked into the tray (or, when
    the spot is empty, a fresh frame and a new try)."""
    world = TwinWorld(["s", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    place = staging_config("larm").place_xy

    class SecondPart(Log):
        dropped = False

        def on_executed(self, phase, planned, report):
            super().on_executed(phase, planned, report)
            if phase == "rise" and not self.dropped:
                self.dropped = True
                world.set_part_pose(1, [place[0] + 0.05, place[1], 0.93], [1, 0, 0, 0])

    log = SecondPart()
    drv, cycle = _cell(world, log)
    r = cycle.run_once(0)
    drv.disconnect()
    laid = [c.verdict for c in log.checks if c.stage == "laid"]
    assert laid[0] == "several", laid
    assert "return_to_bin" in log.steps, log.steps
    assert "repick" in log.steps or ("fresh_frame" in log.steps and r.tries >= 2), log.steps
    assert r.delivered <= 1, r
    phases = {p for p, _ in log.phases}
    assert {"rise", "approach", "descend", "lift", "transfer", "retreat"} <= phases
    for phase, planned in log.phases:
        for traj in planned.values():
            lo = np.array([JOINT_BY_NAME[n].lower for n in traj.joint_names])
            hi = np.array([JOINT_BY_NAME[n].upper for n in traj.joint_names])
            vmax = np.array([JOINT_BY_NAME[n].velocity for n in traj.joint_names])
            assert np.all(traj.q >= lo - 1e-9) and np.all(traj.q <= hi + 1e-9), phase
            if len(traj.t) > 1:
                v = np.abs(np.diff(traj.q, axis=0) / np.diff(traj.t)[:, None])
                assert np.all(v <= vmax * (1 + 1e-6)), phase


class FaultyCamera(SimDriver):
    """The sim driver whose ``fail_at``-th capture is bad in the way ``mode`` names."""

    def __init__(self, world, mode, fail_at):
        super().__init__(world)
        self.mode, self.fail_at, self.n = mode, fail_at, 0

    def capture(self) -> DepthFrame:
        self.n += 1
        frame = super().capture()
        if self.n < self.fail_at:
            return frame
        if self.mode == "silent":
            raise DriverError("depth camera: no frame within 2.0 s")
        if self.mode == "invalid":
            return dataclasses.replace(frame, depth=np.zeros_like(frame.depth))
        if self.mode == "size":
            return dataclasses.replace(frame, depth=frame.depth[:-2, :-2].copy())
        k = frame.intrinsics
        return dataclasses.replace(frame, intrinsics=dataclasses.replace(k, fx=k.fx * 1.1))


@pytest.mark.parametrize("mode", ["size", "intrinsics", "silent", "invalid"])
def test_a_bad_check_frame_is_a_fault_and_delivers_nothing(mode, tmp_path):
    world = TwinWorld(["s", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    log = Log()
    drv, cycle = _cell(world, log, FaultyCamera(world, mode, fail_at=2))  # the check frame
    summary = run_picks(cycle, 3)
    q_end = drv.read_joints().position
    drv.disconnect()
    (r,) = summary.results
    assert r.outcome == "fault", r
    assert r.delivered == 0 and not world.parts_in_tray("larm").any()
    assert "fault" in summary.stop_reason
    # the arm is back at its observe pose (the last motion before the check), not mid-air
    assert np.allclose(q_end, observe_pose_full(), atol=0.02)
    path = write_summary(tmp_path, summary, driver="sim")
    assert '"fault"' in path.read_text()


def test_a_staging_spot_that_cannot_be_cleared_is_a_fault_with_the_arm_parked(tmp_path):
    """A part glued to the staging spot: the clearing picks cannot lift it; after the allowed
    picks the cycle ends as a typed fault, the arm at its observe pose, the summary written."""
    from twin.cell.recovery import CANNOT_CLEAR

    world = TwinWorld(["c", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    x, y = staging_config("larm").place_xy
    world.set_part_pose(1, [x, y, 0.92], [1, 0, 0, 0])
    settle(world, 0.5)
    m, d = world.model, world.data
    link, eq = world.parts[1].link, world.parts[1].weld
    d.mocap_pos[world.lifter_mocap] = d.xpos[link]
    d.mocap_quat[world.lifter_mocap] = d.xquat[link]
    m.eq_data[eq, 3:6] = 0.0
    m.eq_data[eq, 6:10] = [1, 0, 0, 0]
    d.eq_active[eq] = 1  # glued where it lies
    log = Log()
    drv, cycle = _cell(world, log)
    summary = run_picks(cycle, 3, 3)
    q = drv.read_joints().position
    drv.disconnect()
    path = write_summary(tmp_path, summary)
    (r,) = summary.results
    assert (r.outcome, r.reason) == ("fault", CANNOT_CLEAR), r
    assert log.steps.count("clear_staging") >= 1 and world.parts_in_tray("larm").sum() == 0
    home = observe_pose_full()
    assert np.max(np.abs(q - home)) < 0.05  # parked where it waits, out of the camera's view
    assert "fault in cycle 0" in summary.stop_reason and path.exists()


@pytest.mark.parametrize("leans, delivered", [((0.0,), False), (None, True)])
def test_a_part_past_the_top_down_reach_is_repicked_with_a_leaned_hand(leans, delivered):
    """A C-ring at the far corner of the staging spot, where the soak saw the spot declared
    uncleared: no planned grasp on it is in the top-down hand's reach, so with the top-down
    hand alone the re-pick finds nothing reachable; leaned about its closing direction (the
    default), the hand takes the ring to the tray."""
    from twin.cell.recovery import RecoveryConfig

    world = TwinWorld(["c", "c"])
    recovery = RecoveryConfig() if leans is None else RecoveryConfig(spot_leans=leans)
    cfg = CycleConfig(method="graspability", staging=staging_config("larm"), recovery=recovery)
    drv, cycle = _cell(world, Log(), cfg=cfg)
    verified = VerifiedCycle(cycle.ops)
    before = drv.capture()
    isolated_part(world, 0, xy=(0.60, 0.42))
    world.set_part_pose(0, world.part_positions()[0] - [0, 0, 0.008], [1, 0, 0, 0])
    settle(world, 0.5)  # lying flat on the table (the fixture puts it on the bin floor)
    check = verified.check("laid", before, drv.capture())
    assert check.verdict == "one"
    verified.ops.staging_reference = before
    obs = verified._repick_one(check, 1)
    drv.disconnect()
    assert bool(world.parts_in_tray("larm")[0]) is delivered, obs
    assert obs.kind == ("checked" if delivered else "unreachable")


@pytest.mark.parametrize("watch_beyond", [False, True])
def test_a_part_that_came_to_rest_beyond_the_main_rectangle_is_seen_and_delivered(watch_beyond):
    """An S-hook lying on the table beyond the spot's main rectangle, towards the table's edge
    (where laid S-hooks fell over and were lost): a second watched rectangle there (the layout
    file's commented ``also_watched`` example) shows it to the check, which counts it as one,
    and the re-pick takes it to the tray; watching the main rectangle alone, the check sees
    nothing there."""
    world = TwinWorld(["s", "c"])
    staging = staging_config("larm")
    if watch_beyond:
        staging = dataclasses.replace(staging, staging_more=(((0.45, 0.47), (0.05, 0.03)),))
    drv, cycle = _cell(world, Log(), cfg=CycleConfig(method="graspability", staging=staging))
    verified = VerifiedCycle(cycle.ops)
    before = drv.capture()
    isolated_part(world, 0, xy=(0.45, 0.478))
    turn = np.array([1.0, 0.0, 0.0, 1.0]) / np.sqrt(2.0)  # its length along world x
    world.set_part_pose(0, world.part_positions()[0] - [0, 0, 0.008], turn)
    settle(world, 0.5)  # lying flat on the table (the fixture puts it on the bin floor)
    wire = world.data.geom_xpos[list(world.parts[0].geoms)]
    main_y_max = staging.staging_xy[1] + staging.staging_half[1]
    assert wire[:, 1].min() > main_y_max + 0.01  # wholly beyond the main rectangle
    check = verified.check("laid", before, drv.capture())
    if not watch_beyond:
        drv.disconnect()
        assert check.verdict == "none"
        return
    assert check.verdict == "one"
    verified.ops.staging_reference = before
    obs = verified._repick_one(check, 1)
    drv.disconnect()
    assert obs.kind == "checked" and world.parts_in_tray("larm")[0], obs


@pytest.mark.parametrize("xy", [(0.41, 0.40), (0.47, 0.39), (0.52, 0.40)])
def test_a_staging_pick_approaches_high_and_descends_straight_beside_the_tray(xy):
    """The approach to the staging spot starts over the output tray (the observe pose). With
    ``spot_approach`` set it ends that high over the table, and a straight line goes down
    from there, so the fingers never pass low over the tray, where delivered parts can stand
    above its rim (a soak approach that ended 4 cm over the grasp pulled four parts out of
    the tray). It is off by default (``VerifyConfig.spot_approach``). The fingers close along
    y: closing along x at x = 0.41 m, the open finger would come down on the tray's wall 3 cm
    away, which the motion check refuses."""
    from planner.motion.place import world_tcp

    world = TwinWorld(["s"])
    staging = dataclasses.replace(staging_config("larm"), spot_approach=0.11)
    drv, cycle = _cell(world, Log(), cfg=CycleConfig(method="graspability", staging=staging))
    verified = VerifiedCycle(cycle.ops)
    v, tray = verified.verify, world.layout.trays["larm"]
    grasp = forced_grasp([*xy, v.surface_z + 0.003], np.pi / 2)
    pick = verified._plan(grasp, verified._tray_drop(), None, from_staging=True,
                          rise_to=v.surface_z + v.tray_rise, into_tray=True)
    drv.disconnect()
    approach = np.array([world_tcp("larm", q)[:3, 3] for q in pick.phases["approach"].q])
    descend = np.array([world_tcp("larm", q)[:3, 3] for q in pick.phases["descend"].q])
    assert approach[-1, 2] == pytest.approx(v.surface_z + v.spot_approach, abs=2e-3)
    over_tray = np.all(np.abs(approach[:, :2] - tray.center_xy) <= np.asarray(tray.outer_half)
                       + 0.03, axis=1)
    assert np.all(approach[over_tray, 2] >= tray.rim_z + 0.05)
    assert np.ptp(descend[:, :2], axis=0).max() < 2e-3  # straight down
    assert descend[-1, 2] == pytest.approx(v.surface_z + 0.003, abs=2e-3)


@pytest.mark.parametrize("leans, delivered", [((0.0,), False), (None, True)])
def test_a_part_alone_in_the_bins_far_corner_is_picked_with_a_leaned_hand(leans, delivered):
    """A C-ring alone at the bin's far corner, past the top-down hand's reach (a soak's pile
    ended with such a part, and the cycle said "unreachable" until the cell stopped): with
    the top-down hand alone nothing plans; leaned about its closing direction (the default),
    the hand takes it to the tray."""
    from twin.cell.recovery import RecoveryConfig

    world = TwinWorld(["c", "c"])
    recovery = RecoveryConfig() if leans is None else RecoveryConfig(bin_leans=leans)
    isolated_part(world, 0, xy=(0.69, 0.25))
    cfg = CycleConfig(method="graspability", staging=staging_config("larm"), recovery=recovery)
    drv, cycle = _cell(world, Log(), cfg=cfg)
    r = cycle.run_once(0)
    drv.disconnect()
    assert bool(world.parts_in_tray("larm")[0]) is delivered, r
    assert r.outcome == ("success" if delivered else "unreachable"), r
