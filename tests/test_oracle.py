"""The lift oracle on fixtures with a known answer, and the tangle measurement."""

import numpy as np

from twin.sim.fixtures import interlocked_c_pair, isolated_part
from twin.sim.oracle import LINKED, pair_linking, part_centrelines, weld_lift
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


def test_the_linking_of_true_centrelines_tells_hooked_parts_from_parts_apart():
    world = TwinWorld(["c", "c", "u_hook"])
    interlocked_c_pair(world, 0, 1)  # part 2 parked 0.3 m away
    link = pair_linking(world)
    assert link[0, 1] >= LINKED and link[1, 0] == link[0, 1]
    assert link[0, 2] < 0.01 and link[1, 2] < 0.01 and link[2, 2] == 0
    lines = part_centrelines(world)
    assert [len(c) for c in lines] == [17, 17, 17]
    # the world-frame polyline is the shape file's, moved rigidly
    shape = world.cell.part_shapes[2].centreline
    assert np.allclose(np.linalg.norm(np.diff(lines[2], axis=0), axis=1),
                       np.linalg.norm(np.diff(shape, axis=0), axis=1))
