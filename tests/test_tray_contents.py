"""The output tray's contents seen by the bin camera, and the release height that follows them
(``planner.verify.tray_contents``, ``CellOps.release_height``)."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from planner.verify.tray_contents import TrayFill, release_height, tray_fill
from twin.cell.cycle_config import CycleConfig
from twin.cell.ops import CellOps
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.run import move_to
from twin.cell.twin_wiring import OracleJudge
from twin.sim.driver import SimDriver
from twin.sim.pile import settle
from twin.sim.world import TwinWorld

ARM = "larm"


def test_the_release_follows_the_fill_within_its_bounds():
    kw = {"clearance": 0.03, "lowest": 0.06, "highest": 0.10}
    assert release_height(None, **kw) == 0.10  # not seen: high, as before
    assert release_height(TrayFill(top=0.0, seen=1.0), **kw) == 0.06
    assert release_height(TrayFill(top=0.045, seen=1.0), **kw) == pytest.approx(0.075)
    assert release_height(TrayFill(top=0.2, seen=1.0), **kw) == 0.10


def test_bad_release_settings_are_refused():
    with pytest.raises(ValueError, match="tray_release_lowest"):
        CycleConfig(tray_release_lowest=0.12)  # above tray_release_height (0.10)
    with pytest.raises(ValueError, match="tray_release_lowest"):
        CycleConfig(tray_release_lowest=0.0)
    with pytest.raises(ValueError, match="tray_fill_clearance"):
        CycleConfig(tray_fill_clearance=-0.01)
    with pytest.raises(ValueError, match="tray_release_low_gap"):
        CycleConfig(tray_release_low_gap=0.0)
    assert CycleConfig(tray_release_lowest=None).tray_release_lowest is None


def _heap_top(world: TwinWorld, parts: list[int]) -> float:
    """The oracle's top of ``parts`` [m, world z]: each capsule's highest point."""
    m, d = world.model, world.data
    top = -math.inf
    for i in parts:
        for g in world.parts[i].geoms:
            half = m.geom_size[g][1] if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0
            axis_z = abs(d.geom_xmat[g].reshape(3, 3)[2, 2])
            top = max(top, d.geom_xpos[g][2] + m.geom_size[g][0] + half * axis_z)
    return top


@pytest.fixture(scope="module")
def filled():
    """A twin with 4 parts dropped into the left tray and its frame at the observe pose."""
    world = TwinWorld(["c", "s", "c", "s", "c"])
    world.reset(observe_pose_full())
    tray = world.layout.trays[ARM]
    rng = np.random.default_rng(3)
    for k in range(4):
        xy = np.asarray(tray.center_xy) + rng.uniform(-0.03, 0.03, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        world.set_part_pose(k, [*xy, tray.floor_z + 0.05 + 0.02 * k],
                            [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        settle(world, 0.6)
    assert world.parts_in_tray(ARM)[:4].all()
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        yield world, driver, driver.capture()


def test_the_camera_sees_how_high_the_tray_is_filled(filled):
    world, _, frame = filled
    tray = world.layout.trays[ARM]
    fill = tray_fill(frame, tray)
    assert fill is not None and fill.seen > 0.8  # the arm at the observe pose hides little
    truth = _heap_top(world, [0, 1, 2, 3]) - tray.floor_z
    assert truth > 0.015  # a heap, not one flat part
    assert fill.top == pytest.approx(truth, abs=0.004)
    other = tray_fill(frame, world.layout.trays["rarm"])
    assert other is not None and other.top < 0.003  # the right arm's tray is empty


def test_an_unseen_tray_releases_high(filled):
    world, _, frame = filled
    tray = world.layout.trays[ARM]
    hidden = dataclasses.replace(frame, depth=np.zeros_like(frame.depth))  # no valid depth
    assert tray_fill(hidden, tray) is None
    assert tray_fill(dataclasses.replace(frame, world_T_cam=None), tray) is None


@pytest.mark.parametrize("bad", ["size", "nan", "pose"])
def test_a_bad_frame_leaves_the_fill_unknown_and_never_raises(filled, bad):
    """A frame of the wrong size, NaN depth or a broken pose: the fill is unknown (the hand
    opens high), and the camera check that follows is what refuses the frame."""
    world, _, frame = filled
    tray = world.layout.trays[ARM]
    if bad == "size":
        frame = dataclasses.replace(frame, depth=frame.depth[:, :-2])
    elif bad == "nan":
        frame = dataclasses.replace(frame, depth=np.full_like(frame.depth, np.nan))
    else:
        pose = np.array(frame.world_T_cam, dtype=np.float64)
        pose[0, 3] = np.nan
        frame = dataclasses.replace(frame, world_T_cam=pose)
    assert tray_fill(frame, tray) is None


def test_the_cell_releases_over_the_heap_it_saw(filled):
    """With ``tray_release_lowest`` set, ``CellOps`` measures the tray in every capture and
    lowers the hand to ``tray_fill_clearance`` over what it saw; before any capture the release
    is high; the shipped default (off) keeps the fixed height and measures nothing."""
    world, driver, _ = filled
    cfg = CycleConfig(method="graspability", staging=staging_config(ARM),
                      tray_release_lowest=0.06)
    ops = CellOps(driver, OracleJudge(world), cfg, observe_pose(ARM), drop_pose(ARM))
    wire, across = 0.012, 0.035  # m: fingers closed on a wire, and across a part's curls
    assert ops.release_height(wire) == cfg.tray_release_height  # nothing seen yet
    ops.capture()
    assert ops.tray_seen is not None
    expected = ops.tray_seen.top + cfg.tray_fill_clearance
    assert cfg.tray_release_lowest < expected < cfg.tray_release_height
    assert ops.release_height(wire) == pytest.approx(expected)
    # a wide hold, or one whose gap is not known (a re-pick plans before it closes), opens high
    assert ops.release_height(across) == cfg.tray_release_height
    assert ops.release_height(None) == cfg.tray_release_height
    floor = cfg.layout.trays[ARM].floor_z
    assert ops.tray_lowering(ops.drop, wire) == pytest.approx(ops.drop[2, 3] - floor - expected)
    assert ops.tray_lowering(ops.drop) == pytest.approx(ops.drop[2, 3] - floor
                                                        - cfg.tray_release_height)
    every = CellOps(driver, OracleJudge(world), dataclasses.replace(cfg, tray_release_low_gap=None),
                    observe_pose(ARM), drop_pose(ARM))
    every.capture()
    assert every.release_height(None) == pytest.approx(expected)
    assert CycleConfig().tray_release_lowest is None  # shipped off
    fixed = CellOps(driver, OracleJudge(world), dataclasses.replace(cfg, tray_release_lowest=None),
                    observe_pose(ARM), drop_pose(ARM))
    fixed.capture()
    assert fixed.tray_seen is None and fixed.release_height() == cfg.tray_release_height
