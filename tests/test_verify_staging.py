"""planner.verify on synthetic depth: a straight-down camera over an empty plane plus parts."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from hand_geometry import finger_pixels

from planner.types import DepthFrame, Intrinsics
from planner.verify.config import VerifyConfig
from planner.verify.staging import (
    count_parts_on_surface,
    occupied_voxels,
    staging_roi,
    surface_geometry,
)

SURFACE_Z = 0.911
CAM_Z = 1.919
INTR = Intrinsics(fx=1134.0, fy=1134.0, cx=199.5, cy=149.5, width=400, height=300)
# camera straight down: x_cam = world y, y_cam = world x, z_cam = -world z
WORLD_T_CAM = np.array([[0.0, 1.0, 0.0, 0.40], [1.0, 0.0, 0.0, 0.30],
                        [0.0, 0.0, -1.0, CAM_Z], [0.0, 0.0, 0.0, 1.0]])
# The default max_single_voxels (67) was calibrated on the twin's oblique view, where the camera
# also sees part flanks; this straight-down synthetic view sees a flat C as ~34 and the S
# stand-in as ~48 voxels, so the logic is tested with a threshold between one and two. The
# synthetic scene has no bin: its exclusion zone is moved far away.
CFG = VerifyConfig(staging_xy=(0.40, 0.30), staging_half=(0.06, 0.08), staging_more=(),
                   surface_z=0.911, max_single_voxels=55, volume_discount=0.0,
                   bin_xy=(-5.0, -5.0))
PLANE_DEPTH = CAM_Z - SURFACE_Z


def _frame(height: np.ndarray) -> DepthFrame:
    return DepthFrame(depth=(PLANE_DEPTH - height).astype(np.float32), intrinsics=INTR,
                      world_T_cam=WORLD_T_CAM)


def _px(xy_m: tuple[float, float]) -> tuple[int, int]:
    """Pixel (u, v) of a world (x, y) point on the plane."""
    x, y = xy_m
    return (round(INTR.fx * (y - 0.30) / PLANE_DEPTH + INTR.cx),
            round(INTR.fy * (x - 0.40) / PLANE_DEPTH + INTR.cy))


def _c_part(height: np.ndarray, centre: tuple[float, float], angle_deg: float = 0.0) -> None:
    """Draw a flat C ring (R 40 mm, 224 deg, 2 mm wide strip standing 10 mm) into ``height``."""
    u, v = _px(centre)
    r_px = 0.040 * INTR.fx / PLANE_DEPTH
    w_px = max(1, round(0.002 * INTR.fx / PLANE_DEPTH))
    ring = np.zeros(height.shape, np.uint8)
    cv2.ellipse(ring, (u, v), (round(r_px), round(r_px)), angle_deg, -22, 202, 1, w_px + 1)
    height[ring > 0] = np.maximum(height[ring > 0], 0.010)


def _s_part(height: np.ndarray, centre: tuple[float, float]) -> None:
    """Draw a 7 mm wire about 198 mm long as a thick polyline (an S stand-in)."""
    u, v = _px(centre)
    s = 0.020 * INTR.fx / PLANE_DEPTH
    pts = np.array([[u - s, v - 2.5 * s], [u + s, v - 2 * s], [u - s, v + 0.5 * s],
                    [u + s, v + 2.5 * s]], np.int32)
    wire = np.zeros(height.shape, np.uint8)
    cv2.polylines(wire, [pts], False, 1, max(1, round(0.007 * INTR.fx / PLANE_DEPTH)))
    height[wire > 0] = np.maximum(height[wire > 0], 0.0055)


def _count(after_h: np.ndarray, before_h: np.ndarray | None = None,
           robot: np.ndarray | None = None, cfg: VerifyConfig = CFG):
    before = _frame(np.zeros_like(after_h) if before_h is None else before_h)
    mask = np.zeros(after_h.shape, bool) if robot is None else robot
    roi = staging_roi(cfg, WORLD_T_CAM, INTR)
    return count_parts_on_surface(before, _frame(after_h), mask, SURFACE_Z, roi, cfg)


def _empty() -> np.ndarray:
    return np.zeros((INTR.height, INTR.width))


def test_surface_geometry_heights_and_pixel_area():
    h = _empty()
    h[100:110, 100:110] = 0.01
    height, area = surface_geometry(_frame(h), SURFACE_Z, (0, 0, INTR.width, INTR.height))
    assert height[105, 105] == pytest.approx(0.01, abs=1e-6)
    assert abs(height[0, 0]) < 1e-6
    assert area[0, 0] == pytest.approx((PLANE_DEPTH / INTR.fx) ** 2, rel=1e-6)


def test_empty_surface_counts_zero():
    v = _count(_empty())
    assert v.count == 0 and v.area == 0.0 and v.voxels == 0


@pytest.mark.parametrize(("draw", "kind"), [(_c_part, "c"), (_s_part, "s")])
def test_one_part_counts_one(draw, kind):
    h = _empty()
    draw(h, (0.40, 0.30))
    v = _count(h)
    assert v.count == 1, v.components
    assert v.components[0][0] == kind


def test_a_part_in_a_further_watched_rectangle_is_counted_and_beyond_it_is_not():
    """The watched area is the union of its rectangles: a part laid in the second one counts
    (and the ROI grows to take it in); without that rectangle it is not seen."""
    h = _empty()
    _c_part(h, (0.40, 0.445))  # beyond the main rectangle's y edge (0.38)
    assert _count(h).count == 0
    more = dataclasses.replace(CFG, staging_more=(((0.40, 0.44), (0.05, 0.05)),))
    assert more.watched_rects[0] == (CFG.staging_xy, CFG.staging_half)
    np.testing.assert_array_equal(more.over_watched([0.40, 0.40, 0.40], [0.30, 0.44, 0.50]),
                                  [True, True, False])
    v = _count(h, cfg=more)
    assert v.count == 1 and v.components[0][0] == "c", v.components
    with pytest.raises(ValueError, match="staging_more"):
        dataclasses.replace(CFG, staging_more=(((0.40, 0.44), (0.05, 0.0)),))


def test_two_separate_parts_count_two():
    h = _empty()
    _c_part(h, (0.40, 0.26))
    _c_part(h, (0.40, 0.35), angle_deg=90)
    assert _count(h).count == 2


def test_two_overlapping_parts_count_two():
    h = _empty()
    _c_part(h, (0.40, 0.29))
    _c_part(h, (0.41, 0.31), angle_deg=150)
    v = _count(h)
    assert v.count == 2 and v.n_estimate > 1.5


def test_robot_mask_and_before_frame_are_ignored():
    h = _empty()
    h[120:180, 150:250] = 0.05  # something large: the robot, or a fixture already there
    robot = np.zeros(h.shape, bool)
    robot[110:190, 140:260] = True
    assert _count(h, robot=robot).count == 0
    assert _count(h, before_h=h.copy()).count == 0


def test_dropout_does_not_split_a_part():
    h = _empty()
    _c_part(h, (0.40, 0.30))
    frame = _frame(h)
    rng = np.random.default_rng(0)
    depth = frame.depth.copy()
    depth[(h > 0) & (rng.random(h.shape) < 0.2)] = 0.0
    roi = staging_roi(CFG, WORLD_T_CAM, INTR)
    v = count_parts_on_surface(_frame(_empty()), dataclasses.replace(frame, depth=depth),
                               np.zeros(h.shape, bool), SURFACE_Z, roi, CFG)
    assert v.count == 1


def test_voxel_count_follows_length_not_tilt():
    one, two = _empty(), _empty()
    _c_part(one, (0.40, 0.30))
    _c_part(two, (0.40, 0.26))
    _c_part(two, (0.40, 0.35), angle_deg=90)
    roi = staging_roi(CFG, WORLD_T_CAM, INTR)
    n1 = occupied_voxels(_frame(one), _count(one).changed[roi[1]:roi[3], roi[0]:roi[2]],
                         roi, CFG.voxel)
    assert n1 == _count(one).voxels
    assert 0.156 / CFG.voxel < n1 < 2.5 * 0.156 / CFG.voxel  # 156 mm centreline
    assert 1.7 * n1 < _count(two).voxels < 2.3 * n1
    # a tall thin wall (a C standing on edge) has the same centreline: about as many voxels
    edge = _empty()
    u, v = _px((0.40, 0.30))
    edge[v - 1:v + 1, u - 70:u + 70] = 0.08  # 140 px ~ 124 mm long, 80 mm tall
    assert _count(edge).voxels < 3 * 0.124 / CFG.voxel


def test_volume_discount_forgives_a_filled_flank():
    h = _empty()
    _c_part(h, (0.40, 0.30))
    v = _count(h)
    tight = dataclasses.replace(CFG, max_single_voxels=v.voxels - 1)
    assert _count(h, cfg=tight).count == 2
    # the same voxels with a large height-field volume: treated as a leaning single part
    forgiving = dataclasses.replace(tight, volume_discount=5.0, volume_ref=v.volume / 2)
    assert _count(h, cfg=forgiving).count == 1


def test_volume_rule_uses_the_part_models():
    h = _empty()
    _c_part(h, (0.40, 0.29))
    cfg = dataclasses.replace(CFG, rule="volume", multi_ratio=3.0)
    assert _count(h, cfg=cfg).count == 1
    assert _count(h, cfg=dataclasses.replace(cfg, multi_ratio=1.5)).count == 2


def test_config_rejects_bad_values():
    with pytest.raises(ValueError):
        VerifyConfig(multi_ratio=0.5)
    with pytest.raises(ValueError):
        VerifyConfig(rule="guess")
    for bad in ({"load_max_gap": 0.0}, {"load_transfer_speed": 0.0},
                {"load_transfer_speed": 1.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            VerifyConfig(**bad)


def test_verify_package_is_pure():
    root = Path(__file__).resolve().parents[1]
    mods = sorted(f"planner.verify.{p.stem}" for p in (root / "planner" / "verify").glob("*.py"))
    code = ("import json, sys\n" f"for m in {mods!r}: __import__(m)\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env, cwd=root)
    loaded = json.loads(out.stdout)
    assert not [m for m in loaded if m.split(".")[0] in ("mujoco", "dm_control", "rerun", "twin")]
    for path in (root / "planner" / "verify").glob("*.py"):
        text = path.read_text()
        assert len(text.splitlines()) < 300, path.name
        imports = [ln.split()[1] for ln in text.splitlines()
                   if ln.startswith(("import ", "from "))]
        allowed = ("__future__", "dataclasses", "math", "typing", "types", "numpy", "cv2",
                   "planner.types", "planner.motion.kinematics", "planner.nextage",
                   "planner.layout", "planner.gripper", "planner.verify")
        assert all(i.startswith(allowed) for i in imports), (path.name, imports)


def test_points_over_the_bin_or_near_its_walls_are_never_counted():
    h = _empty()
    _c_part(h, (0.40, 0.30))
    near_bin = dataclasses.replace(CFG, bin_xy=(0.40, 0.30))  # the bin where the part lies
    assert _count(h).count == 1
    assert _count(h, cfg=near_bin).count == 0


def test_what_lies_in_the_band_next_to_the_bin_wall_stays_in_the_staging_view():
    """Not counted (the pile's overhang lies there), but real to the fingers: a staged part
    leaning into the band must not vanish from the view the re-pick is planned on."""
    from planner.verify.staging import staging_view

    # the bin's outer wall at x = 0.33, 1 cm short of the rectangle: the band reaches x = 0.36
    cfg = dataclasses.replace(CFG, bin_xy=(0.23, 0.30), bin_outer_half=(0.10, 0.20),
                              bin_margin=0.03)
    h = np.zeros((INTR.height, INTR.width))
    u, v = _px((0.345, 0.30))  # in the band, inside the watched rectangle
    h[v - 3:v + 4, u - 10:u + 11] = 0.040  # a wire leaning 4 cm high
    u2, v2 = _px((0.40, 0.36))  # over the rectangle, outside the band
    h[v2 - 3:v2 + 4, u2 - 10:u2 + 11] = 0.007
    u3, v3 = _px((0.30, 0.30))  # beyond the rectangle: flattened
    h[v3 - 3:v3 + 4, u3 - 3:u3 + 4] = 0.030
    view = staging_view(_frame(h), cfg)
    assert view.depth[v, u] == pytest.approx(PLANE_DEPTH - 0.040, abs=1e-4)
    assert view.depth[v2, u2] == pytest.approx(PLANE_DEPTH - 0.007, abs=1e-4)
    assert view.depth[v3, u3] == pytest.approx(PLANE_DEPTH, abs=1e-4)
    # the count still leaves the band out: only the flat wire is seen
    only_band = np.zeros_like(h)
    only_band[v - 3:v + 4, u - 10:u + 11] = 0.040
    assert _count(only_band, cfg=cfg).count == 0


def test_the_output_tray_beside_the_spot_stays_in_the_staging_view():
    """The arm's tray, 1.6 cm from the watched rectangle, keeps its wall in the re-pick's view,
    and what the robot hides above it is flattened. A wire at the rectangle's edge is then
    grasped with no finger on the wall; in the flattened view its grasp put a finger there
    (the re-pick's fingers struck the tray's wall on held-out twin seeds)."""
    from planner.config import PlannerConfig
    from planner.grasp.methods import grasp_method
    from planner.verify.staging import staging_view

    # the tray's wall along y at x = 0.322 (its outer side at 0.324); the rectangle from 0.34
    cfg = dataclasses.replace(CFG, tray_xy=(0.274, 0.30), tray_outer_half=(0.05, 0.08))
    h = np.zeros((INTR.height, INTR.width))
    _, wall_v = _px((0.322, 0.30))
    h[wall_v - 2:wall_v + 3, :] = 0.05  # 5 cm high
    robot_u, robot_v = _px((0.27, 0.25))
    h[robot_v - 3:robot_v + 4, robot_u - 3:robot_u + 4] = 0.30  # the robot's arm over the tray
    u, v = _px((0.344, 0.30))
    h[v - 3:v + 4, u - 35:u + 36] = 0.007  # a wire along y on the spot, at its edge
    view, flat = staging_view(_frame(h), cfg), staging_view(_frame(h), CFG)  # CFG: no tray
    assert view.depth[wall_v, u] == pytest.approx(PLANE_DEPTH - 0.05, abs=1e-4)
    assert view.depth[robot_v, robot_u] == pytest.approx(PLANE_DEPTH, abs=1e-4)
    assert flat.depth[wall_v, u] == pytest.approx(PLANE_DEPTH, abs=1e-4)
    px_per_mm = INTR.fx / PLANE_DEPTH / 1000

    def on_wall(frame: DepthFrame) -> list[bool]:
        grasps = grasp_method("graspability").plan(frame, PlannerConfig()).grasps
        assert grasps
        rows = [finger_pixels(g, h.shape, px_per_mm)[0] for g in grasps]
        return [bool(((r >= wall_v - 2) & (r < wall_v + 3)).any()) for r in rows]

    assert any(on_wall(flat))
    assert not any(on_wall(view))
