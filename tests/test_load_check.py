"""The wrist load check: the verdict rule (pure), the twin's wrist sensor, and verified cycles
that decide at the top of the lift (the oracle only measures)."""

import dataclasses

import numpy as np
import pytest
from forced_pick import forced_grasp, run_forced

from planner.verify.load import G, LoadConfig, judge_load, payload_kg
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.run import move_to
from twin.cell.twin_wiring import OracleJudge
from twin.cell.verified import VerifiedCycle, VerifiedPicking
from twin.sim.collision import CellCollisionChecker
from twin.sim.driver import SimDriver
from twin.sim.fixtures import interlocked_c_pair, isolated_part
from twin.sim.pile import settle
from twin.sim.world import BIN_FLOOR_Z, TwinWorld

C, S = 0.0245, 0.0598  # kg, the nominal C-ring and S-hook
MIXED = LoadConfig(part_masses=(C, S))


@pytest.mark.parametrize(("grams", "verdict", "sure"), [
    (0.0, "none", False), (12.0, "none", False),  # below half the lightest part
    (13.0, "one", True), (30.0, "one", True),  # one C at +20 %: surely one
    (38.0, "one", False),  # two C at -20 % weigh this much: the camera decides
    (60.0, "one", False), (74.0, "one", False),  # one S (+- its spread) or two C
    (76.0, "several", False), (120.0, "several", False)])  # above the heaviest at +25 %
def test_the_verdict_of_a_payload_in_a_mixed_bin(grams, verdict, sure):
    r = judge_load(grams / 1e3, MIXED)
    assert (r.verdict, r.sure) == (verdict, sure)
    assert str(round(grams, 1)) in r.describe()


def test_with_one_part_kind_every_single_part_is_sure():
    cfg = LoadConfig(part_masses=(C,))
    assert cfg.sure_kg == cfg.several_kg  # nothing between "surely one" and "several"
    assert judge_load(1.2 * C, cfg).sure and judge_load(1.3 * C, cfg).verdict == "several"
    assert judge_load(2 * 0.8 * C, cfg).verdict == "several"  # two parts at -20 %


def test_the_payload_is_the_size_of_the_force_change():
    assert payload_kg([0, 0, -6.0], [0, 0, -6.0 - G * 0.02]) == pytest.approx(0.02)
    assert payload_kg([1.0, 2.0, 3.0], [1.0, 2.0 + 0.3 * G, 3.0 + 0.4 * G]) == pytest.approx(0.5)


@pytest.mark.parametrize("bad", [[0, 0], [0, 0, float("nan")], [[0, 0, 1]]])
def test_a_bad_force_reading_is_refused(bad):
    with pytest.raises(ValueError, match="three finite"):
        payload_kg([0, 0, 0], bad)


@pytest.mark.parametrize("kw", [{"part_masses": ()}, {"part_masses": (0.0,)},
                                {"part_masses": (-0.01,)}, {"part_masses": (C,), "window": 0},
                                {"part_masses": (C,), "mass_tolerance": 0.5}])
def test_bad_load_settings_are_refused(kw):
    with pytest.raises(ValueError):
        LoadConfig(**kw)


GAPPED = LoadConfig(part_masses=(C, S), part_widths=(0.002, 0.007))  # a 2 mm strip, a 7 mm wire


@pytest.mark.parametrize(("grams", "gap_mm", "verdict", "sure"), [
    (49.0, 3.0, "several", False),  # a C-ring in the fingers: a second part, not an S-hook
    (49.0, 8.8, "one", False),  # an S-hook's wire fits too: the camera decides, as before
    (49.0, None, "one", False),  # no gap measured: as before
    (25.0, 3.0, "one", True), (30.0, 2.5, "one", True),  # one C-ring, up to its spread
    (32.0, 3.0, "several", False),  # above one C-ring's spread
    (60.0, 6.6, "one", False),  # the pads give 0.4 mm on the 7 mm wire: still an S-hook
    (49.0, 0.0, "one", False)])  # closed on nothing: no kind fits, every kind is kept
def test_the_finger_gap_names_the_kinds_the_hand_can_hold(grams, gap_mm, verdict, sure):
    gap = None if gap_mm is None else gap_mm / 1e3
    r = judge_load(grams / 1e3, GAPPED, gap)
    assert (r.verdict, r.sure) == (verdict, sure)
    assert ("finger gap" in r.describe()) == (gap is not None)
    # without the widths the gap is never used
    assert judge_load(grams / 1e3, MIXED, gap).verdict == judge_load(grams / 1e3, MIXED).verdict


def test_the_gap_rule_keeps_the_old_thresholds_when_every_kind_fits():
    assert GAPPED.several_kg_for(0.01) == MIXED.several_kg
    assert GAPPED.sure_kg_for(0.01) == MIXED.sure_kg
    assert GAPPED.kinds_for_gap(0.003) == (0,) and GAPPED.kinds_for_gap(0.006) == (0, 1)
    assert GAPPED.kinds_for_gap(float("nan")) == (0, 1)


@pytest.mark.parametrize("kw", [{"part_widths": (0.002,)}, {"part_widths": (0.002, 0.0)},
                                {"part_widths": (0.002, float("nan"))},
                                {"width_tolerance": -0.001}])
def test_bad_part_widths_are_refused(kw):
    with pytest.raises(ValueError):
        LoadConfig(part_masses=(C, S), **kw)


def test_the_twin_gives_each_kind_its_thinnest_section():
    world = TwinWorld(["c", "s", "c"])
    assert world.nominal_part_widths() == pytest.approx((0.002, 0.007))
    assert len(world.nominal_part_widths()) == len(world.nominal_part_masses())


# ---- the twin ---------------------------------------------------------------------------

def _cycle(world, events):
    drv = SimDriver(world)
    drv.connect()
    move_to(drv, observe_pose_full())
    cfg = CycleConfig(method="graspability", staging=staging_config("larm"),
                      load=LoadConfig(part_masses=world.nominal_part_masses(),
                                      part_widths=world.nominal_part_widths()))

    class Log:
        def __getattr__(self, name):
            return lambda *a: events.append((name, a))

    cycle = PickCycle(drv, OracleJudge(world), cfg, observe_pose("larm"), drop_pose("larm"),
                      strategy=VerifiedPicking(), motion_check=CellCollisionChecker(world).check,
                      observers=(Log(),))
    return drv, cycle


def _texts(events):
    return [a[0] for name, a in events if name == "on_event"]


def _steps(events):
    return [a[0].action for name, a in events if name == "on_recovery"]


@pytest.mark.slow
def test_the_twin_wrist_reads_the_hand_and_not_the_arm():
    world = TwinWorld(["c"])
    drv = SimDriver(world, ft_noise=0.0)
    drv.connect()
    move_to(drv, observe_pose_full())
    w = drv.measure_wrench("larm", 0.3)
    hand = world.model.body_subtreemass[world.model.site_bodyid[
        world.model.site(world.cell.names.tcp["larm"]).id]]
    assert np.linalg.norm(w.force) == pytest.approx(hand * G, rel=0.01)
    assert w.samples > 10 and w.window == pytest.approx(0.3, abs=0.01)
    with pytest.raises(ValueError):
        drv.measure_wrench("larm", 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["c", "s"])
def test_an_isolated_part_is_weighed_as_one(kind):
    """A C alone in a bin of C parts is surely one: straight to the tray; an S in a mixed bin
    could weigh as two C: it is laid down and counted by the camera."""
    world = TwinWorld([kind, "c"] if kind == "c" else ["s", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    events: list = []
    drv, cycle = _cycle(world, events)
    r = cycle.run_once(0)
    drv.disconnect()
    loads = [t for t in _texts(events) if t.startswith("wrist load")]
    # this S-hook's first grasp closes across its curls (28 mm): it goes back into the bin at
    # the lift (VerifyConfig.load_drop_back_gap), and the next grasp holds it by a wire
    across = sum(t.startswith("the fingers closed") and "held across its curls" in t
                 for t in _texts(events))
    assert across == (1 if kind == "s" else 0), _texts(events)
    assert r.outcome == ("success" if kind == "c" else "success_after_retry"), r
    assert r.delivered == 1 and world.parts_in_tray("larm")[0], r
    if kind == "c":
        assert "deliver" in _steps(events) and "no lay-down" in (r.reason or "")
        assert len(loads) == 2 and all("surely" in t for t in loads)
    else:
        assert "repick" in _steps(events) and r.verdict == "one"
        assert ": one (" in loads[0] and ": one (" in loads[-1]


@pytest.mark.slow
@pytest.mark.parametrize("kinds", [["c", "c"], ["c", "c", "s"]], ids=["c-bin", "mixed-bin"])
def test_a_lifted_interlocked_pair_is_dropped_back_at_the_lift(kinds):
    """Two interlocked C-rings (about 49 g) go back into the bin at the lift. In a mixed bin
    they weigh like one S-hook, which the load alone would lay down for the camera; but the
    fingers closed on a 2 mm strip, which no S-hook's 7 mm wire leaves, so the wrist says
    "several" there too (the S-hook is parked: it only makes the bin a mixed one)."""
    world = TwinWorld(kinds)
    interlocked_c_pair(world)
    settle(world, 1.5)
    events: list = []
    drv, cycle = _cycle(world, events)
    a = world.part_positions()[0] + world.cell.part_shapes[0].data_origin
    r = run_forced(cycle, forced_grasp([a[0] - 0.040, a[1], BIN_FLOOR_Z + 0.003]))
    drv.disconnect()
    first = next(t for t in _texts(events) if t.startswith("wrist load"))
    assert r.delivered <= 1 and world.parts_in_tray("larm").sum() <= 1, r
    assert world.parts_in_bin().sum() + world.parts_in_tray("larm").sum() == 2  # none lost
    # back at once, nothing laid on the staging spot for it
    assert ": several" in first and "1 part kind(s) fit" in first, first
    assert _steps(events)[:2] == ["return_to_bin", "fresh_frame"]
    laid = [a[0] for name, a in events if name == "on_check" and a[0].stage == "laid"]
    assert len(laid) < r.tries


@pytest.mark.slow
def test_an_empty_grasp_is_caught_at_the_lift_and_retried():
    world = TwinWorld(["c", "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    events: list = []
    drv, cycle = _cycle(world, events)
    r = run_forced(cycle, forced_grasp([0.60, -0.10, BIN_FLOOR_Z + 0.003]))  # empty floor
    drv.disconnect()
    assert any(t.startswith("wrist load") and ": none" in t for t in _texts(events))
    assert _steps(events)[0] == "retry"
    assert r.tries >= 2 and r.outcome in ("success_after_retry", "empty_grasp"), r


def test_the_load_check_needs_a_sensor_on_the_arm():
    """A driver without wrist sensors (the ForceSensing protocol) is not weighed."""
    from twin.cell.ops import CellOps

    class NoSensor:
        pass

    cfg = CycleConfig(load=MIXED)
    ops = CellOps(NoSensor(), None, cfg, np.zeros(7), np.eye(4))  # type: ignore[arg-type]
    assert not ops.can_weigh()
    assert not CellOps(NoSensor(), None, dataclasses.replace(cfg, load=None), np.zeros(7),
                       np.eye(4)).can_weigh()  # type: ignore[arg-type]


@pytest.mark.slow
def test_a_repick_that_weighs_two_parts_sets_them_back_and_delivers_nothing():
    """A re-pick from the staging spot that lifts two parts (here an interlocked pair) never
    carries them to the tray: the wrist weighs "several" at the lift, the hand lowers them
    back onto the spot and opens, and both stay on the table in the camera's view."""
    world = TwinWorld(["c", "c"])
    place = staging_config("larm").place_xy
    events: list = []
    drv, cycle = _cycle(world, events)
    verified = VerifiedCycle(cycle.ops)
    before = drv.capture()
    interlocked_c_pair(world, center_xy=place)
    settle(world, 1.5)
    check = verified.check("laid", before, drv.capture())
    verified.ops.staging_reference = before
    a = world.part_positions()[0] + world.cell.part_shapes[0].data_origin
    grasp = forced_grasp([a[0] - 0.040, a[1], world.layout.table.top_z + 0.003])
    verified._staging_grasps = lambda frame, chk: [grasp]  # the planner's pick, scripted
    obs = verified._repick_one(check, 1)
    drv.disconnect()
    texts = _texts(events)
    phases = [a[0] for name, a in events if name == "on_executed"]
    assert any(t.startswith("wrist load") and ": several" in t for t in texts), texts
    assert any("set back on the spot" in t for t in texts) and "transfer" not in phases
    assert not world.parts_in_tray("larm").any() and obs.kind == "checked"
    pos = world.part_positions()
    (cx, cy), (hx, hy) = staging_config("larm").staging_xy, staging_config("larm").staging_half
    assert np.all(np.abs(pos[:, 0] - cx) < hx + 0.03) and np.all(np.abs(pos[:, 1] - cy) < hy + 0.03)
    assert np.all(pos[:, 2] < world.layout.table.top_z + 0.05)  # lying on the table again


def _repick_with(width, grams, measured=True):
    """What a staging re-pick does after a close to ``width`` [m] and a load of ``grams``
    (None: not weighed): the steps it took, with the hand and the wrist scripted."""
    from drivers.base import GripperState
    from twin.cell.ops import CellOps, Grasped

    ops = CellOps(None, None, CycleConfig(load=GAPPED), np.zeros(7),  # type: ignore[arg-type]
                  np.eye(4))
    load = None if grams is None else judge_load(grams / 1e3, GAPPED, width)
    grasped = Grasped(GripperState("larm", "close", width, measured, 0.3), None, load,
                      np.zeros(3))
    steps: list[str] = []
    ops.grasp = lambda *a, **k: grasped  # type: ignore[method-assign]
    ops.release = lambda pick, clock, before, after, **k: steps.append("transfer")  # type: ignore
    ops.go_home = lambda: steps.append("home") or 0.0  # type: ignore[method-assign]
    ops.event = steps.append  # type: ignore[method-assign]
    verified = VerifiedCycle(ops)
    verified._set_back = lambda: steps.append("set back")  # type: ignore[method-assign]
    verified._deliver(None, into_tray=True)  # type: ignore[arg-type]
    return steps


def test_a_repick_whose_fingers_stopped_open_but_weighs_a_part_sets_it_back():
    """The fingers stopped 46.6 mm open (a fingertip held the wire down), yet the wrist
    weighs an S-hook: it hangs on the outside of a finger, and a fast transfer would fling it
    (a soak lost a part this way). It is set back on the spot, never carried to the tray."""
    steps = _repick_with(0.0466, 60.0)
    assert steps[-1] == "set back" and "transfer" not in steps
    assert "nothing between them, but the wrist weighs a part" in steps[-2]
    assert _repick_with(0.0466, None)[-1] == "set back"  # not weighed: set back all the same
    assert _repick_with(0.0466, 1.0) == ["staging pick: nothing in the hand at the lift; home",
                                         "home"]
    # a real grasp (the S-hook's wire at an angle) goes to the tray; so does an unmeasured
    # gap (a hand without a gap sensor reports the nominal full opening)
    assert _repick_with(0.0125, 60.0) == ["transfer"]
    assert _repick_with(0.048, 60.0, measured=False) == ["transfer"]
