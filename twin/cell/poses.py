"""Cell poses of the pick cycle: where each arm waits (camera view clear) and drops parts,
and where the camera check watches, all from the ``CellLayout``.

The poses are TCP targets solved once by IK, so they follow the cell geometry, not magic
angles. The observe pose holds each hand outside the camera's view of the bin (the layout's
``observe_tcp``; tests/test_cycle.py renders both to check).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import numpy.typing as npt

from planner.layout import CellLayout, default_cell_layout
from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.nextage import GROUPS, JOINT_NAMES, ArmName, arm_pose
from planner.types import Transform
from planner.verify.config import VerifyConfig, verify_config_for

DROP_HEIGHT = 0.25  # m above the tray floor: a part hanging from the fingers clears walls


def observe_pose(arm: ArmName, layout: CellLayout | None = None) -> npt.NDArray[np.float64]:
    """(7,) [torso, J0..J5] [rad] with the hand up and to the side (the layout's observe TCP),
    torso straight (default layout: the shipped ``config/cell.toml``)."""
    layout = layout or default_cell_layout()
    return _observe_q(arm, tuple(layout.observe_tcp[arm]))


@cache
def _observe_q(arm: ArmName, tcp: tuple[float, ...]) -> npt.NDArray[np.float64]:
    target = top_down_grasp_pose(np.array(tcp), 0.0)
    q = solve_grasp_ik(arm, target, arm_pose("factory", arm), use_torso=False).q
    q.setflags(write=False)
    return q


def observe_pose_full(layout: CellLayout | None = None) -> npt.NDArray[np.float64]:
    """(15,) joint positions [rad] in JOINT_NAMES order with both arms at their observe pose."""
    q = np.zeros(len(JOINT_NAMES))
    for arm in ("larm", "rarm"):
        q7 = observe_pose(arm, layout)
        for name, value in zip(GROUPS[arm], q7[1:], strict=True):
            q[JOINT_NAMES.index(name)] = value
    return q


def drop_pose(arm: ArmName, layout: CellLayout | None = None) -> Transform:
    """(4, 4) TCP pose above the output tray on ``arm``'s side, fingers pointing down."""
    tray = (layout or default_cell_layout()).trays[arm]
    centre = np.array([*tray.center_xy, tray.floor_z + DROP_HEIGHT])
    return top_down_grasp_pose(centre, 0.0)


def staging_config(arm: ArmName, layout: CellLayout | None = None,
                   base: VerifyConfig | None = None) -> VerifyConfig:
    """The camera check's settings with ``arm``'s staging spot, the table top and the bin of
    ``layout`` (default: the shipped ``config/cell.toml``)."""
    return verify_config_for(layout or default_cell_layout(), arm, base)
