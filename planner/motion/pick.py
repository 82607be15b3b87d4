"""A full pick as rest-to-rest phases: approach, descend, lift, [raise], transfer, retreat.

Joint-space phases are ruckig segments (``planner.motion.trajectory``); the descent and the lift are
straight TCP lines (``planner.motion.cartesian``). The grasp, pre-grasp and drop configurations come
from ``planner.motion.ik.solve_grasp_ik``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from planner.motion.cartesian import CartesianLimits, GentleZone, plan_cartesian_line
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


LinePhase = Literal["descend", "lift", "raise", "lower", "rise"]


@dataclass(frozen=True, slots=True, kw_only=True)
class LineSpeeds:
    """TCP limits of each straight line of a pick or a place (assumed, no source).

    Fast where the hand is empty or moves straight up or down high above everything; gentle
    (the former 0.1 m/s everywhere) near the pile, where fingers enter it and a lifted part
    must not be shaken loose or swung. Every line is still timed by ruckig and tracked by IK
    within the joint velocity limits (``planner.motion.cartesian``), and a speed scale slows
    all of them alike.

    Attributes:
        descend: the descent above the gentle zone, empty hand over the pile [m/s].
        lift: the lift above the gentle zone, parts in the hand [m/s].
        raise_: the straight rise from the lift's top to the transfer height [m/s].
        lower: a straight lowering with parts in the hand (onto the staging spot, into the
            tray) [m/s].
        rise: the empty hand's rise after opening [m/s].
        gentle: TCP speed within ``gentle_zone`` of the grasp: the end of the descent and the
            start of the lift [m/s].
        gentle_zone: length of that stretch along the line [m].
        fast_acceleration: linear acceleration [m/s^2] of the lines where nothing held can
            be shaken loose that matters: the empty hand's (descend, rise) and the vertical
            lowering right before a release (what it holds is let go next anyway); jerk is
            10 x acceleration per s.
        loaded_acceleration: linear acceleration of the lines that carry parts on (lift,
            raise) and within the gentle zone [m/s^2].
    """

    descend: float = 0.30
    lift: float = 0.25
    raise_: float = 0.30
    lower: float = 0.30
    rise: float = 0.30
    gentle: float = 0.10
    gentle_zone: float = 0.05
    fast_acceleration: float = 1.0
    loaded_acceleration: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"LineSpeeds.{f.name} must be finite and > 0, got {value}")

    def limits(self, phase: LinePhase) -> CartesianLimits:
        """The TCP limits of ``phase``'s line (angular limits: ``CartesianLimits``' own)."""
        speed = {"descend": self.descend, "lift": self.lift, "raise": self.raise_,
                 "lower": self.lower, "rise": self.rise}[phase]
        fast = phase in ("descend", "rise", "lower")
        accel = self.fast_acceleration if fast else self.loaded_acceleration
        return CartesianLimits(speed=speed, acceleration=accel, jerk=10.0 * accel)

    def zone(self, at: Literal["start", "end"]) -> GentleZone:
        """The gentle stretch at the ``at`` end of a line (the grasp's end)."""
        return GentleZone(length=self.gentle_zone, speed=self.gentle, at=at,
                          acceleration=self.loaded_acceleration)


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
    lines: LineSpeeds = LineSpeeds(),  # noqa: B008 (frozen, immutable)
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
        lines: TCP limits of the descent, the lift and the raise (gentle near the grasp).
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

    def line(q_from: npt.NDArray[np.float64], world_T_to: Transform, phase: LinePhase,
             gentle: GentleZone | None = None) -> Segment:
        return plan_cartesian_line(arm, q_from, world_T_to, limits,
                                   line_limits=lines.limits(phase), dt=dt, use_torso=use_torso,
                                   ik_config=ik_config, speed_scale=speed_scale, gentle=gentle)

    phases = {"approach": plan_segment(q_home, pregrasp_ik.q, limits, dt, speed_scale=speed_scale)}
    phases["descend"] = line(pregrasp_ik.q, grasp_ik.world_T_tcp, "descend", lines.zone("end"))
    up[2, 3] = lift_height
    lifted = phases["descend"].q[-1]
    phases["lift"] = line(lifted, up @ grasp_ik.world_T_tcp, "lift", lines.zone("start"))
    q_lifted = phases["lift"].q[-1]
    lift_top = up @ grasp_ik.world_T_tcp
    if transfer_height is not None and transfer_height > lift_top[2, 3] + 1e-3:
        raised = lift_top.copy()
        raised[2, 3] = transfer_height
        phases["raise"] = line(q_lifted, raised, "raise")
        q_lifted = phases["raise"].q[-1]
    tail = plan_transfer(arm, q_lifted, world_T_drop, q_home, limits, use_torso=use_torso,
                         speed_scale=speed_scale, ik_config=ik_config, dt=dt)
    return PickPlan(arm=arm, phases={**phases, **tail.phases},
                    ik={"grasp": grasp_ik, "pregrasp": pregrasp_ik, **tail.ik})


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
    """The end of a pick: "transfer" from ``q_from`` (7,) [rad] (the hand holding its part
    above the bin) to ``world_T_drop`` (4, 4), and "retreat" to ``q_home`` (7,) [rad]. The tail
    of ``plan_pick``, and on its own the end of a pick decided after the lift.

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
