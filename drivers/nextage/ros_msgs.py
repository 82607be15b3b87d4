"""ROS 1 messages as rosbridge JSON: builders and strict parsers (no robot logic here).

ROS 1 rosbridge reads any time or duration that is not ``{"secs", "nsecs"}`` as 0 (a ROS 2
``{"sec", "nanosec"}`` point becomes a 1 ms jump), so only the ROS 1 form is written. Parsers
check every field's type and raise ``ValueError``; the client counts such messages as
rejected and the driver never acts on them.
"""

from __future__ import annotations

import base64
import binascii
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

JOINT_STATE_TYPE = "sensor_msgs/JointState"
GOAL_TYPE = "control_msgs/FollowJointTrajectoryActionGoal"
RESULT_TYPE = "control_msgs/FollowJointTrajectoryActionResult"
FEEDBACK_TYPE = "control_msgs/FollowJointTrajectoryActionFeedback"
STATUS_TYPE = "actionlib_msgs/GoalStatusArray"
CANCEL_TYPE = "actionlib_msgs/GoalID"
WRENCH_TYPE = "geometry_msgs/WrenchStamped"

# actionlib_msgs/GoalStatus
PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED = 0, 1, 2, 3, 4, 5
PREEMPTING, RECALLING, RECALLED, LOST = 6, 7, 8, 9
TERMINAL = frozenset({PREEMPTED, SUCCEEDED, ABORTED, REJECTED, RECALLED, LOST})
STATUS_NAMES = ("PENDING", "ACTIVE", "PREEMPTED", "SUCCEEDED", "ABORTED", "REJECTED",
                "PREEMPTING", "RECALLING", "RECALLED", "LOST")
ZERO_TIME = {"secs": 0, "nsecs": 0}


def ros_time(t: float) -> dict[str, int]:
    """Seconds -> ROS 1 ``{"secs", "nsecs"}`` (non-negative)."""
    if not (math.isfinite(t) and t >= 0):
        raise ValueError(f"time must be finite and >= 0, got {t}")
    secs = int(math.floor(t))
    nsecs = int(round((t - secs) * 1e9))
    if nsecs >= 1_000_000_000:
        secs, nsecs = secs + 1, nsecs - 1_000_000_000
    return {"secs": secs, "nsecs": nsecs}


def as_int(value: Any, what: str) -> int:
    """``value`` if it is a JSON integer (not a bool), else ValueError naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    return value


def as_str(value: Any, what: str) -> str:
    """``value`` if it is a string, else ValueError."""
    if not isinstance(value, str):
        raise ValueError(f"{what} must be a string, got {value!r}")
    return value


def uint8_list(value: Any, what: str) -> list[int]:
    """A ``uint8[]`` field as rosbridge sends it (a base64 string, or a list of 0..255)."""
    if isinstance(value, str):
        try:
            return list(base64.b64decode(value, validate=True))
        except (binascii.Error, ValueError) as e:
            raise ValueError(f"{what}: not base64 ({e})") from e
    if isinstance(value, list) and all(
            isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in value):
        return list(value)
    raise ValueError(f"{what} must be uint8[] (base64 or a list of 0..255), got {value!r:.60}")


def as_dict(value: Any, what: str) -> dict[str, Any]:
    """``value`` if it is a JSON object, else ValueError."""
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be an object, got {value!r}")
    return value


def parse_time(value: Any) -> float:
    """ROS 1 ``{"secs", "nsecs"}`` -> seconds (ValueError for anything else)."""
    d = as_dict(value, "time")
    return as_int(d.get("secs"), "secs") + as_int(d.get("nsecs"), "nsecs") * 1e-9


def header(frame_id: str = "") -> dict[str, Any]:
    """A std_msgs/Header with a zero stamp."""
    return {"seq": 0, "stamp": dict(ZERO_TIME), "frame_id": frame_id}


def as_floats(values: Any, n: int, what: str) -> npt.NDArray[np.float64]:
    """(n,) finite float64 from a JSON list of n numbers, else ValueError."""
    if not isinstance(values, list) or len(values) != n or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise ValueError(f"{what} must be a list of {n} numbers")
    out = np.array(values, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{what} contains NaN or inf")
    return out


def _vector3(value: Any, what: str) -> npt.NDArray[np.float64]:
    v = as_dict(value, what)
    return as_floats([v.get("x"), v.get("y"), v.get("z")], 3, what)


def parse_wrench(msg: dict[str, Any]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """geometry_msgs/WrenchStamped -> (force (3,) [N], torque (3,) [Nm]) in its frame."""
    wrench = as_dict(as_dict(msg, "WrenchStamped").get("wrench"), "WrenchStamped.wrench")
    return (_vector3(wrench.get("force"), "WrenchStamped.wrench.force"),
            _vector3(wrench.get("torque"), "WrenchStamped.wrench.torque"))


def wrench_message(force: npt.ArrayLike, torque: npt.ArrayLike,
                   frame_id: str = "") -> dict[str, Any]:
    """geometry_msgs/WrenchStamped of ``force`` (3,) [N] and ``torque`` (3,) [Nm]."""
    f, t = (np.asarray(v, dtype=np.float64).tolist() for v in (force, torque))
    return {"header": header(frame_id), "wrench": {
        "force": dict(zip("xyz", f, strict=True)), "torque": dict(zip("xyz", t, strict=True))}}


def parse_joint_state(msg: dict[str, Any]) -> tuple[list[str], npt.NDArray[np.float64],
                                                    npt.NDArray[np.float64] | None]:
    """sensor_msgs/JointState -> (names, positions [rad], velocities [rad/s] or None)."""
    names = msg.get("name")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ValueError("JointState.name must be a list of strings")
    if len(set(names)) != len(names):
        raise ValueError("JointState.name has duplicates")
    pos = as_floats(msg.get("position"), len(names), "JointState.position")
    vel_raw = msg.get("velocity")
    vel = as_floats(vel_raw, len(names), "JointState.velocity") if vel_raw else None
    return names, pos, vel


def goal_message(goal_id: str, joint_names: tuple[str, ...], t: npt.NDArray[np.float64],
                 q: npt.NDArray[np.float64], first_point_time: float) -> dict[str, Any]:
    """control_msgs/FollowJointTrajectoryActionGoal with positions and time_from_start only.

    Args:
        goal_id: unique actionlib goal id.
        joint_names: all joints of the group (the bridge rejects partial goals silently).
        t: (N,) times from start [s]; a point at t = 0 is dropped (the bridge starts from its
            current reference; a t = 0 point would be a 1 ms jump).
        q: (N, dof) positions [rad].
        first_point_time: time given to a single remaining point at t = 0 [s].
    """
    keep = t > 1e-9
    times, rows = (t[keep], q[keep]) if keep.any() else (np.array([first_point_time]), q[-1:])
    points = [{"positions": [float(x) for x in row], "velocities": [], "accelerations": [],
               "effort": [], "time_from_start": ros_time(float(ti))}
              for ti, row in zip(times, rows, strict=True)]
    return {
        "header": header(),
        "goal_id": {"stamp": dict(ZERO_TIME), "id": goal_id},
        "goal": {"trajectory": {"header": header(), "joint_names": list(joint_names),
                                "points": points},
                 "path_tolerance": [], "goal_tolerance": [],
                 "goal_time_tolerance": dict(ZERO_TIME)},
    }


def cancel_message(goal_id: str = "") -> dict[str, Any]:
    """actionlib_msgs/GoalID; an empty id with a zero stamp cancels every goal."""
    return {"stamp": dict(ZERO_TIME), "id": goal_id}


@dataclass(frozen=True, slots=True)
class GoalStatus:
    """One goal's state as read from a status, result or feedback message."""

    goal_id: str
    status: int
    text: str = ""
    error_code: int | None = None
    error_string: str = ""


def _goal_status(value: Any) -> GoalStatus:
    d = as_dict(value, "GoalStatus")
    gid = as_str(as_dict(d.get("goal_id"), "goal_id").get("id"), "goal_id.id")
    status = as_int(d.get("status"), "GoalStatus.status")
    if not 0 <= status < len(STATUS_NAMES):
        raise ValueError(f"GoalStatus.status {status} out of range")
    return GoalStatus(gid, status, as_str(d.get("text", ""), "GoalStatus.text"))


def parse_status_array(msg: dict[str, Any]) -> list[GoalStatus]:
    """actionlib_msgs/GoalStatusArray -> statuses."""
    items = msg.get("status_list")
    if not isinstance(items, list):
        raise ValueError("GoalStatusArray.status_list must be a list")
    return [_goal_status(s) for s in items]


def parse_result(msg: dict[str, Any]) -> GoalStatus:
    """FollowJointTrajectoryActionResult -> status with the result's error code."""
    st = _goal_status(msg.get("status"))
    res = as_dict(msg.get("result", {}), "result")
    code = as_int(res.get("error_code", 0), "error_code")
    return GoalStatus(st.goal_id, st.status, st.text, code,
                      as_str(res.get("error_string", ""), "error_string"))


def parse_feedback_id(msg: dict[str, Any]) -> str:
    """The goal id a FollowJointTrajectoryActionFeedback refers to."""
    return _goal_status(msg.get("status")).goal_id
