"""The lift oracle on fixtures with a known answer, and the tangle measurement."""

from twin.sim.fixtures import interlocked_c_pair, isolated_part
from twin.sim.oracle import weld_lift
from twin.sim.pile import settle
from twin.sim.tangle import measure_tangle
from twin.sim.world import TwinWorld


def test_lifting_one_of_an_interlocked_pair_lifts_two():
    world = TwinWorld(["c", "c", "s"])
    interlocked_c_pair(world, 0, 1)
    report = weld_lift(world, 0)
    assert report.lifted == (0, 1)
    assert abs(report.rise[2]) < 1e-3  # the parked part did not move


def test_lifting_an_isolated_part_lifts_one():
    world = TwinWorld(["s", "c"])
    isolated_part(world, 0)
    settle(world, 0.3)
    report = weld_lift(world, 0)
    assert report.lifted == (0,)
    assert abs(report.rise[0] - 0.15) < 0.005


def test_tangle_measurement_counts_lifts_and_drags():
    stats = measure_tangle("s", seeds=range(2), top_k=2, count=6, settle_time=1.0)
    assert stats.lifts == 4
    assert 0 <= stats.dragged <= stats.lifts
    assert stats.extra_parts >= stats.dragged
    assert stats.lost == 0
