"""The load check: what the wrist force sensor says the hand lifted, before any transfer.

The hand is weighed twice with the arm held still: once open at the pre-grasp over the pile
(the tare: the hand alone, in the same orientation as at the top of the lift, since both are
top-down at the grasp's yaw), and once at the top of the lift. The payload is the size of the
difference of the two force vectors over g, so the sensor's offset and the hand's own weight
cancel, and a part still hooked in the pile (a drag) adds its pull, whatever its direction.

The payload is compared with the nominal masses of the parts the bin may hold (from the part
definitions, never from the twin's physics):

- below half the lightest part: nothing was lifted ("none");
- above the heaviest part at the top of its spread (``mass_tolerance``): more than one part,
  or a part dragging the pile ("several"); the cycle drops it back into the bin at once;
- in between: "one" as far as the load can tell. In a mixed bin two light parts can weigh as
  much as one heavy one, so only a payload below what two of the lightest parts can weigh is
  surely one part (``sure``); a cycle may deliver that one without the camera, the others are
  laid down and counted.

The margins come from ``mass_tolerance``: the spread of the real parts' masses around their
nominal ones (material, cut) plus what a hanging part's sway leaves in a short average.

A hand that measures its finger gap tells more: the part between the fingers is at least as
thick as the gap is wide (less what the pads give), so a gap too narrow for some kinds' wire
or strip names the kinds it can hold (``part_widths``). Two C-rings weigh like one S-hook, but
with the fingers closed to 3 mm on a 2 mm strip the part in the hand is a C-ring, and the
second C-ring is "several". The judgement then uses those kinds' masses for the part in the
hand (a second part, of any kind, still adds at least the lightest part's mass).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

G = 9.81  # m/s^2
LoadVerdict = Literal["none", "one", "several"]


@dataclass(frozen=True, slots=True, kw_only=True)
class LoadConfig:
    """Settings of the load check.

    Attributes:
        part_masses: nominal mass [kg] of each part kind the bin may hold (> 0).
        window: how long the arm holds still for each reading [s].
        mass_tolerance: relative spread of a real part's mass (and of the reading) around
            its nominal mass, in (0, 0.5).
        deliver_sure: a cycle may deliver a load that is surely one part straight to the
            tray, without the camera check (``sure``).
        part_widths: the thinnest section [m] of each kind, in the order of ``part_masses``
            (a wire's diameter, a strip's thickness): the narrowest finger gap that kind
            can leave. None: the gap is not used.
        width_tolerance: how much narrower than its section a part may leave the gap [m]
            (the pads give under the grip force; a measured gap's error).
        learn_masses: the cell learns each kind's mass from its own single lifts and judges
            the band the nominal masses leave open by them (``planner.verify.mass_book``).
    """

    part_masses: tuple[float, ...]
    window: float = 0.25
    mass_tolerance: float = 0.25
    deliver_sure: bool = True
    part_widths: tuple[float, ...] | None = None
    width_tolerance: float = 0.0015
    learn_masses: bool = True

    def __post_init__(self) -> None:
        if not self.part_masses or not all(np.isfinite(m) and m > 0 for m in self.part_masses):
            raise ValueError(f"part_masses must be positive masses [kg], got {self.part_masses}")
        if not (self.window > 0 and 0 < self.mass_tolerance < 0.5):
            raise ValueError("load check needs window > 0 s and 0 < mass_tolerance < 0.5")
        if self.part_widths is not None and (
                len(self.part_widths) != len(self.part_masses)
                or not all(np.isfinite(w) and w > 0 for w in self.part_widths)):
            raise ValueError("part_widths must give one positive section [m] per part mass, "
                             f"got {self.part_widths} for {len(self.part_masses)} masses")
        if not (np.isfinite(self.width_tolerance) and self.width_tolerance >= 0):
            raise ValueError(f"width_tolerance must be >= 0 m, got {self.width_tolerance}")

    def kinds_for_gap(self, gap: float | None) -> tuple[int, ...]:
        """Indices of the kinds (into ``part_masses``) that can leave a finger gap of ``gap``
        [m]: every kind when the gap is unknown, the widths are not given, or no kind fits
        (a hand closed on nothing: its own rule, ``twin.cell.outcome.EMPTY_WIDTH``)."""
        every = tuple(range(len(self.part_masses)))
        if gap is None or self.part_widths is None or not np.isfinite(gap):
            return every
        fits = tuple(i for i, w in enumerate(self.part_widths)
                     if w <= gap + self.width_tolerance)
        return fits or every

    @property
    def empty_kg(self) -> float:
        """Payload [kg] below which nothing was lifted: half the lightest part."""
        return 0.5 * min(self.part_masses)

    @property
    def whole_kg(self) -> float:
        """Payload [kg] below which no whole part hangs from the hand: the lightest part at the
        bottom of its spread. A lift off the open table that weighs less holds a part only in
        part (hooked on a finger, its other end still on the table)."""
        return (1 - self.mass_tolerance) * min(self.part_masses)

    @property
    def several_kg(self) -> float:
        """Payload [kg] above which more than one part was lifted: the heaviest part at the
        top of its spread."""
        return self.several_kg_for(None)

    @property
    def sure_kg(self) -> float:
        """Payload [kg] below which the load is surely one part: two of the lightest at the
        bottom of their spread (and never above ``several_kg``)."""
        return self.sure_kg_for(None)

    def several_kg_for(self, gap: float | None) -> float:
        """``several_kg`` when the finger gap is ``gap`` [m]: the heaviest kind that fits it,
        at the top of its spread."""
        return (1 + self.mass_tolerance) * max(self.part_masses[i] for i in
                                               self.kinds_for_gap(gap))

    def sure_kg_for(self, gap: float | None) -> float:
        """``sure_kg`` when the finger gap is ``gap`` [m]: the lightest kind that fits it plus
        the lightest part of all, both at the bottom of their spread (and never above
        ``several_kg_for(gap)``)."""
        held = min(self.part_masses[i] for i in self.kinds_for_gap(gap))
        return min((1 - self.mass_tolerance) * (held + min(self.part_masses)),
                   self.several_kg_for(gap))


@dataclass(frozen=True, slots=True)
class LoadReading:
    """One load check.

    Attributes:
        payload: the lifted load [kg] (size of the force change over g).
        verdict: "none", "one" or "several" (see the module docstring).
        sure: "one", and lighter than any two parts can be (``LoadConfig.sure_kg``).
        empty_kg, sure_kg, several_kg: the thresholds it was judged by [kg].
        gap: the finger gap it was judged with [m] (None: not used).
        kinds: how many of the cell's part kinds fit that gap (all when it was not used).
        learned: the verdict (surely one, or several) came from the part masses the cell
            learned from its own single lifts (``planner.verify.mass_book``), not the nominal
            thresholds.
    """

    payload: float
    verdict: LoadVerdict
    sure: bool
    empty_kg: float
    sure_kg: float
    several_kg: float
    gap: float | None = None
    kinds: int = 0
    learned: bool = False

    def describe(self) -> str:
        """One line for the event log."""
        what = "one, surely" if self.sure else self.verdict
        fit = ("" if self.gap is None else
               f"; finger gap {self.gap * 1e3:.1f} mm: {self.kinds} part kind(s) fit")
        return (f"wrist load {self.payload * 1e3:.1f} g: {what} (none < "
                f"{self.empty_kg * 1e3:.1f} g, surely one < {self.sure_kg * 1e3:.1f} g, "
                f"several > {self.several_kg * 1e3:.1f} g{fit})"
                + ("; by the learned part masses" if self.learned else ""))


def payload_kg(tare: npt.ArrayLike, loaded: npt.ArrayLike) -> float:
    """The load [kg] between two (3,) force readings [N] of the same sensor in one orientation.

    Raises:
        ValueError: a reading that is not three finite numbers.
    """
    a, b = np.asarray(tare, dtype=np.float64), np.asarray(loaded, dtype=np.float64)
    if a.shape != (3,) or b.shape != (3,) or not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError(f"force readings must be three finite values [N], got {a} and {b}")
    return float(np.linalg.norm(b - a) / G)


def judge_load(payload: float, cfg: LoadConfig, gap: float | None = None) -> LoadReading:
    """The verdict of a ``payload`` [kg] under ``cfg``, with the finger gap ``gap`` [m] the
    hand closed to (None: unknown; a hand without a gap sensor)."""
    several, sure = cfg.several_kg_for(gap), cfg.sure_kg_for(gap)
    verdict: LoadVerdict = ("none" if payload < cfg.empty_kg else
                            "several" if payload > several else "one")
    used = gap if gap is not None and cfg.part_widths is not None else None
    return LoadReading(payload=payload, verdict=verdict, sure=verdict == "one" and payload < sure,
                       empty_kg=cfg.empty_kg, sure_kg=sure, several_kg=several, gap=used,
                       kinds=len(cfg.kinds_for_gap(gap)))
