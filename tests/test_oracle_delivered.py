"""The twin's count of parts a cycle delivered: only parts the cycle could have picked."""

import numpy as np

from twin.cell.twin_wiring import OracleJudge
from twin.sim.fixtures import isolated_part
from twin.sim.world import TwinWorld


def test_a_part_knocked_into_the_tray_from_its_wall_is_not_the_cycles_delivery():
    """A part an earlier delivery left outside the tray (on its wall), knocked in by the next
    delivery, is not a second part of that delivery: a soak counted that cycle as a false
    accept (2 parts reached the tray) while the hand had carried one."""
    world = TwinWorld(["c", "c", "c"])
    tray = world.layout.trays["larm"]
    isolated_part(world, 0, xy=(0.50, 0.06))  # in the bin
    beside = (tray.center_xy[0] - tray.inner_half[0] - 0.03, tray.center_xy[1])
    world.set_part_pose(1, [*beside, tray.base_z + 0.01], [1, 0, 0, 0])  # outside the tray
    world.park_part(2)
    judge = OracleJudge(world)
    judge.start_cycle()
    assert not world.parts_in_tray("larm").any() and world.parts_in_bin()[0]
    for i in (0, 1):  # both come to rest in the tray
        world.set_part_pose(i, [*tray.center_xy, tray.floor_z + 0.01 + 0.015 * i],
                            [1, 0, 0, 0])
    assert world.parts_in_tray("larm")[[0, 1]].all()
    assert judge.delivered("larm") == 1
    judge.start_cycle()  # the next cycle: both already lie there
    assert judge.delivered("larm") == 0
    assert np.sum(world.parts_in_tray("larm")) == 2
