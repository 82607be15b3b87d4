"""Laying a lifted part along the bin's wall: the lever arm from the wrist, the places (pure),
and one isolated S-hook laid by the twin's verified cycle."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.motion.ik import top_down_grasp_pose
from planner.verify.config import VerifyConfig
from planner.verify.laydown import MIN_OFFSET, away_from_wall, laydown_yaw, load_lever_arm
from planner.verify.load import G

HAND_F = np.array([0.3, -0.2, 9.0])  # the open hand's own reading [N]
HAND_T = np.array([0.01, 0.02, 0.0])  # [Nm]


def _loaded(r: np.ndarray, kg: float, down: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reading with a load of ``kg`` whose centre sits at ``r`` (sensor frame), gravity
    along ``down`` (unit, sensor frame)."""
    f = kg * G * down
    return HAND_F + f, HAND_T + np.cross(r, f)


@pytest.mark.parametrize("down", [np.array([0.0, 0.0, 1.0]),
                                  np.array([0.0, math.sin(0.3), math.cos(0.3)])])
def test_the_lever_arm_is_the_centre_of_mass_offset_across_the_weight(down):
    r = np.array([0.027, -0.021, 0.15])
    f, t = _loaded(r, 0.060, down)
    lever = load_lever_arm(HAND_F, HAND_T, f, t)
    assert lever is not None
    across = r - down * (r @ down)  # along the weight's line the offset cannot be felt
    np.testing.assert_allclose(lever, across, atol=1e-9)


def test_no_lever_arm_from_a_light_load_or_a_bad_reading():
    f, t = _loaded(np.array([0.03, 0.0, 0.1]), 0.002, np.array([0.0, 0.0, 1.0]))
    assert load_lever_arm(HAND_F, HAND_T, f, t) is None  # 2 g: 0.02 N of force
    f, t = _loaded(np.array([0.03, 0.0, 0.1]), 0.06, np.array([0.0, 0.0, 1.0]))
    assert load_lever_arm(HAND_F, HAND_T, f, t * np.nan) is None
    assert load_lever_arm(HAND_F, HAND_T[:2], f, t) is None


def test_the_wall_a_spot_lies_beside_gives_the_direction():
    cfg = VerifyConfig()  # the left spot, beyond the bin's +y wall
    assert away_from_wall(cfg) == (0.0, 1.0)
    right = dataclasses.replace(cfg, place_xy=(0.47, -0.325))
    assert away_from_wall(right) == (0.0, -1.0)
    beyond_x = dataclasses.replace(cfg, place_xy=(cfg.bin_xy[0] + cfg.bin_outer_half[0] + 0.06,
                                                  cfg.bin_xy[1]))
    assert away_from_wall(beyond_x) == (1.0, 0.0)


@pytest.mark.parametrize("place", [(0.47, 0.385), (0.47, -0.325)])
@pytest.mark.parametrize("lever", [(0.027, 0.021, 0.0), (-0.03, 0.0, 0.0), (0.008, -0.04, 0.01)])
def test_the_yaw_lays_the_part_along_the_wall_with_its_body_away_from_it(lever, place):
    cfg = dataclasses.replace(VerifyConfig(), place_xy=place)
    yaw = laydown_yaw(cfg, lever)
    assert yaw is not None
    pose = top_down_grasp_pose(np.array([*place, 1.0]), yaw)
    away = np.array(away_from_wall(cfg))
    # the closing direction across the wall, so the part's length (TCP y) lies along it
    assert abs(pose[:2, 0] @ away) == pytest.approx(1.0)
    assert abs(pose[:2, 1] @ away) == pytest.approx(0.0, abs=1e-12)
    body = pose[:3, :3] @ np.asarray(lever)
    assert body[:2] @ away == pytest.approx(abs(lever[0]))


def test_a_load_centred_across_the_fingers_gives_no_yaw():
    assert laydown_yaw(VerifyConfig(), (MIN_OFFSET * 0.9, 0.04, 0.0)) is None


def _lay_down_alone(along: bool):
    """An S-hook alone in the bin of a mixed cell (its load weighs one part, not surely one:
    two C-rings weigh as much), one verified cycle up to the camera check after the
    lay-down; the part's geoms' lowest y and the events."""
    from heard import Heard
    from lone_s_hook import lone_s_hook_world

    from twin.cell.observer import CycleObserverBase
    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.driver import SimDriver

    world = lone_s_hook_world()

    class Laid(Exception):
        pass

    class AtCheck(CycleObserverBase):
        def on_event(self, text: str) -> None:
            if text.startswith("staging check (laid)"):
                raise Laid

    driver = SimDriver(world)
    driver.connect()
    heard = Heard()
    cycle = twin_cycle(world, driver, "topology-rerank", "larm", verify=True,
                       observers=[heard, AtCheck()])
    cfg = cycle.ops.cfg
    cycle.ops.cfg = dataclasses.replace(cfg, staging=dataclasses.replace(
        cfg.staging, lay_along_wall=along))
    with pytest.raises(Laid):
        cycle.run_once(0)
    lowest = min(world.data.geom_xpos[g][1] - world.model.geom_rbound[g]
                 for g in world.parts[1].geoms)
    wall = world.layout.bin.center_xy[1] + world.layout.bin.outer_half[1]
    return lowest - wall, heard.events


def test_the_wrist_turns_a_laid_s_hook_along_the_wall_clear_of_the_hidden_strip():
    """Laid as planned before the grasp, its hook points at the bin's wall and rests on the
    4 cm of table the wall hides from the camera; turned by the wrist's torque, it lies
    along the wall, clear of that strip."""
    gap, events = _lay_down_alone(along=True)
    assert any(e.startswith("lay-down along the bin's wall: the load's centre") for e in events)
    assert gap > 0.038, gap
    gap, events = _lay_down_alone(along=False)
    assert not any("along the bin's wall" in e for e in events)
    assert gap < 0.038, gap


def test_a_whole_part_weighs_at_least_the_lightest_part_at_the_bottom_of_its_spread():
    from planner.verify.load import LoadConfig

    cfg = LoadConfig(part_masses=(0.0244, 0.0596), mass_tolerance=0.25)
    assert cfg.whole_kg == pytest.approx(0.75 * 0.0244)
    assert cfg.empty_kg < cfg.whole_kg < min(cfg.part_masses)


@pytest.mark.parametrize(("payload_g", "verdict", "held_in_part"),
                         [(16.0, "one", True), (30.0, "one", False), (16.0, "several", False)])
def test_a_staging_re_pick_lighter_than_any_whole_part_is_held_in_part(payload_g, verdict,
                                                                       held_in_part):
    """A re-pick off the staging table that weighs one part, but less than any whole part
    (16 g: an S-hook hanging on a finger, its other end on the table), is set back on the
    spot instead of going to the tray, where it stayed hooked on the opened hand. This was
    the default `twin pick`'s first cycle until the re-pick's view kept the output tray, whose
    wall the grasp had been planned next to; the run no longer meets it, so the rule is
    tested alone."""
    from types import SimpleNamespace

    from planner.verify.load import LoadConfig, LoadReading
    from twin.cell.verified import VerifiedCycle

    load = LoadConfig(part_masses=(0.0244, 0.0596), mass_tolerance=0.25)
    reading = LoadReading(payload=payload_g / 1000, verdict=verdict, sure=False, empty_kg=0.01,
                          sure_kg=0.04, several_kg=0.07)
    fake = SimpleNamespace(ops=SimpleNamespace(cfg=SimpleNamespace(load=load)))
    grasped = SimpleNamespace(load=reading)
    assert VerifiedCycle._held_in_part(fake, grasped) is held_in_part  # type: ignore[arg-type]
    without = SimpleNamespace(ops=SimpleNamespace(cfg=SimpleNamespace(load=None)))
    assert VerifiedCycle._held_in_part(without, grasped) is False  # type: ignore[arg-type]


def test_a_turned_part_is_laid_nearer_the_wall_than_the_place_point():
    from planner.verify.laydown import turned_laydown_xy

    cfg = VerifyConfig()
    assert turned_laydown_xy(cfg) == pytest.approx((0.47, 0.385 - 0.012))
    right = dataclasses.replace(cfg, place_xy=(0.47, -0.325))
    assert turned_laydown_xy(right) == pytest.approx((0.47, -0.325 + 0.012))
    for bad in (-0.001, 0.05, float("nan")):
        with pytest.raises(ValueError, match="along_wall_shift"):
            dataclasses.replace(cfg, along_wall_shift=bad)
