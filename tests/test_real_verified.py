"""The real-cell path with the camera check, on the loopback robot PC, with scripted frames.

The loopback robot has no parts, so the camera replays frames rendered in the twin for what
the cell would see: the pile, then two parts on the staging spot (a multi-pick), the spot
cleared, one part on it, the spot cleared again. The run must count the multi-pick, put it
back, and deliver only the single part.
"""

import json

import numpy as np
import pytest

from drivers.loopback.server import LoopbackRosbridge
from planner.layout import default_cell_layout
from planner.nextage import JOINT_BY_NAME
from twin.cell.poses import observe_pose_full
from twin.cli.main import main
from twin.cli.pile import save_depth_frame
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.pile import PileConfig, new_pile, settle

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("loopback_timeouts")]


@pytest.fixture(scope="module")
def scripted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scripted")
    world, _ = new_pile(PileConfig(kind="mixed", count=6, seed=3))
    world.set_robot_pose(observe_pose_full())
    x, y = default_cell_layout().staging["larm"].place_xy
    frames = []
    with SimDepthCamera(world, CameraConfig()) as cam:
        pile = cam.capture()
        world.set_part_pose(0, [x - 0.03, y, 0.925], [1, 0, 0, 0])
        world.set_part_pose(1, [x + 0.04, y - 0.01, 0.925], [1, 0, 0, 0])
        settle(world, 0.5)
        two = cam.capture()
        world.park_part(1)
        settle(world, 0.2)
        one = cam.capture()
    frames = [pile, two, pile, one, pile]
    for i, f in enumerate(frames):
        save_depth_frame(f, folder / f"frame_{i:04d}")
    return folder


def test_a_multi_pick_is_counted_put_back_and_only_one_part_delivered(scripted, tmp_path):
    with LoopbackRosbridge(time_scale=20.0) as server:
        rc = main(["pick", "--driver", "nextage", "--host", "127.0.0.1", "--port",
                   str(server.port), "--camera-dir", str(scripted), "--logs", str(tmp_path),
                   "--gripper-settle", "0.02", "--state-max-age", "2.0",
                   "--i-understand-this-moves-a-real-robot",
                   "--cycles", "1"])
        goals = list(server.goals)
        dio = list(server.dio)
    assert rc == 0
    (run,) = tmp_path.iterdir()
    (cycle,) = json.loads((run / "summary.json").read_text())["cycles"]
    assert cycle["outcome"] == "success_after_retry", cycle
    assert cycle["tries"] == 2 and cycle["verdict"] == "one" and cycle["delivered"] is None
    # lay-down, clear back into the bin, lay-down, re-pick: four closings of the left hand
    closes = sum(1 for cmd in dio if cmd == ([0, 0, 0x40, 0], [0, 0, 0xC0, 0]))
    assert closes == 4, dio
    for goal in goals:  # every motion within the reduced real-robot speed
        vmax = np.array([JOINT_BY_NAME[n].velocity for n in goal["names"]]) * 0.25
        assert np.all(np.array(goal["max_velocity"]) <= vmax * (1 + 1e-6) + 1e-9), goal["id"]


@pytest.mark.parametrize(("grams", "outcome", "closes", "clump_shakes", "shakes"), [
    (50.0, "success_after_retry", 4, 1, 0),  # "one" but not surely (two C weigh as much): camera
    (110.0, "returned_to_bin", 3, 0, 0),  # "several" at every lift: dropped back, nothing laid
    # with --clump-shakes 1: shaken over the bin once, still several, dropped back
    (110.0, "returned_to_bin", 3, 1, 3)])
def test_the_wrist_load_check_runs_on_the_real_driver(scripted, tmp_path, grams, outcome,
                                                      closes, clump_shakes, shakes):
    with LoopbackRosbridge(time_scale=20.0, wrench_topics={"larm": "/lhsensor"}) as server:
        server.payload["larm"] = grams / 1e3
        rc = main(["pick", "--driver", "nextage", "--host", "127.0.0.1", "--port",
                   str(server.port), "--camera-dir", str(scripted), "--logs", str(tmp_path),
                   "--gripper-settle", "0.02", "--state-max-age", "2.0",
                   "--wrench-topic", "larm=/lhsensor", "--clump-shakes", str(clump_shakes),
                   "--i-understand-this-moves-a-real-robot", "--cycles", "1"])
        dio = list(server.dio)
        goals = list(server.goals)
    assert rc == 0
    (run,) = tmp_path.iterdir()
    (cycle,) = json.loads((run / "summary.json").read_text())["cycles"]
    assert cycle["outcome"] == outcome, cycle
    assert sum(1 for cmd in dio if cmd == ([0, 0, 0x40, 0], [0, 0, 0xC0, 0])) == closes, dio
    # a shake is the one arm goal that ends where it began, turning the wrist roll only
    shaken = [g for g in goals if g["group"] == "larm"
              and np.allclose(g["final"], g["q_start"], atol=1e-4)]
    assert len(shaken) == shakes, [g["id"] for g in goals]
    for g in shaken:
        assert g["names"][-1] == "LARM_JOINT5" and g["duration"] > 0.5
        assert max(g["max_velocity"][:-1]) < 1e-9 < g["max_velocity"][-1], g


@pytest.mark.parametrize(("lever_x", "yaw"), [(0.03, 90), (-0.03, -90), (0.0, None)])
def test_the_lay_down_is_turned_by_the_wrist_torque_on_the_real_driver(
        scripted, tmp_path, caplog, lever_x, yaw):
    """The load's torque says on which side of the fingers the part hangs: each lay-down is
    re-planned with the closing direction across the bin's wall and the body away from it;
    with no torque (a load centred under the sensor) it goes as planned."""
    caplog.set_level("DEBUG", logger="twin.cell.ops")
    with LoopbackRosbridge(time_scale=20.0, wrench_topics={"larm": "/lhsensor"}) as server:
        server.payload["larm"] = 0.050
        server.payload_lever["larm"] = (lever_x, 0.0, 0.15)
        rc = main(["pick", "--driver", "nextage", "--host", "127.0.0.1", "--port",
                   str(server.port), "--camera-dir", str(scripted), "--logs", str(tmp_path),
                   "--gripper-settle", "0.02", "--state-max-age", "2.0",
                   "--wrench-topic", "larm=/lhsensor",
                   "--i-understand-this-moves-a-real-robot", "--cycles", "1"])
    assert rc == 0
    (run,) = tmp_path.iterdir()
    (cycle,) = json.loads((run / "summary.json").read_text())["cycles"]
    assert cycle["outcome"] == "success_after_retry", cycle
    turned = [r.getMessage() for r in caplog.records
              if r.getMessage().startswith("lay-down along the bin's wall:")]
    if yaw is None:
        assert turned == []
    else:  # both lay-downs of the cycle
        assert len(turned) == 2 and all(m.endswith(f"yaw {yaw} deg") for m in turned), turned


@pytest.fixture(scope="module")
def learning_frames(tmp_path_factory):
    """What the camera sees in a run that learns the part masses: three C-rings delivered by
    load (the bin only), three S-hooks laid down, counted and re-picked (the bin, one part
    on the spot, the spot cleared), then one S-hook more (the bin only)."""
    folder = tmp_path_factory.mktemp("learning")
    world, _ = new_pile(PileConfig(kind="mixed", count=6, seed=3))
    world.set_robot_pose(observe_pose_full())
    x, y = default_cell_layout().staging["larm"].place_xy
    with SimDepthCamera(world, CameraConfig()) as cam:
        pile = cam.capture()
        world.set_part_pose(0, [x - 0.03, y, 0.925], [1, 0, 0, 0])
        settle(world, 0.5)
        one = cam.capture()
    frames = [pile] * 3 + [pile, one, pile] * 3 + [pile]
    for i, f in enumerate(frames):
        save_depth_frame(f, folder / f"frame_{i:04d}")
    return folder


def test_the_cell_learns_the_part_masses_on_the_real_driver(learning_frames, tmp_path, caplog):
    """Three C-rings (surely one by their nominal mass) and three S-hooks counted by the
    camera teach the cell this batch's masses; the next S-hook, nominally "one, maybe" (two
    C-rings weigh as much), goes to the tray by its learned mass, without a lay-down."""
    caplog.set_level("DEBUG", logger="twin.cell.ops")
    c_rings, s_hook = [0.0245, 0.0247, 0.0243], 0.0600
    with LoopbackRosbridge(time_scale=20.0, wrench_topics={"larm": "/lhsensor"}) as server:
        # each close in turn: 3 C-ring lifts; 3 S-hook lifts, each with its re-pick; one more
        server.payload_by_close["larm"] = [*c_rings, *[s_hook] * 6, s_hook]
        rc = main(["pick", "--driver", "nextage", "--host", "127.0.0.1", "--port",
                   str(server.port), "--camera-dir", str(learning_frames), "--logs",
                   str(tmp_path), "--gripper-settle", "0.02", "--state-max-age", "2.0",
                   "--wrench-topic", "larm=/lhsensor",
                   "--i-understand-this-moves-a-real-robot", "--cycles", "7"])
        left = list(server.payload_by_close["larm"])
    assert rc == 0 and left == []
    (run,) = tmp_path.iterdir()
    cycles = json.loads((run / "summary.json").read_text())["cycles"]
    assert [c["outcome"] for c in cycles] == ["success"] * 7, cycles
    events = [r.getMessage() for r in caplog.records]
    laid = [e for e in events if e.startswith("staging check (laid)")]
    assert len(laid) == 3, laid  # the first three S-hooks only
    assert "no lay-down" in cycles[-1]["reason"], cycles[-1]
    learned = [e for e in events if "one, surely" in e and "by the learned part masses" in e]
    # the third S-hook's re-pick, then the last S-hook's two readings (lift, high over the bin)
    assert len(learned) == 3, learned
    assert any(e.startswith("learned part masses: kind 0: 24.5") and "kind 1: 60.0" in e
               for e in events), events
