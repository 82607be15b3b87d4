"""A part left hanging on the open hand after a release into the tray: weighed, shaken off
(``twin.cell.hanging``, ``CellOps.shake_off``), or a typed operator stop."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from heard import Heard

from planner.motion.trajectory import arm_limits
from planner.verify.load import G
from twin.cell.cycle_config import CycleConfig
from twin.cell.hanging import (
    TILT_MATCH,
    EmptyHand,
    PartHangsError,
    shake_goals,
    shake_segment,
    still_hanging,
)
from twin.cell.ops import RobotTime
from twin.cell.recovery import RecoveryConfig
from twin.cell.twin_wiring import twin_cycle
from twin.cell.verified import VerifiedCycle
from twin.sim.driver import SimDriver
from twin.sim.world import TwinWorld

HOOKED = np.load(Path(__file__).parent / "data" / "hooked_s_hook_state.npz")


def test_a_shake_rolls_the_wrist_both_ways_and_back_within_its_limits():
    lim = arm_limits("larm")
    q = np.array([0.1, 0.0, -0.5, -1.8, 0.0, 0.7, 0.2])
    goals = shake_goals(q, lim, 0.5)
    assert [g[6] - q[6] for g in goals] == pytest.approx([0.5, -0.5, 0.0])
    for g in goals:  # only the wrist roll moves
        assert np.array_equal(g[:6], q[:6])
    q[6] = lim.upper[6] - 0.1  # near the limit it turns less that way, never past it
    up, down, back = shake_goals(q, lim, 0.5)
    assert up[6] == pytest.approx(lim.upper[6] - 0.05) and down[6] == pytest.approx(q[6] - 0.5)
    seg = shake_segment(q, lim, 0.5)
    assert np.all(seg.q <= lim.upper + 1e-9) and np.all(seg.q >= lim.lower - 1e-9)
    assert np.allclose(seg.q[0], q) and np.allclose(seg.q[-1], q)


def test_the_open_hand_hangs_only_from_the_empty_threshold_on():
    tare = np.array([0.2, -0.1, -6.5])
    assert still_hanging(tare, tare + [0, 0, -0.002 * G], 0.012) is None  # 2 g: sensor noise
    assert still_hanging(tare, tare + [0, 0, -0.060 * G], 0.012) == pytest.approx(0.060)


def test_a_reading_compares_with_the_tare_only_at_the_same_tilt():
    """The hand's own weight turns with the sensor: 1 deg of tilt alone reads as ~11 g of a
    0.66 kg hand, so only readings within TILT_MATCH of the tare's axis are compared."""
    down = np.array([0.0, 0.0, -1.0])
    empty = EmptyHand(np.array([0.0, 0.0, -0.66 * G]), down)
    assert empty.tilt_to(down) == pytest.approx(0.0, abs=1e-7)
    lean = np.array([0.0, np.sin(np.radians(15)), -np.cos(np.radians(15))])
    assert np.degrees(empty.tilt_to(lean)) == pytest.approx(15.0)
    assert empty.tilt_to(lean) > TILT_MATCH > empty.tilt_to([0.0, 1e-3, -1.0])
    turned = 0.66 * G * np.array([0.0, np.sin(np.radians(1)), -np.cos(np.radians(1))])
    assert 0.010 < still_hanging(empty.force, turned, 0.0) < 0.013  # 1 deg: ~11.5 g


@pytest.mark.parametrize(("shakes", "roll"), [(-1, 0.5), (2, 0.0), (2, 2.0), (2, float("nan"))])
def test_bad_shake_settings_are_refused(shakes, roll):
    with pytest.raises(ValueError, match="hang_shakes"):
        RecoveryConfig(hang_shakes=shakes, hang_roll=roll)


def _hooked(shakes: int = 2):
    """The twin as a soak left it (``benchmarks/capture_hooked_part.py``): the left hand just
    opened over the tray, part 0 (an S-hook) hooked round a finger, 8 parts in the tray. The
    cycle's ops, the open empty hand's reading at this pose, and what the observers
    heard."""
    kinds = [str(k) for k in HOOKED["kinds"]]
    world = TwinWorld(kinds)
    sizes = (world.model.nq, world.model.nv, world.model.nu)
    assert sizes == tuple(int(HOOKED[k]) for k in ("nq", "nv", "nu")), (
        "the model changed since the fixture was captured: rerun "
        "benchmarks/capture_hooked_part.py")
    world.restore((HOOKED["state"], np.zeros(len(world.data.warning), dtype=np.int64)))
    drv = SimDriver(world)
    drv.connect()
    heard = Heard()
    ops = twin_cycle(world, drv, "graspability", "larm", verify=True, observers=[heard]).ops
    ops.cfg = dataclasses.replace(ops.cfg, recovery=dataclasses.replace(ops.cfg.recovery,
                                                                        hang_shakes=shakes))
    # the stroke's tare stands in as the open, empty hand read at this very pose
    snap = world.snapshot()  # the reading holds the arm still: taken, then undone
    world.park_part(0)
    empty = EmptyHand(drv.measure_wrench("larm", 0.25).force, ops.hand_axis())
    world.restore(snap)
    return world, ops, empty, heard


def test_the_fixture_is_the_hazard_a_hooked_part_rides_home_on_the_open_hand():
    """Without the check, the move home carries the hook up to the observe pose (the soak
    then dropped it on the table on the next motion)."""
    world, ops, _, _ = _hooked()
    ops.go_home()
    tcp_z = world.data.site_xpos[world.tcp_site["larm"]][2]
    assert world.part_positions()[0][2] > tcp_z - 0.05 > 1.0, world.part_positions()[0]


def test_a_part_hooked_round_a_finger_is_shaken_off_into_the_tray():
    """Weighed after the release, it hangs; one shake drops it into the tray, the hand weighs
    empty, and the cycle goes on."""
    world, ops, empty, heard = _hooked(shakes=2)
    in_tray = world.parts_in_tray("larm").sum() - 1  # part 0 hangs over the tray: not counted
    clock = RobotTime()
    ops.shake_off(empty, clock)
    assert heard.phases == ["shake"]
    assert any("a part hangs on a finger" in e for e in heard.events)
    assert heard.events[-1] == "the open hand is empty after 1 shake(s)"
    ops.go_home()  # the hand rises empty: the hook stays below, on the tray's heap
    tcp_z = world.data.site_xpos[world.tcp_site["larm"]][2]
    assert world.part_positions()[0][2] < min(tcp_z - 0.1, world.layout.trays["larm"].rim_z + 0.02)
    assert world.parts_in_tray("larm")[0] and world.parts_in_tray("larm").sum() >= in_tray + 1
    assert clock.s > 1.0  # the readings before and after the shake, and the shake itself


def test_after_a_leaned_grasp_the_open_hand_is_not_weighed():
    """A tare read at another tilt would weigh the hand's own weight: no check, an event."""
    _, ops, empty, heard = _hooked()
    lean = np.array([0.0, np.sin(np.radians(15)), -np.cos(np.radians(15))])
    clock = RobotTime()
    ops.shake_off(EmptyHand(empty.force, lean), clock)
    assert heard.phases == [] and clock.s == 0.0
    assert heard.events == ["the open hand is not weighed: it is tilted 15.0 deg from where "
                            "its tare was read"]


def test_a_part_that_stays_on_the_hand_is_a_typed_operator_stop():
    """No shake allowed (or none that helps): a typed fault, never the move home with the
    part on the hand."""
    _, ops, empty, heard = _hooked(shakes=0)
    with pytest.raises(PartHangsError, match="still hang on the open hand after 0 shake"):
        ops.shake_off(empty, RobotTime())
    assert heard.phases == []


def test_an_empty_hand_after_the_release_is_weighed_once_and_left_alone():
    world, ops, empty, heard = _hooked()
    world.park_part(0)
    clock = RobotTime()
    ops.shake_off(empty, clock)
    assert heard.phases == [] and heard.events == []
    assert clock.s == pytest.approx(0.25, abs=0.01)  # one reading


def test_a_disturbed_tare_alone_does_not_make_an_empty_hand_hang():
    """A load lighter than a whole part hangs only if it weighs the threshold against the last
    empty-hand reading too: a stroke's tare off by a finger's contact with a part is not an
    operator stop. A whole part always hangs, even when the last reading itself held a missed
    hook (so one miss cannot hide the next)."""
    up, whole = np.array([0.0, 0.0, 1.0]), 0.0184
    empty, tare_off = np.array([0.0, 0.0, -6.5]), np.array([0.0, 0.0, -6.5 + 0.0127 * G])
    assert still_hanging(tare_off, empty, 0.012) == pytest.approx(0.0127, rel=1e-6)
    assert still_hanging(tare_off, empty, 0.012, empty, whole_kg=whole) is None
    assert still_hanging(tare_off, empty, 0.012, empty) == pytest.approx(0.0127, rel=1e-6)
    hooked = empty + 0.0598 * G * -up
    assert still_hanging(tare_off, hooked, 0.012, empty, whole_kg=whole) == pytest.approx(
        0.0598 + 0.0127, rel=1e-6)
    poisoned = hooked  # a "last empty" reading taken while a missed hook hung on the hand
    assert still_hanging(empty, hooked, 0.012, poisoned, whole_kg=whole) == pytest.approx(
        0.0598)


def test_the_cell_keeps_going_on_a_disturbed_tare_and_still_shakes_off_a_hooked_part():
    """Twin: the open, empty hand found empty once is the second tare. A later stroke's tare
    off by 13 g (a finger pressing on a part while it was read) then leaves the empty hand
    alone, with an event; the hooked S-hook still weighs as hanging and is shaken off."""
    world, ops, empty, heard = _hooked(shakes=2)
    snap = world.snapshot()
    world.park_part(0)
    ops.shake_off(empty, RobotTime())  # an empty hand: its reading becomes the second tare
    assert ops.last_empty is not None and heard.events == []
    disturbed = EmptyHand(empty.force + np.array([0.0, 0.0, 0.013 * G]), empty.axis)
    ops.shake_off(disturbed, RobotTime())
    assert heard.phases == []
    assert len(heard.events) == 1 and "the tare was disturbed" in heard.events[0]
    assert ops.last_empty is not None and np.allclose(ops.last_empty.force, empty.force,
                                                      atol=0.05)  # not the disturbed reading
    world.restore(snap)  # the hook on the finger again
    ops.shake_off(disturbed, RobotTime())
    assert heard.phases == ["shake"]
    assert heard.events[-1] == "the open hand is empty after 1 shake(s)"


def test_a_second_tare_that_held_a_missed_hook_does_not_hide_the_next_one():
    """The last empty-hand reading was taken while a hook hung on the hand unseen; the hook on
    the finger now still weighs a whole part against the clean tare, and is shaken off."""
    world, ops, empty, heard = _hooked(shakes=2)
    force = ops.driver.measure_wrench("larm", 0.25).force  # the hand with the hook on it
    ops.last_empty = EmptyHand(force, empty.axis)
    ops.shake_off(empty, RobotTime())
    assert heard.phases == ["shake"]
    assert heard.events[-1] == "the open hand is empty after 1 shake(s)"


def test_the_verified_cycle_ends_a_part_left_on_the_hand_as_a_fault_with_the_arm_stopped():
    """The policy: ``PartHangsError`` from any step ends the cycle as a typed fault (counted as
    an operator stop), after the robot's stop."""
    from twin.cell.ops import CellOps

    ops = CellOps(None, None, CycleConfig(), np.zeros(7), np.eye(4))  # type: ignore[arg-type]
    stops: list[str] = []
    ops.stop_safely = lambda: stops.append("stop")  # type: ignore[method-assign]
    verified = VerifiedCycle(ops)

    def hangs(*a, **k):
        raise PartHangsError("60 g still hang on the open hand after 2 shake(s)")

    verified.check = hangs  # type: ignore[method-assign]
    result = verified.run(0, None, None, {}, 0.0)  # type: ignore[arg-type]
    assert result.outcome == "fault" and stops == ["stop"]
    assert result.reason is not None and result.reason.startswith("part hangs on the hand")
