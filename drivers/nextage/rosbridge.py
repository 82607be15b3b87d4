"""A small rosbridge v2 client (JSON over WebSocket) for a ROS 1 robot PC.

Why our own client on ``websockets`` (sync API) and not roslibpy 2.1:

* Clean failure. roslibpy reconnects for ever after a drop and resubscribes by itself; a robot
  driver must notice the drop and stop, never carry on silently. Here a drop closes the
  client for good (``closed`` is set, pending calls fail at once) and the driver's watchdog
  turns it into a fault; reconnecting is an explicit ``connect()``.
* Restartable and testable. roslibpy runs on the twisted reactor, which cannot be restarted
  within one process, so connect / disconnect / connect (and a test suite) does not work.
* Timeouts and id matching we control. Every service call carries a unique id and waits on
  ``threading.Event.wait`` (monotonic clock) with a deadline; a response with an unknown,
  duplicate or mismatched id is rejected and counted, never delivered to the wrong caller.
* ROS 1 actionlib is plain topics (goal, cancel, status, feedback, result), so no action
  client is needed (roslibpy's ROS 1 ActionClient also blocks ~3 s at construction).

Safety of input: only text frames are accepted and only ``json.loads`` is used on them (no
pickle, no YAML, no eval); each message must be a JSON object with a known string ``op``.
Anything else is dropped, logged and counted in ``stats``.

Threading: one reader thread per connection runs the subscription callbacks (keep them
short); sends are serialised by a lock. Importing this module opens no socket and does not
import ``websockets`` (that happens in ``connect``).
"""

from __future__ import annotations

import inspect
import itertools
import json
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from drivers.errors import ConnectionFailedError, DriverError

log = logging.getLogger(__name__)

Message = dict[str, Any]
Callback = Callable[[Message], None]
KNOWN_OPS = frozenset({"publish", "service_response", "status", "set_level", "fragment", "png",
                       "call_service", "advertise", "subscribe", "unsubscribe", "unadvertise"})


class BridgeClosedError(DriverError):
    """The rosbridge connection is closed (dropped by the peer, or closed by us)."""


class ServiceCallError(DriverError):
    """A rosbridge service call failed (result false, or a malformed answer)."""


class ServiceTimeoutError(ServiceCallError):
    """No matching service response arrived before the deadline."""


@dataclass
class BridgeStats:
    """Counters of what the reader saw (for tests and diagnostics)."""

    received: int = 0
    rejected: int = 0  # malformed, wrong-typed, binary, unknown op
    unmatched: int = 0  # service responses with an unknown, duplicate or mismatched id


@dataclass
class _Pending:
    service: str
    done: threading.Event
    reply: Message | None = None
    error: str | None = None


class RosbridgeClient:
    """One rosbridge v2 connection: publish, subscribe, call services; fails closed."""

    def __init__(self, host: str, port: int = 9090, *, connect_timeout: float = 3.0,
                 close_timeout: float = 1.0, max_size: int = 64 * 2**20,
                 proxy: str | None = None) -> None:
        self.url = f"ws://{host}:{port}"
        self.proxy = proxy  # None: connect directly, whatever http(s)_proxy say
        self.connect_timeout = connect_timeout
        self.close_timeout = close_timeout
        self.max_size = max_size
        self.stats = BridgeStats()
        self.closed = threading.Event()
        self.close_reason: str | None = None
        self._ws: Any = None
        self._reader: threading.Thread | None = None
        self._send_lock = threading.Lock()
        self._lock = threading.Lock()
        self._subs: dict[str, list[Callback]] = {}
        self._pending: dict[str, _Pending] = {}
        self._ids = itertools.count(1)
        self.closed.set()

    # ---- lifecycle ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """True while the WebSocket is open."""
        return not self.closed.is_set()

    def connect(self) -> None:
        """Open the WebSocket; raises ConnectionFailedError (nothing left open) on failure."""
        if self.connected:
            return
        try:
            from websockets.sync.client import connect
        except ImportError as e:  # the ``real`` extra is missing
            raise ConnectionFailedError(
                "the real-robot driver needs websockets: pip install 'tangle-twin[real]'") from e
        # No keepalive pings (the joint-state watchdog is the heartbeat); ``legacy`` (17.1+)
        # returns the connection itself, as older releases do. ``proxy`` (15.0+) defaults
        # to True there, which honours http_proxy/https_proxy/all_proxy from the
        # environment: a robot link goes direct unless a proxy is configured explicitly.
        known = inspect.signature(connect).parameters
        extra: dict[str, Any] = {k: v for k, v in (("ping_interval", None), ("legacy", True),
                                                   ("proxy", self.proxy)) if k in known}
        if self.proxy is not None and "proxy" not in known:
            raise ConnectionFailedError(
                f"a proxy ({self.proxy}) was asked for, but the installed websockets has no "
                f"proxy support (15.0 or newer needed)")
        via = f" via proxy {self.proxy}" if self.proxy is not None else ""
        try:
            ws = connect(self.url, open_timeout=self.connect_timeout,
                         close_timeout=self.close_timeout, max_size=self.max_size,
                         compression=None, **extra)
        except Exception as e:  # noqa: BLE001 (OSError, TimeoutError, InvalidHandshake, ...)
            blame = (f" (the proxy {self.proxy} may be the one that failed; connect without "
                     f"it to tell)") if self.proxy is not None else ""
            raise ConnectionFailedError(f"cannot reach rosbridge at {self.url}{via}: "
                                        f"{type(e).__name__}: {e}{blame}") from e
        self._ws = ws
        self.close_reason = None
        self.closed.clear()
        self._reader = threading.Thread(target=self._read_loop, name="rosbridge-reader",
                                        daemon=True)
        self._reader.start()

    def close(self) -> None:
        """Close the connection (idempotent); pending calls fail with BridgeClosedError."""
        ws = self._ws
        if ws is not None:
            try:
                ws.close()
            except Exception:  # noqa: BLE001 (closing a broken socket may raise anything)
                log.debug("error while closing %s", self.url, exc_info=True)
        reader = self._reader
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=self.close_timeout + 1.0)
        self._mark_closed("closed by the client")
        self._ws = None
        self._reader = None
        with self._lock:
            self._subs.clear()

    def _mark_closed(self, reason: str) -> None:
        with self._lock:
            if self.closed.is_set():
                return
            self.close_reason = reason
            self.closed.set()
            pending = list(self._pending.values())
            self._pending.clear()
        for p in pending:
            p.error = f"connection closed: {reason}"
            p.done.set()

    # ---- sending ------------------------------------------------------------------------
    def send(self, message: Message) -> None:
        """Send one op (a JSON object); raises BridgeClosedError if the connection is gone."""
        text = json.dumps(message, allow_nan=False)
        ws = self._ws
        if ws is None or self.closed.is_set():
            raise BridgeClosedError(f"rosbridge {self.url} is not connected "
                                    f"({self.close_reason or 'never opened'})")
        try:
            with self._send_lock:
                ws.send(text)
        except Exception as e:  # noqa: BLE001 (ConnectionClosed, OSError, ...)
            self._mark_closed(f"send failed: {type(e).__name__}: {e}")
            raise BridgeClosedError(f"rosbridge {self.url}: send failed ({e})") from e

    def advertise(self, topic: str, msg_type: str) -> None:
        """Announce that we publish ``topic`` (ROS 1 type name ``pkg/Type``)."""
        self.send({"op": "advertise", "topic": topic, "type": msg_type})

    def publish(self, topic: str, msg: Message) -> None:
        """Publish one message on an advertised topic."""
        self.send({"op": "publish", "topic": topic, "msg": msg})

    def subscribe(self, topic: str, msg_type: str, callback: Callback, *,
                  throttle_rate: int = 0, queue_length: int = 1) -> None:
        """Receive ``topic``; ``callback(msg)`` runs in the reader thread."""
        with self._lock:
            first = topic not in self._subs
            self._subs.setdefault(topic, []).append(callback)
        if first:
            self.send({"op": "subscribe", "id": f"sub:{topic}", "topic": topic,
                       "type": msg_type, "throttle_rate": int(throttle_rate),
                       "queue_length": int(queue_length)})

    def unsubscribe(self, topic: str) -> None:
        """Stop receiving ``topic`` (all callbacks)."""
        with self._lock:
            had = self._subs.pop(topic, None)
        if had and self.connected:
            self.send({"op": "unsubscribe", "id": f"sub:{topic}", "topic": topic})

    def call_service(self, service: str, args: Message, timeout: float) -> Message:
        """Call a ROS service and return its ``values``.

        Raises:
            ServiceTimeoutError: no response with our id within ``timeout`` [s] (monotonic).
            ServiceCallError: ``result`` false or malformed ``values``.
            BridgeClosedError: the connection went down.
        """
        call_id = f"call:{next(self._ids)}:{service}"
        pending = _Pending(service=service, done=threading.Event())
        with self._lock:
            self._pending[call_id] = pending
        try:
            self.send({"op": "call_service", "id": call_id, "service": service, "args": args})
            if not pending.done.wait(timeout):
                raise ServiceTimeoutError(f"{service}: no response within {timeout:.2f} s")
        finally:
            with self._lock:
                self._pending.pop(call_id, None)
        if pending.error is not None:
            raise BridgeClosedError(f"{service}: {pending.error}")
        reply = pending.reply or {}
        values = reply.get("values")
        if reply.get("result") is not True:
            raise ServiceCallError(f"{service} failed: {values!r}")
        if not isinstance(values, dict):
            raise ServiceCallError(f"{service}: values must be an object, got {values!r}")
        return values

    # ---- receiving ----------------------------------------------------------------------
    def _read_loop(self) -> None:
        ws = self._ws
        reason = "connection closed by the peer"
        try:
            for frame in ws:
                self._handle(frame)
        except Exception as e:  # noqa: BLE001 (ConnectionClosedError and friends)
            reason = f"connection lost: {type(e).__name__}: {e}"
        self._mark_closed(reason)

    def _reject(self, why: str, raw: object) -> None:
        self.stats.rejected += 1
        log.warning("rosbridge: rejected message (%s): %.120r", why, raw)

    def _handle(self, frame: str | bytes) -> None:
        self.stats.received += 1
        if not isinstance(frame, str):
            self._reject("binary frame", frame)
            return
        try:
            msg = json.loads(frame)
        except (ValueError, RecursionError):
            self._reject("not JSON", frame)
            return
        if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
            self._reject("not an object with a string op", frame)
            return
        op = msg["op"]
        if op == "publish":
            topic, body = msg.get("topic"), msg.get("msg")
            if not isinstance(topic, str) or not isinstance(body, dict):
                self._reject("publish needs a string topic and an object msg", frame)
                return
            with self._lock:
                callbacks = list(self._subs.get(topic, ()))
            for cb in callbacks:
                try:
                    cb(body)
                except Exception as e:  # noqa: BLE001 (a bad message must not kill the reader)
                    self._reject(f"bad {topic} message: {type(e).__name__}: {e}", frame)
        elif op == "service_response":
            self._handle_response(msg, frame)
        elif op == "status":
            log.info("rosbridge status %s: %s", msg.get("level"), msg.get("msg"))
        elif op in KNOWN_OPS:
            log.debug("rosbridge: ignoring op %s", op)
        else:
            self._reject(f"unknown op {op!r}", frame)

    def _handle_response(self, msg: Message, frame: str) -> None:
        call_id = msg.get("id")
        with self._lock:
            pending = self._pending.get(call_id) if isinstance(call_id, str) else None
            if pending is not None and msg.get("service") not in (None, pending.service):
                pending = None  # right id, wrong service: not our answer
            if pending is not None and pending.done.is_set():
                pending = None  # duplicate
            if pending is not None:
                pending.reply = msg
                pending.done.set()
                return
        self.stats.unmatched += 1
        log.warning("rosbridge: service response with unknown, duplicate or mismatched id "
                    "rejected: %.120r", frame)
