"""The cycle time breakdown (benchmarks/cycle_breakdown.py): its spans add up to the cycle's."""

import pytest
from benchmark_module import load_benchmark

pytestmark = [pytest.mark.slow, pytest.mark.render]
MOTION = ("approach", "descend", "lift", "transfer", "return", "settle")


def test_an_unverified_cycle_splits_into_phases_that_add_up():
    bd = load_benchmark("cycle_breakdown")
    (rec,) = bd.run_series(80010, "graspability", verify=False, cycles=1, noise=False,
                           jitter=True)
    assert rec.outcome != "fault" and rec.physics is not None
    labels = {(s.stage, s.label) for s in rec.spans}
    assert {("bin pick", p) for p in ("approach", "descend", "close", "lift")} <= labels
    # the executed phases and the gripper strokes are exactly the robot time the cycle reports
    motion = sum(s.sim_s for s in rec.spans if s.label in MOTION)
    strokes = sum(s.sim_s for s in rec.spans if s.label in ("open", "close", "release"))
    assert motion + strokes == pytest.approx(rec.reported_sim_s, abs=1e-6)
    assert strokes > 0.1
    assert all(s.sim_s == 0.0 for s in rec.spans if s.stage == "observe")  # camera: no robot
    assert all(s.wall_s >= 0 and s.cpu_s >= 0 for s in rec.spans)
    (gap,) = rec.gaps
    assert gap.stage == "bin pick" and gap.lift_start is not None and gap.joint
    table = bd.breakdown_table([rec])
    assert "| bin pick | descend | larm |" in table and "**" in table
    assert "bin pick" in bd.gap_table([rec])
