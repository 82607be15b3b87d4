"""Cell poses of the pick cycle: where each arm waits (camera view clear) and drops parts.

Both are TCP targets solved once by IK, so they follow the cell geometry, not magic angles.
The observe pose holds each hand outside the camera's view of the bin: the frustum through the
bin opening narrows towards the camera, and at 1.12 m its edge is at |y - 0.06| ~ 0.22 m, so
hands at y = +0.42 / -0.30 stay out of it (tests/test_cycle.py renders both to check).
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import numpy.typing as npt

from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.nextage import GROUPS, JOINT_NAMES, ArmName, arm_pose
from planner.types import Transform
from planner.verify.config import VerifyConfig
from twin.sim.world import TRAY_CENTER

OBSERVE_TCP = {"larm": (0.30, 0.42, 1.12), "rarm": (0.30, -0.30, 1.12)}  # world [m]
# Staging spots of verified picks: the free table beyond each output tray, in the bin camera's
# view; a transfer from the bin to it does not pass over the tray. Parts are laid at PLACE_XY
# (in reach of that side's hand at every grasp yaw); the camera watches STAGING_XY +- the
# config's half extents, wider, for parts that swing off on the way (world x, y [m]).
STAGING_XY = {"larm": (0.51, 0.385), "rarm": (0.51, -0.325)}
PLACE_XY = {"larm": (0.47, 0.385), "rarm": (0.47, -0.325)}
DROP_HEIGHT = 0.25  # m above the tray floor: a part hanging from the fingers clears walls


@cache
def observe_pose(arm: ArmName) -> npt.NDArray[np.float64]:
    """(7,) [torso, J0..J5] [rad] with the hand up and to the side, torso straight."""
    target = top_down_grasp_pose(np.array(OBSERVE_TCP[arm]), 0.0)
    q = solve_grasp_ik(arm, target, arm_pose("factory", arm), use_torso=False).q
    q.setflags(write=False)
    return q


def observe_pose_full() -> npt.NDArray[np.float64]:
    """(15,) joint positions [rad] in JOINT_NAMES order with both arms at their observe pose."""
    q = np.zeros(len(JOINT_NAMES))
    for arm in ("larm", "rarm"):
        q7 = observe_pose(arm)
        for name, value in zip(GROUPS[arm], q7[1:], strict=True):
            q[JOINT_NAMES.index(name)] = value
    return q


def drop_pose(arm: str) -> Transform:
    """(4, 4) TCP pose above the drop tray on ``arm``'s side, fingers pointing down."""
    centre = TRAY_CENTER[arm] + np.array([0.0, 0.0, DROP_HEIGHT])
    return top_down_grasp_pose(centre, 0.0)


def staging_config(arm: str, base: VerifyConfig | None = None) -> VerifyConfig:
    """The camera check's settings with ``arm``'s staging spot."""
    return dataclasses.replace(base or VerifyConfig(), staging_xy=STAGING_XY[arm],
                               place_xy=PLACE_XY[arm])
