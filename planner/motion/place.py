"""Laying parts down and letting go: the motions a verified pick adds to a plain pick.

A verified pick lays what it lifted on a flat staging spot, so the bin camera can count it:
after the joint-space transfer to a pose above the spot, a straight line lowers the hand, the
gripper opens, a straight line raises it again, and a joint-space move takes the arm home (out
of the camera's view). Every release into the output tray (plain and verified picks) is the
same place: the transfer ends over the tray, clear of its walls, and a straight line lowers the
hand into it before it opens, so nothing is dropped from high enough to bounce out.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from planner.motion.cartesian import plan_cartesian_line
from planner.motion.kinematics import tcp_pose, world_from_waist
from planner.motion.pick import LineSpeeds, PickPlan
from planner.motion.trajectory import (
    CONTROL_PERIOD,
    JointLimits,
    chain,
    joint_vector,
    plan_segment,
)
from planner.nextage import ArmName
from planner.types import Transform

PLACE_PHASES = ("lower", "rise", "retreat")
"""Open the gripper after "lower" (before "rise", or "retreat" without a rise); "retreat" ends
at the home pose."""


def world_tcp(arm: ArmName, q7: npt.NDArray[np.float64]) -> Transform:
    """(4, 4) world_T_tcp [m] of the (7,) configuration ``q7`` [rad]."""
    return world_from_waist(tcp_pose(arm, float(q7[0]), q7[1:]))


def plan_place(arm: ArmName, q_place: npt.ArrayLike, q_home: npt.ArrayLike, rise: float,
               limits: JointLimits, *, lower: float = 0.0, speed_scale: float = 1.0,
               lines: LineSpeeds = LineSpeeds(),  # noqa: B008 (frozen, immutable)
               dt: float = CONTROL_PERIOD, use_torso: bool = True) -> PickPlan:
    """From ``q_place``: [lower by ``lower``], (open), rise by ``rise`` [m], and go home.

    Args:
        arm: "larm" or "rarm".
        q_place: (7,) configuration [rad] where the transfer ended, above the place spot.
        q_home: (7,) home/observe configuration [rad] the retreat ends at.
        rise: straight TCP rise along world z after opening [m]: the open fingers leave
            the laid parts without dragging them; 0 = no rise, the retreat starts where the
            hand opened.
        limits: 7-DoF limits of the arm.
        lower: straight TCP descent before opening [m]; 0 = open where the transfer ended.
        speed_scale: time scaling of every phase (lines and the retreat), in (0, 1].
        lines: TCP limits of the lowering (parts in the hand) and the rise (empty hand).
        dt: controller period [s].
        use_torso: let the straight lines turn CHEST_JOINT0; if False it stays at
            ``q_place[0]`` (``q_home`` must then have the same torso angle).

    Returns:
        A plan with phases ``PLACE_PHASES`` ("lower" only when ``lower`` > 0, "rise" only
        when ``rise`` > 0); the caller opens the gripper after "lower".

    Raises:
        UnreachableError: a line has no IK solution along the way.
        ValueError: ``rise`` or ``lower`` is negative.
    """
    if not (rise >= 0 and lower >= 0):
        raise ValueError(f"rise and lower must be >= 0 m, got {rise} and {lower}")
    q = joint_vector("q_place", q_place, limits.dof)
    q_home = joint_vector("q_home", q_home, limits.dof)
    phases = {}
    if lower > 0:
        bottom = world_tcp(arm, q)
        bottom[2, 3] -= lower
        phases["lower"] = plan_cartesian_line(arm, q, bottom, limits, dt=dt,
                                               line_limits=lines.limits("lower"),
                                               speed_scale=speed_scale, use_torso=use_torso)
        q = phases["lower"].q[-1]
    if rise > 0:
        top = world_tcp(arm, q)
        top[2, 3] += rise
        phases["rise"] = plan_cartesian_line(arm, q, top, limits, dt=dt,
                                             line_limits=lines.limits("rise"),
                                             speed_scale=speed_scale, use_torso=use_torso)
        q = phases["rise"].q[-1]
    phases["retreat"] = plan_segment(q, q_home, limits, dt,
                                     speed_scale=speed_scale)
    return PickPlan(arm=arm, phases=phases, ik={})


def with_place(pick: PickPlan, q_home: npt.ArrayLike, rise: float, limits: JointLimits, *,
               lower: float = 0.0, speed_scale: float = 1.0,
               lines: LineSpeeds = LineSpeeds(),  # noqa: B008 (frozen, immutable)
               dt: float = CONTROL_PERIOD, use_torso: bool = True) -> PickPlan:
    """``pick`` with its retreat replaced by a place (``plan_place``) where its transfer ends.

    The straight lowering is chained onto the transfer: one trajectory, so there is no start
    check in between, where an arm carrying parts still lags the end of the fast transfer by
    ~15 mrad. Phases: ``pick``'s up to "transfer", then ["rise",] "retreat"; the caller opens
    the gripper after "transfer".

    Raises:
        UnreachableError, ValueError: from ``plan_place``.
    """
    place = plan_place(pick.arm, pick.phases["transfer"].q[-1], q_home, rise, limits,
                       lower=lower, speed_scale=speed_scale, lines=lines, dt=dt,
                       use_torso=use_torso)
    phases = {k: v for k, v in pick.phases.items() if k != "retreat"}
    if "lower" in place.phases:
        phases["transfer"] = chain([phases["transfer"], place.phases.pop("lower")])
    return PickPlan(arm=pick.arm, phases={**phases, **place.phases}, ik=pick.ik)
