"""Settings of the real NEXTAGE driver: bridge names, timeouts, safety limits, hand DIO pins.

Every number here is a real-robot default; tests shrink the timeouts. Names follow
hrpsys_ros_bridge (NEXTAGE/HIRO configuration) and the Hands05 pin map (docs/cell.md §2.1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from planner.gripper import GRIPPER
from planner.nextage import GROUPS
from planner.types import JointGroup

DIO_SERVICE = "/RobotHardwareServiceROSBridge/writeDigitalOutputWithMask"
DIO_SERVICE_TYPE = "hrpsys_ros_bridge/OpenHRP_RobotHardwareService_writeDigitalOutputWithMask"
# RobotHardwareService::readDigitalOutput: no arguments, answers operation_return and dOut.
DIO_READ_SERVICE = "/RobotHardwareServiceROSBridge/readDigitalOutput"
DIO_READ_SERVICE_TYPE = "hrpsys_ros_bridge/OpenHRP_RobotHardwareService_readDigitalOutput"
# Hands05 (hand version 0.5.1, the default since 2014), 1-based pins: arm -> (close, open).
HANDS05_PINS: Mapping[str, tuple[int, int]] = MappingProxyType({"larm": (23, 24),
                                                                "rarm": (21, 22)})


@dataclass(frozen=True, slots=True, kw_only=True)
class HandIOConfig:
    """The pneumatic ChuckHand behind the RobotHardware digital outputs (its DIO wiring; the
    hand's geometry is ``planner.gripper.GripperSpec``).

    Attributes:
        service: ROS service writing (dout, mask) byte arrays.
        service_type: its ROS 1 type (``pkg/Type``).
        read_service: ROS service reading the outputs back (``dOut`` bytes), called after a
            write timed out or failed to learn the hand's state; None if the interface has
            none (the fault then says the state is unknown and could not be read).
        pins: arm -> (close pin, open pin), 1-based DO numbers (Hands05 by default; the
            older Iros13Hands uses 25/26 left, 20/21 right).
        n_bytes: output bytes sent (hrpsys pads to ``lengthDigitalOutput()``; 32 DO = 4).
        settle: wait after the valve switched [s]: the stroke time, as no sensor reports it.
        open_width: nominal finger gap when open [m] (48 mm).
        closed_width: nominal gap reported after closing [m]. The hand has no width sensor,
            so the real gap is unknown; this is the thinnest part section (2 mm), so the cycle
            treats a closed hand as holding something and reports "count not verified".
    """

    service: str = DIO_SERVICE
    service_type: str = DIO_SERVICE_TYPE
    read_service: str | None = DIO_READ_SERVICE
    pins: Mapping[str, tuple[int, int]] = field(default_factory=lambda: HANDS05_PINS)
    n_bytes: int = 4
    settle: float = 0.5
    open_width: float = GRIPPER.max_opening
    closed_width: float = 0.002

    def __post_init__(self) -> None:
        object.__setattr__(self, "pins", MappingProxyType(dict(self.pins)))
        if set(self.pins) != {"larm", "rarm"}:
            raise ValueError(f"hand pins needed for larm and rarm, got {sorted(self.pins)}")
        for arm, pair in self.pins.items():
            if len(pair) != 2 or pair[0] == pair[1] or not all(
                    isinstance(p, int) and 1 <= p <= 8 * self.n_bytes for p in pair):
                raise ValueError(f"{arm} pins {pair}: two distinct DO numbers in "
                                 f"1..{8 * self.n_bytes} (close, open)")
        if self.settle < 0 or not 0 <= self.closed_width < self.open_width:
            raise ValueError("settle >= 0 and 0 <= closed_width < open_width required")

    def decode(self, arm: str, dout: list[int]) -> str:
        """The hand state that output bytes ``dout`` command: "open", "close" or "unknown"
        (both or neither of the arm's pins set, or too few bytes)."""
        def on(pin: int) -> bool:
            k = (pin - 1) // 8
            return k < len(dout) and bool(dout[k] >> ((pin - 1) % 8) & 1)

        close_pin, open_pin = self.pins[arm]
        state = {(True, False): "close", (False, True): "open"}
        return state.get((on(close_pin), on(open_pin)), "unknown")

    def dio_bytes(self, arm: str, command: str) -> tuple[list[int], list[int]]:
        """(dout, mask) bytes for one hand command; bit i -> byte i // 8, LSB first.

        Pin p (1-based) is bit p - 1. Example: close larm (DO23, mask DO23+24) gives
        dout [0, 0, 0x40, 0] and mask [0, 0, 0xC0, 0].
        """
        if arm not in self.pins or command not in ("open", "close"):
            raise ValueError(f"gripper({arm!r}, {command!r}): arm larm|rarm, command "
                             f"open|close")
        close_pin, open_pin = self.pins[arm]
        dout, mask = [0] * self.n_bytes, [0] * self.n_bytes
        for pin in (close_pin, open_pin):
            mask[(pin - 1) // 8] |= 1 << ((pin - 1) % 8)
        on = close_pin if command == "close" else open_pin
        dout[(on - 1) // 8] |= 1 << ((on - 1) % 8)
        return dout, mask



@dataclass(frozen=True, slots=True, kw_only=True)
class NextageConfig:
    """Connection, timeouts and safety limits of the real driver (times in s, angles in rad).

    Attributes:
        host, port: the ROS 1 PC running rosbridge_server (websocket, default 9090).
        groups: controller groups with a FollowJointTrajectory action server.
        action_ns: action server name per group, ``{group}`` is replaced.
        joint_states_topic: sensor_msgs/JointState topic.
        joint_states_throttle: rosbridge throttle_rate [ms] for joint states (10 = 100 Hz).
        connect_timeout: WebSocket open deadline.
        first_state_timeout: wait for the first joint state and every action status at connect.
        service_timeout: deadline of every service call.
        goal_accept_timeout: a goal not seen in any status/feedback/result by then is a fault.
        state_max_age: the watchdog stops the arm when the newest joint state is older.
        watchdog_period: watchdog check period.
        speed_scale: joint velocity limits are scaled by this before sending (0.25 default).
        start_tolerance: max |measured - trajectory start| per joint [rad].
        overrun_factor, overrun_margin: execution longer than factor x planned + margin is a
            fault (MoveIt's 1.1 x + 0.5 s).
        hold_time: duration of the 1-point hold goal sent after a cancel.
        point_period: send every sample if 0, else resample the waypoints at this period.
        hand: gripper settings.
        proxy: WebSocket proxy URL for the robot link (``http://host:port``,
            ``socks5h://host:port``); None (the default) connects directly and ignores the
            ``http_proxy``/``https_proxy``/``all_proxy`` environment variables.
        wrench_topics: arm -> geometry_msgs/WrenchStamped topic of its wrist force sensor
            (hrpsys_ros_bridge publishes one per sensor, named after it, e.g.
            ``{"rarm": "/rhsensor"}``); empty: no wrist sensor, no load check.
    """

    host: str
    port: int = 9090
    groups: tuple[JointGroup, ...] = ("torso", "head", "larm", "rarm")
    action_ns: str = "/{group}_controller/follow_joint_trajectory_action"
    joint_states_topic: str = "/joint_states"
    joint_states_throttle: int = 10
    connect_timeout: float = 3.0
    first_state_timeout: float = 3.0
    service_timeout: float = 2.0
    goal_accept_timeout: float = 1.0
    state_max_age: float = 0.5
    watchdog_period: float = 0.02
    speed_scale: float = 0.25
    start_tolerance: float = 0.01
    overrun_factor: float = 1.1
    overrun_margin: float = 0.5
    hold_time: float = 0.3
    point_period: float = 0.0
    hand: HandIOConfig = field(default_factory=HandIOConfig)
    proxy: str | None = None
    wrench_topics: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        bad_arms = [a for a in self.wrench_topics if a not in ("larm", "rarm")]
        if bad_arms or not all(t.startswith("/") for t in self.wrench_topics.values()):
            raise ValueError(f"wrench_topics maps larm/rarm to absolute topic names, got "
                             f"{dict(self.wrench_topics)}")
        if not self.host:
            raise ValueError("NextageConfig.host: the robot PC's host name or address")
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be in 1..65535, got {self.port}")
        unknown = [g for g in self.groups if g not in GROUPS]
        if unknown or not self.groups:
            raise ValueError(f"unknown groups {unknown}; valid: {', '.join(GROUPS)}")
        if self.proxy is not None and not self.proxy.startswith(
                ("http://", "https://", "socks5://", "socks5h://", "socks4://", "socks4a://")):
            raise ValueError(f"proxy must be an http(s):// or socks URL, got {self.proxy!r}")
        if not 0 < self.speed_scale <= 1:
            raise ValueError(f"speed_scale must be in (0, 1], got {self.speed_scale}")
        positive = ("connect_timeout", "first_state_timeout", "service_timeout",
                    "goal_accept_timeout", "state_max_age", "watchdog_period", "hold_time",
                    "start_tolerance", "overrun_factor")
        bad = [n for n in positive if not getattr(self, n) > 0]
        if bad or self.overrun_margin < 0 or self.point_period < 0:
            raise ValueError(f"NextageConfig: {bad or 'overrun_margin/point_period'} must be "
                             f"> 0 (>= 0 for overrun_margin and point_period)")

    def action(self, group: JointGroup) -> str:
        """Action server name of ``group``."""
        return self.action_ns.format(group=group)
