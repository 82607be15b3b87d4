"""Straight Cartesian TCP lines (descent, lift): path timing and IK tracking along the path.

A path parameter s in [0, 1] is timed by ruckig under the Cartesian limits, through
``planner.motion.trajectory.plan_segment`` on a 1-DoF ``JointLimits`` (ruckig is imported only in
``planner.motion.trajectory``). The TCP follows the segment between the start and end poses with its
orientation interpolated geodesically; ``track_path`` solves IK per sample, seeded by the
previous ones.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from planner.errors import PlanningError, UnreachableError
from planner.motion.ik import IKConfig, ik_step, solve_ik_local
from planner.motion.kinematics import WORLD_T_WAIST, so3_exp, so3_log, tcp_poses, waist_from_world
from planner.motion.trajectory import (
    CONTROL_PERIOD,
    JointLimits,
    Segment,
    chain,
    check_within,
    joint_vector,
    plan_segment,
)
from planner.nextage import ArmName
from planner.types import Transform

logger = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

_SLOWDOWN_PASSES = 4  # line attempts, each slowed down by the measured joint-velocity excess
_TRACKING_RADIUS = 1e-3  # [m] weighted seed error below which one LM step suffices


@dataclass(frozen=True, slots=True, kw_only=True)
class CartesianLimits:
    """TCP limits of a straight line (assumed, no source; docs/twin-physics.md §9).

    Attributes:
        speed, acceleration, jerk: linear limits [m/s], [m/s^2], [m/s^3].
        angular_speed, angular_acceleration, angular_jerk: angular limits [rad/s], [rad/s^2],
            [rad/s^3].
    """

    speed: float = 0.1
    acceleration: float = 0.5
    jerk: float = 5.0
    angular_speed: float = 0.5
    angular_acceleration: float = 2.5
    angular_jerk: float = 25.0

    def __post_init__(self) -> None:
        for name in ("speed", "acceleration", "jerk", "angular_speed", "angular_acceleration",
                     "angular_jerk"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CartesianLimits.{name} must be finite and > 0, got {value}")


@dataclass(frozen=True, slots=True, kw_only=True)
class GentleZone:
    """A stretch at one end of a straight line moved at a lower TCP speed.

    The line is still one rest-to-rest motion: ruckig brings the path parameter to the zone's
    speed exactly where the zone begins (or leaves it there), with no stop in between.

    Attributes:
        length: length of the stretch along the line [m], > 0.
        speed: TCP speed limit within it [m/s], > 0 (the angular speed limit is scaled alike).
        at: "end" (the last ``length`` of the line: a descent into the pile) or "start" (the
            first: a lift off the pile).
        acceleration: linear acceleration limit within it [m/s^2] (jerk and the angular
            limits scale alike); None = the line's.
    """

    length: float
    speed: float
    at: Literal["start", "end"]
    acceleration: float | None = None

    def __post_init__(self) -> None:
        values = (self.length, self.speed, 1.0 if self.acceleration is None else self.acceleration)
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"GentleZone length, speed and acceleration must be finite and > 0, "
                             f"got {self.length} m, {self.speed} m/s, {self.acceleration} m/s^2")
        if self.at not in ("start", "end"):
            raise ValueError(f"GentleZone.at must be 'start' or 'end', got {self.at!r}")


_MIN_FAST_FRACTION = 0.15  # a fast stretch shorter than this share of the line is not worth it


def _profile(length: float, angle: float, line_limits: CartesianLimits, scale: float,
             gentle: GentleZone | None, dt: float) -> Segment:
    """Rest-to-rest timing of the path parameter s (1-DoF segment, s from 0 to 1).

    With ``gentle`` (and a gentle speed below the line's), the zone's share of the path is
    moved at the gentle speed and the rest at the line's, joined at the zone's speed with zero
    acceleration (``chain`` checks the junction); the whole line is gentle when the other
    stretch is too short to speed up in, or ruckig would overshoot the junction.
    """
    fast = _path_limits(length, angle, line_limits, scale)
    if gentle is None or gentle.speed >= line_limits.speed:
        return plan_segment([0.0], [1.0], fast, dt)
    v_ratio = gentle.speed / line_limits.speed
    a_ratio = min(1.0, (gentle.acceleration or line_limits.acceleration)
                  / line_limits.acceleration)
    slow_limits = replace(line_limits, speed=gentle.speed,
                          angular_speed=line_limits.angular_speed * v_ratio,
                          acceleration=line_limits.acceleration * a_ratio,
                          angular_acceleration=line_limits.angular_acceleration * a_ratio,
                          jerk=line_limits.jerk * a_ratio,
                          angular_jerk=line_limits.angular_jerk * a_ratio)
    slow = _path_limits(length, angle, slow_limits, scale)
    share = gentle.length / max(length, 1e-12)
    if share >= 1.0 - _MIN_FAST_FRACTION:
        return plan_segment([0.0], [1.0], slow, dt)
    v = slow.velocity  # (1,) the junction's path speed [1/s]
    if gentle.at == "end":
        junction = 1.0 - share
        first = plan_segment([0.0], [junction], fast, dt, v1=v)
        if float(first.q[:, 0].max()) > junction + 1e-9:  # would overshoot: stay gentle
            return plan_segment([0.0], [1.0], slow, dt)
        return chain([first, plan_segment([junction], [1.0], slow, dt, v0=v)])
    junction = share
    second = plan_segment([junction], [1.0], fast, dt, v0=v)
    if float(second.q[:, 0].min()) < junction - 1e-9:
        return plan_segment([0.0], [1.0], slow, dt)
    return chain([plan_segment([0.0], [junction], slow, dt, v1=v), second])


def _path_limits(
    length: float, angle: float, line_limits: CartesianLimits, scale: float
) -> JointLimits:
    """1-DoF limits of s in [0, 1]: tighter of the linear and angular limits, slowed by scale."""
    bounds = [min(linear / max(length, 1e-12), angular / max(angle, 1e-12)) * scale**power
              for power, (linear, angular) in enumerate(
                  [(line_limits.speed, line_limits.angular_speed),
                   (line_limits.acceleration, line_limits.angular_acceleration),
                   (line_limits.jerk, line_limits.angular_jerk)], start=1)]  # fmt: skip
    lower, upper, velocity, acceleration, jerk = (
        np.array([x], dtype=np.float64) for x in (0.0, 1.0, *bounds))
    return JointLimits(joint_names=("s",), lower=lower, upper=upper, velocity=velocity,
                       acceleration=acceleration, jerk=jerk)


def plan_cartesian_line(
    arm: ArmName,
    q_start: npt.ArrayLike,
    world_T_tcp_end: Transform,
    limits: JointLimits,
    *,
    line_limits: CartesianLimits = CartesianLimits(),  # noqa: B008 (frozen, immutable)
    dt: float = CONTROL_PERIOD,
    use_torso: bool = True,
    ik_config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    max_deviation: float = 2e-3,
    tcp_offset: float | None = None,
    speed_scale: float = 1.0,
    gentle: GentleZone | None = None,
) -> Segment:
    """Straight TCP line (e.g. vertical descent or lift), rest to rest.

    Args:
        arm: "larm" or "rarm".
        q_start: (7,) start configuration [torso, J0..J5] [rad].
        world_T_tcp_end: (4, 4) end TCP pose in the world [m].
        limits: limits of the 7-DoF chain (see ``planner.motion.trajectory.arm_limits``).
        line_limits: TCP speed/acceleration/jerk limits.
        dt: controller period [s].
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        ik_config: IK settings (the torso stays within ``ik_config.torso_range``).
        max_deviation: largest accepted TCP distance from the line [m].
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.
        speed_scale: in (0, 1]; the TCP limits and the joint velocity limits are both scaled by
            it (x scale, x scale^2, x scale^3 for speed, acceleration, jerk), as for the
            joint-space phases, so a line never moves a joint faster than the scaled limit.
        gentle: a stretch at the start or end moved at a lower TCP speed (near the pile);
            None = the whole line under ``line_limits``.

    Returns:
        Segment with ``max_tcp_deviation`` set (FK of every sample vs the line).

    Raises:
        UnreachableError: a sample has no IK solution within the joint limits.
        PlanningError: bad input, joint velocity limit exceeded after all slow-down passes, or a
            deviation above ``max_deviation``.
    """
    if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
        raise PlanningError(f"speed_scale must be in (0, 1], got {speed_scale}")
    q_start = joint_vector("q_start", q_start, limits.dof)
    check_within("start q_start", q_start, limits)
    start = tcp_poses(arm, q_start, tcp_offset)[0]
    end = waist_from_world(np.asarray(world_T_tcp_end, dtype=np.float64))
    if not np.all(np.isfinite(end)):
        raise PlanningError("line end pose contains NaN or inf")
    delta_p, delta_r = end[:3, 3] - start[:3, 3], so3_log(start[:3, :3].T @ end[:3, :3])
    length, angle = float(np.linalg.norm(delta_p)), float(np.linalg.norm(delta_r))
    if length < 1e-9 and angle < 1e-9:
        zero = np.zeros((1, limits.dof))
        return Segment(joint_names=limits.joint_names, t=np.zeros(1), q=q_start[None],
                       qd=zero, qdd=zero, max_tcp_deviation=0.0)  # fmt: skip
    scale = speed_scale
    velocity = limits.velocity * speed_scale
    for _ in range(_SLOWDOWN_PASSES):  # later passes: slowed by the measured excess
        profile = _profile(length, angle, line_limits, scale, gentle, dt)
        t, s = profile.t, np.clip(profile.q[:, 0], 0.0, 1.0)
        targets = np.repeat(start[None], t.shape[0], axis=0)
        targets[:, :3, 3] += s[:, None] * delta_p
        if angle > 0.0:
            targets[:, :3, :3] = start[:3, :3] @ so3_exp(s[:, None] * delta_r)
        q = track_path(arm, targets, q_start, s, use_torso=use_torso, config=ik_config,
                       tcp_offset=tcp_offset)  # fmt: skip
        excess = float(np.max(np.abs(np.diff(q, axis=0)) / dt / velocity))
        if excess <= 1.0:
            break
        logger.info("line for %s exceeds joint velocity by x%.2f; slowing down", arm, excess)
        scale /= excess * 1.05
    else:
        raise PlanningError(f"line for {arm} exceeds joint velocity limits by x{excess:.2f}")
    check_within("line sample", q.min(axis=0), limits)
    check_within("line sample", q.max(axis=0), limits)
    deviation = _line_deviation(tcp_poses(arm, q, tcp_offset)[:, :3, 3], start[:3, 3], end[:3, 3])
    if deviation > max_deviation:
        raise PlanningError(f"TCP leaves the line by {deviation * 1e3:.2f} mm")
    qd = np.gradient(q, dt, axis=0)
    qd[[0, -1]] = 0.0
    qdd = np.gradient(qd, dt, axis=0)
    qdd[[0, -1]] = 0.0
    return Segment(joint_names=limits.joint_names, t=t, q=q, qd=qd, qdd=qdd,
                   max_tcp_deviation=deviation)  # fmt: skip


def _line_deviation(points: FloatArray, a: FloatArray, b: FloatArray) -> float:
    """Largest distance [m] of (N, 3) points from the segment a-b."""
    ab = b - a
    denom = float(ab @ ab)
    s = np.zeros(len(points)) if denom == 0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return float(np.max(np.linalg.norm(points - (a + s[:, None] * ab), axis=1)))


def track_path(
    arm: ArmName,
    waist_T_tcp_path: FloatArray,
    q_start: FloatArray,
    progress: FloatArray | None = None,
    *,
    use_torso: bool = True,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> FloatArray:
    """IK along a densely sampled TCP path, each sample seeded from the previous ones.

    The seed of sample k extrapolates the last two solutions in proportion to the path
    progress. From a seed closer than ``_TRACKING_RADIUS`` one LM step is taken (its error is
    second order in the seed error); farther seeds get a full local solve. All samples are then
    verified with a batched FK; a sample above the path tolerance is solved again.

    Args:
        arm: "larm" or "rarm".
        waist_T_tcp_path: (N, 4, 4) TCP poses in the WAIST frame [m]; sample 0 must be the TCP
            pose at ``q_start`` (it is not solved again).
        q_start: (7,) configuration at sample 0 [rad].
        progress: (N,) increasing path parameter of the samples (the predictor); default index.
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        config: solver settings (tolerances, damping, ``torso_range``).
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        (N, 7) joint positions [rad], each within ``path_tolerance`` of its target.

    Raises:
        UnreachableError: a sample has no solution within tolerance and joint limits.
    """
    count = waist_T_tcp_path.shape[0]
    progress = np.arange(count, dtype=np.float64) if progress is None else np.asarray(progress)
    path = np.empty((count, 7))
    path[0] = q_start
    for k in range(1, count):
        seed = path[k - 1]
        if k >= 2 and progress[k - 1] > progress[k - 2]:
            ratio = (progress[k] - progress[k - 1]) / (progress[k - 1] - progress[k - 2])
            seed = seed + ratio * (path[k - 1] - path[k - 2])
        stepped, seed_cost = ik_step(arm, waist_T_tcp_path[k], seed, use_torso=use_torso,
                                     config=config, tcp_offset=tcp_offset)  # fmt: skip
        if seed_cost < _TRACKING_RADIUS**2:
            path[k] = stepped
        else:
            path[k] = solve_ik_local(arm, waist_T_tcp_path[k], seed, use_torso=use_torso,
                                     config=config, tcp_offset=tcp_offset)[0]  # fmt: skip
        if not use_torso:
            path[k, 0] = q_start[0]
    reached = tcp_poses(arm, path, tcp_offset)
    pos_err = np.linalg.norm(reached[:, :3, 3] - waist_T_tcp_path[:, :3, 3], axis=1)
    cos_rot = (np.einsum("nij,nij->n", reached[:, :3, :3], waist_T_tcp_path[:, :3, :3]) - 1) / 2
    rot_err = np.arccos(np.clip(cos_rot, -1.0, 1.0))
    off_path = (pos_err > config.path_tolerance) | (rot_err > config.path_tolerance)
    for i in np.flatnonzero(off_path):
        path[i], pos_err[i], rot_err[i], _ = solve_ik_local(
            arm, waist_T_tcp_path[i], path[i], use_torso=use_torso, config=config,
            tcp_offset=tcp_offset,
        )  # fmt: skip
        if pos_err[i] > config.path_tolerance or rot_err[i] > config.path_tolerance:
            where = np.round((WORLD_T_WAIST @ waist_T_tcp_path[i])[:3, 3], 4).tolist()
            raise UnreachableError(
                f"{arm} path sample {i}/{count - 1} at world {where} not reachable within joint "
                f"limits: error {pos_err[i] * 1e3:.2f} mm, {math.degrees(rot_err[i]):.2f} deg"
            )
    return path
