"""The depth camera: metric depth, sensor conventions, back-projection, bad settings."""

import numpy as np
import pytest

from twin.errors import CameraConfigError
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.noise import DepthNoiseConfig
from twin.sim.world import BIN_CENTER_XY, BIN_FLOOR_Z, BIN_INNER_HALF, BIN_RIM_Z, TwinWorld

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def empty_cell():
    world = TwinWorld([])
    cam = SimDepthCamera(world)
    yield world, cam
    cam.close()


def _world_points(frame, mask):
    v, u = np.nonzero(mask)
    pts = frame.intrinsics.backproject(u, v, frame.depth[v, u])
    return pts @ frame.world_T_cam[:3, :3].T + frame.world_T_cam[:3, 3]


def test_frame_is_sensor_like(empty_cell):
    _, cam = empty_cell
    f = cam.capture()
    assert f.depth.dtype == np.float32 and f.depth.shape == (772, 1032)
    assert np.all(np.isfinite(f.depth)) and f.depth.min() >= 0.0
    assert f.depth.max() < 2.5  # far-plane background became 0, not zfar * extent
    assert f.intrinsics.fx == pytest.approx(0.5 * 772 / np.tan(np.deg2rad(37.6) / 2))
    assert f.frame_id == 1 and cam.capture().frame_id == 2


def test_known_box_tops_come_back_at_their_true_height(empty_cell):
    _, cam = empty_cell
    f = cam.capture()
    pts = _world_points(f, f.depth > 0)
    # Bin floor: the box top at z = 0.919 m, inside the inner footprint.
    inner = np.all(np.abs(pts[:, :2] - BIN_CENTER_XY) < BIN_INNER_HALF - 0.03, axis=1)
    assert np.abs(pts[inner, 2] - BIN_FLOOR_Z).max() < 1e-3
    # Bin wall tops at z = 1.039 m: pixels over the 20 mm wall footprint, 4 mm from its edges.
    off = np.abs(pts[:, :2] - BIN_CENTER_XY)
    outer = BIN_INNER_HALF + 0.020
    on_x_wall = (off[:, 0] > BIN_INNER_HALF[0] + 0.004) & (off[:, 0] < outer[0] - 0.004)
    rim = on_x_wall & (off[:, 1] < BIN_INNER_HALF[1])
    assert rim.sum() > 1000
    assert np.abs(pts[rim, 2] - BIN_RIM_Z).max() < 1e-3


def test_camera_is_one_metre_above_the_bin_floor_looking_down(empty_cell):
    _, cam = empty_cell
    t = cam.world_T_cam
    assert t[2, 3] - BIN_FLOOR_Z == pytest.approx(1.0, abs=1e-9)
    assert np.allclose(t[:3, 2], [0, 0, -1])  # optical axis straight down


def test_bin_roi_covers_the_bin_opening(empty_cell):
    _, cam = empty_cell
    u0, v0, u1, v1 = cam.bin_roi()
    assert 0 <= u0 < u1 <= 1032 and 0 <= v0 < v1 <= 772
    # the opening is 0.478 m wide along u at 0.88 m range: ~616 px
    rim_range = cam.world_T_cam[2, 3] - BIN_RIM_Z
    assert (u1 - u0) == pytest.approx(0.478 * cam.intrinsics.fx / rim_range, abs=3)


def test_resolution_over_the_framebuffer_is_refused_with_valid_range(empty_cell):
    world, _ = empty_cell
    with pytest.raises(CameraConfigError, match="valid: 1..2064 x 1..1544"):
        SimDepthCamera(world, CameraConfig(width=4000, height=3000))
    with pytest.raises(CameraConfigError, match="valid: topdown, overview"):
        SimDepthCamera(world, CameraConfig(name="side"))


def test_noise_is_seeded_and_keeps_the_invalid_convention(empty_cell):
    world, _ = empty_cell
    frames = []
    for seed in (1, 1, 2):
        with SimDepthCamera(world, CameraConfig(noise=DepthNoiseConfig(), noise_seed=seed)) as c:
            frames.append(c.capture().depth)
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])
    assert frames[0].min() == 0.0 and np.all(np.isfinite(frames[0]))
