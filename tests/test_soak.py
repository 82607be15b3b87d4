"""A few cycles of the soak benchmark (benchmarks/soak.py): clean physics, recordings verify."""

import json

import pytest
from benchmark_module import load_benchmark

pytestmark = [pytest.mark.slow, pytest.mark.render]


def test_soak_few_cycles_are_clean_and_recordings_verify(tmp_path):
    soak = load_benchmark("soak")
    # 3 C parts so the bin empties and is repoured. The unverified graspability cycle: parts
    # can bounce out of the output tray (an open finding of the 1,000-cycle soak), and this
    # pile is one where none does, so a new escape is a regression
    fig = soak.run_soak(6, tmp_path / "soak", parts="c", count=3, seed=1, method="graspability",
                        verify=False, verify_every=2, progress=False)
    saved = json.loads((tmp_path / "soak" / "soak.json").read_text())
    assert saved["cycles_run"] == fig.cycles_run == 6
    assert fig.nan_cycles == [] and fig.mujoco_warnings == {}
    assert fig.escaped_parts == 0
    assert fig.recordings_checked >= 3 and fig.recordings_verified == fig.recordings_checked
    assert fig.cycle_s_max >= fig.cycle_s_median > 0
    # throughput in robot time: every cycle's robot time over the single-part cycles
    assert fig.singles == fig.outcomes.get("success", 0) + fig.outcomes.get(
        "success_after_retry", 0) > 0
    assert fig.robot_s_per_single == pytest.approx(fig.robot_s / fig.singles, abs=0.01)
    assert fig.parts_per_hour == pytest.approx(3600 / fig.robot_s_per_single, abs=0.1)
    assert fig.tries >= fig.singles
    assert fig.singles_without_camera == fig.singles  # unverified: no camera verdict
    assert fig.piles >= 2, fig.outcomes  # the bin emptied and was repoured
    assert fig.clean and saved["clean"]
    assert sorted(p.name for p in (tmp_path / "soak").glob("*.rrd")) == []  # checked, removed


def test_a_trail_tells_each_step_and_where_the_parts_out_of_place_lie(tmp_path):
    """The soak's ``--trails``: a cycle's steps, with the parts out of place after each phase
    (here a C-ring put on the floor), as one block of text."""
    import numpy as np

    from drivers.base import ExecutionReport, GripperState
    from twin.cell.recovery import Recovery
    from twin.sim.world import TwinWorld

    soak = load_benchmark("soak")
    world = TwinWorld(["c"])
    world.set_part_pose(0, [0.10, 0.30, 0.01], [1.0, 0.0, 0.0, 0.0])
    trail = soak.Trail(world, "larm")
    trail.on_cycle_start(7)
    trail.on_event("wrist load 25.0 g: one, surely")
    trail.on_recovery(Recovery("deliver", "the wrist weighed surely one part: to the tray"))
    trail.on_gripper("larm", "close", GripperState("larm", "close", 0.0031, True, 0.3))
    zero = np.zeros((1, 15))
    trail.on_executed("lift", {}, ExecutionReport(("larm",), np.zeros(1), zero, zero, 1.5, 1.5,
                                                  0.0, False))
    text = trail.text(7, "success", {0})
    lines = text.splitlines()
    assert lines[0] == "cycle 7: success, escaped [0]"
    assert "gripper close 3.1 mm" in lines[3] and "recovery deliver" in lines[2]
    assert lines[4].startswith("  lift 1.50 s") and "out of place {0: [0.1, 0.3," in lines[4]
    trail.on_cycle_start(8)
    assert trail.text(8, "fault (x)", set()).splitlines() == ["cycle 8: fault (x), escaped []"]


def test_soak_settings_are_cycle_config_fields_in_json():
    soak = load_benchmark("soak")
    assert soak.settings(["tray_release_lowest=0.06", "tray_release_low_gap=null"]) == {
        "tray_release_lowest": 0.06, "tray_release_low_gap": None}
    for bad in (["tray_release_lowest"], ["no_such_field=1"], ["tray_release_lowest=0,06"],
                ["staging.no_such_field=1"], ["load_transfer_speed=0.8"]):
        with pytest.raises(ValueError):
            soak.settings(bad)
    changes = soak.settings(["staging.load_transfer_speed=0.8", "release_rise=0.02"])
    cfg = soak.with_settings(soak.CycleConfig(), changes)
    assert cfg.staging.load_transfer_speed == 0.8 and cfg.release_rise == 0.02
    assert cfg.staging.load_max_gap == soak.CycleConfig().staging.load_max_gap


def test_a_soak_with_settings_runs_them_and_records_them(tmp_path):
    soak = load_benchmark("soak")
    fig = soak.run_soak(2, tmp_path / "soak", parts="c", count=3, seed=1, method="graspability",
                        verify=False, verify_every=2, progress=False,
                        cycle_settings={"tray_release_height": 0.09})
    saved = json.loads((tmp_path / "soak" / "soak.json").read_text())
    assert saved["settings"] == fig.settings == {"tray_release_height": 0.09}
    assert fig.cycles_run == 2
