"""The robot behind the loopback bridge: goals played like hrpsys_ros_bridge plays them.

A goal's points are interpolated linearly from the joint positions at its arrival (the
SequencePlayer queue); durations are the differences of ``time_from_start``, clamped to
>= 1 ms; joints are mapped by name; a goal that lacks joints of its group stays ACTIVE for
ever and moves nothing (what the real bridge does, HrpsysJointTrajectoryBridge.cpp); a new
goal preempts the group's current one; a cancel stops the group where it is.
"""

from __future__ import annotations

import base64
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.nextage import ros_msgs as rm
from planner.nextage import GROUPS, JOINT_NAMES, POSE_ORDER, named_pose
from planner.types import JointGroup

log = logging.getLogger(__name__)
Finished = tuple[JointGroup, str, int, str, int]  # group, goal id, status, text, error_code
STATUS_MEMORY = 5.0  # s a terminal goal stays in the status list (actionlib keeps them ~5 s)


@dataclass
class Motion:
    """One goal being played."""

    goal_id: str
    cols: npt.NDArray[np.intp]
    times: npt.NDArray[np.float64]
    points: npt.NDArray[np.float64]
    start: float
    hang: bool = False


@dataclass
class LoopbackFaults:
    """Fault injection switches (set them at any time from the test thread).

    Attributes:
        drop_after_goal: abruptly close every connection this long [s] after a goal arrives.
        mute: send nothing at all (a network partition: the socket stays open).
        joint_states: False stops the joint-state stream (stale state).
        result_delay: extra seconds before a finished goal reports SUCCEEDED (slow reply).
        hang_goals: goals stay ACTIVE for ever; ignore_goals: goals are never acknowledged.
        abort_after: abort goals this long [s] after they start (controller error).
        service_delay: seconds before a service answers; service_mode: "ok", "false"
            (operation_return false), "fail" (result false), "wrong_id", "duplicate",
            "wrong_service", "wrong_type" (values not an object), "none" (never answers;
            the write is still applied). read_mode (readDigitalOutput): "ok", "none" (never
            answers), "missing" (the service does not exist).
    """

    drop_after_goal: float | None = None
    mute: bool = False
    joint_states: bool = True
    result_delay: float = 0.0
    hang_goals: bool = False
    ignore_goals: bool = False
    abort_after: float | None = None
    service_delay: float = 0.0
    service_mode: str = "ok"
    read_mode: str = "ok"


def dio_bytes(value: Any) -> list[int]:
    """uint8[] as rosbridge accepts it: a base64 string or a list of ints."""
    return list(base64.b64decode(value)) if isinstance(value, str) else [int(v) for v in value]


def off_pose() -> npt.NDArray[np.float64]:
    """(15,) the NEXTAGE "off" pose in JOINT_NAMES order [rad] (where the twin starts)."""
    pose = dict(zip(POSE_ORDER, named_pose("off"), strict=True))
    return np.array([pose[n] for n in JOINT_NAMES])


class LoopbackRobot:
    """Joint positions [rad] (JOINT_NAMES order) moved by goals; actionlib status per group."""

    def __init__(self, q0: npt.NDArray[np.float64], time_scale: float = 1.0) -> None:
        self.q = np.array(q0, dtype=np.float64)
        self.time_scale = time_scale
        self.motions: dict[JointGroup, Motion] = {}
        self.status: dict[JointGroup, dict[str, tuple[int, float]]] = {g: {} for g in GROUPS}

    def _end(self, group: JointGroup, gid: str, status: int, text: str, now: float,
             code: int = 0) -> Finished:
        self.status[group][gid] = (status, now)
        return group, gid, status, text, code

    def on_goal(self, group: JointGroup, msg: dict[str, Any], now: float, hang: bool = False
                ) -> list[Finished]:
        """Start a FollowJointTrajectoryActionGoal; returns the preempted goal, if any."""
        gid = rm.as_str(msg["goal_id"]["id"], "goal id")
        traj = msg["goal"]["trajectory"]
        names = list(traj["joint_names"])
        times = [rm.parse_time(p["time_from_start"]) for p in traj["points"]]
        pos = np.array([p["positions"] for p in traj["points"]], dtype=np.float64)
        out = []
        old = self.motions.pop(group, None)
        if old is not None:
            out.append(self._end(group, old.goal_id, rm.PREEMPTED, "preempted", now))
        cols = np.array([JOINT_NAMES.index(n) for n in GROUPS[group]])
        complete = sorted(names) == sorted(GROUPS[group]) and len(times) > 0
        if complete:
            pos = pos[:, [names.index(n) for n in GROUPS[group]]]
            t = np.maximum.accumulate(np.maximum(np.array(times), 1e-3))
        else:
            log.error("loopback: %s goal lacks joints of the group; it stays ACTIVE", group)
            pos, t = np.empty((0, len(cols))), np.empty(0)
        self.motions[group] = Motion(gid, cols, np.r_[0.0, t], np.vstack([self.q[cols], pos]),
                                     now, hang=hang or not complete)
        self.status[group][gid] = (rm.ACTIVE, 0.0)
        return out

    def on_cancel(self, group: JointGroup, gid: str, now: float) -> list[Finished]:
        """Cancel the group's goal (``gid`` or "" for all): it stops where it is."""
        m = self.motions.get(group)
        if m is None or gid not in ("", m.goal_id):
            return []
        del self.motions[group]
        return [self._end(group, m.goal_id, rm.PREEMPTED, "canceled", now)]

    def advance(self, now: float, result_delay: float = 0.0, abort_after: float | None = None
                ) -> list[Finished]:
        """Move every group to time ``now`` [s, monotonic]; returns goals that ended."""
        out = []
        for group, m in list(self.motions.items()):
            if len(m.times) > 1:
                tau = (now - m.start) * self.time_scale
                self.q[m.cols] = [np.interp(tau, m.times, m.points[:, j])
                                  for j in range(len(m.cols))]
            if abort_after is not None and now - m.start >= abort_after:
                del self.motions[group]
                out.append(self._end(group, m.goal_id, rm.ABORTED, "servo off (injected)", now,
                                     code=-1))
            elif not m.hang and now >= m.start + m.times[-1] / self.time_scale + result_delay:
                del self.motions[group]
                out.append(self._end(group, m.goal_id, rm.SUCCEEDED, "", now))
        return out

    def status_list(self, group: JointGroup, now: float) -> list[dict[str, Any]]:
        """actionlib_msgs/GoalStatus entries of ``group`` (terminal ones for a few seconds)."""
        goals = self.status[group]
        for gid in [g for g, (_, t) in goals.items() if t and now - t > STATUS_MEMORY]:
            del goals[gid]
        return [{"goal_id": {"stamp": dict(rm.ZERO_TIME), "id": gid}, "status": s, "text": ""}
                for gid, (s, _) in goals.items()]
