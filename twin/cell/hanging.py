"""A part left hanging on the open hand after a release into the tray: weigh, shake it off.

An S-hook can hook round a finger: the fingers open over the tray and it stays on the hand.
The move home then carries it away, and the next motion drops it wherever the hand is (seen
in a soak: a cycle counted as delivered while the hook hung on the hand at the observe pose,
and the part ended on the table). So at each release into the tray, where the picking arm has
a wrist force sensor, the open hand holds still once more (``LoadConfig.window``) and is weighed
against the stroke's own tare, read with the open, empty hand at the pre-grasp (a load
lighter than a whole part also against the last open hand found empty: a second tare, for a
stroke's tare disturbed by a finger touching a part; ``still_hanging``). The two
readings compare only at one tilt: the hand's own weight (about 0.66 kg in the twin) turns
with the sensor, and 1 deg of tilt alone reads as about 11 g. So the check runs when the hand
axis at the release is within ``TILT_MATCH`` of the tare's (every top-down stroke: 0.03 deg
measured), and is skipped, with an event, after a leaned grasp (a 15 deg lean read as 173 g).
What the hand weighs from ``LoadConfig.empty_kg`` on hangs on it.

Two other designs were measured and dropped. Weighing the closed hand just before it opens
and again once open (the difference left the hand) needs no tare, but when the part already
rests on the tray's floor or heap before the fingers open, nothing leaves the hand and the
part reads as hanging: 5 faults in 120 noisy bench cycles, the two traced false. And on a
one-part copy of the captured state the hook slid off by itself within 1.4 s of holding
still, so the fixture keeps the soak's whole tray.

The shake: the wrist rolls by ``RecoveryConfig.hang_roll`` one way, then the other, then
back, in place over the tray (a joint move of the last joint only, planned by ruckig within
the limits and collision-checked like every motion). Measured on the hooked S-hook of soak
seed 68000, cycle 9: one shake of 0.5 rad (1.8 s) let it fall into the tray; so did 0.8-1.5
rad, and a lowering with a sideways move. Still hanging after ``RecoveryConfig.hang_shakes``
shakes: a typed fault (``PartHangsError``), the arm stopped over the tray, for the operator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.motion.pick import PickPlan
from planner.motion.trajectory import JointLimits, Segment, chain, plan_segment
from planner.nextage import ArmName
from planner.verify.load import payload_kg

WRIST_ROLL = 6  # index of the wrist roll (J5) in a (7,) [torso, J0..J5] configuration
WRIST_PITCH = 5  # index of the wrist pitch (J4): turning it swings the hand and what hangs
TILT_MATCH = math.radians(0.5)  # rad; the hand's weight turned by this reads as ~6 g
ROLL_MARGIN = 0.05  # rad kept from the roll's position limits


class PartHangsError(RuntimeError):
    """A part still hangs on the open hand after the allowed shakes: an operator stop."""


def shake_goals(q7: npt.ArrayLike, limits: JointLimits, roll: float, joint: int = WRIST_ROLL
                ) -> list[npt.NDArray[np.float64]]:
    """The (7,) [rad] goals of one shake from ``q7``: the wrist joint ``joint`` (an index of
    ``q7``; the roll by default, ``WRIST_PITCH`` swings what hangs) turned ``+roll``,
    ``-roll``, then back to ``q7``; each turn is clipped to ``ROLL_MARGIN`` inside the
    joint's limits (a turn near a limit goes less far that way, never past it)."""
    q = np.asarray(q7, dtype=np.float64)
    lo = float(limits.lower[joint]) + ROLL_MARGIN
    hi = float(limits.upper[joint]) - ROLL_MARGIN
    goals = []
    for step in (roll, -roll):
        g = q.copy()
        g[joint] = min(max(q[joint] + step, lo), hi)
        goals.append(g)
    goals.append(q.copy())
    return goals


def shake_segment(q7: npt.ArrayLike, limits: JointLimits, roll: float,
                  speed_scale: float = 1.0, joint: int = WRIST_ROLL) -> Segment:
    """One shake from ``q7`` (7,) [rad] as a single rest-to-rest-to-rest segment (ruckig)."""
    points = [np.asarray(q7, dtype=np.float64), *shake_goals(q7, limits, roll, joint)]
    return chain([plan_segment(a, b, limits, speed_scale=speed_scale)
                  for a, b in zip(points[:-1], points[1:], strict=True)])


@dataclass(frozen=True, slots=True)
class EmptyHand:
    """The wrist's reading of the open, empty hand, and where it was read.

    Attributes:
        force: (3,) the wrist force [N] (the stroke's tare at the pre-grasp).
        axis: (3,) the hand's axis (the TCP's z) in the world at that reading.
    """

    force: npt.NDArray[np.float64]
    axis: npt.NDArray[np.float64]

    def tilt_to(self, axis: npt.ArrayLike) -> float:
        """The angle [rad] between this reading's hand axis and ``axis`` (3,)."""
        a, b = np.asarray(self.axis, dtype=np.float64), np.asarray(axis, dtype=np.float64)
        cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
        return math.acos(min(1.0, max(-1.0, cos)))


def still_hanging(empty: npt.ArrayLike, force: npt.ArrayLike, empty_kg: float,
                  last_empty: npt.ArrayLike | None = None, *,
                  whole_kg: float = 0.0) -> float | None:
    """What hangs on the open hand [kg], from the empty hand's reading ``empty`` and the
    reading ``force`` (3,) [N] at the same tilt, if it is ``empty_kg`` or more; else None.

    ``last_empty`` (3,) [N]: the last reading, at the same tilt, of an open hand found empty
    against its own stroke's tare. A load lighter than ``whole_kg`` (no whole part; 0: no
    load) hangs only if it weighs ``empty_kg`` or more against that reading too. A stroke's
    tare read while a finger rested on a part is off by the contact, and an empty hand then
    weighed 12.7 g against it (a soak's false operator stop). A load of a whole part or more
    always hangs, whatever ``last_empty`` says, so a reading that itself held a missed part
    cannot hide the next one.
    """
    load = payload_kg(empty, force)
    if load < empty_kg:
        return None
    if (last_empty is not None and load < whole_kg
            and payload_kg(last_empty, force) < empty_kg):
        return None
    return load


def shake_plan(arm: ArmName, segment: Segment) -> PickPlan:
    """``segment`` as a one-phase plan ("shake"), for the motion check."""
    return PickPlan(arm=arm, phases={"shake": segment}, ik={})


def describe_hanging(load_kg: float, shakes: int) -> str:
    """The event line for a part found hanging after ``shakes`` shakes."""
    return (f"open hand weighs {load_kg * 1e3:.1f} g after the release: a part hangs on a "
            f"finger ({shakes} shake(s) so far)")
