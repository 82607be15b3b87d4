"""A bin lift that weighs more than one part: the wrist shakes over the bin, what falls off falls
back into it, and a hand that then weighs one part goes on as a single
(``VerifiedCycle._shake_clump``, ``RecoveryConfig.clump_shakes``)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from heard import Heard

from drivers.base import GripperState
from twin.cell.ops import Grasped
from twin.cell.recovery import RecoveryConfig
from twin.cell.run_config import PickRunConfig
from twin.cell.twin_wiring import twin_cycle
from twin.cell.verified import VerifiedCycle, attempt_verdict, early_verdict
from twin.sim.driver import SimDriver
from twin.sim.world import TwinWorld

CLUMP = np.load(Path(__file__).parent / "data" / "clump_at_lift_state.npz")


@pytest.mark.parametrize(("shakes", "roll"), [(-1, 0.5), (1, 0.0), (1, 2.0), (1, float("nan"))])
def test_bad_clump_shake_settings_are_refused(shakes, roll):
    with pytest.raises(ValueError, match="clump_shakes"):
        RecoveryConfig(clump_shakes=shakes, clump_roll=roll)


def lifted(world: TwinWorld) -> np.ndarray:
    """Parts hanging from the hand: above the bin's rim less 6 cm (the pile lies lower)."""
    return np.nonzero(world.part_positions()[:, 2] > world.layout.bin.rim_z - 0.06)[0]


def _clump(shakes: int = 1):
    """The twin as a soak left it (``benchmarks/capture_clump.py``): the left hand at the top
    of a bin lift, two or more parts hanging from it; the verified cycle on it, the stroke
    as it closed and lifted (its tare read with the lifted parts taken away), and what the
    observers heard."""
    kinds = [str(k) for k in CLUMP["kinds"]]
    world = TwinWorld(kinds)
    sizes = (world.model.nq, world.model.nv, world.model.nu)
    assert sizes == tuple(int(CLUMP[k]) for k in ("nq", "nv", "nu")), (
        "the model changed since the fixture was captured: rerun benchmarks/capture_clump.py")
    world.restore((CLUMP["state"], np.zeros(len(world.data.warning), dtype=np.int64)))
    drv = SimDriver(world)
    drv.connect()
    heard = Heard()
    ops = twin_cycle(world, drv, "graspability", "larm", verify=True, observers=[heard]).ops
    ops.cfg = dataclasses.replace(ops.cfg, recovery=dataclasses.replace(
        ops.cfg.recovery, clump_shakes=shakes))
    snap = world.snapshot()  # the tare holds the arm still: read, then undone
    for i in lifted(world):
        world.park_part(int(i))
    tare = drv.measure_wrench("larm", 0.25).force
    world.restore(snap)
    closed = GripperState("larm", "close", float(CLUMP["width"]), True, 0.3)
    cycle = VerifiedCycle(ops)
    load = ops.weigh(tare, cycle.clock, closed.width)
    grasped = Grasped(closed, None, load, tare, ops.hand_axis())
    heard.events.clear()
    return world, cycle, grasped, heard


def test_the_fixture_is_a_clump_the_wrist_weighs_as_several():
    world, _, grasped, _ = _clump()
    assert len(lifted(world)) >= 2
    assert early_verdict(grasped) == "several", grasped.load


def test_one_shake_over_the_bin_drops_the_neighbour_back_and_leaves_one_part():
    world, cycle, grasped, heard = _clump(shakes=1)
    in_bin, t0 = world.parts_in_bin().sum(), cycle.clock.s
    after = cycle._shake_clump(grasped)
    assert heard.phases == ["shake"]
    assert heard.events[-1] == "load check after shake 1 over the bin: one"
    assert early_verdict(after) is None and after.load.verdict == "one"
    assert after.tare is grasped.tare and after.closed == grasped.closed
    assert len(lifted(world)) == 1  # the neighbour fell ...
    assert world.parts_in_bin().sum() >= in_bin  # ... back into the bin, none left it
    assert cycle.clock.s - t0 > 1.0  # the shake and the reading after it


def test_without_clump_shakes_the_load_is_left_as_it_weighed():
    world, cycle, grasped, heard = _clump(shakes=0)
    t0 = cycle.clock.s
    after = cycle._shake_clump(grasped)
    assert after is grasped and heard.phases == [] and cycle.clock.s == t0
    assert len(lifted(world)) >= 2


def test_a_lift_that_weighed_several_is_a_bad_grasp_in_the_attempt_record():
    """A learner reads the grasp's own result: several when its lift weighed several, even
    after a shake left one part that the camera then counted."""
    assert attempt_verdict(True, "one") == "several"
    assert attempt_verdict(True, None) == "several"
    assert attempt_verdict(False, "none") == "none"
    assert attempt_verdict(False, None) == "one"  # delivered by load, no camera verdict


def test_the_option_reaches_the_cycle_and_a_negative_count_is_refused():
    world = TwinWorld(["c_shape", "s_shape"])
    drv = SimDriver(world)
    cycle = twin_cycle(world, drv, "graspability", "larm", verify=True,
                       recovery=RecoveryConfig(clump_shakes=2, clump_joint="pitch"))
    rec = cycle.ops.cfg.recovery
    assert (rec.clump_shakes, rec.clump_joint) == (2, "pitch")
    assert twin_cycle(world, drv, "graspability", "larm",
                      verify=True).ops.cfg.recovery.clump_shakes == 0  # shipped off
    with pytest.raises(ValueError, match="clump-shakes"):
        PickRunConfig(clump_shakes=-1)
    with pytest.raises(ValueError, match="clump_joint"):
        RecoveryConfig(clump_joint="elbow")  # type: ignore[arg-type]
