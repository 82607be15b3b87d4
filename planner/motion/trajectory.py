"""Time-optimal, jerk-limited joint trajectories (ruckig, offline): limits, segments, chaining.

The only module that imports ruckig; ``planner.motion.cartesian`` times its path parameter through
``plan_segment`` on a 1-DoF ``JointLimits``. Rules for the community build (docs/twin-physics.md
§9): ``Ruckig`` is always built with zero waypoints and ``intermediate_positions``
is never set (either would call ruckig's cloud API); position limits are ignored by ruckig, so
every segment's ``position_extrema`` is checked here; ``calculate()`` succeeds with
``Result.Working``; bad inputs raise ``RuckigError``, converted to ``PlanningError``.
Segments are rest-to-rest or state-to-state and whole controller cycles long
(``DurationDiscretization.Discrete``), so ``chain`` keeps v and a continuous at junctions.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, RuckigError, Trajectory

from planner.errors import PlanningError
from planner.nextage import (
    ACCELERATION_PER_VELOCITY,
    GROUPS,
    JERK_PER_ACCELERATION,
    ArmName,
    arm_chain,
)
from planner.types import JointGroup, JointTrajectory

logger = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

CONTROL_PERIOD = 0.005  # [s] hrpsys control period (200 Hz)
MAX_DURATION = 7e3  # [s] longest duration ruckig supports
_LIMIT_TOLERANCE = 1e-9  # [rad] slack on position limit checks
START_LIMIT_SLACK = 1e-3  # [rad] measured start states this close beyond a limit are clipped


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

    Velocity = VRML ``uvlimit``; acceleration and jerk are the assumed factors of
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


def joint_vector(name: str, value: npt.ArrayLike | None, dof: int) -> FloatArray:
    """``value`` as a validated (dof,) float64 array (zeros if None).

    Raises:
        PlanningError: wrong shape, NaN or inf (the message names ``name``).
    """
    array = np.zeros(dof) if value is None else np.asarray(value, dtype=np.float64)
    if array.shape != (dof,):
        raise PlanningError(f"{name} must have shape ({dof},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise PlanningError(f"{name} contains NaN or inf: {array}")
    return array


def check_within(name: str, q: FloatArray, limits: JointLimits) -> None:
    """Raise PlanningError naming every joint of q (dof,) [rad] outside ``limits``."""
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
    start = (joint_vector("q0", q0, dof), joint_vector("v0", v0, dof), joint_vector("a0", a0, dof))
    goal = (joint_vector("q1", q1, dof), joint_vector("v1", v1, dof), joint_vector("a1", a1, dof))
    # A measured start state resting on a limit can read a hair beyond it (servo and sensor
    # noise); pull it inside rather than refuse to move away from the limit.
    q_start = np.clip(start[0], limits.lower, limits.upper)
    if np.max(np.abs(q_start - start[0])) <= START_LIMIT_SLACK:
        start = (q_start, start[1], start[2])
    check_within("start q0", start[0], limits)
    check_within("target q1", goal[0], limits)
    bounds = (limits.velocity * speed_scale, limits.acceleration * speed_scale**2,
              limits.jerk * speed_scale**3)  # fmt: skip
    if np.any(np.abs(goal[1]) > bounds[0]):
        raise PlanningError(f"target velocity {goal[1]} exceeds the limits {bounds[0]}")
    shortest = float(np.max(np.abs(goal[0] - start[0]) / bounds[0]))
    if shortest > MAX_DURATION:
        raise PlanningError(f"duration >= {shortest:.0f} s exceeds ruckig's {MAX_DURATION} s")
    trajectory = _ruckig(start, goal, bounds, dt)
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


def rebase(segment: Segment, q_start: npt.ArrayLike, limits: JointLimits,
           speed_scale: float = 1.0) -> Segment:
    """``segment`` re-planned to start at ``q_start`` (dof,) [rad] and end where it ended.

    The start offset is blended out along the segment's own timing with a quintic weight
    (zero velocity and acceleration at both ends), so the result is still rest to rest, ends
    exactly at the same state, and stays within ``|q_start - q[0]|`` of the planned path
    (joint space). For a small gap between where the arm is and where a phase was planned
    to start (the hand pushed aside by parts while closing).

    Raises:
        PlanningError: a zero-length segment, a shape mismatch, or a sample outside the
            joint limits or above the velocity limits x ``speed_scale``.
    """
    q_start = joint_vector("q_start", q_start, limits.dof)
    if segment.q.shape[1] != limits.dof or segment.t.shape[0] < 2 or segment.duration <= 0:
        raise PlanningError("rebase needs a segment of the limits' joints with a duration > 0")
    offset = q_start - segment.q[0]
    duration = segment.duration
    tau = (segment.t / duration)[:, None]
    weight = 1 - (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    d_weight = -(30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    dd_weight = -(60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    q = segment.q + weight * offset
    qd = segment.qd + d_weight * offset
    qdd = segment.qdd + dd_weight * offset
    check_within("rebased sample", q.min(axis=0), limits)
    check_within("rebased sample", q.max(axis=0), limits)
    velocity = np.abs(np.diff(q, axis=0)) / np.diff(segment.t)[:, None]
    if np.any(velocity > limits.velocity * speed_scale):
        j = int(np.argmax(velocity.max(axis=0) / limits.velocity))
        raise PlanningError(f"rebased segment moves {limits.joint_names[j]} faster than its "
                            f"limit x speed scale {speed_scale:g}")
    # (a line's max_tcp_deviation no longer holds: the start leaves the line)
    return Segment(joint_names=segment.joint_names, t=segment.t, q=q, qd=qd, qdd=qdd)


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
