"""Test helper: a verified cycle made to try one given grasp first (scripted picks)."""

import dataclasses
import time

import numpy as np

from planner.grasp.grasps import Grasp, PlanResult
from planner.grasp.plan import plan
from planner.motion.ik import top_down_grasp_pose
from twin.cell.verified import VerifiedCycle


def forced_grasp(xyz, yaw=0.0):
    """A top-down grasp at world ``xyz`` [m] with yaw [rad], scored above any planned one."""
    pose = top_down_grasp_pose(np.asarray(xyz, float), yaw)
    return Grasp(u=0, v=0, angle=0.0, depth=1.0, width=0.048, score=1.0, graspability=1.0,
                 entanglement=None, height=0.002, cam_T_grasp=pose, world_T_grasp=pose)


def run_forced(cycle, grasp):
    """One verified cycle that tries ``grasp`` first (then whatever the planner finds); its
    result with the parts the oracle saw reach the left tray."""
    frame = cycle.driver.capture()
    cycle.judge.start_cycle()
    planned = plan(frame, "graspability")
    result = PlanResult(method="graspability", grasps=[grasp, *planned.grasps])
    r = VerifiedCycle(cycle.ops).run(0, frame, result, {}, time.perf_counter())
    return dataclasses.replace(r, delivered=cycle.judge.delivered("larm"))
