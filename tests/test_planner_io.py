"""Depth file formats: round trips, sidecars, rejects."""

import json

import cv2
import numpy as np
import pytest

from planner import io
from planner.errors import InvalidDepthError
from planner.grasp.depth import check_extrinsics
from planner.grasp.plan import plan
from planner.types import DepthFrame, Intrinsics


def depth_image(shape=(120, 160), noise=1e-4):
    rng = np.random.default_rng(0)
    heights = np.zeros(shape, np.float32)
    heights[30:60, 40:120] = 0.007
    heights[70:90, 20:60] = 0.0203
    depth = (1.0 - heights + rng.normal(0, noise, shape)).astype(np.float32)
    depth[5:9, 5:9] = 0.0  # invalid
    return depth


def test_npy_round_trip_with_sidecar(tmp_path):
    depth = depth_image()
    intr = Intrinsics(fx=1134.0, fy=1135.0, cx=79.5, cy=59.0, width=160, height=120)
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.1, 1.9]
    frame = DepthFrame(depth=depth, intrinsics=intr, world_T_cam=pose, roi=(10, 10, 150, 110))
    path = tmp_path / "pile.npy"
    io.save_depth_npy(path, frame)
    side = json.loads(io.sidecar_path(path).read_text())
    assert {"fx", "fy", "cx", "cy", "roi", "world_T_cam"} <= side.keys()
    loaded = io.load_depth(path)
    assert loaded.kind == "npy" and not loaded.relative_height
    assert np.array_equal(loaded.frame.depth, depth)
    assert loaded.frame.intrinsics == intr
    assert loaded.frame.roi == (10, 10, 150, 110)
    assert np.allclose(loaded.frame.world_T_cam, pose)


def test_npy_without_sidecar_and_with_a_channel_axis(tmp_path):
    path = tmp_path / "d.npy"
    np.save(path, depth_image()[..., None].astype(np.float64))
    loaded = io.load_depth(path)
    assert loaded.frame.intrinsics is None and loaded.frame.depth.shape == (120, 160)
    assert loaded.frame.depth.dtype == np.float32


def test_png16_millimetre_round_trip(tmp_path):
    depth = depth_image()
    path = tmp_path / "d.png"
    io.save_depth_png16(path, depth)
    assert cv2.imread(str(path), cv2.IMREAD_UNCHANGED).dtype == np.uint16
    loaded = io.load_depth(path)
    assert loaded.kind == "png16"
    valid = depth > 0
    assert np.all(loaded.frame.depth[~valid] == 0)
    assert np.max(np.abs(loaded.frame.depth[valid] - depth[valid])) <= 0.0005 + 1e-6


def test_png8_with_height_range(tmp_path):
    depth = depth_image(noise=0.0)
    path = tmp_path / "g.png"
    io.save_depth_png8(path, depth, height_range_mm=51.0, standoff=1.0)
    loaded = io.load_depth(path, height_range_mm=51.0, standoff=1.0)
    assert loaded.kind == "png8" and not loaded.relative_height
    valid = depth > 0
    err = np.abs(loaded.frame.depth - depth)[valid]
    assert err.max() <= 51.0 / 255 / 2 / 1000 + 1e-6  # half a grey level
    grey = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert grey[80, 40] > grey[40, 80] > grey[100, 150]  # brighter = closer


def test_png8_without_height_range_is_relative(tmp_path, caplog):
    grey = np.zeros((100, 100), np.uint8)
    grey[40:60, 20:80] = 14
    path = tmp_path / "g.png"
    cv2.imwrite(str(path), np.dstack([grey] * 3))  # grey stored as RGB is accepted
    with caplog.at_level("WARNING"):
        loaded = io.load_depth(path)
    assert loaded.relative_height and "relative" in caplog.text
    height = 1.0 - loaded.frame.depth
    assert height[50, 50] == pytest.approx(14 * io.RELATIVE_MM_PER_LEVEL / 1000, abs=1e-6)
    assert height[0, 0] == pytest.approx(0.0, abs=1e-6)


def test_loaded_frames_plan(tmp_path):
    depth = depth_image()
    io.save_depth_png16(tmp_path / "d.png", depth)
    result = plan(io.load_depth(tmp_path / "d.png").frame, "graspability")
    assert result.grasps and result.working.intrinsics_assumed


def test_rejects(tmp_path):
    with pytest.raises(FileNotFoundError):
        io.load_depth(tmp_path / "missing.npy")
    colour = np.zeros((20, 20, 3), np.uint8)
    colour[..., 2] = 255
    cv2.imwrite(str(tmp_path / "c.png"), colour)
    with pytest.raises(InvalidDepthError, match="colour"):
        io.load_depth(tmp_path / "c.png")
    (tmp_path / "x.tiff").write_bytes(b"abc")
    with pytest.raises(InvalidDepthError, match="suffix"):
        io.load_depth(tmp_path / "x.tiff")
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(InvalidDepthError):
        io.load_depth(tmp_path / "bad.png")
    np.save(tmp_path / "i.npy", np.ones((10, 10), np.uint16))
    with pytest.raises(InvalidDepthError, match="float"):
        io.load_depth(tmp_path / "i.npy")
    np.save(tmp_path / "s.npy", np.ones((10, 10), np.float32))
    (tmp_path / "s.json").write_text(json.dumps({"fx": 1.0, "fy": 1.0}))
    with pytest.raises(InvalidDepthError, match="sidecar"):
        io.load_depth(tmp_path / "s.npy")
    (tmp_path / "s.json").write_text("{nope")
    with pytest.raises(InvalidDepthError, match="sidecar"):
        io.load_depth(tmp_path / "s.npy")


def test_depth_files_expands_folders(tmp_path):
    for name in ("b.npy", "a.png", "notes.txt", "c.json"):
        (tmp_path / name).write_bytes(b"")
    other = tmp_path / "z.npy"
    assert io.depth_files([tmp_path, other]) == [tmp_path / "a.png", tmp_path / "b.npy", other]


def test_a_sidecar_of_another_size_is_refused(tmp_path):
    """Issue 23.15: width/height in the sidecar that disagree with the image are an error."""
    path = tmp_path / "pile.npy"
    np.save(path, depth_image())
    meta = {"fx": 100.0, "fy": 100.0, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120}
    io.sidecar_path(path).write_text(json.dumps(meta))
    assert io.load_depth(path).frame.intrinsics.width == 160  # agreeing: read
    for key, value in (("width", 640), ("height", 480)):
        io.sidecar_path(path).write_text(json.dumps({**meta, key: value}))
        with pytest.raises(InvalidDepthError, match=f"says {key} {value} but the image is "
                                                    "160x120"):
            io.load_depth(path)


def test_a_nan_in_the_camera_pose_is_named_as_such(tmp_path):
    """Issue 23.15: before, a NaN in world_T_cam read "got shape (4, 4)"."""
    path = tmp_path / "pile.npy"
    np.save(path, depth_image())
    pose = np.eye(4).tolist()
    pose[1][3] = float("nan")
    io.sidecar_path(path).write_text(json.dumps({"fx": 100.0, "fy": 100.0, "cx": 79.5,
                                                 "cy": 59.5, "world_T_cam": pose}))
    with pytest.raises(InvalidDepthError, match=r"non-finite entries at \[1\]\[3\]") as err:
        check_extrinsics(io.load_depth(path).frame.world_T_cam)
    assert "shape" not in str(err.value)
