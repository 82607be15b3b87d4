"""The hand body above the fingers, the fingertip clearance and the wall band of the detector."""

import dataclasses

import numpy as np
import pytest

from planner.config import PlannerConfig
from planner.grasp import synthetic as syn
from planner.grasp.candidate_features import feature_fingerprint
from planner.grasp.plan import plan
from planner.presets import preset
from planner.types import DepthFrame, Intrinsics

PX_PER_MM = 1.134
SHAPE = (300, 300)
CFG = PlannerConfig()


def _frame(heights, roi=None):
    f = PX_PER_MM * 1000.0
    k = Intrinsics(fx=f, fy=f, cx=(SHAPE[1] - 1) / 2, cy=(SHAPE[0] - 1) / 2, width=SHAPE[1],
                   height=SHAPE[0])
    return DepthFrame(depth=(1.0 - heights).astype(np.float32), intrinsics=k, roi=roi)


def _lone_wire(height_mm=7.0):
    pts = np.linspace([60.0, 132.0], [200.0, 132.0], 100)  # horizontal wire, mm
    return syn.render_heights([syn.Wire(pts, 7.0, height_mm)], SHAPE, PX_PER_MM)


def test_fingertips_stop_above_what_is_under_the_fingers_and_below_the_wire_centre():
    g = plan(_frame(_lone_wire()), "graspability").grasps[0]
    clearance = CFG.grasp.tip_clearance
    assert clearance - 1e-9 <= g.height <= 0.0035  # above the floor, below the wire's centre


def test_a_post_under_the_hand_body_but_outside_the_fingers_blocks_the_grasp():
    heights = _lone_wire()
    best = plan(_frame(heights), "graspability").grasps[0]
    u, v = int(round(best.u)), int(round(best.v))
    # an 80 mm tall post 33 mm to the side, across the closing direction: clear of the
    # fingers (12.5 mm half length + 1 mm margin) but under the 60 mm deep body
    across = np.array([-np.sin(best.angle), np.cos(best.angle)])
    pu, pv = (np.array([u, v]) + across * 28 * PX_PER_MM).round().astype(int)
    blocked = heights.copy()
    blocked[pv - 2:pv + 3, pu - 2:pu + 3] = 0.080
    assert _valid_at(heights, best)
    assert not _valid_at(blocked, best)  # that grasp is gone
    # the same post lower than the fingers reach (66 mm) lets it back in
    low = heights.copy()
    low[pv - 2:pv + 3, pu - 2:pu + 3] = best.height + 0.060
    assert _valid_at(low, best)


def _valid_at(heights, grasp):
    return _valid_at_point(heights, CFG, grasp.u, grasp.v, grasp.angle)


def test_no_segments_along_the_bin_walls():
    heights, roi = syn.bin_heights(SHAPE, PX_PER_MM * 0.5)
    res = plan(_frame(heights + 0.0, roi=roi), "topology")
    assert res.reason == "bin_empty" or res.n_segments == 0
    pile = syn.render_heights([syn.Wire(np.linspace([100.0, 250.0], [180.0, 250.0], 50), 7, 7)],
                              SHAPE, PX_PER_MM * 0.5, heights)
    res = plan(_frame(pile, roi=roi), "topology")
    segs = res.segments_input_px()
    u0, v0, u1, v1 = roi
    band = CFG.segments.wall_band * 1000 * PX_PER_MM * 0.5 * 0.8
    mids = (segs[:, :2] + segs[:, 2:]) / 2
    near_wall = ((mids[:, 0] < u0 + band) | (mids[:, 0] > u1 - band)
                 | (mids[:, 1] < v0 + band) | (mids[:, 1] > v1 - band))
    assert len(segs) > 0 and not near_wall.any()


def _valid_at_point(heights, cfg, u_px, v_px, angle):
    res = plan(_frame(heights), "graspability", cfg)
    col, row = res.working.to_working(u_px, v_px)
    k = int(np.argmin(np.abs(res.graspability.angles - angle)))
    return bool(res.graspability.valid[k, int(round(float(row))), int(round(float(col)))])


def test_contact_only_under_the_central_fingers_drops_a_wire_that_crosses_a_corner():
    """A hand 14 mm past the wire's end: the full 25 mm closing region still reaches the wire,
    its central 12.5 mm does not (a corner contact is pushed out as the fingers close)."""
    heights = _lone_wire()
    best = plan(_frame(heights), "graspability").grasps[0]  # closing across the wire (along v)
    central = preset("metric-central")
    assert central.hand.contact_length == pytest.approx(CFG.hand.finger_length / 2)
    u, v = 214.0 * PX_PER_MM, 132.0 * PX_PER_MM  # on the wire's axis, past its end at 200 mm
    assert _valid_at_point(heights, CFG, u, v, best.angle)
    assert not _valid_at_point(heights, central, u, v, best.angle)
    # over the wire's middle both hold it
    mid = plan(_frame(heights), "graspability", central).grasps[0]
    assert abs(mid.angle - best.angle) < 1e-9 and 60 * PX_PER_MM < mid.u < 200 * PX_PER_MM
    # the default's fingerprint is the one shipped models were trained with; the preset's differs
    assert feature_fingerprint(CFG) != feature_fingerprint(central)
    with pytest.raises(ValueError, match="contact_length"):
        dataclasses.replace(CFG.hand, contact_length=0.03)
