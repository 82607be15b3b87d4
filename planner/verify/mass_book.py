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
        """The book as JSON-ready data: the nominal masses [kg] it was learned against and
        each kind's samples [kg] (``from_dict`` reads it back)."""
        return {"part_masses_kg": [float(m) for m in self.cfg.part_masses],
                "samples_kg": {str(k): list(s) for k, s in sorted(self.samples.items())}}

    def load(self, data: object) -> None:
        """Replace the samples by those of ``data`` (``as_dict``'s form).

        Raises:
            ValueError: ``data`` is malformed, or was learned against other nominal masses
                (another part set): the message says which, in one line.
        """
        if not isinstance(data, dict) or not isinstance(data.get("samples_kg"), dict):
            raise ValueError("not a learned-masses record (no samples_kg)")
        nominal = data.get("part_masses_kg")
        ours = [float(m) for m in self.cfg.part_masses]
        if (not isinstance(nominal, list) or len(nominal) != len(ours)
                or not np.allclose(nominal, ours, rtol=1e-6, atol=0.0)):
            raise ValueError(f"learned for part masses {_grams(nominal)}, this cell's are "
                             f"{_grams(ours)}: another part set")
        samples: dict[int, list[float]] = {}
        for key, values in data["samples_kg"].items():
            if not (str(key).isdigit() and int(key) < len(ours) and isinstance(values, list)
                    and all(isinstance(v, (int, float)) and np.isfinite(v) and v > 0
                            for v in values)):
                raise ValueError(f"bad samples for kind {key!r}: {values!r}")
            samples[int(key)] = [float(v) for v in values][-self.recent:]
        self.samples = samples


def _grams(masses: object) -> str:
    """``masses`` [kg] as a short text in grams (anything else as it is)."""
    if isinstance(masses, list) and all(isinstance(m, (int, float)) for m in masses):
        return "(" + ", ".join(f"{1e3 * m:.1f}" for m in masses) + ") g"
    return repr(masses)
