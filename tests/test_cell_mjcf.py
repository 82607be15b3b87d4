"""The twin is built from the cell layout: default = cell.xml bit for bit, a moved cell moves."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from planner.layout import CellLayout, Container, cell_layout_from_dict, default_cell_layout
from twin.cell.run_config import PickRunConfig
from twin.cell.sim_run import run_sim
from twin.sim.camera import SimDepthCamera
from twin.sim.cell_mjcf import BIN_WALLS, STAGING_SITE, TRAY_BODY, apply_layout
from twin.sim.collision import CellCollisionChecker
from twin.sim.fixtures import isolated_part
from twin.sim.paths import CELL_XML
from twin.sim.pile import PileConfig, lost_parts, new_pile
from twin.sim.scene import build_cell
from twin.sim.world import TwinWorld


def _model_bytes(model: mujoco.MjModel) -> bytes:
    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def _compile(arena: mjcf.RootElement) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())


def shifted_layout() -> CellLayout:
    """The default cell with the bin 5 cm further from the robot and the table 2 cm higher."""
    data = default_cell_layout().to_dict()
    data["bin"]["center_xy_m"][0] += 0.05
    data["table"]["top_z_m"] += 0.02
    data["camera"]["position_m"][0] += 0.05  # the camera stays over the bin
    return cell_layout_from_dict(data, source="shifted")


def test_default_layout_rebuilds_cell_xml_bit_for_bit():
    """Every number the layout rewrites equals cell.xml's: the compiled models are identical."""
    plain = mjcf.from_path(str(CELL_XML))
    laid = mjcf.from_path(str(CELL_XML))
    apply_layout(laid, default_cell_layout())
    assert _model_bytes(_compile(laid)) == _model_bytes(_compile(plain))


def test_the_shifted_layout_changes_the_compiled_cell():
    """The test above can fail: another layout compiles to another model."""
    laid = mjcf.from_path(str(CELL_XML))
    apply_layout(laid, shifted_layout())
    assert _model_bytes(_compile(laid)) != _model_bytes(_compile(mjcf.from_path(str(CELL_XML))))


def _boxes(model: mujoco.MjModel, data: mujoco.MjData, names: list[str]) -> np.ndarray:
    """(n, 2, 3) world lower and upper corners of axis-aligned box geoms."""
    out = []
    for n in names:
        g = model.geom(n)
        assert g.type[0] == mujoco.mjtGeom.mjGEOM_BOX
        assert np.allclose(data.geom_xmat[g.id].reshape(3, 3), np.eye(3))
        c, h = data.geom_xpos[g.id], model.geom_size[g.id]
        out.append([c - h, c + h])
    return np.array(out)


def _assert_container(model, data, box: Container, floor: str, walls: list[str]) -> None:
    (cx, cy), (ix, iy), (ox, oy) = box.center_xy, box.inner_half, box.outer_half
    f = _boxes(model, data, [floor])[0]
    assert np.allclose(f, [[cx - ox, cy - oy, box.base_z], [cx + ox, cy + oy, box.floor_z]])
    w = _boxes(model, data, walls)  # +x, -x, +y, -y
    assert np.allclose(w[:, 0, 2], box.base_z) and np.allclose(w[:, 1, 2], box.rim_z)
    # inner faces bound the interior, outer faces the footprint
    assert np.allclose([w[0, 0, 0], w[1, 1, 0], w[2, 0, 1], w[3, 1, 1]],
                       [cx + ix, cx - ix, cy + iy, cy - iy])
    assert np.allclose([w[0, 1, 0], w[1, 0, 0], w[2, 1, 1], w[3, 0, 1]],
                       [cx + ox, cx - ox, cy + oy, cy - oy])
    body = model.body(floor.removesuffix("_floor"))
    assert np.allclose(data.xpos[body.id], [cx, cy, box.base_z])


@pytest.mark.parametrize("which", ["default", "shifted"])
def test_bodies_sit_where_the_layout_says(which):
    layout = default_cell_layout() if which == "default" else shifted_layout()
    cell = build_cell([], layout)
    m, d = cell.model, mujoco.MjData(cell.model)
    mujoco.mj_forward(m, d)
    t = layout.table
    top = _boxes(m, d, ["table_top"])[0]
    hx, hy = t.size_xy[0] / 2, t.size_xy[1] / 2
    assert np.allclose(top, [[t.center_xy[0] - hx, t.center_xy[1] - hy, t.top_z - t.thickness],
                             [t.center_xy[0] + hx, t.center_xy[1] + hy, t.top_z]])
    legs = _boxes(m, d, [f"table_leg{i}" for i in range(4)])
    assert np.allclose(legs[:, 0, 2], 0.0) and np.allclose(legs[:, 1, 2], t.top_z - t.thickness)
    assert np.all((legs[:, 0, :2] >= top[0, :2]) & (legs[:, 1, :2] <= top[1, :2]))
    _assert_container(m, d, layout.bin, "bin_floor", list(BIN_WALLS))
    for arm, body in TRAY_BODY.items():
        _assert_container(m, d, layout.trays[arm], f"{body}_floor",
                          [f"{body}_wall{i}" for i in range(4)])
        assert np.allclose(d.site_xpos[m.site(f"{body}_center").id],
                           [*layout.trays[arm].center_xy, layout.trays[arm].floor_z])
        spot = layout.staging[arm]
        site = m.site(STAGING_SITE[arm])
        assert np.allclose(d.site_xpos[site.id][:2], spot.watched_center_xy)
        assert np.allclose(m.site_size[site.id][:2], spot.watched_half)
    assert np.allclose(d.site_xpos[m.site("bin_floor_center").id],
                       [*layout.bin.center_xy, layout.bin.floor_z])
    assert np.allclose(d.cam_xpos[m.camera("topdown").id], layout.camera_position)
    if which == "shifted":
        assert layout.bin.center_xy == pytest.approx((0.58, 0.06))
        assert layout.bin.floor_z == pytest.approx(0.939) and layout.bin.rim_z == 1.059


@pytest.mark.render
def test_the_camera_sees_the_shifted_bin_floor():
    """Depth at the shifted bin's centre reads its floor; the bin ROI follows the bin."""
    layout = shifted_layout()
    world = TwinWorld([], layout=layout)
    default_cam = SimDepthCamera(TwinWorld([]))
    cam = SimDepthCamera(world)
    try:
        frame = cam.capture()
        centre = frame.intrinsics.cx, frame.intrinsics.cy
        depth = frame.depth[round(centre[1]), round(centre[0])]
        assert depth == pytest.approx(layout.camera_position[2] - layout.bin.floor_z, abs=1e-3)
        # the ROI stays centred under the camera and grows as the rim comes 2 cm closer
        (u0, v0, u1, v1), (a0, b0, a1, b1) = cam.bin_roi(), default_cam.bin_roi()
        assert abs((u0 + u1 - 1) / 2 - centre[0]) < 1.5 and abs((v0 + v1 - 1) / 2 - centre[1]) < 1.5
        zoom = (1.919 - 1.039) / (layout.camera_position[2] - layout.bin.rim_z)
        assert (u1 - u0, v1 - v0) == pytest.approx(((a1 - a0) * zoom, (b1 - b0) * zoom), abs=2)
    finally:
        cam.close()
        default_cam.close()


@pytest.mark.slow
def test_a_pile_pours_into_the_shifted_bin():
    layout = shifted_layout()
    world, report = new_pile(PileConfig(kind="mixed", count=4, seed=5, settle_time=1.0), layout)
    assert world.layout == layout and report.lost == () and lost_parts(world) == ()
    pos = world.part_positions()
    assert np.all(np.abs(pos[:, 0] - 0.58) < layout.bin.inner_half[0])
    assert np.all(pos[:, 2] > layout.bin.floor_z)
    isolated_part(world, 0)
    assert world.parts_in_bin()[0]
    assert np.allclose(world.part_positions()[0, :2], layout.bin.center_xy)


def test_a_buffer_bin_is_generated_and_checked_for_collisions():
    data = default_cell_layout().to_dict()
    data["buffer"] = {"center_xy_m": [0.77, -0.33], "inner_size_xy_m": [0.12, 0.10],
                      "wall_height_m": 0.06, "wall_thickness_m": 0.005,
                      "floor_thickness_m": 0.008}
    layout = cell_layout_from_dict(data)
    world = TwinWorld([], layout=layout)
    mujoco.mj_forward(world.model, world.data)
    _assert_container(world.model, world.data, layout.buffer, "buffer_floor",
                      [f"buffer_wall{i}" for i in range(4)])
    checker = CellCollisionChecker(world)
    buffer_geoms = world.model.body("buffer").geomnum[0]
    assert buffer_geoms == 5
    assert checker._cell_geom[world.model.geom("buffer_wall0").id]
    plain = TwinWorld([]).model  # the default cell has no buffer
    assert "buffer" not in [plain.body(i).name for i in range(plain.nbody)]


def test_a_world_refuses_a_cell_of_another_layout():
    cell = build_cell([])
    with pytest.raises(ValueError, match="another layout"):
        TwinWorld([], cell=cell, layout=shifted_layout())
    assert TwinWorld([], cell=cell, layout=dataclasses.replace(default_cell_layout())).layout \
        == default_cell_layout()


@pytest.mark.slow
@pytest.mark.render
def test_a_verified_pick_cycle_runs_on_the_shifted_cell(tmp_path):
    """The whole verified cycle (bin pick, lay-down, camera check, re-pick into the tray) on a
    cell whose bin moved 5 cm and whose table rose 2 cm: every pose and check follows."""
    layout = shifted_layout()
    # the camera path itself (the load check would deliver a lone C-ring without a lay-down)
    cfg = PickRunConfig(cycles=1, count=3, seed=5, logs=tmp_path, verify=True, layout=layout,
                        load_check=False)
    report = run_sim(cfg)
    assert report.summary is not None and report.run_dir is not None
    (first,) = report.summary.results
    # the camera counted one part on the moved staging spot and it went into the moved tray
    assert (first.outcome, first.verdict) == ("success", "one"), (first.outcome, first.reason)
    summary = json.loads((report.run_dir / "summary.json").read_text())
    assert summary["cell"]["bin"]["center_xy_m"][0] == pytest.approx(layout.bin.center_xy[0])
    assert summary["cell"]["table"]["top_z_m"] == pytest.approx(layout.table.top_z)
