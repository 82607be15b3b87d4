"""Both arms of the twin at once: one thread per arm, stepped in lockstep on one world.

Each arm runs its own, unchanged pick cycle in its own thread, on an ``ArmSimDriver`` that
commands only that arm. The threads never run at the same time: ``Lockstep`` gives the turn
to one arm at a time, in a fixed order, and makes one physics step when every live arm has
asked for one. Planning therefore takes no sim time (the robot time of a cycle is its
motion, as in a one-arm run), and a run is the same on every repeat.

The arms share the bin through ``BinClaim``: an arm that captures a frame of the bin, or
moves into the camera's view of it (``planner.motion.view_zone``), first claims it and waits,
holding still, while the other arm has it. The claim passes on the moment the holder's motion
leaves the view zone for good, when it starts a motion that stays out of view (a lay-down's
re-pick at its staging spot, the way home), or when its cycle ends. No arm ever hides the bin
(or the table next to it) from the other's camera. An open hand's motion down into the pile
planned from a frame older than the other arm's last reach into it is counted
(``ArmSimDriver.stale_picks``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from drivers.base import START_TOLERANCE, Arm, GripperCommand, GripperState
from drivers.errors import TrajectoryRejectedError
from planner.layout import ARMS
from planner.motion.kinematics import WAIST_HEIGHT, tcp_poses
from planner.motion.view_zone import BinViewZone, arm_points, in_view_zone
from planner.nextage import GROUPS, JOINT_NAMES, arm_chain_index
from planner.types import DepthFrame
from twin.sim.camera import CameraConfig
from twin.sim.driver import SimDriver
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)

TORSO = JOINT_NAMES.index("CHEST_JOINT0")
# rad: how far an arm's plan may stray from the held torso angle. The torso's own servo sags
# a few mrad under the arms' reaction torques, and plans start from the measured joints; the
# torso part of a plan is not sent (an arm's driver commands only its arm), so the hand is off
# by at most about 0.6 m x this.
TORSO_HOLD = START_TOLERANCE
ZONE_STRIDE = 4  # test every 4th 5 ms sample of a motion against the view zone (and the last)


class Lockstep:
    """Turns of the arm threads on one world, and its physics steps.

    Args:
        world: the twin; only ``step`` advances it.
        members: the arms, in turn order.
    """

    def __init__(self, world: TwinWorld, members: Sequence[str]) -> None:
        if len(set(members)) != len(members) or not members:
            raise ValueError(f"lockstep members must be distinct and not empty: {members}")
        self.world = world
        self.order = tuple(members)
        self._cv = threading.Condition()
        self._live = set(members)
        self._waiting: set[str] = set()
        self._turn: str | None = self.order[0]
        self.steps = 0
        # the closest the two arms' link centrelines came [m] (the twin's robot links do not
        # collide with each other: this is what a run reports instead)
        self.min_arm_gap = float("inf")

    def enter(self, me: str) -> None:
        """Block until it is ``me``'s turn (a thread's first call)."""
        with self._cv:
            self._cv.wait_for(lambda: self._turn == me)

    def step(self, me: str) -> None:
        """``me`` waits for the next physics step (made once every live arm waits for it),
        and for its turn after it."""
        with self._cv:
            if self._turn != me:
                raise RuntimeError(f"lockstep: {me} stepped out of turn ({self._turn}'s)")
            self._waiting.add(me)
            self._pass_turn()
            self._cv.wait_for(lambda: self._turn == me)

    def leave(self, me: str) -> None:
        """``me`` is done: the others go on without it."""
        with self._cv:
            self._live.discard(me)
            self._waiting.discard(me)
            if self._turn == me or self._turn is None:
                self._pass_turn()

    def _pass_turn(self) -> None:
        ready = [a for a in self.order if a in self._live and a not in self._waiting]
        if ready:
            self._turn = ready[0]
        elif self._live:  # every live arm waits: one step for all, then the first one's turn
            mujoco.mj_step(self.world.model, self.world.data)
            self.steps += 1
            self._waiting.clear()
            self._turn = next(a for a in self.order if a in self._live)
        else:
            self._turn = None
        self._cv.notify_all()


class BinClaim:
    """Which arm may look at and reach into the bin; the others queue for it, in order.

    ``entries`` counts each arm's motions into the pile, the TCP below the rim (a frame is
    stale once another arm's count rose after it was taken).
    """

    def __init__(self) -> None:
        self.owner: str | None = None
        self.queue: list[str] = []
        self.entries: dict[str, int] = {}

    def others_entries(self, me: str) -> int:
        """How many motions into the bin the arms other than ``me`` made so far."""
        return sum(n for arm, n in self.entries.items() if arm != me)

    def free_for(self, me: str) -> bool:
        """True if ``me`` has the bin, or takes it now (nobody has it, nobody queues first)."""
        if self.owner == me:
            return True
        if self.owner is None and (not self.queue or self.queue[0] == me):
            if self.queue:
                self.queue.pop(0)
            self.owner = me
            return True
        if me not in self.queue:
            self.queue.append(me)
        return False

    def release(self, me: str) -> None:
        """``me`` gives the bin back (no-op if it does not have it)."""
        if self.owner == me:
            self.owner = None


class ArmSimDriver(SimDriver):
    """The sim driver of one arm of a two-arm twin: commands only ``arm``'s joints and
    gripper, steps through ``lockstep`` and shares the bin through ``claim``.

    ``interrupted``, if given, is asked before each step: True (the operator pressed Ctrl-C in
    the main thread) raises ``KeyboardInterrupt`` in this arm's thread, as Ctrl-C does in a
    one-arm run. ``waited_s`` is the sim time [s] this arm spent holding still for the bin.
    """

    def __init__(self, world: TwinWorld, arm: Arm, lockstep: Lockstep, claim: BinClaim,
                 zone: BinViewZone, camera: CameraConfig | None = None,
                 on_step: Callable[[float], None] | None = None,
                 interrupted: Callable[[], bool] | None = None) -> None:
        super().__init__(world, camera, on_step)
        self.interrupted = interrupted
        self.arm: Arm = arm
        self.lockstep, self.claim, self.zone = lockstep, claim, zone
        self._q7_index = np.array(arm_chain_index(arm))
        self._leave_at: int | None = None
        self._frame_seen = 0  # the other arm's bin entries when this arm's last frame was taken
        self.waited_s = 0.0
        self.stale_picks = 0  # open-hand motions into the pile on a frame the other arm outdated
        self.waits: dict[str, float] = {}  # sim time [s] held for the bin, by what waited
        self._hand: GripperCommand = "open"  # the last gripper command
        self.alone = False  # also sets the joints this driver commands

    @property
    def alone(self) -> bool:
        """True while this arm works alone (the other holds still): it may turn the torso."""
        return self._alone

    @alone.setter
    def alone(self, value: bool) -> None:
        self._alone = value
        self._commands = np.isin(np.array(JOINT_NAMES), GROUPS[self.arm])
        self._commands[TORSO] = value

    def _step(self) -> None:
        if self.interrupted is not None and self.interrupted():
            raise KeyboardInterrupt
        self.lockstep.step(self.arm)
        if self.on_step is not None:
            self.on_step(self.world.data.time)

    def __enter__(self) -> ArmSimDriver:
        self.connect()
        return self

    def hold_until_bin_is_mine(self, why: str = "motion") -> None:
        """Hold still (stepping) until this arm has the bin; the wait counts under ``why``."""
        t0 = float(self.world.data.time)
        self.hold_while(lambda: not self.claim.free_for(self.arm))
        self.waits[why] = self.waits.get(why, 0.0) + float(self.world.data.time) - t0

    def hold_while(self, condition: Callable[[], bool]) -> None:
        """Hold still (stepping) while ``condition()`` is True; the time counts as waited."""
        t0 = float(self.world.data.time)
        while condition():
            self._step()
        self.waited_s += float(self.world.data.time) - t0

    def release_bin(self) -> None:
        """Give the bin to the next arm (the end of a cycle)."""
        self.claim.release(self.arm)

    def _before_motion(self, grid: npt.NDArray[np.float64], q_cmd: npt.NDArray[np.float64]
                       ) -> None:
        torso = q_cmd[:, TORSO]
        held = float(self.world.data.ctrl[self.world.robot_act[TORSO]])
        if not self.alone and np.abs(torso - held).max() > TORSO_HOLD:
            raise TrajectoryRejectedError(
                f"{self.arm}: the plan turns the shared torso by "
                f"{np.abs(torso - held).max():.4f} rad; with both arms at work it stays at "
                f"{held:.4f} rad (plan with use_torso=False)")
        idx = np.unique(np.r_[np.arange(0, len(q_cmd), ZONE_STRIDE), len(q_cmd) - 1])
        q7 = q_cmd[np.ix_(idx, self._q7_index)]
        inside = in_view_zone(self.zone, self.arm, q7)
        self._leave_at = None
        if not inside.any():  # the whole motion is out of view: the bin is free meanwhile
            self.claim.release(self.arm)
            return
        self.hold_until_bin_is_mine()
        tcp_z = tcp_poses(self.arm, q7)[:, 2, 3] + WAIST_HEIGHT
        down_into_pile = tcp_z.min() < min(self.zone.rim_z, tcp_z[0] - 0.01)
        if down_into_pile and self._hand != "close":
            # an open hand down into the pile (a pick; not a drop over it, parts lowered back
            # into it or the rise after): the frame it was planned from must still be true
            if self.claim.others_entries(self.arm) != self._frame_seen:
                # the cycle planned from a frame older than the other arm's last pick (a
                # lay-down's or a clearing's plan from the frame before it): counted, and it
                # goes on, as a one-arm cell goes on after its own clearing changed the pile
                self.stale_picks += 1
                log.warning("%s: into the pile on a frame older than the other arm's last "
                            "pick", self.arm)
            self.claim.entries[self.arm] = self.claim.entries.get(self.arm, 0) + 1
        last = int(idx[np.nonzero(inside)[0][-1]])
        if not inside[-1]:  # the motion ends out of view: the bin is free from there
            self._leave_at = min(last + ZONE_STRIDE, len(q_cmd) - 1)

    def _at_sample(self, k: int) -> None:
        if k % ZONE_STRIDE == 0:
            self._measure_arm_gap()
        if self._leave_at is not None and k >= self._leave_at:
            self.claim.release(self.arm)
            self._leave_at = None

    def _measure_arm_gap(self) -> None:
        q = self.world.robot_q()
        mine = arm_points(self.arm, q[self._q7_index])[0]
        for other in ARMS:
            if other != self.arm and other in self.lockstep.order:
                theirs = arm_points(other, q[list(arm_chain_index(other))])[0]
                gap = float(np.min(np.linalg.norm(mine[:, None] - theirs[None], axis=2)))
                self.lockstep.min_arm_gap = min(self.lockstep.min_arm_gap, gap)

    def _after_motion(self) -> None:
        if self._leave_at is not None:
            self.claim.release(self.arm)
            self._leave_at = None

    def gripper(self, arm: Arm, command: GripperCommand) -> GripperState:
        """This arm's gripper only."""
        if arm != self.arm:
            raise ValueError(f"the {self.arm} driver of a two-arm twin cannot work {arm}'s hand")
        self._hand = command
        return super().gripper(arm, command)

    def capture(self) -> DepthFrame:
        """A frame of the bin, taken once this arm has the bin (the other arm is out of the
        camera's view of it, and stays out until this arm's hand has left it again)."""
        self.hold_until_bin_is_mine("capture")
        self._frame_seen = self.claim.others_entries(self.arm)
        return super().capture()
