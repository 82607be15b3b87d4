"""Do parts delivered by their weight slip out of the hand less at a slower transfer?

A load the wrist weighs as surely one part goes from the bin straight to the tray, held as it
was grasped in the pile (often by one wire of an S-hook, or across its hook). In three 1 000-
cycle soaks 7 S-hooks slipped out of the hand during that transfer, at full speed. This study
runs verified cycles as ``benchmarks/soak.py`` does (mixed piles, repoured when empty) and,
at every delivery by load, replays the delivery from the same twin state at each speed scale
of ``--speeds`` (``VerifyConfig.load_transfer_speed``), then goes on with the shipped one:

    python benchmarks/transfer_slip_study.py --cycles 400 --seed 74000 --out F.jsonl
    python benchmarks/transfer_slip_study.py --report F.jsonl

Each row: the cycle, the parts held at the start (the twin's oracle, for measuring only),
their kinds, the wrist payload and finger gap, and per speed whether every held part ended in
the tray, and the delivery's robot time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from drivers.base import ExecutionReport  # noqa: E402
from planner.types import JointGroup, JointTrajectory  # noqa: E402
from twin.bench.bench import sign_test  # noqa: E402
from twin.cell.hanging import PartHangsError  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.ops import Grasped, RobotTime  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.cell.verified import VerifiedCycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.oracle import held_parts  # noqa: E402
from twin.sim.pile import PileConfig, make_pile, new_pile, pile_kind  # noqa: E402

ARM = "larm"


def in_hand(world: Any, parts: tuple[int, ...]) -> np.ndarray:
    """(n, 3) positions [m] of ``parts`` (their root bodies) in the picking hand's TCP frame."""
    d = world.data
    site = world.tcp_site[ARM]
    R, t = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]  # noqa: N806
    return (np.asarray(world.part_positions())[list(parts)] - t) @ R


class TransferEnd(CycleObserverBase):
    """Where the held parts lie in the hand when a transfer (and its lowering) ends."""

    def __init__(self, world: Any) -> None:
        self.world, self.parts, self.at_end = world, (), np.zeros((0, 3))

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        if phase == "transfer" and self.parts:
            self.at_end = in_hand(self.world, self.parts)


def replaying(world: Any, speeds: list[float], rows: list[dict[str, Any]],
              cycle_no: Callable[[], int], end: TransferEnd) -> Callable[..., bool]:
    """A ``VerifiedCycle._deliver_by_load`` that first replays the delivery at each speed."""
    original = VerifiedCycle._deliver_by_load

    def deliver(self: VerifiedCycle, grasped: Grasped) -> bool:
        held = held_parts(world, ARM)
        shipped = self.verify
        if not held or grasped.load is None or not grasped.load.sure:
            return original(self, grasped)
        state, clock, last_empty = world.snapshot(), self.clock, self.ops.last_empty
        row: dict[str, Any] = {"cycle": cycle_no(), "held": list(held),
                               "kinds": [world.parts[p].kind for p in held],
                               "payload_g": round(grasped.load.payload * 1e3, 1),
                               "gap_mm": (round(grasped.closed.width * 1e3, 1)
                                          if grasped.closed.measured else None),
                               "speeds": {}}
        try:
            for s in speeds:
                world.restore(state)
                self.clock, self.ops.last_empty = RobotTime(), last_empty
                self.verify = dataclasses.replace(shipped, load_transfer_speed=s)
                end.parts, end.at_end = held, np.full((len(held), 3), np.nan)
                start = in_hand(world, held)
                try:
                    went, hangs = original(self, grasped), False
                except PartHangsError:  # a part left on the open hand: not in the tray
                    went, hangs = True, True
                end.parts = ()
                in_tray = world.parts_in_tray(ARM)
                shift = np.linalg.norm(end.at_end - start, axis=1)
                row["speeds"][str(s)] = {
                    "delivered": went, "hangs": hangs,
                    "all_in_tray": bool(all(in_tray[p] for p in held)),
                    "robot_s": round(self.clock.s, 2),
                    "shift_mm": round(float(np.max(shift)) * 1e3, 2)}
        finally:  # the shipped run goes on from the state before the replays
            world.restore(state)
            self.verify, self.clock, self.ops.last_empty = shipped, clock, last_empty
        rows.append(row)
        return original(self, grasped)

    return deliver


def run(cycles: int, seed: int, speeds: list[float], out: Path, parts: str) -> None:
    kind = pile_kind(parts)
    world, _ = new_pile(PileConfig(kind=kind, count=10, seed=seed))
    driver = SimDriver(world)
    rows: list[dict[str, Any]] = []
    now = {"cycle": 0}
    end = TransferEnd(world)
    original = VerifiedCycle._deliver_by_load
    VerifiedCycle._deliver_by_load = replaying(  # type: ignore[method-assign]
        world, speeds, rows, lambda: now["cycle"], end)
    try:
        _cycles(world, driver, kind, cycles, seed, rows, now, end, out)
    finally:
        VerifiedCycle._deliver_by_load = original  # type: ignore[method-assign]


def _cycles(world: Any, driver: SimDriver, kind: Any, cycles: int, seed: int,
            rows: list[dict[str, Any]], now: dict[str, int], end: TransferEnd,
            out: Path) -> None:
    written = 0
    with driver, out.open("w") as f:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, "topology-rerank", ARM, verify=True, observers=[end])
        failures = 0
        for i in range(cycles):
            now["cycle"] = i
            r = cycle.run_once(i)
            failures = 0 if r.outcome in ("success", "success_after_retry") else failures + 1
            for row in rows[written:]:
                f.write(json.dumps(row) + "\n")
            f.flush()
            written = len(rows)
            if (r.outcome in ("no_grasp", "fault") or world.parts_in_bin().sum() == 0
                    or failures >= 3):
                failures = 0
                world.reset(observe_pose_full())
                make_pile(world, PileConfig(kind=kind, count=10, seed=seed + i + 1))
                cycle.ops.new_batch()
                move_to(driver, observe_pose_full())
            if (i + 1) % 20 == 0:
                print(f"cycle {i + 1}/{cycles}: {written} deliveries by load", flush=True)


def report(path: Path) -> str:
    rows = [json.loads(x) for x in path.read_text().splitlines() if x]
    speeds = list(rows[0]["speeds"]) if rows else []
    lines = [f"## {path}", "", f"{len(rows)} deliveries by load", "",
             "| speed | parts | delivered (went to the tray) | a held part not in the tray | "
             "grip shift in the transfer, median / 90th pct / max [mm] | median robot s |",
             "|---|---|---|---|---|---|"]
    for part in ("all", "c", "s"):
        sel = [r for r in rows if part == "all" or part in r["kinds"]]
        for s in speeds:
            lost = sum(r["speeds"][s]["delivered"] and not r["speeds"][s]["all_in_tray"]
                       for r in sel)
            went = sum(r["speeds"][s]["delivered"] for r in sel)
            t = sorted(r["speeds"][s]["robot_s"] for r in sel)
            sh = np.array([r["speeds"][s]["shift_mm"] for r in sel], dtype=float)
            sh = sh[np.isfinite(sh)]
            shift = (f"{np.median(sh):.1f} / {np.percentile(sh, 90):.1f} / {sh.max():.1f}"
                     if sh.size else "-")
            lines.append(f"| {s} | {part} ({len(sel)}) | {went} | {lost} | {shift} | "
                         f"{t[len(t) // 2] if t else '-'} |")
    if len(speeds) >= 2:
        lines.append("")
        base = speeds[0]
        for s in speeds[1:]:
            a = sum(not r["speeds"][base]["all_in_tray"] and r["speeds"][s]["all_in_tray"]
                    for r in rows)
            b = sum(r["speeds"][base]["all_in_tray"] and not r["speeds"][s]["all_in_tray"]
                    for r in rows)
            lines.append(f"- {s} against {base}: saved {a}, lost {b} "
                         f"(sign test p = {sign_test(a, b):.3g})")
            d = [(r["speeds"][base]["shift_mm"], r["speeds"][s]["shift_mm"]) for r in rows]
            d = [(x, y) for x, y in d if np.isfinite(x) and np.isfinite(y) and x != y]
            up = sum(y > x for x, y in d)
            lines.append(f"  grip shift at {s} larger / smaller than at {base}: {up} / "
                         f"{len(d) - up} (sign test p = {sign_test(up, len(d) - up):.3g})")
    lines.append("")
    lines.append("Lost at some speed (cycle, kinds, payload g, gap mm, per speed in tray):")
    for r in rows:
        if not all(v["all_in_tray"] for v in r["speeds"].values()):
            per = ", ".join(f"{s}: {'in' if v['all_in_tray'] else 'OUT'}"
                            for s, v in r["speeds"].items())
            lines.append(f"- {r['cycle']}, {r['kinds']}, {r['payload_g']}, {r['gap_mm']}: {per}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=400)
    ap.add_argument("--seed", type=int, default=74000)
    ap.add_argument("--speeds", type=float, nargs="+", default=[1.0, 0.7, 0.5])
    ap.add_argument("--parts", default="mixed", help="pile kind (s: every S-hook by load)")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--report", type=Path)
    a = ap.parse_args()
    if a.report:
        print(report(a.report))
        return 0
    if a.out is None:
        ap.error("--out is needed")
    run(a.cycles, a.seed, a.speeds, a.out, a.parts)
    print(report(a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
