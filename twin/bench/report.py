"""Benchmark outputs: the CSV of picks, the Table I markdown with Wilson intervals, a bar chart."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from twin.bench.bench import (
    PAPER_DECISION_S,
    PAPER_TABLE,
    PickRow,
    as_dict,
    is_single,
    row_label,
    sign_test,
    variant_label,
    wilson,
)
from twin.cell.recovery import DELIVERED_BY_LOAD

PILE_LABEL = {"c": "C-shaped", "s": "S-shaped", "mixed": "mixed"}


def write_csv(rows: Sequence[PickRow], path: Path) -> None:
    """One line per pick."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(as_dict(rows[0]).keys()))
        writer.writeheader()
        writer.writerows(as_dict(r) for r in rows)


def rates(rows: Sequence[PickRow], pile: str | None, method: str) -> tuple[int, int]:
    """(successes, picks) for a pile (None = all) and method label (``row_label``)."""
    sel = [r for r in rows if row_label(r) == method and (pile is None or r.pile == pile)]
    return sum(is_single(r) for r in sel), len(sel)


def _cell(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} ({k / n:.0%}, {lo:.0%}-{hi:.0%})" if n else "-"


def markdown_table(rows: Sequence[PickRow], piles: Sequence[str], methods: Sequence[str],
                   title: str) -> str:
    """Table I layout: rows = piles + total + decision time, columns = methods (+ paper)."""
    head = ["pile", *[f"{m} (twin)" for m in methods],
            *[f"{m} (paper)" for m in methods if m in PAPER_DECISION_S]]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for pile in [*piles, None]:
        cells = [PILE_LABEL.get(pile, pile) if pile else "**total**"]
        cells += [_cell(*rates(rows, pile, m)) for m in methods]
        for m in methods:
            if m in PAPER_DECISION_S:
                if pile is None:
                    k = sum(PAPER_TABLE[p][m] for p in piles if p in PAPER_TABLE)
                    n = 20 * sum(p in PAPER_TABLE for p in piles)
                else:
                    k = PAPER_TABLE.get(pile, {}).get(m, 0)
                    n = 20 if pile in PAPER_TABLE else 0  # the paper had no such pile: "-"
                cells.append(f"{k}/{n} ({k / n:.0%})" if n else "-")
        lines.append("| " + " | ".join(cells) + " |")
    times = ["median decision time"]
    for m in methods:
        ms = [r.plan_ms for r in rows if row_label(r) == m]
        times.append(f"{np.median(ms):.1f} ms" if ms else "-")
    times += [f"{PAPER_DECISION_S[m]:.1f} s" for m in methods if m in PAPER_DECISION_S]
    lines.append("| " + " | ".join(times) + " |")
    lines += ["", "Cells: exactly-one-part picks / picks (rate, Wilson 95 % interval). "
              "Paper: real NEXTAGE, 3 trials x 20 picks per pile, Core i5-6400.", ""]
    lines += paired_lines(rows, methods)
    lines += verify_lines(rows, methods)
    outcome_names = sorted({r.outcome for r in rows})
    lines += ["| pile | method | " + " | ".join(outcome_names) + " |",
              "|" + "---|" * (2 + len(outcome_names))]
    for pile in piles:
        for m in methods:
            sel = [r for r in rows if r.pile == pile and row_label(r) == m]
            counts = [str(sum(r.outcome == o for r in sel)) for o in outcome_names]
            lines.append(f"| {PILE_LABEL.get(pile, pile)} | {m} | " + " | ".join(counts) + " |")
    return "\n".join(lines) + "\n"


def paired_lines(rows: Sequence[PickRow], methods: Sequence[str]) -> list[str]:
    """Each method against the first on the picks both made from the same pile state.

    Picks are paired by (seed, trial, pick) when that state is the same for every method: with
    protocol "repour" every pick, with "redrop" only each trial's first pick.
    """
    if len(methods) < 2:
        return []
    by = {(row_label(r), r.seed, r.trial, r.pick): is_single(r) for r in rows
          if r.pick == 0 or r.protocol == "repour"}
    base = methods[0]
    out = [f"Paired with {base} on the same pile states (single for this method and not for "
           f"{base} / the reverse; same-state picks):", ""]
    for m in methods[1:]:
        keys = [k[1:] for k in by if k[0] == m and (base, *k[1:]) in by]
        win = sum(by[(m, *k)] and not by[(base, *k)] for k in keys)
        loss = sum(by[(base, *k)] and not by[(m, *k)] for k in keys)
        out.append(f"- {m}: +{win} / -{loss} of {len(keys)} "
                   f"(two-sided sign test p = {sign_test(win, loss):.3f})")
    return [*out, ""]


@dataclass(frozen=True, slots=True)
class VerifyCounts:
    """What the verified picks of a set of rows came to.

    Attributes:
        cycles: rows (cycles).
        singles: cycles that put exactly one part in the tray.
        first_try: of them, on the first try.
        deliveries: cycles that put any part in the tray.
        false_accepts: cycles that put more than one part in the tray.
        by_load: singles delivered on the wrist load alone (no lay-down).
        stops: cycles that ended in a fault (an operator stop).
        tries: grasp attempts over all cycles.
        robot_s: robot time over all cycles [s].
    """

    cycles: int
    singles: int
    first_try: int
    deliveries: int
    false_accepts: int
    by_load: int
    stops: int
    tries: int
    robot_s: float

    @property
    def robot_s_per_single(self) -> float:
        """Robot time of every cycle over the single-part cycles [s] (NaN without any)."""
        return self.robot_s / self.singles if self.singles else math.nan


def verify_counts(rows: Sequence[PickRow]) -> VerifyCounts:
    """The counts of ``rows`` (camera-checked or not: ``is_single`` knows which)."""
    singles = [r for r in rows if is_single(r)]
    return VerifyCounts(
        cycles=len(rows), singles=len(singles),
        first_try=sum(r.tries == 1 for r in singles),
        deliveries=sum(r.delivered > 0 for r in rows),
        false_accepts=sum(r.delivered > 1 for r in rows),
        by_load=sum(r.reason.startswith(DELIVERED_BY_LOAD) for r in singles),
        stops=sum(r.outcome == "fault" for r in rows), tries=sum(r.tries for r in rows),
        robot_s=sum(r.robot_s for r in rows))


def _verify_metrics(sel: Sequence[PickRow]) -> dict[str, str]:
    c = verify_counts(sel)
    n, per_part = c.cycles, c.robot_s_per_single
    lo, hi = wilson(c.false_accepts, c.deliveries)
    return {
        "first-try single rate": f"{c.first_try}/{n} ({c.first_try / n:.0%})" if n else "-",
        "delivered-single rate": _cell(c.singles, n),
        "false accepts (deliveries of more than one part)":
            f"{c.false_accepts}/{c.deliveries} ({c.false_accepts / c.deliveries:.1%}, "
            f"95 % {lo:.1%}-{hi:.1%})" if c.deliveries else "0/0",
        "singles delivered on the wrist load alone (no lay-down)": f"{c.by_load}/{c.singles}",
        "operator stops (fault cycles)": f"{c.stops}/{n}",
        "mean cycles between operator stops":
            f"{n / c.stops:.1f}" if c.stops else f"> {n} (none)",
        "mean tries per delivered part": f"{c.tries / c.singles:.2f}" if c.singles else "-",
        "robot time per pick": f"{c.robot_s / n:.1f} s" if n else "-",
        "robot time per delivered single part": (
            f"{per_part:.1f} s ({3600 / per_part:.0f} parts/h)" if c.singles else "-"),
    }


def verify_lines(rows: Sequence[PickRow], methods: Sequence[str]) -> list[str]:
    """Each method with the camera check against itself without, on the same picks (paired)."""
    out: list[str] = []
    for m in methods:
        off_rows = [r for r in rows if row_label(r) == m and not r.verify]
        v = variant_label(off_rows[0].method, True) if off_rows else None
        if v is None or v not in methods:
            continue
        off = _verify_metrics(off_rows)
        on = _verify_metrics([r for r in rows if row_label(r) == v])
        out += [f"Camera check and recovery, {m}: the same picks with the check off and on",
                "", f"| | {m} | {v} |", "|---|---|---|"]
        out += [f"| {k} | {off[k]} | {on[k]} |" for k in off]
        out.append("")
    for v in methods:  # camera-checked runs without their unverified twin (--verified-only)
        on_rows = [r for r in rows if row_label(r) == v and r.verify]
        if not on_rows or any(row_label(r) in methods and not r.verify and
                              variant_label(r.method, True) == v for r in rows):
            continue
        on = _verify_metrics(on_rows)
        out += [f"Camera check and recovery, {v}", "", f"| | {v} |", "|---|---|"]
        out += [f"| {k} | {on[k]} |" for k in on]
        out.append("")
    return out


def bar_chart(rows: Sequence[PickRow], piles: Sequence[str], methods: Sequence[str],
              path: Path) -> None:
    """Success rate per pile and method with Wilson 95 % error bars (OpenCV drawing)."""
    w, h, left, bottom, top = 900, 520, 70, 70, 40
    img = np.full((h, w, 3), 255, np.uint8)
    colours = [(200, 120, 40), (40, 160, 60), (60, 60, 200), (160, 60, 160)]
    groups = [*piles, "total"]
    gw = (w - left - 20) / len(groups)
    bw = gw * 0.8 / max(len(methods), 1)
    y = lambda r: int(h - bottom - r * (h - bottom - top))  # noqa: E731
    for r in np.linspace(0, 1, 6):
        cv2.line(img, (left, y(r)), (w - 20, y(r)), (225, 225, 225), 1)
        cv2.putText(img, f"{r:.0%}", (10, y(r) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    for gi, pile in enumerate(groups):
        x0 = left + gi * gw + gw * 0.1
        for mi, m in enumerate(methods):
            k, n = rates(rows, None if pile == "total" else pile, m)
            if not n:
                continue
            lo, hi = wilson(k, n)
            xa, xb = int(x0 + mi * bw), int(x0 + (mi + 1) * bw - 4)
            cv2.rectangle(img, (xa, y(k / n)), (xb, y(0)), colours[mi % 4], -1)
            xc = (xa + xb) // 2
            cv2.line(img, (xc, y(lo)), (xc, y(hi)), (0, 0, 0), 2)
            for yy in (y(lo), y(hi)):
                cv2.line(img, (xc - 6, yy), (xc + 6, yy), (0, 0, 0), 2)
        cv2.putText(img, PILE_LABEL.get(pile, pile), (int(x0), h - bottom + 25),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1)
    for mi, m in enumerate(methods):
        x = left + 190 * mi
        cv2.rectangle(img, (x + 10, 10), (x + 30, 28), colours[mi % 4], -1)
        cv2.putText(img, m, (x + 36, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1)
    cv2.putText(img, "exactly-one-part picks (Wilson 95% CI)", (left, h - 15),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (80, 80, 80), 1)
    cv2.imwrite(str(path), img)
