"""The real NEXTAGE OPEN behind the driver interface, through rosbridge and hrpsys_ros_bridge.

Wire (ROS 1, rosbridge v2 JSON; see docs/real-robot.md):

* ``/joint_states`` (sensor_msgs/JointState), mapped by name (the robot sends joint-id order).
* One FollowJointTrajectory goal per group on ``/<group>_controller/follow_joint_trajectory_action``
  (actionlib topics goal, cancel, status, feedback, result); positions and time_from_start
  only; all groups of a motion are sent together and waited on together.
* The pneumatic hands through ``writeDigitalOutputWithMask`` (``HandIOConfig``).

Safety (the software's part; e-stop and protective stop are the controller's): trajectories
are checked against position limits, velocity limits x ``speed_scale`` (0.25 by default) and
the measured start (0.01 rad) before anything is sent; a watchdog thread stops the arm when
joint states are older than 0.5 s (cancel every goal and let the controller stop: no motion is
computed from stale data) or the connection drops; other faults and ``stop()`` cancel, then
send a 1-point hold at the commanded setpoint if it passes the same limit checks as every
motion; aborted or unacknowledged goals, and execution longer than 1.1 x planned + 0.5 s, are
faults. A fault is latched: every later motion or gripper command
raises ExecutionFault until a human calls ``reset_fault()``. All deadlines use
``time.monotonic`` (and ``threading`` waits, which are monotonic). Importing opens no socket.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence

import numpy as np

from drivers.base import (
    Arm,
    ExecutionReport,
    GripperCommand,
    GripperState,
    JointState,
    Wrench,
    validate_trajectories,
)
from drivers.depth_source import DepthSource
from drivers.errors import (
    ConnectionFailedError,
    DriverError,
    ExecutionFault,
    NotConnectedError,
    SensorUnavailableError,
    TrajectoryRejectedError,
)
from drivers.nextage import ros_msgs as rm
from drivers.nextage.config import HandIOConfig, NextageConfig
from drivers.nextage.link import Goal, NextageLink, StopRecord, execution_report, resample
from drivers.nextage.rosbridge import BridgeClosedError, RosbridgeClient, ServiceCallError
from planner.nextage import JOINT_NAMES
from planner.types import DepthFrame, Intrinsics, JointTrajectory

log = logging.getLogger(__name__)
__all__ = ["DepthSource", "GripperFault", "HandIOConfig", "NextageConfig", "NextageDriver",
           "StopRecord"]


class GripperFault(ExecutionFault):
    """The hand's digital-output service failed, timed out or answered false."""


class NextageDriver:
    """CellDriver for the real robot. ``camera`` is a DepthSource (FileCamera, RosDepthCamera)."""

    joint_names = JOINT_NAMES

    def __init__(self, config: NextageConfig, camera: DepthSource | None = None) -> None:
        self.config = config
        self.camera = camera
        self.intrinsics: Intrinsics | None = None
        self.stops: list[StopRecord] = []
        self._stop_lock = threading.Lock()  # one stop at a time: records in the order sent
        self._link: NextageLink | None = None
        self._cond = threading.Condition(threading.RLock())
        self._fault: str | None = None
        self._fault_event = threading.Event()
        self._stopped = threading.Event()  # set once the stop after a fault was issued
        self._stopped.set()
        self._watchdog: threading.Thread | None = None
        self._quit = threading.Event()
        # what the driver knows of each hand: "open", "close", or "unknown" (never commanded,
        # or a command failed or timed out: the write may still reach the robot later)
        self.hand_state: dict[str, str] = {"larm": "unknown", "rarm": "unknown"}

    # ---- lifecycle ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """True while the bridge connection is open."""
        return self._link is not None and self._link.client.connected

    @property
    def client(self) -> RosbridgeClient | None:
        """The bridge client while connected (diagnostics: ``client.stats``)."""
        return None if self._link is None else self._link.client

    def connect(self) -> None:
        """Connect, subscribe, wait for joint states and every action server's status.

        A latched fault stays latched across reconnects.

        Raises:
            ConnectionFailedError: unreachable bridge, no joint states, a missing action
                server or camera; everything opened so far is closed again.
        """
        if self._link is not None:
            if self._link.client.connected:
                return
            self.disconnect()  # a dropped connection: clean up first
        link = NextageLink(self.config, self._cond)
        link.open()
        try:
            if self.camera is not None:
                self.camera.open(link.client)
                self.intrinsics = self.camera.intrinsics
        except BaseException as e:
            link.close()
            if isinstance(e, DriverError) and not isinstance(e, ConnectionFailedError):
                raise ConnectionFailedError(f"camera: {e}") from e
            raise
        self._link = link
        self._quit.clear()
        self._watchdog = threading.Thread(target=self._watch, args=(link,),
                                          name="nextage-watchdog", daemon=True)
        self._watchdog.start()
        log.info("connected to %s (%s)", link.client.url, ", ".join(self.config.groups))

    def disconnect(self) -> None:
        """Cancel active goals, stop the watchdog, close camera and bridge (idempotent)."""
        link = self._link
        if link is None:
            return
        if link.goals:
            self.stop()
        self._quit.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=2.0)
        if self.camera is not None:
            self.camera.close()
        link.close()
        self._link = None
        self._watchdog = None

    def __enter__(self) -> NextageDriver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _require(self) -> NextageLink:
        if self._link is None:
            raise NotConnectedError("nextage driver: call connect() first")
        return self._link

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

    def _trip(self, reason: str, hold: bool = True) -> None:
        """Latch a fault and stop; no-op if a fault is already latched.

        ``hold=False`` (stale joint states) cancels only: no motion is computed while the
        robot cannot be seen, the controller stops on the cancel.
        """
        with self._cond:
            if self._fault is not None:
                return
            self._stopped.clear()
            self._fault = reason
            self._fault_event.set()
            self._cond.notify_all()
        log.error("FAULT: %s; stopping", reason)
        try:
            self._stop(hold=hold)
        finally:
            self._stopped.set()

    def _raise_fault(self) -> None:
        """Raise the latched fault once its stop has been issued (by whichever thread)."""
        self._stopped.wait(timeout=2.0)
        raise ExecutionFault(self._fault or "fault")

    def _watch(self, link: NextageLink) -> None:
        c = self.config
        while not self._quit.wait(c.watchdog_period):
            if link.client.closed.is_set():
                self._trip(f"connection to rosbridge lost ({link.client.close_reason})")
                continue
            age = time.monotonic() - link.t_state
            if age > c.state_max_age:
                self._trip(f"joint states stale: newest is {age:.2f} s old "
                           f"(> {c.state_max_age} s); goals cancelled, no hold sent",
                           hold=False)

    # ---- state --------------------------------------------------------------------------
    def read_joints(self) -> JointState:
        """Newest joint state [rad, rad/s], stamped with the monotonic receive time.

        Raises:
            ExecutionFault: the newest state is older than ``state_max_age``.
        """
        link = self._require()
        with self._cond:
            q, qd, t = link.q, link.qd, link.t_state
        age = time.monotonic() - t
        if q is None or age > self.config.state_max_age:
            raise ExecutionFault(f"joint states stale ({age:.2f} s old)")
        return JointState(position=q.copy(), velocity=qd.copy(), stamp=float(t))

    # ---- motion -------------------------------------------------------------------------
    def execute(self, trajectories: Sequence[JointTrajectory]) -> ExecutionReport:
        """Send one goal per group, wait for all; see the module docstring for the checks."""
        link = self._require()
        self._check_fault()
        c = self.config
        off = [t.group for t in trajectories if t.group not in c.groups]
        if off:
            raise TrajectoryRejectedError(f"groups {off} not served; valid: {', '.join(c.groups)}")
        q_now = self.read_joints().position
        planned = validate_trajectories(trajectories, q_now, c.speed_scale, c.start_tolerance)
        goals: list[Goal] = []
        t0 = time.monotonic()
        try:
            goals = link.send_goals([(t.group, *resample(t, c.point_period))
                                     for t in trajectories], q_now)
            t_end = self._wait(link, goals, t0, planned)
        except BridgeClosedError as e:
            self._trip(f"goal could not be sent: {e}")
            self._stopped.wait(timeout=2.0)
            raise ExecutionFault(self._fault or str(e)) from e
        except BaseException as e:  # Ctrl-C or a bug while goals run: stop before unwinding
            if not isinstance(e, ExecutionFault):
                self._trip(f"execution interrupted: {type(e).__name__}: {e}")
            raise
        finally:
            samples = link.forget(goals or list(link.goals.values()))
        return execution_report(trajectories, q_now, samples, t0, t_end, planned)

    def _wait(self, link: NextageLink, goals: list[Goal], t0: float, planned: float) -> float:
        c = self.config
        deadline = t0 + c.overrun_factor * planned + c.overrun_margin
        while True:
            with self._cond:
                self._cond.wait(0.01)
                now = time.monotonic()
                late = [g.group for g in goals if not g.accepted
                        and now - g.sent > c.goal_accept_timeout]
                failed = [g for g in goals if g.final is not None
                          and (g.final.status != rm.SUCCEEDED or g.final.error_code)]
                done = all(g.final is not None for g in goals)
            if self._fault is not None:
                self._raise_fault()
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

    def stop(self) -> None:
        """Cancel every goal (ours by id, then cancel-all per group); hold what was moving.

        The hold is at the commanded setpoint and passes the same limit checks as every
        motion, or is not sent (``link.NextageLink.cancel_and_hold``).
        """
        self._stop(hold=True)

    def _stop(self, hold: bool) -> None:
        with self._stop_lock:  # a user stop and a fault's stop may race (watchdog, execute)
            link = self._link
            record = StopRecord(time.monotonic(), (), (), sent=False)
            if link is not None and link.client.connected:
                try:
                    record = link.cancel_and_hold(hold=hold)
                except BridgeClosedError as e:
                    log.error("stop could not reach the robot: %s", e)
                if record.no_hold:
                    log.warning("stop: %s", record.no_hold)
            self.stops.append(record)

    # ---- gripper ------------------------------------------------------------------------
    def gripper(self, arm: Arm, command: GripperCommand) -> GripperState:
        """Switch the hand's valves; wait ``settle``. No width sensor: measured=False."""
        link = self._require()
        self._check_fault()
        hand = self.config.hand
        dout, mask = hand.dio_bytes(arm, command)  # ValueError for a bad arm/command
        t0 = time.monotonic()
        try:
            values = link.client.call_service(hand.service, {"dout": dout, "mask": mask},
                                              self.config.service_timeout)
            if values.get("operation_return") is not True:
                raise ServiceCallError(f"operation_return {values.get('operation_return')!r}")
        except (ServiceCallError, BridgeClosedError) as e:
            self.hand_state[arm] = "unknown"
            reason = f"gripper {arm} {command} failed: {e}"
            self._trip(reason)
            reason = f"{reason}; {self._read_back(link, arm, command)}"
            with self._cond:
                if self._fault is not None and self._fault.startswith(f"gripper {arm}"):
                    self._fault = reason
            raise GripperFault(reason) from e
        self.hand_state[arm] = command
        if self._fault_event.wait(hand.settle):
            self._raise_fault()
        width = hand.open_width if command == "open" else hand.closed_width
        return GripperState(arm=arm, command=command, width=width, measured=False,
                            duration=time.monotonic() - t0)

    def _read_back(self, link: NextageLink, arm: Arm, command: GripperCommand) -> str:
        """After a failed or timed-out write: read the outputs back, say what they show."""
        hand = self.config.hand
        head = "hand state unknown"
        late = "the write may still reach the robot later: check the hand before a restart"
        if hand.read_service is None:
            return f"{head} (no read-back service configured); {late}"
        try:
            values = link.client.call_service(hand.read_service, {},
                                              self.config.service_timeout)
            raw = values.get("dOut", values.get("dout"))
            if values.get("operation_return") is not True or raw is None:
                raise ServiceCallError(f"answered {values!r}")
            outputs = rm.uint8_list(raw, "dOut")
        except (ServiceCallError, BridgeClosedError, ValueError) as e:
            return f"{head}: the outputs could not be read back ({e}); {late}"
        state = hand.decode(arm, outputs)
        shown = "[" + ", ".join(f"0x{b:02X}" for b in outputs) + "]"
        if state == command:
            return (f"{head}: outputs read back {shown} show {arm} {command} applied "
                    f"(the answer was lost)")
        return (f"{head}: outputs read back {shown} show {arm} {state}, not {command} "
                f"(yet); {late}")

    # ---- wrist force/torque -------------------------------------------------------------
    def has_wrist_sensor(self, arm: Arm) -> bool:
        """True if ``config.wrench_topics`` names a WrenchStamped topic for ``arm``."""
        return arm in self.config.wrench_topics

    def measure_wrench(self, arm: Arm, window: float) -> Wrench:
        """Wait ``window`` [s] with no motion commanded (the arm holds) and average the
        wrench samples received in its last two thirds (the first lets the sway decay).

        Raises:
            SensorUnavailableError: no topic for ``arm``, or no sample in the window (a
                silent sensor: the caller must not trust a load it cannot read).
            ExecutionFault: a latched fault (the watchdog tripped while waiting).
        """
        link = self._require()
        self._check_fault()
        if not self.has_wrist_sensor(arm):
            raise SensorUnavailableError(f"no wrist force sensor topic for {arm} "
                                         "(NextageConfig.wrench_topics)")
        if not window > 0:
            raise ValueError(f"wrench window must be > 0 s, got {window}")
        t0 = time.monotonic()
        if self._fault_event.wait(window):
            self._raise_fault()
        t_from = t0 + window / 3
        with self._cond:
            samples = [(f, t) for ts, f, t in link.wrenches[arm] if ts >= t_from]
        if not samples:
            raise SensorUnavailableError(
                f"no wrench on {self.config.wrench_topics[arm]} in the last "
                f"{2 * window / 3:.2f} s: is the force sensor publishing?")
        forces, torques = zip(*samples, strict=True)
        return Wrench(arm=arm, force=np.mean(forces, axis=0), torque=np.mean(torques, axis=0),
                      samples=len(samples), window=time.monotonic() - t0)

    # ---- camera -------------------------------------------------------------------------
    def capture(self) -> DepthFrame:
        """One fresh depth frame from the configured camera."""
        self._require()
        if self.camera is None:
            raise DriverError("no camera configured (use --camera-topic or --camera-dir)")
        frame = self.camera.capture()
        self.intrinsics = self.camera.intrinsics
        return frame
