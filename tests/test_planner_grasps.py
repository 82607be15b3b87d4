"""Grasps: geometry, collision with neighbours and walls, rotation, determinism, poses."""

import dataclasses
import math

import numpy as np
import pytest
from hand_geometry import finger_pixels as _finger_pixels

from planner.config import PlannerConfig
from planner.grasp import synthetic as syn
from planner.grasp.entanglement import EntanglementMap
from planner.grasp.plan import plan
from planner.grasp.select import choose_regions
from planner.types import DepthFrame, Intrinsics

PX_PER_MM = 1.134  # twin camera at 1.0 m: fx = 1134 px
HAND = PlannerConfig().hand


def intrinsics(shape):
    f = PX_PER_MM * 1000.0
    return Intrinsics(fx=f, fy=f, cx=(shape[1] - 1) / 2, cy=(shape[0] - 1) / 2, width=shape[1],
                      height=shape[0])


def frame_of(heights, roi=None, world_T_cam=None):
    depth = (1.0 - heights).astype(np.float32)
    return DepthFrame(depth=depth, intrinsics=intrinsics(heights.shape), roi=roi,
                      world_T_cam=world_T_cam)


def wire(p0, p1, width=7.0, n=100):
    return syn.Wire(np.linspace(p0, p1, n), width, width)


def finger_pixels(grasp, shape):
    return _finger_pixels(grasp, shape, PX_PER_MM)


def assert_collision_free(result, heights):
    assert result.grasps
    for g in result.grasps:
        rows, cols = finger_pixels(g, heights.shape)
        assert rows.size > 0
        assert heights[rows, cols].max() <= g.height + 1e-6, g


def test_lone_wire_gets_a_grasp_across_it():
    heights = syn.render_heights([wire((60, 130), (200, 130))], (260, 300), PX_PER_MM)
    result = plan(frame_of(heights), "graspability")
    best = result.grasps[0]
    assert best.angle_deg == pytest.approx(90.0)  # closing along v, across the wire along u
    assert abs(best.v - 130 * PX_PER_MM) <= 3.5 * PX_PER_MM  # centred on the wire
    assert 60 * PX_PER_MM <= best.u <= 200 * PX_PER_MM
    assert best.width == HAND.max_opening
    assert best.height < 0.007 - HAND.hand_depth + 1e-9  # fingertips below the wire's top
    assert best.depth == pytest.approx(1.0 - best.height)
    assert 0.0 < best.score <= 1.0
    assert_collision_free(result, heights)


def test_no_finger_on_a_taller_neighbour():
    heights = syn.render_heights([wire((40, 130), (240, 130))], (260, 300), PX_PER_MM)
    block = np.zeros_like(heights)  # a 40 mm block 15 mm beside the left half of the wire
    rows = slice(round(142 * PX_PER_MM), round(180 * PX_PER_MM))
    block[rows, round(30 * PX_PER_MM):round(140 * PX_PER_MM)] = 0.04
    heights = np.maximum(heights, block)
    result = plan(frame_of(heights), "graspability")
    assert_collision_free(result, heights)
    for g in result.grasps:  # grasps on the wire stay clear of the block's half
        if abs(g.v - 130 * PX_PER_MM) < 10 * PX_PER_MM:
            assert g.u > 140 * PX_PER_MM - 1


def small_bin(shape=(300, 300), wall_px=20):
    heights = np.full(shape, 0.12, np.float32)
    heights[wall_px:-wall_px, wall_px:-wall_px] = 0.0
    return heights, (wall_px, wall_px, shape[1] - wall_px, shape[0] - wall_px)


def test_no_finger_on_the_bin_wall_and_no_grasp_on_the_rim():
    heights, roi = small_bin()
    x0 = roi[0] / PX_PER_MM + 3.5  # a wire lying against the left wall
    heights = syn.render_heights([wire((x0, 60), (x0, 220)), wire((120, 200), (220, 200))],
                                 heights.shape, PX_PER_MM, heights)
    result = plan(frame_of(heights, roi=roi), "graspability")
    assert_collision_free(result, heights)
    for g in result.grasps:
        assert roi[0] <= g.u < roi[2] and roi[1] <= g.v < roi[3]


def test_rotating_the_image_rotates_the_best_grasp():
    heights = syn.render_heights([syn.s_hook(130, 120, 0.35)], (240, 260), PX_PER_MM)
    a = plan(frame_of(heights), "topology").grasps[0]
    rotated = np.ascontiguousarray(np.rot90(heights))  # new[r, c] = old[c, W - 1 - r]
    b = plan(frame_of(rotated), "topology").grasps[0]
    assert (a.angle_deg - b.angle_deg) % 180 == pytest.approx(90.0, abs=1e-6)
    w = heights.shape[1]
    assert b.u == pytest.approx(a.v, abs=3.0)
    assert b.v == pytest.approx(w - 1 - a.u, abs=3.0)


def test_results_are_deterministic():
    pile = syn.random_pile(6, np.random.default_rng(5), (260.0, 260.0), spread=0.3)
    heights = syn.render_heights(pile, (300, 300), PX_PER_MM)
    for method in ("topology", "graspability"):
        a, b = plan(frame_of(heights), method), plan(frame_of(heights), method)
        assert [(g.u, g.v, g.angle, g.score) for g in a.grasps] == \
            [(g.u, g.v, g.angle, g.score) for g in b.grasps]
        assert len(a.grasps) >= 2


def test_grasps_are_ranked_and_apart():
    pile = syn.random_pile(6, np.random.default_rng(2), (260.0, 260.0), spread=0.3)
    heights = syn.render_heights(pile, (300, 300), PX_PER_MM)
    result = plan(frame_of(heights), "graspability")
    scores = [g.score for g in result.grasps]
    assert scores == sorted(scores, reverse=True)
    assert len(result.grasps) <= PlannerConfig().select.n_grasps
    min_px = PlannerConfig().select.min_distance * 1000 * PX_PER_MM
    for i, g in enumerate(result.grasps):
        for h in result.grasps[:i]:
            assert math.hypot(g.u - h.u, g.v - h.v) >= min_px - 2.0


def test_grasp_pose_frames():
    heights = syn.render_heights([wire((60, 130), (200, 100))], (260, 300), PX_PER_MM)
    world_T_cam = np.eye(4)
    world_T_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera looking down
    world_T_cam[:3, 3] = [0.5, 0.0, 1.9]
    result = plan(frame_of(heights, world_T_cam=world_T_cam), "graspability")
    g = result.grasps[0]
    pose = g.cam_T_grasp
    rot = pose[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(rot[:, 2], [0, 0, 1])  # approach = camera +z
    assert np.allclose(rot[:, 0], [math.cos(g.angle), math.sin(g.angle), 0])  # closing dir
    intr = intrinsics(heights.shape)
    assert np.allclose(pose[:3, 3], intr.backproject(g.u, g.v, g.depth))
    assert np.allclose(g.world_T_grasp, world_T_cam @ pose)
    assert g.world_T_grasp[2, 2] == pytest.approx(-1.0)  # approach points down in the world
    assert 0.0 <= g.angle < math.pi and g.angle_deg == pytest.approx(math.degrees(g.angle))
    assert g.center_px == (g.u, g.v)


def fake_map(e_s, windows):
    k = len(windows)
    z = np.zeros((1, k))
    return EntanglementMap(windows=np.array(windows), counts=z.astype(int), W_s=z, D_s=z, C_s=z,
                           E_s=np.asarray(e_s, float).reshape(1, k),
                           E=np.zeros((10, 40), np.float32), weights=(0.8, 0.15, 0.05))


def test_regions_fall_back_to_later_windows_when_the_lowest_have_no_grasp():
    windows = [(0, 0, 10, 10), (10, 0, 20, 10), (20, 0, 30, 10), (30, 0, 40, 10)]
    emap = fake_map([0.0, 0.5, 0.2, 0.9], windows)
    pile = np.ones((10, 40), bool)
    g = np.zeros((10, 40), np.float32)
    g[5, 35] = 0.7  # only the most entangled window has a valid grasp
    cfg = PlannerConfig().select
    one = type(cfg)(k_regions=1)
    mask, chosen, batch = choose_regions(emap, pile, g, one)
    assert list(chosen) == [3] and batch == 3 and mask[5, 35] and not mask[5, 5]
    g[5, 5] = 0.1  # now the least entangled window has one
    _, chosen, batch = choose_regions(emap, pile, g, one)
    assert list(chosen) == [0] and batch == 0
    assert choose_regions(emap, pile, np.zeros_like(g), cfg) is None


def test_topology_flags_fallbacks():
    pile = syn.random_pile(8, np.random.default_rng(4), (260.0, 260.0), spread=0.25)
    heights = syn.render_heights(pile, (300, 300), PX_PER_MM)
    result = plan(frame_of(heights), "topology")
    assert result.writhe > PlannerConfig().topology.w_tangle and not result.tangle_free
    assert result.region is not None and result.grasps
    assert result.fallback_used == (result.fallback is not None)
    for g in result.grasps:
        assert g.entanglement is not None
        assert g.score == pytest.approx(g.graspability * (1 - g.entanglement), rel=1e-5)


@pytest.mark.parametrize("n", [1, 8, 16])
def test_other_orientation_counts(n):
    heights = syn.render_heights([wire((60, 130), (200, 160))], (260, 300), PX_PER_MM)
    cfg = PlannerConfig(hand=dataclasses.replace(HAND, n_orientations=n))
    result = plan(frame_of(heights), "graspability", cfg)
    assert result.graspability.G.shape[0] == n
    step = 180.0 / n
    for g in result.grasps:
        assert g.angle_deg / step == pytest.approx(round(g.angle_deg / step), abs=1e-6)
    assert_collision_free(result, heights)


@pytest.mark.parametrize("rule", ["product", "weighted_sum", "region_only"])
def test_combination_rules(rule):
    pile = syn.random_pile(8, np.random.default_rng(4), (260.0, 260.0), spread=0.25)
    heights = syn.render_heights(pile, (300, 300), PX_PER_MM)
    cfg = PlannerConfig(select=dataclasses.replace(PlannerConfig().select, combine=rule))
    result = plan(frame_of(heights), "topology", cfg)
    assert result.grasps
    g = result.grasps[0]
    expected = {"product": g.graspability * (1 - g.entanglement),
                "weighted_sum": 0.5 * g.graspability + 0.5 * (1 - g.entanglement),
                "region_only": g.graspability}[rule]
    assert g.score == pytest.approx(expected, rel=1e-5)


def test_candidate_search_reranks_graspabilitys_own_grasps_by_entanglement():
    pile = syn.random_pile(8, np.random.default_rng(4), (260.0, 260.0), spread=0.25)
    frame = frame_of(syn.render_heights(pile, (300, 300), PX_PER_MM))
    cfg = PlannerConfig(select=dataclasses.replace(PlannerConfig().select, search="candidates"))
    plain = plan(frame, "graspability", cfg)
    result = plan(frame, "topology", cfg)
    assert result.entanglement is not None and result.region is None
    key = lambda g: (round(g.u, 3), round(g.v, 3), round(g.angle, 6))  # noqa: E731
    assert sorted(map(key, result.grasps)) == sorted(map(key, plain.grasps))
    scores = [g.score for g in result.grasps]
    assert scores == sorted(scores, reverse=True)
    for g in result.grasps:
        assert g.score == pytest.approx(g.graspability * (1 - g.entanglement), rel=1e-5)
    # the re-ranking is real on this pile: some grasp moves away from its graspability rank
    assert [key(g) for g in result.grasps] != [key(g) for g in plain.grasps]


def test_unknown_search_is_refused():
    with pytest.raises(ValueError, match="search"):
        dataclasses.replace(PlannerConfig().select, search="everywhere")
