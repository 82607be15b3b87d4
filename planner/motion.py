"""Time-optimal, jerk-limited joint trajectories and straight Cartesian lines (ruckig, offline).

The only module that imports ruckig. Rules for the community build (cell notes, sim-pitfalls
§2.4): ``Ruckig`` is always built with zero waypoints and ``intermediate_positions`` is never
set (either would call ruckig's cloud API); position limits are ignored by ruckig, so every
segment's ``position_extrema`` is checked here; ``calculate()`` succeeds with
``Result.Working``; bad inputs raise ``RuckigError``, converted to ``PlanningError``.
Segments are rest-to-rest or state-to-state and whole controller cycles long
(``DurationDiscretization.Discrete``), so ``chain`` keeps v and a continuous at junctions.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, RuckigError, Trajectory

from planner.errors import PlanningError
from planner.ik import IKConfig, IKSolution, solve_grasp_ik, track_path
from planner.kinematics import so3_exp, so3_log, tcp_poses, waist_from_world
from planner.nextage import (
    ACCELERATION_PER_VELOCITY,
    GROUPS,
    JERK_PER_ACCELERATION,
    ArmName,
    arm_chain,
)
from planner.types import JointGroup, JointTrajectory, Transform

logger = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

CONTROL_PERIOD = 0.005  # [s] hrpsys control period (200 Hz)
MAX_DURATION = 7e3  # [s] longest duration ruckig supports
_LIMIT_TOLERANCE = 1e-9  # [rad] slack on position limit checks
_SLOWDOWN_PASSES = 4  # Cartesian line attempts, slowed down by the joint-velocity excess


def _frozen_array(values: npt.ArrayLike) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class JointLimits:
    """Per-joint limits of a planning group (arrays are converted to read-only float64).

    Attributes:
        joint_names: names in column order.
        lower, upper: (dof,) position limits [rad].
        velocity: (dof,) [rad/s], acceleration: (dof,) [rad/s^2], jerk: (dof,) [rad/s^3].
    """

    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray

    def __post_init__(self) -> None:
        dof = len(self.joint_names)
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            array = _frozen_array(getattr(self, name))
            if array.shape != (dof,) or not np.all(np.isfinite(array)):
                raise ValueError(f"JointLimits.{name} must be {dof} finite values, got {array}")
            if name in ("velocity", "acceleration", "jerk") and np.any(array <= 0):
                raise ValueError(f"JointLimits.{name} must be > 0, got {array}")
            object.__setattr__(self, name, array)
        if np.any(self.lower >= self.upper):
            raise ValueError(f"JointLimits: lower {self.lower} must be below upper {self.upper}")

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)


ArmLimits = JointLimits


def arm_limits(arm: ArmName) -> JointLimits:
    """Limits of the 7-DoF chain [CHEST_JOINT0, arm J0..J5] from the NEXTAGE table.

    Velocity = VRML ``uvlimit``; acceleration and jerk are the [suggest] factors of
    ``planner.nextage`` (2 x velocity /s, 10 x acceleration /s).
    """
    chain = arm_chain(arm)
    velocity = np.array([j.velocity for j in chain])
    acceleration = ACCELERATION_PER_VELOCITY * velocity
    return JointLimits(
        joint_names=tuple(j.name for j in chain),
        lower=np.array([j.lower for j in chain]), upper=np.array([j.upper for j in chain]),
        velocity=velocity, acceleration=acceleration,
        jerk=JERK_PER_ACCELERATION * acceleration,
    )  # fmt: skip


@dataclass(frozen=True, slots=True, kw_only=True)
class CartesianLimits:
    """[suggest] TCP limits of a straight line: linear [m/s, m/s^2, m/s^3], angular [rad/s...]."""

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


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Segment:
    """A sampled trajectory at a fixed period, t = k * dt.

    Attributes:
        joint_names: column names.
        t: (N,) time from the segment start [s]; N == 1 for a zero-length segment.
        q, qd, qdd: (N, dof) position [rad], velocity [rad/s], acceleration [rad/s^2].
        max_tcp_deviation: for Cartesian lines, largest TCP distance from the line [m].
    """

    joint_names: tuple[str, ...]
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    max_tcp_deviation: float | None = field(default=None)

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return float(self.t[-1])


def _vector(name: str, value: npt.ArrayLike | None, dof: int) -> FloatArray:
    array = np.zeros(dof) if value is None else np.asarray(value, dtype=np.float64)
    if array.shape != (dof,):
        raise PlanningError(f"{name} must have shape ({dof},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise PlanningError(f"{name} contains NaN or inf: {array}")
    return array


def _check_within(name: str, q: FloatArray, limits: JointLimits) -> None:
    bad = (q < limits.lower - _LIMIT_TOLERANCE) | (q > limits.upper + _LIMIT_TOLERANCE)
    if bad.any():
        joints = [f"{limits.joint_names[i]}={q[i]:.4f}" for i in np.flatnonzero(bad)]
        raise PlanningError(f"{name} outside the joint limits: {', '.join(joints)}")


def _ruckig(
    start: tuple[FloatArray, FloatArray, FloatArray],
    goal: tuple[FloatArray, FloatArray, FloatArray],
    bounds: tuple[FloatArray, FloatArray, FloatArray],
    dt: float,
) -> Trajectory:
    """One offline, cycle-aligned ruckig solve (no waypoints, no cloud)."""
    dof = start[0].shape[0]
    inp = InputParameter(dof)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        a.tolist() for a in start
    )
    inp.target_position, inp.target_velocity, inp.target_acceleration = (a.tolist() for a in goal)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (a.tolist() for a in bounds)
    inp.duration_discretization = DurationDiscretization.Discrete
    trajectory = Trajectory(dof)
    try:
        result = Ruckig(dof, dt).calculate(inp, trajectory)
    except (RuckigError, ValueError) as exc:  # ValueError: a Result code the binding lacks
        raise PlanningError(f"ruckig rejected the input: {exc}") from exc
    if result != Result.Working:
        raise PlanningError(f"ruckig failed with {result}")
    if not trajectory.duration <= MAX_DURATION:
        raise PlanningError(f"duration {trajectory.duration} s exceeds ruckig's {MAX_DURATION} s")
    return trajectory


def _sample(
    trajectory: Trajectory, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sample t (N,), q, qd, qdd (N, dof) every dt up to the (cycle-aligned) duration."""
    count = round(trajectory.duration / dt)
    t = np.arange(count + 1) * dt
    states = np.array([trajectory.at_time(float(ti)) for ti in t])  # (N, 3, dof)
    return t, states[:, 0], states[:, 1], states[:, 2]


def plan_segment(
    q0: npt.ArrayLike,
    q1: npt.ArrayLike,
    limits: JointLimits,
    dt: float = CONTROL_PERIOD,
    v0: npt.ArrayLike | None = None,
    v1: npt.ArrayLike | None = None,
    speed_scale: float = 1.0,
    *,
    a0: npt.ArrayLike | None = None,
    a1: npt.ArrayLike | None = None,
) -> Segment:
    """Time-optimal joint-space segment from state (q0, v0, a0) to (q1, v1, a1).

    Args:
        q0, q1: (dof,) start and target positions [rad].
        limits: joint limits; velocity/acceleration/jerk are scaled by speed_scale^1/^2/^3
            (a uniformly slowed-down motion).
        dt: sample and controller period [s]; the duration is a whole number of periods.
        v0, v1: (dof,) start and target velocities [rad/s]; default 0.
        speed_scale: time scaling in (0, 1].
        a0, a1: (dof,) start and target accelerations [rad/s^2]; default 0.

    Returns:
        The sampled segment, t = k * dt, last sample exactly at the target state.

    Raises:
        PlanningError: NaN/inf or out-of-limit states, |v1| above the (scaled) limit, ruckig
            failure, or a position extremum outside the joint limits.
    """
    dof = limits.dof
    if not (math.isfinite(dt) and dt > 0):
        raise PlanningError(f"dt must be finite and > 0, got {dt}")
    if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
        raise PlanningError(f"speed_scale must be in (0, 1], got {speed_scale}")
    start = tuple(_vector(n, v, dof) for n, v in (("q0", q0), ("v0", v0), ("a0", a0)))
    goal = tuple(_vector(n, v, dof) for n, v in (("q1", q1), ("v1", v1), ("a1", a1)))
    _check_within("start q0", start[0], limits)
    _check_within("target q1", goal[0], limits)
    bounds = (limits.velocity * speed_scale, limits.acceleration * speed_scale**2,
              limits.jerk * speed_scale**3)  # fmt: skip
    if np.any(np.abs(goal[1]) > bounds[0]):
        raise PlanningError(f"target velocity {goal[1]} exceeds the limits {bounds[0]}")
    shortest = float(np.max(np.abs(goal[0] - start[0]) / bounds[0]))
    if shortest > MAX_DURATION:
        raise PlanningError(f"duration >= {shortest:.0f} s exceeds ruckig's {MAX_DURATION} s")
    trajectory = _ruckig(start, goal, bounds, dt)  # type: ignore[arg-type]
    for i, extremum in enumerate(trajectory.position_extrema):
        if extremum.min < limits.lower[i] - _LIMIT_TOLERANCE or (
            extremum.max > limits.upper[i] + _LIMIT_TOLERANCE
        ):
            raise PlanningError(
                f"{limits.joint_names[i]} would leave its limits [{limits.lower[i]:.4f}, "
                f"{limits.upper[i]:.4f}] (extrema {extremum.min:.4f}..{extremum.max:.4f})"
            )
    t, q, qd, qdd = _sample(trajectory, dt)
    return Segment(joint_names=limits.joint_names, t=t, q=q, qd=qd, qdd=qdd)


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
) -> Segment:
    """Straight TCP line (e.g. vertical descent or lift), rest to rest.

    Ruckig times a path parameter s in [0, 1] under the Cartesian limits; the TCP moves on the
    segment between the start pose (FK of ``q_start``) and ``world_T_tcp_end`` with its
    orientation interpolated geodesically; IK runs per sample seeded by the previous ones.

    Args:
        arm: "larm" or "rarm".
        q_start: (7,) start configuration [torso, J0..J5] [rad].
        world_T_tcp_end: (4, 4) end TCP pose in the world [m].
        limits: limits of the 7-DoF chain (see ``arm_limits``).
        line_limits: TCP speed/acceleration/jerk limits.
        dt: controller period [s].
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        ik_config: IK settings.
        max_deviation: largest accepted TCP distance from the line [m].
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        Segment with ``max_tcp_deviation`` set (FK of every sample vs the line).

    Raises:
        UnreachableError: a sample has no IK solution within the joint limits.
        PlanningError: bad input, joint velocity limit exceeded even after one slow-down, or a
            deviation above ``max_deviation``.
    """
    q_start = _vector("q_start", q_start, limits.dof)
    _check_within("start q_start", q_start, limits)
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
    scale = 1.0
    for _ in range(_SLOWDOWN_PASSES):  # later passes: slowed by the measured excess
        bounds = [min(linear / max(length, 1e-12), angular / max(angle, 1e-12)) * scale**p
                  for p, (linear, angular) in enumerate(
                      [(line_limits.speed, line_limits.angular_speed),
                       (line_limits.acceleration, line_limits.angular_acceleration),
                       (line_limits.jerk, line_limits.angular_jerk)], start=1)]  # fmt: skip
        profile = _ruckig((np.zeros(1), np.zeros(1), np.zeros(1)),
                          (np.ones(1), np.zeros(1), np.zeros(1)),
                          tuple(np.array([b]) for b in bounds), dt)  # type: ignore[arg-type]
        t, s = _sample(profile, dt)[:2]
        s = np.clip(s[:, 0], 0.0, 1.0)
        targets = np.repeat(start[None], t.shape[0], axis=0)
        targets[:, :3, 3] += s[:, None] * delta_p
        if angle > 0.0:
            targets[:, :3, :3] = start[:3, :3] @ so3_exp(s[:, None] * delta_r)
        q = track_path(arm, targets, q_start, s, use_torso=use_torso, config=ik_config,
                       tcp_offset=tcp_offset)  # fmt: skip
        excess = float(np.max(np.abs(np.diff(q, axis=0)) / dt / limits.velocity))
        if excess <= 1.0:
            break
        logger.info("line for %s exceeds joint velocity by x%.2f; slowing down", arm, excess)
        scale /= excess * 1.05
    else:
        raise PlanningError(f"line for {arm} exceeds joint velocity limits by x{excess:.2f}")
    _check_within("line sample", q.min(axis=0), limits)
    _check_within("line sample", q.max(axis=0), limits)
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


def chain(segments: Sequence[Segment], tolerance: float = 1e-9) -> Segment:
    """Concatenate segments state to state on one time base.

    Raises:
        PlanningError: no segments, different joints, or a jump in q, qd or qdd larger than
            ``tolerance`` at a junction (the next segment must start where the last ended).
    """
    if not segments:
        raise PlanningError("chain needs at least one segment")
    first = segments[0]
    dt = float(np.median(np.diff(first.t))) if first.t.shape[0] > 1 else None
    parts = [(first.t, first.q, first.qd, first.qdd)]
    offset = first.duration
    for index, (prev, nxt) in enumerate(zip(segments[:-1], segments[1:], strict=True), start=1):
        if nxt.joint_names != first.joint_names:
            raise PlanningError(f"segment {index} has joints {nxt.joint_names}")
        for name in ("q", "qd", "qdd"):
            jump = float(np.max(np.abs(getattr(nxt, name)[0] - getattr(prev, name)[-1])))
            if jump > tolerance:
                raise PlanningError(f"discontinuous {name} at junction {index}: {jump:.3g}")
        parts.append((nxt.t[1:] + offset, nxt.q[1:], nxt.qd[1:], nxt.qdd[1:]))
        offset += nxt.duration
    t, q, qd, qdd = (np.concatenate(arrays) for arrays in zip(*parts, strict=True))
    if dt is not None and np.any(np.abs(np.diff(t) - dt) > 1e-9):
        logger.debug("chained segments have different periods")
    return Segment(joint_names=first.joint_names, t=t, q=q, qd=qd, qdd=qdd)


def split_groups(segment: Segment, arm: ArmName) -> dict[JointGroup, JointTrajectory]:
    """Split a 7-DoF [torso, arm] segment into hrpsys ``torso`` and arm group trajectories.

    Returns:
        {"torso": (N, 1) trajectory, arm: (N, 6) trajectory}, both on ``segment.t``.
    """
    expected = GROUPS["torso"] + GROUPS[arm]
    if segment.joint_names != expected:
        raise PlanningError(f"expected joints {expected}, got {segment.joint_names}")
    return {
        "torso": JointTrajectory(group="torso", joint_names=GROUPS["torso"], t=segment.t,
                                 q=segment.q[:, :1], qd=segment.qd[:, :1]),
        arm: JointTrajectory(group=arm, joint_names=GROUPS[arm], t=segment.t,
                             q=segment.q[:, 1:], qd=segment.qd[:, 1:]),
    }  # fmt: skip


PICK_PHASES = ("approach", "descend", "lift", "transfer", "retreat")
"""Phase order of a pick: close the gripper after "descend", open it after "transfer"."""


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
) -> PickPlan:
    """Plan home -> pre-grasp -> straight descent -> lift -> over the drop pose -> home.

    Args:
        arm: "larm" or "rarm".
        q_home: (7,) home/observe configuration [torso, J0..J5] [rad].
        world_T_grasp: (4, 4) TCP grasp pose in the world [m] (tcp z = approach direction).
        world_T_drop: (4, 4) TCP pose above the drop tray in the world [m].
        limits: 7-DoF limits (``arm_limits``).
        pregrasp_height: height of the pre-grasp above the grasp along world z [m].
        lift_height: lift distance along world z [m].
        use_torso: let IK use CHEST_JOINT0; if False it stays at ``q_home[0]``.
        speed_scale: time scaling of the joint-space phases, in (0, 1].
        line_limits: TCP limits of the descent and the lift.
        ik_config: IK settings.
        dt: controller period [s].

    Returns:
        The plan; the caller closes the gripper after "descend" and opens it after "transfer".

    Raises:
        UnreachableError: an IK (grasp, pre-grasp, drop or a line sample) has no solution;
            the caller should try the next grasp candidate.
        PlanningError: any other planning failure.
    """
    q_home = _vector("q_home", q_home, limits.dof)
    up = np.eye(4)
    grasp_ik = solve_grasp_ik(arm, world_T_grasp, q_home, use_torso, config=ik_config)
    up[2, 3] = pregrasp_height
    pregrasp_ik = solve_grasp_ik(arm, up @ grasp_ik.world_T_tcp, grasp_ik.q, use_torso,
                                 config=replace(ik_config, allow_flip=False))  # fmt: skip
    line = {"line_limits": line_limits, "dt": dt, "use_torso": use_torso, "ik_config": ik_config}
    phases = {"approach": plan_segment(q_home, pregrasp_ik.q, limits, dt, speed_scale=speed_scale)}
    phases["descend"] = plan_cartesian_line(arm, pregrasp_ik.q, grasp_ik.world_T_tcp, limits,
                                            **line)  # type: ignore[arg-type]
    up[2, 3] = lift_height
    lifted = phases["descend"].q[-1]
    phases["lift"] = plan_cartesian_line(arm, lifted, up @ grasp_ik.world_T_tcp, limits,
                                         **line)  # type: ignore[arg-type]
    q_lifted = phases["lift"].q[-1]
    drop_ik = solve_grasp_ik(arm, world_T_drop, q_lifted, use_torso, config=ik_config)
    phases["transfer"] = plan_segment(q_lifted, drop_ik.q, limits, dt, speed_scale=speed_scale)
    phases["retreat"] = plan_segment(drop_ik.q, q_home, limits, dt, speed_scale=speed_scale)
    return PickPlan(arm=arm, phases=phases,
                    ik={"grasp": grasp_ik, "pregrasp": pregrasp_ik, "drop": drop_ik})
