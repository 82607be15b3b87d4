"""The real NEXTAGE OPEN behind the driver interface, through rosbridge and hrpsys_ros_bridge.

Wire (ROS 1, rosbridge v2 JSON; see docs/real-robot.md):

* ``/joint_states`` (sensor_msgs/JointState), mapped by name (the robot sends joint-id order).
* One FollowJointTrajectory goal per group on ``/<group>_controller/follow_joint_trajectory_action``
  (actionlib topics goal, cancel, status, feedback, result); positions and time_from_start
  only; all groups of a motion are sent together and waited on together.
* The pneumatic hands through ``writeDigitalOutputWithMask`` (``HandConfig``).

Safety (the software's part; e-stop and protective stop are the controller's): trajectories
are checked against position limits, velocity limits x ``speed_scale`` (0.25 by default) and
the measured start (0.01 rad) before anything is sent; a watchdog thread stops the arm (cancel
every goal, then a 1-point hold goal at the measured position) when joint states are older
than 0.5 s or the connection drops; aborted or unacknowledged goals, and execution longer than
1.1 x planned + 0.5 s, are faults. A fault is latched: every later motion or gripper command
raises ExecutionFault until a human calls ``reset_fault()``. All deadlines use
``time.monotonic`` (and ``threading`` waits, which are monotonic). Importing opens no socket.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from drivers import ros_msgs as rm
from drivers.base import Arm, ExecutionReport, GripperCommand, GripperState, JointState, \
    validate_trajectories
from drivers.errors import ConnectionFailedError, DriverError, ExecutionFault, \
    NotConnectedError, TrajectoryRejectedError
from drivers.nextage_config import HandConfig, NextageConfig
from drivers.rosbridge import BridgeClosedError, RosbridgeClient, ServiceCallError
from planner.nextage import GROUPS, JOINT_NAMES
from planner.types import DepthFrame, Intrinsics, JointTrajectory

log = logging.getLogger(__name__)
__all__ = ["DepthSource", "GripperFault", "HandConfig", "NextageConfig", "NextageDriver"]
_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}


class GripperFault(ExecutionFault):
    """The hand's digital-output service failed, timed out or answered false."""


class DepthSource(Protocol):
    """A depth camera the driver owns: opened on connect (with the bridge), closed after."""

    intrinsics: Intrinsics | None

    def open(self, client: RosbridgeClient | None) -> None:
        """Start (subscribe, open files); raise DriverError if impossible."""

    def close(self) -> None:
        """Stop (idempotent)."""

    def capture(self) -> DepthFrame:
        """One fresh frame."""


@dataclass
class _Goal:
    goal_id: str
    group: str
    sent: float
    accepted: bool = False
    final: rm.GoalStatus | None = None


@dataclass(frozen=True, slots=True)
class StopRecord:
    """What one stop() did (diagnostics): monotonic time, goals cancelled, groups held."""

    t: float
    cancelled: tuple[str, ...]
    held: tuple[str, ...]
    sent: bool


class NextageDriver:
    """CellDriver for the real robot. ``camera`` is a DepthSource (FileCamera, RosDepthCamera)."""

    joint_names = JOINT_NAMES

    def __init__(self, config: NextageConfig, camera: DepthSource | None = None) -> None:
        self.config = config
        self.camera = camera
        self.intrinsics: Intrinsics | None = None
        self.stops: list[StopRecord] = []
        self._client: RosbridgeClient | None = None
        self._cond = threading.Condition(threading.RLock())
        self._q: npt.NDArray[np.float64] | None = None
        self._qd = np.zeros(len(JOINT_NAMES))
        self._t_state = -np.inf
        self._status_seen: set[str] = set()
        self._goals: dict[str, _Goal] = {}
        self._samples: list[tuple[float, npt.NDArray[np.float64]]] | None = None
        self._fault: str | None = None
        self._fault_event = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._quit = threading.Event()
        self._ids = itertools.count(1)
        self._session = uuid.uuid4().hex[:6]

    # ---- lifecycle ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """True while the bridge connection is open."""
        return self._client is not None and self._client.connected

    def connect(self) -> None:
        """Connect, subscribe, wait for joint states and every action server's status.

        Raises:
            ConnectionFailedError: unreachable bridge, no joint states, a missing action
                server or camera; everything opened so far is closed again.
        """
        if self._client is not None:
            return
        c = self.config
        client = RosbridgeClient(c.host, c.port, connect_timeout=c.connect_timeout)
        client.connect()
        try:
            client.subscribe(c.joint_states_topic, rm.JOINT_STATE_TYPE, self._on_joint_state,
                             throttle_rate=c.joint_states_throttle)
            for g in c.groups:
                ns = c.action(g)
                client.advertise(f"{ns}/goal", rm.GOAL_TYPE)
                client.advertise(f"{ns}/cancel", rm.CANCEL_TYPE)
                client.subscribe(f"{ns}/status", rm.STATUS_TYPE,
                                 lambda m, g=g: self._on_status(g, m))
                client.subscribe(f"{ns}/result", rm.RESULT_TYPE, self._on_result)
                client.subscribe(f"{ns}/feedback", rm.FEEDBACK_TYPE, self._on_feedback,
                                 throttle_rate=100)
            deadline = time.monotonic() + c.first_state_timeout
            with self._cond:
                while self._q is None or len(self._status_seen) < len(c.groups):
                    left = deadline - time.monotonic()
                    if left <= 0 or client.closed.is_set():
                        missing = [g for g in c.groups if g not in self._status_seen]
                        raise ConnectionFailedError(
                            f"rosbridge {client.url} is up but "
                            f"{'no ' + c.joint_states_topic if self._q is None else ''}"
                            f"{' no action status from ' + ', '.join(missing) if missing else ''}"
                            f" within {c.first_state_timeout:.1f} s "
                            f"({client.close_reason or 'is hrpsys_ros_bridge running?'})")
                    self._cond.wait(min(left, 0.05))
            if self.camera is not None:
                self.camera.open(client)
                self.intrinsics = self.camera.intrinsics
        except BaseException as e:
            client.close()
            self._reset_state()
            if isinstance(e, DriverError) and not isinstance(e, ConnectionFailedError):
                raise ConnectionFailedError(f"connect failed: {e}") from e
            raise
        self._client = client
        self._quit.clear()
        self._watchdog = threading.Thread(target=self._watch, name="nextage-watchdog",
                                          daemon=True)
        self._watchdog.start()
        log.info("connected to %s (%s)", client.url, ", ".join(c.groups))

    def disconnect(self) -> None:
        """Cancel active goals, stop the watchdog, close camera and bridge (idempotent)."""
        client = self._client
        if client is None:
            return
        if self._goals:
            self.stop()
        self._quit.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=2.0)
        if self.camera is not None:
            self.camera.close()
        client.close()
        self._client = None
        self._watchdog = None
        self._reset_state()

    def _reset_state(self) -> None:
        with self._cond:
            self._q, self._t_state, self._samples = None, -np.inf, None
            self._status_seen.clear()
            self._goals.clear()

    def __enter__(self) -> NextageDriver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _require(self) -> RosbridgeClient:
        if self._client is None:
            raise NotConnectedError("nextage driver: call connect() first")
        return self._client

    # ---- faults -------------------------------------------------------------------------
    @property
    def fault(self) -> str | None:
        """The latched fault, or None."""
        return self._fault

    def reset_fault(self) -> None:
        """Clear a latched fault. Human-facing only: nothing in the driver calls it."""
        if self._fault is not None:
            log.warning("fault reset by the operator: %s", self._fault)
        self._fault = None
        self._fault_event.clear()

    def _check_fault(self) -> None:
        if self._fault is not None:
            raise ExecutionFault(f"latched fault, no automatic resume: {self._fault}; "
                                 f"call reset_fault() after checking the cell")

    def _trip(self, reason: str) -> None:
        """Latch a fault and stop (cancel + hold); no-op if a fault is already latched."""
        with self._cond:
            if self._fault is not None:
                return
            self._fault = reason
            self._fault_event.set()
            self._cond.notify_all()
        log.error("FAULT: %s; stopping", reason)
        self.stop()

    def _watch(self) -> None:
        c, client = self.config, self._client
        while not self._quit.wait(c.watchdog_period):
            if client is None or client.closed.is_set():
                self._trip(f"connection to rosbridge lost "
                           f"({client.close_reason if client else 'no client'})")
                continue
            age = time.monotonic() - self._t_state
            if age > c.state_max_age:
                self._trip(f"joint states stale: newest is {age:.2f} s old "
                           f"(> {c.state_max_age} s)")

    # ---- subscriptions (reader thread) --------------------------------------------------
    def _on_joint_state(self, msg: dict) -> None:
        names, pos, vel = rm.parse_joint_state(msg)
        cols = [_INDEX.get(n, -1) for n in names]
        if sorted(i for i in cols if i >= 0) != list(range(len(JOINT_NAMES))):
            raise ValueError(f"JointState lacks joints: {sorted(set(JOINT_NAMES) - set(names))}")
        q = np.empty(len(JOINT_NAMES))
        qd = np.zeros(len(JOINT_NAMES))
        for k, i in enumerate(cols):
            if i >= 0:
                q[i] = pos[k]
                qd[i] = vel[k] if vel is not None else 0.0
        now = time.monotonic()
        with self._cond:
            self._q, self._qd, self._t_state = q, qd, now
            if self._samples is not None:
                self._samples.append((now, q))
            self._cond.notify_all()

    def _on_status(self, group: str, msg: dict) -> None:
        statuses = rm.parse_status_array(msg)
        with self._cond:
            self._status_seen.add(group)
            for s in statuses:
                goal = self._goals.get(s.goal_id)
                if goal is not None:
                    goal.accepted = True
                    if s.status in rm.TERMINAL and goal.final is None:
                        goal.final = s
            self._cond.notify_all()

    def _on_result(self, msg: dict) -> None:
        res = rm.parse_result(msg)
        with self._cond:
            goal = self._goals.get(res.goal_id)
            if goal is not None:
                goal.accepted = True
                goal.final = res  # the result carries the error code: it wins over status
                self._cond.notify_all()

    def _on_feedback(self, msg: dict) -> None:
        gid = rm.parse_feedback_id(msg)
        with self._cond:
            if gid in self._goals:
                self._goals[gid].accepted = True

    # ---- state --------------------------------------------------------------------------
    def read_joints(self) -> JointState:
        """Newest joint state [rad, rad/s], stamped with the monotonic receive time.

        Raises:
            ExecutionFault: the newest state is older than ``state_max_age``.
        """
        self._require()
        with self._cond:
            q, qd, t = self._q, self._qd, self._t_state
        age = time.monotonic() - t
        if q is None or age > self.config.state_max_age:
            raise ExecutionFault(f"joint states stale ({age:.2f} s old)")
        return JointState(position=q.copy(), velocity=qd.copy(), stamp=float(t))

    # ---- motion -------------------------------------------------------------------------
    def _points(self, traj: JointTrajectory) -> tuple[npt.NDArray[np.float64],
                                                      npt.NDArray[np.float64]]:
        period = self.config.point_period
        if period <= 0 or len(traj.t) < 3:
            return traj.t, traj.q
        grid = np.unique(np.r_[np.arange(0.0, traj.duration, period), traj.duration])
        return grid, np.column_stack([np.interp(grid, traj.t, traj.q[:, j])
                                      for j in range(traj.q.shape[1])])

    def execute(self, trajectories: Sequence[JointTrajectory]) -> ExecutionReport:
        """Send one goal per group, wait for all; see the module docstring for the checks."""
        client = self._require()
        self._check_fault()
        c = self.config
        off = [t.group for t in trajectories if t.group not in c.groups]
        if off:
            raise TrajectoryRejectedError(f"groups {off} not served; valid: {', '.join(c.groups)}")
        q_now = self.read_joints().position
        planned = validate_trajectories(trajectories, q_now, c.speed_scale, c.start_tolerance)
        msgs = []
        for traj in trajectories:
            gid = f"tt-{self._session}-{traj.group}-{next(self._ids):04d}"
            t, q = self._points(traj)
            msgs.append((traj.group, gid, rm.goal_message(gid, GROUPS[traj.group], t, q,
                                                          c.hold_time)))
        t0 = time.monotonic()
        with self._cond:
            self._samples = [(t0, q_now)]
            goals = [_Goal(gid, group, t0) for group, gid, _ in msgs]
            self._goals.update({g.goal_id: g for g in goals})
        try:
            for group, _, msg in msgs:
                client.publish(f"{c.action(group)}/goal", msg)
            t_end = self._wait(goals, t0, planned)
        except BridgeClosedError as e:
            self._trip(f"goal could not be sent: {e}")
            raise ExecutionFault(self._fault or str(e)) from e
        finally:
            with self._cond:
                samples, self._samples = self._samples or [], None
                for g in goals:
                    self._goals.pop(g.goal_id, None)
        return self._report(trajectories, q_now, samples, t0, t_end, planned)

    def _wait(self, goals: list[_Goal], t0: float, planned: float) -> float:
        c = self.config
        deadline = t0 + c.overrun_factor * planned + c.overrun_margin
        while True:
            with self._cond:
                self._cond.wait(0.01)
                fault = self._fault
                now = time.monotonic()
                late = [g.group for g in goals if not g.accepted
                        and now - g.sent > c.goal_accept_timeout]
                failed = [g for g in goals if g.final is not None
                          and (g.final.status != rm.SUCCEEDED or g.final.error_code)]
                done = all(g.final is not None for g in goals)
            if fault is not None:
                raise ExecutionFault(fault)
            reason = None
            if failed:
                f = failed[0].final
                assert f is not None
                reason = (f"{failed[0].group} goal {rm.STATUS_NAMES[f.status]} "
                          f"(error_code {f.error_code}, {f.error_string or f.text or 'no text'})")
            elif late:
                reason = f"goals of {late} not acknowledged within {c.goal_accept_timeout} s"
            elif done:
                return now
            elif now > deadline:
                reason = (f"execution overrun: {now - t0:.2f} s > {c.overrun_factor} x "
                          f"{planned:.2f} s + {c.overrun_margin} s")
            if reason is not None:
                self._trip(reason)
                raise ExecutionFault(reason)

    def _report(self, trajectories: Sequence[JointTrajectory], q_now: npt.NDArray[np.float64],
                samples: list[tuple[float, npt.NDArray[np.float64]]], t0: float, t_end: float,
                planned: float) -> ExecutionReport:
        t = np.array([s[0] - t0 for s in samples])
        measured = np.array([s[1] for s in samples])
        commanded = np.tile(q_now, (len(t), 1))
        moving = np.zeros(len(JOINT_NAMES), bool)
        for traj in trajectories:
            for col, name in enumerate(traj.joint_names):
                commanded[:, _INDEX[name]] = np.interp(t, traj.t, traj.q[:, col])
                moving[_INDEX[name]] = True
        err = np.abs(measured - commanded)[:, moving]
        return ExecutionReport(
            groups=tuple(tr.group for tr in trajectories), t=t, q_commanded=commanded,
            q_measured=measured, planned_duration=planned, duration=float(t_end - t0),
            max_tracking_error=float(err.max()) if err.size else 0.0, velocity_limited=False)

    def stop(self) -> None:
        """Cancel every goal (ours by id, then cancel-all per group); hold what was moving."""
        client = self._client
        with self._cond:
            active = list(self._goals.values())
            q = None if self._q is None else self._q.copy()
        held = tuple(sorted({g.group for g in active}))
        sent = False
        if client is not None and client.connected:
            c = self.config
            try:
                for g in active:
                    client.publish(f"{c.action(g.group)}/cancel", rm.cancel_message(g.goal_id))
                for group in c.groups:
                    client.publish(f"{c.action(group)}/cancel", rm.cancel_message())
                for group in held if q is not None else ():
                    gid = f"tt-{self._session}-{group}-hold-{next(self._ids):04d}"
                    row = q[[_INDEX[n] for n in GROUPS[group]]][None, :]  # type: ignore[index]
                    client.publish(f"{c.action(group)}/goal", rm.goal_message(
                        gid, GROUPS[group], np.array([0.0]), row, c.hold_time))
                sent = True
            except BridgeClosedError as e:
                log.error("stop could not reach the robot: %s", e)
        self.stops.append(StopRecord(time.monotonic(), tuple(g.goal_id for g in active),
                                     held, sent))

    # ---- gripper ------------------------------------------------------------------------
    def gripper(self, arm: Arm, command: GripperCommand) -> GripperState:
        """Switch the hand's valves; wait ``settle``. No width sensor: measured=False."""
        client = self._require()
        self._check_fault()
        hand = self.config.hand
        dout, mask = hand.dio_bytes(arm, command)  # ValueError for a bad arm/command
        try:
            values = client.call_service(hand.service, {"dout": dout, "mask": mask},
                                         self.config.service_timeout)
            if values.get("operation_return") is not True:
                raise ServiceCallError(f"operation_return {values.get('operation_return')!r}")
        except (ServiceCallError, BridgeClosedError) as e:
            reason = f"gripper {arm} {command} failed: {e}"
            self._trip(reason)
            raise GripperFault(reason) from e
        if self._fault_event.wait(hand.settle):
            raise ExecutionFault(self._fault or "fault while the hand moved")
        width = hand.open_width if command == "open" else hand.closed_width
        return GripperState(arm=arm, command=command, width=width, measured=False)

    # ---- camera -------------------------------------------------------------------------
    def capture(self) -> DepthFrame:
        """One fresh depth frame from the configured camera."""
        self._require()
        if self.camera is None:
            raise DriverError("no camera configured (use --camera-topic or --camera-dir)")
        frame = self.camera.capture()
        self.intrinsics = self.camera.intrinsics
        return frame
