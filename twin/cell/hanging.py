"""A part left hanging on the open hand after a release into the tray: weigh, shake it off.

An S-hook can hook round a finger: the fingers open over the tray and it stays on the hand.
The move home then carries it away, and the next motion drops it wherever the hand is (seen
in a soak: a cycle counted as delivered while the hook hung on the hand at the observe pose,
and the part ended on the table). So at each release into the tray, where the picking arm has
a wrist force sensor, the hand is weighed just before it opens and again once open, at the
same pose: what left the hand is the difference, and the rest of what the wrist weighed at
the lift still hangs on it if it is ``LoadConfig.empty_kg`` or more. Both readings are taken
at one pose, so gravity loads the sensor alike whatever the hand's tilt (a tare from the
pre-grasp would not do: after a grasp leaned 15 deg, the hand's own weight alone read as
173 g against a top-down release).

The shake: the wrist rolls by ``RecoveryConfig.hang_roll`` one way, then the other, then
back, in place over the tray (a joint move of the last joint only, planned by ruckig within
the limits and collision-checked like every motion). Measured on the hooked S-hook of soak
seed 68000, cycle 9: one shake of 0.5 rad (1.8 s) let it fall into the tray; so did 0.8-1.5
rad, and a lowering with a sideways move. Still hanging after ``RecoveryConfig.hang_shakes``
shakes: a typed fault (``PartHangsError``), the arm stopped over the tray, for the operator.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from planner.motion.pick import PickPlan
from planner.motion.trajectory import JointLimits, Segment, chain, plan_segment
from planner.nextage import ArmName
from planner.verify.load import payload_kg

WRIST_ROLL = 6  # index of the wrist roll (J5) in a (7,) [torso, J0..J5] configuration
ROLL_MARGIN = 0.05  # rad kept from the roll's position limits


class PartHangsError(RuntimeError):
    """A part still hangs on the open hand after the allowed shakes: an operator stop."""


def shake_goals(q7: npt.ArrayLike, limits: JointLimits, roll: float
                ) -> list[npt.NDArray[np.float64]]:
    """The (7,) [rad] goals of one shake from ``q7``: the wrist rolled ``+roll``, ``-roll``,
    then back to ``q7``; each roll is clipped to ``ROLL_MARGIN`` inside the joint's limits
    (a roll near a limit turns less that way, never past it)."""
    q = np.asarray(q7, dtype=np.float64)
    lo = float(limits.lower[WRIST_ROLL]) + ROLL_MARGIN
    hi = float(limits.upper[WRIST_ROLL]) - ROLL_MARGIN
    goals = []
    for step in (roll, -roll):
        g = q.copy()
        g[WRIST_ROLL] = min(max(q[WRIST_ROLL] + step, lo), hi)
        goals.append(g)
    goals.append(q.copy())
    return goals


def shake_segment(q7: npt.ArrayLike, limits: JointLimits, roll: float,
                  speed_scale: float = 1.0) -> Segment:
    """One shake from ``q7`` (7,) [rad] as a single rest-to-rest-to-rest segment (ruckig)."""
    points = [np.asarray(q7, dtype=np.float64), *shake_goals(q7, limits, roll)]
    return chain([plan_segment(a, b, limits, speed_scale=speed_scale)
                  for a, b in zip(points[:-1], points[1:], strict=True)])


def still_hanging(closed: npt.ArrayLike, force: npt.ArrayLike, carried_kg: float,
                  empty_kg: float) -> float | None:
    """What still hangs on the open hand [kg], if it is ``empty_kg`` or more; else None.

    ``closed`` and ``force`` (3,) [N] are the wrist readings just before the hand opened and
    now, at the same pose; ``carried_kg`` what the wrist weighed at the lift. What left the
    hand is their difference; the rest of ``carried_kg`` still hangs on it.
    """
    hanging = carried_kg - payload_kg(closed, force)
    return hanging if hanging >= empty_kg else None


def shake_plan(arm: ArmName, segment: Segment) -> PickPlan:
    """``segment`` as a one-phase plan ("shake"), for the motion check."""
    return PickPlan(arm=arm, phases={"shake": segment}, ik={})


def describe_hanging(load_kg: float, shakes: int) -> str:
    """The event line for a part found hanging after ``shakes`` shakes."""
    return (f"open hand weighs {load_kg * 1e3:.1f} g after the release: a part hangs on a "
            f"finger ({shakes} shake(s) so far)")
