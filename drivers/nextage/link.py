"""The ROS side of the real driver: joint-state cache, actionlib goals, cancel and hold.

``NextageLink`` owns one rosbridge connection and knows the hrpsys_ros_bridge names; it
holds no safety policy (that is ``drivers.nextage.driver.NextageDriver``). Subscription callbacks
run in the client's reader thread and update state under one condition variable, which the
driver waits on.
"""

from __future__ import annotations

import collections
import functools
import itertools
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.base import ExecutionReport, validate_trajectories
from drivers.errors import ConnectionFailedError, TrajectoryRejectedError
from drivers.nextage import ros_msgs as rm
from drivers.nextage.config import NextageConfig
from drivers.nextage.rosbridge import RosbridgeClient
from planner.nextage import GROUPS, JOINT_NAMES
from planner.types import JointGroup, JointTrajectory

INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}
Samples = list[tuple[float, npt.NDArray[np.float64]]]  # (monotonic t [s], (15,) q [rad])


@dataclass
class Goal:
    """One sent goal and what the robot said about it."""

    goal_id: str
    group: JointGroup
    sent: float
    accepted: bool = False
    final: rm.GoalStatus | None = None
    cancelled: bool = False  # a stop already cancelled it and held its group
    t: npt.NDArray[np.float64] | None = None  # the sent waypoints: times from start [s]
    q: npt.NDArray[np.float64] | None = None  # (N, dof) positions [rad]

    def setpoint(self, now: float) -> npt.NDArray[np.float64] | None:
        """The commanded position of the group at monotonic ``now`` (the sent trajectory,
        interpolated on the send time base; its end once finished), or None if unknown."""
        if self.t is None or self.q is None or not len(self.t):
            return None
        tau = now - self.sent
        return np.array([np.interp(tau, self.t, self.q[:, j]) for j in range(self.q.shape[1])])


@dataclass(frozen=True, slots=True)
class StopRecord:
    """What one stop did: monotonic time, goals cancelled, groups held, reached the robot.

    ``no_hold`` says why no hold goal was sent for the cancelled goals (empty if held or
    nothing was moving).
    """

    t: float
    cancelled: tuple[str, ...]
    held: tuple[str, ...]
    sent: bool
    no_hold: str = ""


WRENCH_SAMPLES = 2000  # per wrist: 2 s of a 1 kHz sensor, 20 s at 100 Hz


class NextageLink:
    """Bridge connection, joint states [rad] in JOINT_NAMES order, goal bookkeeping."""

    def __init__(self, config: NextageConfig, cond: threading.Condition) -> None:
        self.config = config
        self.cond = cond
        self.client = RosbridgeClient(config.host, config.port,
                                      connect_timeout=config.connect_timeout,
                                      proxy=config.proxy)
        self.q: npt.NDArray[np.float64] | None = None
        self.qd = np.zeros(len(JOINT_NAMES))
        self.t_state = -np.inf  # monotonic receive time of the newest joint state
        self.goals: dict[str, Goal] = {}  # goals we wait on
        self.samples: Samples | None = None
        self._status_seen: set[str] = set()
        # arm -> recent (monotonic receive time, force (3,) [N], torque (3,) [Nm]) samples
        self.wrenches: dict[str, collections.deque[tuple[float, npt.NDArray[np.float64],
                                                        npt.NDArray[np.float64]]]] = {
            arm: collections.deque(maxlen=WRENCH_SAMPLES) for arm in config.wrench_topics}
        self._ids = itertools.count(1)
        self._session = uuid.uuid4().hex[:6]

    # ---- connection ---------------------------------------------------------------------
    def open(self) -> None:
        """Connect, subscribe, advertise; wait for a joint state and every group's status.

        Raises:
            ConnectionFailedError: (the client is closed again before raising).
        """
        c, client = self.config, self.client
        client.connect()
        try:
            client.subscribe(c.joint_states_topic, rm.JOINT_STATE_TYPE, self._on_joint_state,
                             throttle_rate=c.joint_states_throttle)
            for g in c.groups:
                ns = c.action(g)
                client.advertise(f"{ns}/goal", rm.GOAL_TYPE)
                client.advertise(f"{ns}/cancel", rm.CANCEL_TYPE)
                client.subscribe(f"{ns}/status", rm.STATUS_TYPE,
                                 functools.partial(self._on_status, g))
                client.subscribe(f"{ns}/result", rm.RESULT_TYPE, self._on_result)
                client.subscribe(f"{ns}/feedback", rm.FEEDBACK_TYPE, self._on_feedback,
                                 throttle_rate=100)
            for arm, topic in c.wrench_topics.items():
                client.subscribe(topic, rm.WRENCH_TYPE, functools.partial(self._on_wrench, arm))
            deadline = time.monotonic() + c.first_state_timeout
            with self.cond:
                while self.q is None or len(self._status_seen) < len(c.groups):
                    left = deadline - time.monotonic()
                    if left <= 0 or client.closed.is_set():
                        missing = [g for g in c.groups if g not in self._status_seen]
                        what = ([c.joint_states_topic] if self.q is None else []) + \
                            [f"{c.action(g)}/status" for g in missing]
                        raise ConnectionFailedError(
                            f"rosbridge {client.url} is up but nothing on {', '.join(what)} "
                            f"within {c.first_state_timeout:.1f} s "
                            f"({client.close_reason or 'is hrpsys_ros_bridge running?'})")
                    self.cond.wait(min(left, 0.05))
        except BaseException:
            client.close()
            raise

    def close(self) -> None:
        """Close the connection (idempotent)."""
        self.client.close()

    # ---- subscriptions (reader thread) --------------------------------------------------
    def _on_joint_state(self, msg: dict) -> None:
        names, pos, vel = rm.parse_joint_state(msg)
        cols = [INDEX.get(n, -1) for n in names]
        if sorted(i for i in cols if i >= 0) != list(range(len(JOINT_NAMES))):
            raise ValueError(f"JointState lacks joints: {sorted(set(JOINT_NAMES) - set(names))}")
        q, qd = np.empty(len(JOINT_NAMES)), np.zeros(len(JOINT_NAMES))
        for k, i in enumerate(cols):
            if i >= 0:
                q[i] = pos[k]
                qd[i] = vel[k] if vel is not None else 0.0
        now = time.monotonic()
        with self.cond:
            self.q, self.qd, self.t_state = q, qd, now
            if self.samples is not None:
                self.samples.append((now, q))
            self.cond.notify_all()

    def _on_wrench(self, arm: str, msg: dict[str, Any]) -> None:
        force, torque = rm.parse_wrench(msg)
        with self.cond:
            self.wrenches[arm].append((time.monotonic(), force, torque))

    def _on_status(self, group: JointGroup, msg: dict[str, Any]) -> None:
        statuses = rm.parse_status_array(msg)
        with self.cond:
            self._status_seen.add(group)
            for s in statuses:
                goal = self.goals.get(s.goal_id)
                if goal is not None:
                    goal.accepted = True
                    if s.status in rm.TERMINAL and goal.final is None:
                        goal.final = s
            self.cond.notify_all()

    def _on_result(self, msg: dict) -> None:
        res = rm.parse_result(msg)
        with self.cond:
            goal = self.goals.get(res.goal_id)
            if goal is not None:
                goal.accepted = True
                goal.final = res  # the result carries the error code: it wins over status
                self.cond.notify_all()

    def _on_feedback(self, msg: dict) -> None:
        gid = rm.parse_feedback_id(msg)
        with self.cond:
            if gid in self.goals:
                self.goals[gid].accepted = True

    # ---- commands -----------------------------------------------------------------------
    def new_id(self, group: str, kind: str = "") -> str:
        """A goal id unique across driver sessions, e.g. ``tt-3fa2c1-larm-0007``."""
        return f"tt-{self._session}-{group}{kind}-{next(self._ids):04d}"

    def send_goals(self, goals: Sequence[tuple[JointGroup, npt.NDArray[np.float64],
                                                npt.NDArray[np.float64]]],
                   q_now: npt.NDArray[np.float64]) -> list[Goal]:
        """Register and publish one goal per (group, t (N,), q (N, dof)); start sampling.

        Raises:
            BridgeClosedError: the connection is gone (registered goals stay for ``stop``).
        """
        msgs, sent = [], []
        t0 = time.monotonic()
        for group, t, q in goals:
            gid = self.new_id(group)
            msgs.append((group, rm.goal_message(gid, GROUPS[group], t, q,
                                                self.config.hold_time)))
            sent.append(Goal(gid, group, t0, t=np.asarray(t, float), q=np.asarray(q, float)))
        with self.cond:
            self.samples = [(t0, q_now)]
            self.goals.update({g.goal_id: g for g in sent})
        for group, msg in msgs:
            self.client.publish(f"{self.config.action(group)}/goal", msg)
        return sent

    def forget(self, goals: Sequence[Goal]) -> Samples:
        """Stop waiting on ``goals``; return the joint samples recorded since they were sent."""
        with self.cond:
            samples, self.samples = self.samples or [], None
            for g in goals:
                self.goals.pop(g.goal_id, None)
        return samples

    def cancel_and_hold(self, hold: bool = True) -> StopRecord:
        """Cancel our goals by id and every goal per group; hold where we commanded.

        The hold is a 1-point goal per moving group at its *commanded setpoint* now (the sent
        trajectory on the send time base, never a measured pose). The controller's reference
        is close to it, not on it: it started when the goal arrived and stopped when the
        cancel arrived (or, on a bridge that keeps playing a cancelled trajectory, runs on), so
        the hold moves the arm by what it runs in those latencies (1-2 mrad over
        ``hold_time`` against a rosbridge emulator). It is sent only if it passes
        ``validate_trajectories`` as the motion [fresh measured state -> setpoint] in
        ``hold_time`` (the worst case should the reference be at the measured state), with
        the driver's speed scale and start tolerance. ``hold=False`` (stale joint states: the
        robot cannot be seen) or a failed check sends the cancels only and lets the
        controller stop; the reason is in ``StopRecord.no_hold``. Goals a previous stop
        already handled are not cancelled or held again.

        Returns:
            What was sent.

        Raises:
            BridgeClosedError: nothing could be sent.
        """
        c, client = self.config, self.client
        now = time.monotonic()
        with self.cond:
            active = [g for g in self.goals.values() if not g.cancelled]
            for g in active:
                g.cancelled = True
            fresh = self.q is not None and now - self.t_state <= c.state_max_age
            q_meas = None if self.q is None else self.q.copy()
        holds: list[JointTrajectory] = []
        no_hold = ""
        if active:
            if not hold:
                no_hold = "hold not allowed (joint states stale): cancel only"
            elif not fresh or q_meas is None:
                no_hold = "no fresh joint state to check a hold against: cancel only"
            else:
                holds, no_hold = hold_trajectories(active, now, q_meas, c)
        for g in active:
            client.publish(f"{c.action(g.group)}/cancel", rm.cancel_message(g.goal_id))
        for group in c.groups:
            client.publish(f"{c.action(group)}/cancel", rm.cancel_message())
        for h in holds:
            client.publish(f"{c.action(h.group)}/goal", rm.goal_message(
                self.new_id(h.group, "-hold"), GROUPS[h.group], np.array([0.0]), h.q[-1:],
                c.hold_time))
        return StopRecord(time.monotonic(), tuple(g.goal_id for g in active),
                          tuple(sorted(h.group for h in holds)), sent=True, no_hold=no_hold)


def hold_trajectories(goals: Sequence[Goal], now: float, q_measured: npt.NDArray[np.float64],
                      config: NextageConfig) -> tuple[list[JointTrajectory], str]:
    """Hold motions for the groups of ``goals``: (trajectories, "") or ([], why not).

    Each is [measured -> commanded setpoint at ``now``] over ``config.hold_time``, checked by
    ``validate_trajectories`` (limits, velocity x speed scale, start) like every motion.
    """
    trajs: list[JointTrajectory] = []
    for g in sorted({g.group: g for g in goals}.values(), key=lambda g: g.group):
        target = g.setpoint(now)
        if target is None:
            return [], f"{g.group}: commanded setpoint unknown: cancel only"
        start = q_measured[[INDEX[n] for n in GROUPS[g.group]]]
        trajs.append(JointTrajectory(group=g.group, joint_names=GROUPS[g.group],
                                     t=np.array([0.0, config.hold_time]),
                                     q=np.vstack([start, target])))
    try:
        validate_trajectories(trajs, q_measured, config.speed_scale, config.start_tolerance)
    except TrajectoryRejectedError as e:
        return [], f"hold refused by the limit checks ({e}): cancel only"
    return trajs, ""


def resample(traj: JointTrajectory, period: float) -> tuple[npt.NDArray[np.float64],
                                                            npt.NDArray[np.float64]]:
    """Waypoints (t (M,), q (M, dof)) to send: every sample if ``period`` is 0."""
    if period <= 0 or len(traj.t) < 3:
        return traj.t, traj.q
    grid = np.unique(np.r_[np.arange(0.0, traj.duration, period), traj.duration])
    return grid, np.column_stack([np.interp(grid, traj.t, traj.q[:, j])
                                  for j in range(traj.q.shape[1])])


def execution_report(trajectories: Sequence[JointTrajectory], q_now: npt.NDArray[np.float64],
                     samples: Samples, t0: float, t_end: float, planned: float
                     ) -> ExecutionReport:
    """What ran: measured joint states against the plan, on the send time base."""
    t = np.array([max(s[0] - t0, 0.0) for s in samples])
    measured = np.array([s[1] for s in samples])
    commanded = np.tile(q_now, (len(t), 1))
    moving = np.zeros(len(JOINT_NAMES), bool)
    for traj in trajectories:
        for col, name in enumerate(traj.joint_names):
            commanded[:, INDEX[name]] = np.interp(t, traj.t, traj.q[:, col])
            moving[INDEX[name]] = True
    err = np.abs(measured - commanded)[:, moving]
    return ExecutionReport(
        groups=tuple(tr.group for tr in trajectories), t=t, q_commanded=commanded,
        q_measured=measured, planned_duration=planned, duration=float(t_end - t0),
        max_tracking_error=float(err.max()) if err.size else 0.0, velocity_limited=False)
