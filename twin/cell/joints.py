"""One arm's 7-DoF chain [torso, J0..J5] out of the robot's full joint state."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from drivers.base import JointState
from planner.nextage import ArmName, arm_chain_index


def arm_q7(state: JointState, arm: ArmName) -> npt.NDArray[np.float64]:
    """(7,) [torso, J0..J5] of ``arm`` from a full joint state [rad]."""
    return np.asarray(state.position, dtype=np.float64)[list(arm_chain_index(arm))]
