"""Bad input (docs/algorithm.md §9, cases P1-P9): a typed error or "no grasp" with a reason.

Never a crash.
"""

import dataclasses

import cv2
import numpy as np
import pytest
from hand_geometry import finger_pixels as _finger_pixels

from planner.config import DepthConfig, HandConfig, PlannerConfig, SelectConfig, TopologyConfig
from planner.errors import InvalidDepthError
from planner.grasp import synthetic as syn
from planner.grasp.plan import plan
from planner.types import DepthFrame, Intrinsics

PX_PER_MM = 1.134
HAND = PlannerConfig().hand


def intrinsics(shape):
    f = PX_PER_MM * 1000.0
    return Intrinsics(fx=f, fy=f, cx=(shape[1] - 1) / 2, cy=(shape[0] - 1) / 2, width=shape[1],
                      height=shape[0])


def pile_heights(shape=(300, 300), seed=3):
    pile = syn.random_pile(6, np.random.default_rng(seed), (260.0, 260.0), spread=0.3)
    return syn.render_heights(pile, shape, PX_PER_MM)


def frame(depth, roi=None, intr="auto"):
    shape = np.asarray(depth).shape[:2]
    return DepthFrame(depth=depth, intrinsics=intrinsics(shape) if intr == "auto" else intr,
                      roi=roi)


@pytest.mark.parametrize("method", ["topology", "graspability"])
@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf, -1.0, 50.0])
def test_all_invalid_frame(method, fill):
    result = plan(frame(np.full((120, 160), fill, np.float32)), method)
    assert result.grasps == [] and result.reason == "invalid_frame"


@pytest.mark.parametrize("method", ["topology", "graspability"])
def test_constant_depth_is_an_empty_bin(method):
    result = plan(frame(np.full((200, 240), 0.8, np.float32)), method)
    assert result.grasps == [] and result.reason == "bin_empty"


def test_empty_bin_with_walls_and_noise():
    heights = np.full((300, 300), 0.12, np.float32)
    heights[20:-20, 20:-20] = 0.0
    noise = np.random.default_rng(0).normal(0, 0.0003, heights.shape).astype(np.float32)
    depth = 1.0 - heights + noise
    for roi in [(20, 20, 280, 280), None]:
        result = plan(frame(depth, roi=roi), "topology")
        assert result.grasps == [] and result.reason == "bin_empty"


def test_one_part_in_a_bin_is_not_empty():
    heights = np.full((300, 300), 0.12, np.float32)
    heights[20:-20, 20:-20] = 0.0
    heights = syn.render_heights([syn.c_ring(130, 130, 0.0)], heights.shape, PX_PER_MM, heights)
    result = plan(frame(1.0 - heights, roi=(20, 20, 280, 280)), "topology")
    assert result.reason is None and result.grasps


def finger_pixels(grasp, shape):
    return _finger_pixels(grasp, shape, PX_PER_MM)


def assert_clear_of_invalid(result, invalid):
    for g in result.grasps:
        assert not invalid[int(round(g.v)), int(round(g.u))]
        assert not invalid[finger_pixels(g, invalid.shape)].any(), g


@pytest.mark.parametrize("share", [0.05, 0.30])
def test_random_nan_pixels(share):
    """Scattered invalid pixels are filled with the highest height around them (a sensor drops
    pixels along every edge), so no grasp may collide with what is really there."""
    heights = pile_heights()
    depth = 1.0 - heights
    invalid = np.random.default_rng(1).random(depth.shape) < share
    depth[invalid] = np.nan
    for method in ("topology", "graspability"):
        result = plan(frame(depth), method)
        for g in result.grasps:
            under = heights[finger_pixels(g, heights.shape)]
            assert under.max(initial=0.0) <= g.height + 1e-3, g  # fingers clear the true pile
        if share <= 0.05:
            assert result.grasps, result.reason  # sparse dropouts do not blind the planner


def edge_dropout(depth, share, rng):
    """Drop ``share`` of the pixels within 1-2 px of every depth step over 5 mm, as a
    structured-light sensor does along every edge (the twin's noise model)."""
    gx = np.abs(cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=1))
    gy = np.abs(cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=1))
    edge = cv2.dilate(((gx > 0.005) | (gy > 0.005)).astype(np.uint8), np.ones((3, 3), np.uint8))
    out = depth.copy()
    out[edge.astype(bool) & (rng.random(depth.shape) < share)] = np.nan
    return out


def test_edge_dropout_leaves_the_hand_its_room():
    """A fifth of the pixels along every wire's edges missing: the hand finds about as much
    room as in the full frame, and still never lands on a wire. Pooled so that one missing
    input pixel voided a working pixel (``valid_if_any_input=False``), the same frame left a
    quarter of the room, and the best grasps were the marginal ones."""
    heights = pile_heights()
    depth = 1.0 - heights
    dropped = edge_dropout(depth, 0.2, np.random.default_rng(0))
    assert np.isnan(dropped).sum() > 1000
    cfg = PlannerConfig()
    strict = dataclasses.replace(cfg, depth=dataclasses.replace(cfg.depth,
                                                                valid_if_any_input=False))
    room = {name: [plan(frame(d), "graspability", c).graspability.valid.sum()
                   for d in (depth, dropped)] for name, c in (("any", cfg), ("all", strict))}
    assert room["any"][0] == room["all"][0]  # a full frame pools the same either way
    assert room["any"][1] >= 0.9 * room["any"][0], room
    assert room["all"][1] < 0.5 * room["all"][0], room
    result = plan(frame(dropped), "graspability", cfg)
    assert result.grasps
    for g in result.grasps:
        under = heights[finger_pixels(g, heights.shape)]
        assert under.max(initial=0.0) <= g.height + 1e-3, g  # fingers clear the true pile


def test_nan_blobs_on_the_top_part():
    heights = pile_heights()
    depth = 1.0 - heights
    invalid = np.zeros(depth.shape, bool)
    rows, cols = np.nonzero(heights > 0.009)  # blobs where parts lie on top of others
    for k in np.random.default_rng(2).choice(rows.size, 6, replace=False):
        r, c = rows[k], cols[k]
        invalid[max(0, r - 6):r + 7, max(0, c - 6):c + 7] = True
    depth[invalid] = np.nan
    depth[:5, :5] = 0.0  # and some sensor-invalid zeros
    invalid[:5, :5] = True
    for method in ("topology", "graspability"):
        result = plan(frame(depth), method)
        assert result.grasps, result.reason
        assert_clear_of_invalid(result, invalid)


def test_far_plane_background_is_invalid():
    heights = pile_heights()
    depth = 1.0 - heights
    depth[:, :40] = 50.0  # MuJoCo-style far plane (zfar * extent)
    result = plan(frame(depth), "graspability")
    assert result.grasps
    assert all(g.u > 40 + HAND.max_opening * 1000 * PX_PER_MM / 2 for g in result.grasps)
    depth[:, :200] = 150.0  # a far plane covering most of the image is still not millimetres
    assert plan(frame(depth), "topology").reason in (None, "no_valid_grasp", "bin_empty")


def test_accepted_layouts_give_identical_results():
    depth = (1.0 - pile_heights()).astype(np.float32)
    ref = plan(frame(depth), "topology")
    big = np.zeros((depth.shape[0], 2 * depth.shape[1]), np.float32)
    big[:, ::2] = depth
    variants = [depth[..., None], depth.astype(np.float64), np.asfortranarray(depth), big[:, ::2]]
    for v in variants:
        r = plan(frame(v), "topology")
        assert [(g.u, g.v, g.angle) for g in r.grasps] == [(g.u, g.v, g.angle) for g in ref.grasps]


@pytest.mark.parametrize("bad", [
    np.ones((50, 60, 3), np.float32),  # colour
    np.ones((50, 60, 2), np.float32),
    np.ones(3000, np.float32),  # 1-D
    np.ones((50, 60), np.uint16) * 1000,  # integer millimetres
    np.ones((50, 60), bool),
    np.ones((4, 4), np.float32),  # too small
    [[1.0] * 60] * 50,  # not an array
])
def test_rejected_arrays(bad):
    with pytest.raises(InvalidDepthError):
        plan(DepthFrame(depth=bad), "topology")


def test_millimetres_given_as_metres_are_rejected():
    depth = (1.0 - pile_heights()) * 1000.0
    with pytest.raises(InvalidDepthError, match="millimetres"):
        plan(frame(depth), "graspability")


def test_malformed_frame_fields_are_rejected():
    depth = (1.0 - pile_heights()).astype(np.float32)
    with pytest.raises(InvalidDepthError, match="roi"):
        plan(frame(depth, roi=(0, 0, 400, 100)), "topology")
    with pytest.raises(InvalidDepthError, match="intrinsics"):
        plan(frame(depth, intr=intrinsics((100, 100))), "topology")
    with pytest.raises(InvalidDepthError, match="world_T_cam"):
        plan(dataclasses.replace(frame(depth), world_T_cam=np.eye(3)), "topology")
    # ill-typed on purpose (type: ignore below): callers without a type checker get errors too
    with pytest.raises(InvalidDepthError):
        plan("depth.png", "topology")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="method"):
        plan(frame(depth), "cnn")  # type: ignore[arg-type]


def test_frame_without_intrinsics_uses_the_nominal_scale(caplog):
    depth = (1.0 - pile_heights()).astype(np.float32)
    with caplog.at_level("WARNING"):
        result = plan(DepthFrame(depth=depth), "graspability")
    assert "no intrinsics" in caplog.text
    assert result.working.intrinsics_assumed
    ref = plan(frame(depth), "graspability")
    assert [x for g in result.grasps for x in (g.u, g.v)] == \
        pytest.approx([x for g in ref.grasps for x in (g.u, g.v)])


def test_hand_wider_than_the_image():
    depth = (1.0 - pile_heights((60, 60))).astype(np.float32)  # 53 mm < the 66 mm hand
    depth[20:40, 20:40] = 0.99
    result = plan(frame(depth), "topology")
    assert result.grasps == [] and result.reason == "hand_too_large"
    huge = PlannerConfig(hand=HandConfig(max_opening=1.0))
    result = plan(frame((1.0 - pile_heights()).astype(np.float32)), "graspability", huge)
    assert result.grasps == [] and result.reason == "hand_too_large"


def test_configs_validate():
    with pytest.raises(ValueError):
        DepthConfig(pitch=-1.0)
    with pytest.raises(ValueError):
        DepthConfig(min_depth=2.0, max_depth=1.0)
    with pytest.raises(ValueError):
        TopologyConfig(sigma_w=0.9)
    with pytest.raises(ValueError):
        HandConfig(n_orientations=0)
    # ill-typed on purpose (type: ignore below): the runtime checks must catch these too
    with pytest.raises(ValueError):
        SelectConfig(combine="max")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        PlannerConfig(DepthConfig())  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        PlannerConfig().depth.pitch = 0.002  # type: ignore[misc]
