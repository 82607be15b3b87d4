"""Part masses learned from the cell's own single lifts, to judge a load more tightly.

The load check judges a payload against the nominal masses of the cell's part kinds, each
with a wide tolerance (``LoadConfig.mass_tolerance``, 25 %) for the real parts' spread and
the reading. In a mixed bin that leaves a band where one heavy part and two light ones weigh
alike (one S-hook, 59.8 g nominal; two C-rings, 49 g): there the load says only "one, maybe",
and the part is laid down for the camera to count, about 5 s of robot time.

The parts of one batch spread far less than 25 %. So every lift that the cell itself found
to be one part (the camera counted one on the staging spot, or the load was surely one by
the nominal rule) adds its payload to that kind's samples: the kind whose nominal window
holds it. Once a kind has ``needed`` samples that agree (each within ``max_spread`` of their
median), its mass is known to ``spread`` (at least; more if the samples spread more), and:

- a payload that fits one learned kind's window and no combination of two or three parts
  (learned kinds at their learned windows, the others at their nominal ones) is surely one
  part: it may go to the tray without the camera, like a surely-one load;
- a payload that fits no single kind (learned or nominal) but a combination is several.

The nominal verdicts "none", "several" and "surely one" are never overridden: the book only
decides inside the band the nominal rule leaves open. Samples that disagree leave the kind
unlearned; when the newest ``needed`` agree among themselves but not with the older ones (a
new batch, a heavier material), the older ones are dropped. The book knows nothing of
the twin: on a real cell it learns from the same verdicts, and it is emptied when the
operator pours parts of another batch (``clear``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from planner.verify.load import LoadConfig, LoadReading


@dataclass(slots=True)
class PartMassBook:
    """Masses of the part kinds (``cfg.part_masses`` order) learned from single lifts.

    Attributes:
        cfg: the load check's settings (nominal masses and tolerance).
        needed: agreeing samples before a kind's mass counts as learned (>= 2).
        recent: samples kept per kind, the newest (>= needed).
        spread: the least relative half-width of a learned kind's window (the reading's and
            the batch's spread), in (0, cfg.mass_tolerance).
        max_spread: samples further than this (relative) from their median disagree: the
            kind is not learned until they agree again.
        samples: payloads [kg] per kind index, oldest first.
    """

    cfg: LoadConfig
    needed: int = 3
    recent: int = 8
    spread: float = 0.06
    max_spread: float = 0.10
    samples: dict[int, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (2 <= self.needed <= self.recent):
            raise ValueError(f"mass book needs 2 <= needed <= recent, got {self.needed}, "
                             f"{self.recent}")
        if not (0 < self.spread <= self.max_spread < self.cfg.mass_tolerance):
            raise ValueError("mass book needs 0 < spread <= max_spread < mass_tolerance, got "
                             f"{self.spread}, {self.max_spread}, {self.cfg.mass_tolerance}")

    def nominal_window(self, kind: int) -> tuple[float, float]:
        """Kind ``kind``'s nominal mass window [kg] (its mass +- the tolerance)."""
        m, tol = self.cfg.part_masses[kind], self.cfg.mass_tolerance
        return (1 - tol) * m, (1 + tol) * m

    def kind_of(self, payload: float) -> int | None:
        """The one kind whose nominal window holds ``payload`` [kg]; None if none or several."""
        fits = [k for k in range(len(self.cfg.part_masses))
                if self.nominal_window(k)[0] <= payload <= self.nominal_window(k)[1]]
        return fits[0] if len(fits) == 1 else None

    def _agree(self, s: list[float]) -> bool:
        """True if every sample of ``s`` is within ``max_spread`` of their median."""
        med = float(np.median(s))
        return max(abs(x - med) for x in s) <= self.max_spread * med

    def learned_window(self, kind: int) -> tuple[float, float] | None:
        """Kind ``kind``'s learned mass window [kg], None until ``needed`` samples agree."""
        s = self.samples.get(kind, [])
        if len(s) < self.needed or not self._agree(s):
            return None
        med = float(np.median(s))
        half = max(self.spread * med, 1.5 * max(abs(x - med) for x in s))
        return med - half, med + half

    def window(self, kind: int) -> tuple[float, float]:
        """The learned window of ``kind`` [kg] if learned, else its nominal one."""
        return self.learned_window(kind) or self.nominal_window(kind)

    def add(self, payload: float) -> int | None:
        """Record ``payload`` [kg] of a lift the cell found to be one part; returns the kind
        it was filed under (None: no single kind's nominal window holds it, not filed). When
        the newest ``needed`` samples agree and the older ones do not agree with them (another
        batch, a heavier material), the older ones are dropped."""
        if not np.isfinite(payload):
            return None
        kind = self.kind_of(payload)
        if kind is None:
            return None
        s = self.samples.setdefault(kind, [])
        s.append(float(payload))
        del s[:-self.recent]
        if len(s) > self.needed and self._agree(s[-self.needed:]) and not self._agree(s):
            del s[:-self.needed]
        return kind

    def clear(self) -> None:
        """Forget every sample (the operator poured parts of another batch)."""
        self.samples.clear()

    def combinations(self) -> list[tuple[tuple[int, ...], tuple[float, float]]]:
        """Every combination of two or three parts with its mass window [kg] (the sum of its
        parts' windows, learned where learned)."""
        return self._combinations([self.window(k) for k in range(len(self.cfg.part_masses))])

    @staticmethod
    def _combinations(windows: list[tuple[float, float]]
                      ) -> list[tuple[tuple[int, ...], tuple[float, float]]]:
        """The combinations of two or three parts of kinds with mass ``windows`` [kg]."""
        kinds = range(len(windows))
        combos: list[tuple[int, ...]] = [(a, b) for a in kinds for b in kinds if a <= b]
        combos += [(a, b, c) for a in kinds for b in kinds for c in kinds if a <= b <= c]
        return [(combo, (sum(windows[k][0] for k in combo), sum(windows[k][1] for k in combo)))
                for combo in combos]

    def judge(self, reading: LoadReading) -> LoadReading:
        """``reading`` decided further where the nominal rule left it open ("one", not
        sure): surely one when its payload fits exactly one learned kind and no combination;
        several when it fits no single kind but a combination. Anything else unchanged."""
        if reading.verdict != "one" or reading.sure:
            return reading
        p = reading.payload
        kinds = range(len(self.cfg.part_masses))
        learned_windows = [self.learned_window(k) for k in kinds]
        windows = [w or self.nominal_window(k) for k, w in zip(kinds, learned_windows,
                                                               strict=True)]
        learned = [k for k, w in zip(kinds, learned_windows, strict=True)
                   if w is not None and w[0] <= p <= w[1]]
        single = [k for k, (lo, hi) in zip(kinds, windows, strict=True) if lo <= p <= hi]
        combo = any(lo <= p <= hi for _, (lo, hi) in self._combinations(windows))
        if len(learned) == 1 and single == learned and not combo:
            return replace(reading, sure=True, learned=True)
        if not single and combo:
            return replace(reading, verdict="several", learned=True)
        return reading

    def describe(self) -> str:
        """One line: each kind's learned mass, or how many samples it has."""
        parts = []
        for k in range(len(self.cfg.part_masses)):
            w = self.learned_window(k)
            n = len(self.samples.get(k, []))
            parts.append(f"kind {k}: {1e3 * (w[0] + w[1]) / 2:.1f} +- "
                         f"{1e3 * (w[1] - w[0]) / 2:.1f} g ({n} samples)" if w else
                         f"kind {k}: not learned ({n} samples)")
        return "learned part masses: " + "; ".join(parts)

    def as_dict(self) -> dict[str, object]:
        """The book as JSON-ready data: per kind, its nominal mass [kg] and its samples [kg]
        (``load`` reads it back, matching kinds by their nominal mass, not their order)."""
        return {"kinds": [{"nominal_kg": float(m), "samples_kg": list(self.samples.get(k, []))}
                          for k, m in enumerate(self.cfg.part_masses)]}

    def load(self, data: object) -> None:
        """Replace the samples by those of ``data`` (``as_dict``'s form). Kinds are matched
        by their nominal masses (a pile may list its kinds in another order).

        Raises:
            ValueError: ``data`` is malformed, or was learned for other nominal masses
                (another part set): the message says which, in one line.
        """
        kinds = data.get("kinds") if isinstance(data, dict) else None
        if not isinstance(kinds, list) or not all(
                isinstance(k, dict) and isinstance(k.get("nominal_kg"), (int, float))
                and isinstance(k.get("samples_kg"), list) for k in kinds):
            raise ValueError("not a learned-masses record (kinds with nominal_kg, samples_kg)")
        theirs = [float(k["nominal_kg"]) for k in kinds]
        ours = [float(m) for m in self.cfg.part_masses]
        match = [[j for j, m in enumerate(theirs) if math.isclose(m, o, rel_tol=1e-6)]
                 for o in ours]
        if len(theirs) != len(ours) or any(len(js) != 1 for js in match):
            raise ValueError(f"learned for part masses {_grams(sorted(theirs))}, this cell's "
                             f"are {_grams(sorted(ours))}: another part set")
        samples: dict[int, list[float]] = {}
        for k, (j,) in enumerate(match):
            values = kinds[j]["samples_kg"]
            if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0
                       for v in values):
                raise ValueError(f"bad samples for the {1e3 * ours[k]:.1f} g kind: {values!r}")
            if values:
                samples[k] = [float(v) for v in values][-self.recent:]
        self.samples = samples


def _grams(masses: list[float]) -> str:
    """``masses`` [kg] as a short text in grams."""
    return "(" + ", ".join(f"{1e3 * m:.1f}" for m in masses) + ") g"
