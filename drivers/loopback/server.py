"""A loopback robot PC: a rosbridge v2 server on 127.0.0.1 that plays a NEXTAGE.

It speaks the subset the real driver uses, the way rosbridge + hrpsys_ros_bridge do: actionlib
topics per group (goals played by interpolating their points from the current position,
status at 10 Hz, feedback, result), ``/joint_states`` at ~100 Hz in joint-id order (CHEST,
HEAD, RARM, LARM), a geometry_msgs/WrenchStamped per wrist force sensor asked for (the hand's
weight plus a payload a test sets), the digital-output services (write with mask, recording
dout/mask; read back), and optionally a depth image + camera_info pair. A goal lacking joints
of its group stays ACTIVE for ever, as on the real bridge. ``faults`` injects what a real link
does wrong (see ``LoopbackFaults``).

Used by the tests and for a dry run of ``twin pick --driver nextage`` without a robot::

    python -m drivers.loopback.server --port 9090 --time-scale 5
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import logging
import socket
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.loopback.robot import Finished, LoopbackFaults, LoopbackRobot, dio_bytes, off_pose
from drivers.nextage import ros_msgs as rm
from drivers.nextage.config import DIO_READ_SERVICE, DIO_SERVICE, HandIOConfig
from drivers.nextage.ros_camera import encode_depth
from planner.nextage import GROUPS, JOINT_NAMES, POSE_ORDER
from planner.types import DepthFrame, JointGroup

log = logging.getLogger(__name__)
ACTION = "/{group}_controller/follow_joint_trajectory_action"
HAND_WEIGHT_N = 6.47  # what the hand alone weighs on its wrist sensor [N]


@dataclass
class _Conn:
    ws: Any
    subs: set[str] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)


class LoopbackRosbridge:
    """The server; ``start()`` returns the ephemeral port. Records everything it receives."""

    def __init__(self, q0: npt.ArrayLike | None = None, *, rate: float = 100.0,
                 time_scale: float = 1.0, port: int = 0, camera_frames: Sequence[DepthFrame] = (),
                 camera_topic: str = "/camera/depth/image", encoding: str = "32FC1",
                 camera_rate: float = 10.0, wrench_topics: Mapping[str, str] | None = None
                 ) -> None:
        self.robot = LoopbackRobot(off_pose() if q0 is None else np.asarray(q0), time_scale)
        self.rate, self._port = rate, port
        self.faults = LoopbackFaults()
        self.goals: list[dict[str, Any]] = []  # received goals: t, group, id, names, final
        self.cancels: list[tuple[float, str, str]] = []  # (monotonic t, group, goal id)
        self.dio: list[tuple[list[int], list[int]]] = []  # (dout, mask) bytes per call
        self.dio_times: list[float] = []  # monotonic time of each call
        # the digital outputs as the robot has them: a write lands after ``service_delay``
        # (a slow robot PC, whether or not the caller still waits), before the answer
        self.outputs = [0] * 4
        self.dio_applied: list[float] = []  # monotonic time each write landed
        self.dio_reads: list[float] = []  # monotonic time of each readDigitalOutput call
        self.connections = 0
        self.camera_frames = list(camera_frames)
        self.camera_topic, self.encoding = camera_topic, encoding
        self.camera_period = 1.0 / camera_rate
        # wrist force sensors: arm -> WrenchStamped topic, published with every joint state;
        # the hand weighs HAND_WEIGHT_N, plus ``payload[arm]`` [kg] while its outputs say
        # closed (the default hand pins), as if it held that load, its centre of mass at
        # ``payload_lever[arm]`` (3,) [m] from the sensor in its frame (the torque it makes)
        self.wrench_topics = dict(wrench_topics or {})
        self.payload = {arm: 0.0 for arm in self.wrench_topics}
        self.payload_lever = {arm: (0.0, 0.0, 0.0) for arm in self.wrench_topics}
        # optional: the payload [kg] of each closing of the hand in turn (a run that lifts
        # different parts); each close takes the next one into ``payload[arm]``
        self.payload_by_close: dict[str, list[float]] = {arm: [] for arm in self.wrench_topics}
        self._closed = {arm: False for arm in self.wrench_topics}
        self._hand = HandIOConfig()
        self._conns: list[_Conn] = []
        self._lock = threading.RLock()
        self._quit = threading.Event()
        self._threads: list[threading.Thread] = []
        self._server: Any = None
        self._t0_wall, self._t0 = time.time(), time.monotonic()

    # ---- lifecycle ----------------------------------------------------------------------
    def start(self) -> int:
        """Listen on 127.0.0.1 and start the 100 Hz robot thread; returns the port."""
        from websockets.sync.server import serve

        self._server = serve(self._handler, "127.0.0.1", self._port, compression=None,
                             max_size=64 * 2**20)
        self.port = int(self._server.socket.getsockname()[1])
        for target in (self._server.serve_forever, self._tick_loop):
            th = threading.Thread(target=target, daemon=True, name="loopback")
            th.start()
            self._threads.append(th)
        return self.port

    def stop(self) -> None:
        """Close every connection and stop the threads."""
        self._quit.set()
        if self._server is not None:
            self._server.shutdown()
        self.drop()
        for th in self._threads:
            th.join(timeout=2.0)

    def __enter__(self) -> LoopbackRosbridge:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def drop(self, only: Sequence[object] | None = None) -> None:
        """Abruptly close every connection (or those in ``only``; no close frame), like a
        crashed bridge."""
        with self._lock:
            conns = [c for c in self._conns if only is None or c in only]
            self._conns = [c for c in self._conns if c not in conns]
        for c in conns:
            with contextlib.suppress(OSError):
                c.ws.socket.shutdown(socket.SHUT_RDWR)

    def inject(self, raw: str | bytes) -> None:
        """Send a raw frame (garbage, binary, wrong types) to every client."""
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            with c.lock:
                c.ws.send(raw)

    # ---- sending ------------------------------------------------------------------------
    def _stamp(self) -> dict[str, int]:
        return rm.ros_time(self._t0_wall + time.monotonic() - self._t0)

    def _send(self, conn: _Conn, msg: dict[str, Any]) -> None:
        if self.faults.mute:
            return
        try:
            with conn.lock:
                conn.ws.send(json.dumps(msg))
        except Exception:  # noqa: BLE001 (a closed client)
            log.debug("loopback: send failed", exc_info=True)

    def publish(self, topic: str, msg: dict[str, Any]) -> None:
        """Publish to every client subscribed to ``topic``."""
        with self._lock:
            conns = [c for c in self._conns if topic in c.subs]
        for c in conns:
            self._send(c, {"op": "publish", "topic": topic, "msg": msg})

    # ---- receiving ----------------------------------------------------------------------
    def _handler(self, ws: Any) -> None:
        conn = _Conn(ws)
        with self._lock:
            self._conns.append(conn)
            self.connections += 1
        try:
            for raw in ws:
                try:
                    self._handle(conn, json.loads(raw))
                except (ValueError, KeyError, TypeError, IndexError) as e:
                    log.warning("loopback: bad message %.100r: %s", raw, e)
        except Exception:  # noqa: BLE001 (connection closed)
            pass
        finally:
            with self._lock:
                if conn in self._conns:
                    self._conns.remove(conn)

    def _handle(self, conn: _Conn, msg: dict[str, Any]) -> None:
        op = msg["op"]
        if op == "subscribe":
            conn.subs.add(msg["topic"])
        elif op == "unsubscribe":
            conn.subs.discard(msg["topic"])
        elif op == "publish":
            topic = msg["topic"]
            for g in GROUPS:
                ns = ACTION.format(group=g)
                if topic == f"{ns}/goal":
                    self._on_goal(g, msg["msg"])
                elif topic == f"{ns}/cancel":
                    self._on_cancel(g, rm.as_str(msg["msg"].get("id", ""), "id"))
        elif op == "call_service":
            th = threading.Thread(target=self._answer, args=(conn, msg), daemon=True)
            th.start()

    def _answer(self, conn: _Conn, msg: dict[str, Any]) -> None:
        f = self.faults
        service, call_id = msg["service"], msg.get("id")
        if service == DIO_READ_SERVICE and f.read_mode != "missing":
            self._answer_read(conn, call_id, service)
            return
        if service != DIO_SERVICE:
            self._send(conn, {"op": "service_response", "id": call_id, "service": service,
                              "values": f"Service {service} does not exist", "result": False})
            return
        args = msg["args"]
        dout, mask = dio_bytes(args["dout"]), dio_bytes(args["mask"])
        self.dio.append((dout, mask))
        self.dio_times.append(time.monotonic())
        time.sleep(f.service_delay)
        if f.service_mode not in ("false", "fail"):
            with self._lock:
                for k, (d, m) in enumerate(zip(dout, mask, strict=False)):
                    if k < len(self.outputs):
                        self.outputs[k] = (self.outputs[k] & ~m | d & m) & 0xFF
                self.dio_applied.append(time.monotonic())
        reply = {"op": "service_response", "id": call_id, "service": service,
                 "values": {"operation_return": f.service_mode != "false"},
                 "result": f.service_mode != "fail"}
        mode = f.service_mode
        if mode == "none":
            return
        if mode == "wrong_id":
            reply["id"] = f"{call_id}-other"
        elif mode == "wrong_service":
            reply["service"] = "/other/service"
        elif mode == "wrong_type":
            reply["values"] = [1, 2, 3]
        for _ in range(2 if mode == "duplicate" else 1):
            self._send(conn, reply)

    def _answer_read(self, conn: _Conn, call_id: Any, service: str) -> None:
        """readDigitalOutput: ``dOut`` as rosbridge encodes uint8[] (base64)."""
        self.dio_reads.append(time.monotonic())
        if self.faults.read_mode == "none":
            return
        with self._lock:
            out = bytes(self.outputs)
        self._send(conn, {"op": "service_response", "id": call_id, "service": service,
                          "values": {"operation_return": True,
                                     "dOut": base64.b64encode(out).decode("ascii")},
                          "result": True})

    @property
    def q(self) -> npt.NDArray[np.float64]:
        """(15,) current joint positions [rad], JOINT_NAMES order."""
        return self.robot.q.copy()

    def _on_goal(self, group: JointGroup, msg: dict[str, Any]) -> None:
        now = time.monotonic()
        points = msg["goal"]["trajectory"]["points"]
        t = np.array([0.0] + [rm.parse_time(p["time_from_start"]) for p in points])
        q = np.array([p["positions"] for p in points], dtype=np.float64)
        speed = np.abs(np.diff(q, axis=0) / np.diff(t[1:])[:, None]).max(axis=0) \
            if len(points) > 1 else np.zeros(q.shape[1:])
        with self._lock:
            q_start = self.robot.q[[JOINT_NAMES.index(n) for n in GROUPS[group]]].tolist()
        self.goals.append({"t": now, "group": group, "id": msg["goal_id"]["id"],
                           "q_start": q_start,  # the group's position on arrival [rad]
                           "names": list(msg["goal"]["trajectory"]["joint_names"]),
                           "points": len(points), "duration": float(t[-1]),
                           "max_velocity": speed.tolist(),  # rad/s per joint, goal time
                           "final": q[-1].tolist() if len(points) else []})
        if self.faults.drop_after_goal is not None:
            # only the connections of now: a late timer (a busy machine) must not drop a
            # client that reconnected meanwhile
            with self._lock:
                now_conns = list(self._conns)
            timer = threading.Timer(self.faults.drop_after_goal, self.drop, (now_conns,))
            timer.daemon = True
            timer.start()
        if self.faults.ignore_goals:
            return
        with self._lock:
            self._results(self.robot.on_goal(group, msg, now, hang=self.faults.hang_goals))

    def _on_cancel(self, group: JointGroup, gid: str) -> None:
        now = time.monotonic()
        with self._lock:
            self.cancels.append((now, group, gid))
            self._results(self.robot.on_cancel(group, gid, now))

    def _results(self, finished: list[Finished]) -> None:
        for group, gid, status, text, code in finished:
            self.publish(f"{ACTION.format(group=group)}/result", {
                "header": self._header(),
                "status": {"goal_id": {"stamp": rm.ZERO_TIME, "id": gid}, "status": status,
                           "text": text},
                "result": {"error_code": code, "error_string": text if code else ""}})

    def _header(self, seq: int = 0, frame_id: str = "") -> dict[str, Any]:
        return {"seq": seq, "stamp": self._stamp(), "frame_id": frame_id}

    # ---- the 100 Hz loop ----------------------------------------------------------------
    def _tick_loop(self) -> None:
        period, k, next_t = 1.0 / self.rate, 0, time.monotonic()
        last_cam, n_cam = -np.inf, 0
        order = [JOINT_NAMES.index(n) for n in POSE_ORDER]  # joint-id order, as the robot
        while not self._quit.is_set():
            next_t += period
            self._quit.wait(max(0.0, next_t - time.monotonic()))
            now = time.monotonic()
            f = self.faults
            with self._lock:
                q_prev = self.robot.q.copy()
                finished = self.robot.advance(now, f.result_delay, f.abort_after)
                q = self.robot.q.copy()
            # the state that reached the goal goes out before the goal's result, as on the robot
            # (the bridge reports success once the SequencePlayer queue is empty)
            if f.joint_states:
                self.publish("/joint_states", {
                    "header": self._header(k), "name": list(POSE_ORDER),
                    "position": q[order].tolist(),
                    "velocity": ((q - q_prev)[order] / period).tolist(), "effort": []})
            for arm, topic in self.wrench_topics.items():
                held = self._hand.decode(arm, self.outputs) == "close"
                if held and not self._closed[arm] and self.payload_by_close[arm]:
                    self.payload[arm] = self.payload_by_close[arm].pop(0)
                self._closed[arm] = held
                carried = 9.81 * self.payload[arm] * held
                force = [0.0, 0.0, -(HAND_WEIGHT_N + carried)]
                lx, ly, _ = self.payload_lever[arm]
                # torque = lever x (0, 0, -carried)
                self.publish(topic, rm.wrench_message(force, [-ly * carried, lx * carried, 0.0]))
            with self._lock:
                self._results(finished)
            if k % max(1, round(self.rate / 10)) == 0:
                self._publish_status(now)
            if self.camera_frames and now - last_cam >= self.camera_period:
                last_cam = now
                self._publish_camera(k, n_cam)
                n_cam += 1
            k += 1

    def _publish_status(self, now: float) -> None:
        with self._lock:
            for group in GROUPS:
                ns = ACTION.format(group=group)
                self.publish(f"{ns}/status", {"header": self._header(),
                                              "status_list": self.robot.status_list(group, now)})
                m = self.robot.motions.get(group)
                if m is not None:
                    self.publish(f"{ns}/feedback", {"header": self._header(), "status": {
                        "goal_id": {"stamp": rm.ZERO_TIME, "id": m.goal_id}, "status": 1}})

    def _publish_camera(self, k: int, n: int) -> None:
        # the n-th image cycles through the frames in order: two in a row differ when any differ
        frame = self.camera_frames[n % len(self.camera_frames)]
        hdr = self._header(k, "camera_optical")
        self.publish(self.camera_topic, encode_depth(frame.depth, self.encoding, hdr))
        i = frame.intrinsics
        if i is not None:
            h, w = frame.depth.shape
            self.publish(self.camera_topic.rsplit("/", 1)[0] + "/camera_info", {
                "header": hdr, "height": h, "width": w, "distortion_model": "", "D": [],
                "K": [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0]})


def main() -> None:
    """Serve a loopback robot PC until Ctrl-C (a dry run for ``twin pick --driver nextage``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--port", type=int, default=9090)
    p.add_argument("--time-scale", type=float, default=1.0, help="play motions N x faster")
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO)
    with LoopbackRosbridge(port=args.port, time_scale=args.time_scale) as srv:
        print(f"loopback rosbridge on ws://127.0.0.1:{srv.port} (Ctrl-C to stop)")  # noqa: T201
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
