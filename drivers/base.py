"""The driver interface shared by the simulated and the real NEXTAGE cell.

SI units at this boundary: rad, rad/s, m, s, N. Each adapter converts to device units inside.
Joint order is hrpsys's joint table order (``JOINT_NAMES``: CHEST, HEAD0-1, LARM0-5, RARM0-5);
groups are the real controller's: torso, head, larm, rarm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, Self, runtime_checkable

import numpy as np
import numpy.typing as npt

from drivers.errors import TrajectoryRejectedError
from planner.nextage import GROUPS, JOINT_BY_NAME, JOINT_NAMES
from planner.types import DepthFrame, Intrinsics, JointTrajectory

Arm = Literal["larm", "rarm"]
GripperCommand = Literal["open", "close"]
START_TOLERANCE = 0.01  # rad, MoveIt's allowed_start_tolerance
VELOCITY_TOLERANCE = 1e-6  # relative slack on velocity limits


@dataclass(frozen=True, slots=True)
class JointState:
    """Measured joint state.

    Attributes:
        position: (15,) joint positions [rad] in JOINT_NAMES order.
        velocity: (15,) joint velocities [rad/s].
        stamp: time of the measurement [s] (driver clock: sim time or monotonic).
    """

    position: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    stamp: float


@dataclass(frozen=True, slots=True)
class ExecutionReport:
    """What a trajectory execution actually did.

    Attributes:
        groups: executed groups.
        t: (N,) sample times [s] from the start.
        q_commanded: (N, 15) commanded positions [rad] (after the driver's own limiter).
        q_measured: (N, 15) measured positions [rad].
        planned_duration: [s].
        duration: executed duration [s].
        max_tracking_error: max |commanded - measured| over the moving joints [rad].
        velocity_limited: True if the driver's limiter had to clamp a command.
    """

    groups: tuple[str, ...]
    t: npt.NDArray[np.float64]
    q_commanded: npt.NDArray[np.float64]
    q_measured: npt.NDArray[np.float64]
    planned_duration: float
    duration: float
    max_tracking_error: float
    velocity_limited: bool


@dataclass(frozen=True, slots=True)
class GripperState:
    """Result of a gripper command.

    Attributes:
        arm: which hand.
        command: "open" or "close".
        width: finger gap reached [m] (measured in sim; nominal on hands without a sensor).
        measured: True if ``width`` comes from a sensor, False if it is the nominal value.
        duration: how long the stroke took [s], robot time the cycle spends on it (sim: the
            sim time it took to settle; real: the command's measured wall time, valve write
            and settle wait).
    """

    arm: Arm
    command: GripperCommand
    width: float
    measured: bool
    duration: float


@runtime_checkable
class CellDriver(Protocol):
    """A robot cell: arm joints, two grippers, one depth camera."""

    joint_names: tuple[str, ...]
    intrinsics: Intrinsics | None

    def connect(self) -> None:
        """Open connections; raises ConnectionFailedError with nothing half-initialised."""

    def disconnect(self) -> None:
        """Close connections (idempotent)."""

    def __enter__(self) -> Self:
        """``connect()``; returns the driver."""

    def __exit__(self, *exc: object) -> None:
        """``disconnect()``."""

    def read_joints(self) -> JointState:
        """The latest measured joint state."""

    def execute(self, trajectories: Sequence[JointTrajectory]) -> ExecutionReport:
        """Run one trajectory per group, on a shared time base, and block until done.

        Raises TrajectoryRejectedError before any motion, ExecutionFault after a stop.
        """

    def gripper(self, arm: Arm, command: GripperCommand) -> GripperState:
        """Open or close a pneumatic parallel gripper; blocks until it settled."""

    def capture(self) -> DepthFrame:
        """One depth frame (owns its array), stamped, metres, 0 = invalid."""

    def stop(self) -> None:
        """Stop all motion now and hold position."""


@dataclass(frozen=True, slots=True)
class Wrench:
    """A wrist force/torque reading, averaged while the arm holds still.

    Attributes:
        arm: which wrist.
        force: (3,) force [N] in the sensor frame (what the hand and its load exert).
        torque: (3,) torque [Nm] in the sensor frame.
        samples: readings averaged.
        window: how long the arm held still while they were taken [s] (robot time).
    """

    arm: Arm
    force: npt.NDArray[np.float64]
    torque: npt.NDArray[np.float64]
    samples: int
    window: float


@runtime_checkable
class ForceSensing(Protocol):
    """A cell whose wrists carry force/torque sensors (optional: a cell without them does not
    implement it, and the pick cycle then skips the load check)."""

    def has_wrist_sensor(self, arm: Arm) -> bool:
        """True if ``arm``'s wrist has a sensor this driver reads."""

    def measure_wrench(self, arm: Arm, window: float) -> Wrench:
        """Hold the arm still for ``window`` [s] and average its wrist sensor over it.

        Raises SensorUnavailableError if the arm has no sensor or no reading arrived.
        """


def validate_trajectories(trajectories: Sequence[JointTrajectory], q_now: npt.NDArray[np.float64],
                          speed_scale: float = 1.0, start_tolerance: float = START_TOLERANCE
                          ) -> float:
    """Check trajectories before sending them; return the common duration [s].

    Checks: known, distinct groups with all their joints in order; the same duration; every
    position inside the joint limits; finite-difference velocity within the real limits x
    ``speed_scale``; the first sample within ``start_tolerance`` of the measured state.

    Raises:
        TrajectoryRejectedError: with the first violation found.
    """
    if not trajectories:
        raise TrajectoryRejectedError("no trajectory given")
    seen: set[str] = set()
    durations = []
    for traj in trajectories:
        if traj.group not in GROUPS:
            raise TrajectoryRejectedError(
                f"unknown group {traj.group!r}; valid: {', '.join(GROUPS)}")
        if traj.group in seen:
            raise TrajectoryRejectedError(f"group {traj.group!r} given twice")
        seen.add(traj.group)
        if tuple(traj.joint_names) != tuple(GROUPS[traj.group]):
            raise TrajectoryRejectedError(
                f"group {traj.group} needs joints {GROUPS[traj.group]}, got {traj.joint_names}")
        durations.append(traj.duration)
        for col, name in enumerate(traj.joint_names):
            spec = JOINT_BY_NAME[name]
            q = traj.q[:, col]
            if q.min() < spec.lower - 1e-9 or q.max() > spec.upper + 1e-9:
                raise TrajectoryRejectedError(
                    f"{name} leaves its limits [{spec.lower:.4f}, {spec.upper:.4f}] rad "
                    f"(min {q.min():.4f}, max {q.max():.4f})")
            if len(q) > 1:
                v = np.abs(np.diff(q) / np.diff(traj.t)).max()
                vmax = spec.velocity * speed_scale
                if v > vmax * (1 + VELOCITY_TOLERANCE) + 1e-9:
                    raise TrajectoryRejectedError(
                        f"{name} velocity {v:.3f} rad/s exceeds {vmax:.3f} rad/s "
                        f"(limit {spec.velocity:.3f} x speed scale {speed_scale:g})")
            start_err = abs(q[0] - q_now[JOINT_NAMES.index(name)])
            if start_err > start_tolerance:
                raise TrajectoryRejectedError(
                    f"{name} starts {start_err:.4f} rad away from the measured state "
                    f"(tolerance {start_tolerance} rad)")
    if max(durations) - min(durations) > 1e-6:
        raise TrajectoryRejectedError(f"group trajectories differ in duration: {durations}")
    return float(max(durations))
