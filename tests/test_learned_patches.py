"""Learned ranker, pure parts: grasp patches, the pile split and ROC-AUC (no torch, no MuJoCo)."""

import itertools
import math

import numpy as np
import pytest

from planner.grasp import synthetic as syn
from planner.grasp.patches import PatchSpec, grasp_features, grasp_patch, grasp_patches
from planner.grasp.plan import plan
from planner.types import DepthFrame, Intrinsics
from twin.learn.dataset import DatasetError
from twin.learn.ranker import model_view
from twin.learn.train import roc_auc, split_piles

PX_PER_MM = 1.134  # twin camera at 1.0 m


def frame_of(heights):
    f = PX_PER_MM * 1000.0
    intr = Intrinsics(fx=f, fy=f, cx=(heights.shape[1] - 1) / 2, cy=(heights.shape[0] - 1) / 2,
                      width=heights.shape[1], height=heights.shape[0])
    return DepthFrame(depth=(1.0 - heights).astype(np.float32), intrinsics=intr)


def lone_wire(shape=(260, 300)):
    wire = syn.Wire(np.linspace((60, 130), (200, 130), 100), 7.0, 7.0)  # along u, 7 mm thick
    return syn.render_heights([wire], shape, PX_PER_MM)


def test_patch_puts_the_closing_direction_along_columns_relative_to_the_fingertips():
    result = plan(frame_of(lone_wire()), "graspability")
    g = result.grasps[0]
    assert g.angle_deg == pytest.approx(90.0)  # closing across the wire
    spec = PatchSpec()
    patch = grasp_patch(result.working, g.u, g.v, g.angle, g.height, spec)
    assert patch.shape == (64, 64) and patch.dtype == np.float32
    assert np.allclose(patch[:, :8], -g.height, atol=1e-6)  # bare floor, below the fingertips
    cols = np.flatnonzero(patch.max(axis=0) > 0.003)  # the 7 mm wire crosses the closing axis
    assert cols.min() >= 26 and cols.max() <= 37  # ... in the middle, ~5 px wide
    assert patch.max() == pytest.approx(0.007 - g.height, abs=3e-4)
    rows = np.flatnonzero(patch.max(axis=1) > 0.003)
    assert rows.size > 40  # and runs along the finger length
    batch = grasp_patches(result.working, result.grasps, spec)
    assert batch.shape == (len(result.grasps), 64, 64) and np.array_equal(batch[0], patch)
    assert grasp_features(result.grasps).shape == (len(result.grasps), 2)


def test_rotating_the_image_rotates_nothing_in_the_patch():
    heights = lone_wire((280, 280))
    u, v, angle, tip = 130.0, 147.0, math.pi / 2, 0.002
    a = plan(frame_of(heights), "graspability").working
    b = plan(frame_of(np.rot90(heights).copy()), "graspability").working  # 90 deg CCW
    pa = grasp_patch(a, u, v, angle, tip, PatchSpec())
    # np.rot90: input pixel (u, v) -> (v, W - 1 - u); directions turn by -90 deg
    pb = grasp_patch(b, v, heights.shape[1] - 1 - u, angle - math.pi / 2, tip, PatchSpec())
    assert np.abs(pa - pb).max() < 1e-4  # the 180 deg turned patch would differ by 3 mm


def test_patch_spec_checks_its_values_and_schema():
    with pytest.raises(ValueError, match="even"):
        PatchSpec(size_px=63)
    d = PatchSpec(size_px=32).as_dict()
    assert PatchSpec.from_dict(d) == PatchSpec(size_px=32)
    with pytest.raises(ValueError, match="schema"):
        PatchSpec.from_dict({**d, "schema": 99})


def test_roc_auc_matches_the_pairwise_definition_with_ties():
    rng = np.random.default_rng(3)
    y = rng.integers(0, 2, 40)
    s = rng.integers(0, 5, 40).astype(float)  # many ties
    both = list(zip(s, y, strict=True))
    pairs = [(1.0 if sp > sn else 0.5 if sp == sn else 0.0)
             for (sp, yp), (sn, yn) in itertools.product(both, both) if yp and not yn]
    assert roc_auc(y, s) == pytest.approx(np.mean(pairs))
    assert roc_auc([0, 0, 1, 1], [0.1, 0.2, 0.3, 0.4]) == 1.0
    assert roc_auc([1, 1, 0, 0], [0.1, 0.2, 0.3, 0.4]) == 0.0
    assert roc_auc([1, 1], [0.1, 0.2]) is None


def test_validation_split_holds_out_whole_piles_of_every_kind():
    seeds = np.repeat(np.arange(10000, 10012), 7)  # 12 piles, kinds c, s, mixed in turn
    train, val = split_piles(seeds, 0.25)
    assert val == [10003, 10007, 10011] and not set(train) & set(val)
    assert sorted(train + val) == list(range(10000, 10012))
    assert {(s - 10000) % 3 for s in val} == {0, 1, 2}
    assert split_piles([5, 5, 5], 0.25) == ([5], [])
    assert split_piles([1, 2], 0.25) == ([1], [2])


def test_the_central_crop_of_a_wider_stored_patch_is_the_rankers_own_view():
    result = plan(frame_of(lone_wire()), "graspability")
    wide = grasp_patches(result.working, result.grasps, PatchSpec(size_px=128))
    own = grasp_patches(result.working, result.grasps, PatchSpec())
    view = model_view(wide, PatchSpec(size_px=128))
    assert view.shape == own.shape and np.abs(view - own).max() < 1e-6
    assert np.array_equal(model_view(own, PatchSpec()), own)  # its own size: as it is
    with pytest.raises(DatasetError, match="at least 64 px"):
        model_view(own[:, :32, :32], PatchSpec(size_px=32))
    with pytest.raises(DatasetError, match="mm/px"):
        model_view(wide, PatchSpec(size_px=128, pitch=0.003))
