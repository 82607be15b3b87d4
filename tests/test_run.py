"""The run loop's stop rules."""

import pytest

from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full
from twin.cell.run import move_to, run_picks
from twin.cell.twin_wiring import OracleJudge
from twin.sim.world import TwinWorld

pytestmark = pytest.mark.slow


def test_empty_bin_ends_the_run_at_once_without_motion():
    from twin.sim.driver import SimDriver

    world = TwinWorld(["s"])  # the only part is parked outside the cell
    with SimDriver(world) as drv:
        move_to(drv, observe_pose_full())
        q = world.robot_q()
        cycle = PickCycle(drv, OracleJudge(world), CycleConfig(), observe_pose("larm"),
                          drop_pose("larm"))
        summary = run_picks(cycle, max_cycles=5)
    assert [r.outcome for r in summary.results] == ["no_grasp"]
    assert summary.results[0].reason == "bin_empty"
    assert summary.stop_reason == "bin empty"
    assert (world.robot_q() == q).all()
