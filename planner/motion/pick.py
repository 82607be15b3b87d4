"""A full pick as rest-to-rest phases: approach, descend, lift, [raise], transfer, retreat.

Joint-space phases are ruckig segments (``planner.motion.trajectory``); the descent and the lift are
straight TCP lines (``planner.motion.cartesian``). The grasp, pre-grasp and drop configurations come
from ``planner.motion.ik.solve_grasp_ik``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from planner.motion.cartesian import CartesianLimits, plan_cartesian_line
from planner.motion.ik import IKConfig, IKSolution, solve_grasp_ik
from planner.motion.trajectory import (
    CONTROL_PERIOD,
    JointLimits,
    Segment,
    joint_vector,
    plan_segment,
    split_groups,
)
from planner.nextage import ArmName
from planner.types import JointGroup, JointTrajectory, Transform

PICK_PHASES = ("approach", "descend", "lift", "raise", "transfer", "retreat")
"""Phase order of a pick: close the gripper after "descend", open it after "transfer".
"raise" (a straight line up to the transfer height) is present only when the lift ends below
that height."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class PickPlan:
    """A planned pick, phase by phase (each phase starts and ends at rest).

    Attributes:
        arm: "larm" or "rarm".
        phases: phase name (``PICK_PHASES``) -> 7-DoF segment [torso, J0..J5].
        ik: "grasp", "pregrasp", "drop" -> the IK solutions the plan was built on.
    """

    arm: ArmName
    phases: dict[str, Segment]
    ik: dict[str, IKSolution]

    @property
    def duration(self) -> float:
        """Total motion time [s] (gripper actions excluded)."""
        return sum(segment.duration for segment in self.phases.values())

    def trajectories(self, phase: str) -> dict[JointGroup, JointTrajectory]:
        """hrpsys group trajectories ("torso" and the arm) of one phase."""
        return split_groups(self.phases[phase], self.arm)


def plan_pick(
    arm: ArmName,
    q_home: npt.ArrayLike,
    world_T_grasp: Transform,
    world_T_drop: Transform,
    limits: JointLimits,
    pregrasp_height: float = 0.10,
    lift_height: float = 0.15,
    *,
    use_torso: bool = True,
    speed_scale: float = 1.0,
    line_limits: CartesianLimits = CartesianLimits(),  # noqa: B008 (frozen, immutable)
    ik_config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    dt: float = CONTROL_PERIOD,
    transfer_height: float | None = None,
) -> PickPlan:
    """Plan home -> pre-grasp -> straight descent -> lift -> over the drop pose -> home.

    Args:
        arm: "larm" or "rarm".
        q_home: (7,) home/observe configuration [torso, J0..J5] [rad].
        world_T_grasp: (4, 4) TCP grasp pose in the world [m] (tcp z = approach direction).
        world_T_drop: (4, 4) TCP pose above the drop tray in the world [m].
        limits: 7-DoF limits (``planner.motion.trajectory.arm_limits``).
        pregrasp_height: height of the pre-grasp above the grasp along world z [m].
        lift_height: lift distance along world z [m].
        use_torso: let IK use CHEST_JOINT0 (within ``ik_config.torso_range``); if False it
            stays at ``q_home[0]``.
        speed_scale: time scaling of every phase, joint-space and straight lines, in (0, 1].
        line_limits: TCP limits of the descent and the lift.
        ik_config: IK settings.
        dt: controller period [s].
        transfer_height: world z [m] the TCP rises to, straight up, before the joint-space
            transfer (so a part hanging from the fingers clears the bin wall); None = no raise.

    Returns:
        The plan; the caller closes the gripper after "descend" and opens it after "transfer".

    Raises:
        UnreachableError: an IK (grasp, pre-grasp, drop or a line sample) has no solution;
            the caller should try the next grasp candidate.
        PlanningError: any other planning failure.
    """
    q_home = joint_vector("q_home", q_home, limits.dof)
    up = np.eye(4)
    grasp_ik = solve_grasp_ik(arm, world_T_grasp, q_home, use_torso, config=ik_config)
    up[2, 3] = pregrasp_height
    pregrasp_ik = solve_grasp_ik(arm, up @ grasp_ik.world_T_tcp, grasp_ik.q, use_torso,
                                 config=replace(ik_config, allow_flip=False))  # fmt: skip

    def line(q_from: npt.NDArray[np.float64], world_T_to: Transform) -> Segment:
        return plan_cartesian_line(arm, q_from, world_T_to, limits, line_limits=line_limits,
                                   dt=dt, use_torso=use_torso, ik_config=ik_config,
                                   speed_scale=speed_scale)

    phases = {"approach": plan_segment(q_home, pregrasp_ik.q, limits, dt, speed_scale=speed_scale)}
    phases["descend"] = line(pregrasp_ik.q, grasp_ik.world_T_tcp)
    up[2, 3] = lift_height
    lifted = phases["descend"].q[-1]
    phases["lift"] = line(lifted, up @ grasp_ik.world_T_tcp)
    q_lifted = phases["lift"].q[-1]
    lift_top = up @ grasp_ik.world_T_tcp
    if transfer_height is not None and transfer_height > lift_top[2, 3] + 1e-3:
        raised = lift_top.copy()
        raised[2, 3] = transfer_height
        phases["raise"] = line(q_lifted, raised)
        q_lifted = phases["raise"].q[-1]
    drop_ik = solve_grasp_ik(arm, world_T_drop, q_lifted, use_torso, config=ik_config)
    phases["transfer"] = plan_segment(q_lifted, drop_ik.q, limits, dt, speed_scale=speed_scale)
    phases["retreat"] = plan_segment(drop_ik.q, q_home, limits, dt, speed_scale=speed_scale)
    return PickPlan(arm=arm, phases=phases,
                    ik={"grasp": grasp_ik, "pregrasp": pregrasp_ik, "drop": drop_ik})


def plan_transfer(
    arm: ArmName,
    q_from: npt.ArrayLike,
    world_T_drop: Transform,
    q_home: npt.ArrayLike,
    limits: JointLimits,
    *,
    use_torso: bool = True,
    speed_scale: float = 1.0,
    ik_config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    dt: float = CONTROL_PERIOD,
) -> PickPlan:
    """The end of a pick decided after the lift: "transfer" from ``q_from`` (7,) [rad] (the
    hand holding its part above the bin) to ``world_T_drop`` (4, 4), and "retreat" to
    ``q_home`` (7,) [rad].

    Raises:
        UnreachableError: no IK solution at the drop pose.
        PlanningError: any other planning failure.
    """
    q_from = joint_vector("q_from", q_from, limits.dof)
    q_home = joint_vector("q_home", q_home, limits.dof)
    drop_ik = solve_grasp_ik(arm, world_T_drop, q_from, use_torso, config=ik_config)
    return PickPlan(arm=arm, phases={
        "transfer": plan_segment(q_from, drop_ik.q, limits, dt, speed_scale=speed_scale),
        "retreat": plan_segment(drop_ik.q, q_home, limits, dt, speed_scale=speed_scale)},
        ik={"drop": drop_ik})
