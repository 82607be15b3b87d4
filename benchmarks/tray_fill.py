"""What a filling output tray does to the parts released into it: the product's verified cycle
delivers one part after another into the left tray, and after each delivery the benchmark
counts the parts that left the cell and the parts left hanging on the open hand.

Run: python benchmarks/tray_fill.py [--trials 4] [--parts 10] [--seed 84000] [--height 0.10]
                                    [--out rows.jsonl]
     python benchmarks/tray_fill.py --compare before.jsonl after.jsonl

Each trial starts with an empty tray and ``--parts`` parts (C-rings and S-hooks, shuffled from
the seed). Part k is laid alone (flat, random place and yaw) on the bin floor, the earlier
parts staying wherever they came to rest (most in the tray), and the cycle runs until the part
has left the bin (at most 3 cycles). Each delivery is charged to the tray's fill before it
(the parts the oracle finds in the tray). A part is *lost* when it lies outside the bin, the
trays and the staging area at the end of a cycle (on the table or the floor), and *hanging*
when it is 5 cm or more above the tray's rim then (caught on the open fingers at the observe
pose; it falls somewhere later). Each part is counted once, at the delivery it left with. A
part left on the staging area is not lost (the next cycle's start check clears it) and is
counted apart. ``--height`` sets the TCP height over the tray floor where the hand opens
(``CycleConfig.tray_release_height``).

Why this exists: in 1 000-cycle soaks many lost parts lay just outside the tray's walls, or
hung on the open hand after a release onto a tray holding 7 or more parts, so the tray's fill
was suspected. With isolated parts it is not the cause: no part was left hanging and none
lost at the tray in 400 deliveries, opening at 0.10 m over the floor or (a release height
that rose 5 mm per part already in the tray from 0.07 m: tried, and not kept for that) at the
fill-aware height; most lost parts were laid S-hooks that fell over on the staging
spot and came to rest beyond its watched area (docs/verify.md §2).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from planner.nextage import ArmName  # noqa: E402
from twin.bench.bench import sign_test  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.census import at_staging  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import settle  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

ARM: ArmName = "larm"
HANG_ABOVE_RIM = 0.05  # m


def lay_alone(world: TwinWorld, i: int, rng: np.random.Generator) -> None:
    """Lay part ``i`` flat on the bin floor at a random place and yaw, within 8 cm of the
    bin's centre; the other parts stay where they are (the bin is otherwise empty)."""
    b = world.layout.bin
    xy = np.asarray(b.center_xy) + rng.uniform(-0.08, 0.08, 2)
    yaw = rng.uniform(-math.pi, math.pi)
    z = b.floor_z + world.cell.part_shapes[i].thickness / 2 + 0.0005
    world.set_part_pose(i, [*xy, z], [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    settle(world, 0.5)


def run_trial(seed: int, parts: int, height: float | None = None) -> list[dict[str, object]]:
    """One trial: ``parts`` deliveries into an empty tray; a row per delivery."""
    rng = np.random.default_rng(seed)
    kinds = [str(k) for k in rng.permutation(["c", "s"] * (parts // 2) + ["c"] * (parts % 2))]
    world = TwinWorld(kinds)
    world.reset(observe_pose_full())  # every part parked
    rows: list[dict[str, object]] = []
    tray = world.layout.trays[ARM]
    played: list[int] = []
    lost: set[int] = set()  # parts already counted out (each is counted once)
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, "graspability", ARM, verify=True)
        if height is not None:
            cycle.ops.cfg = replace(cycle.ops.cfg, tray_release_height=height,
                                    tray_release_lowest=None)
        n = 0
        for i in range(parts):
            fill = int(world.parts_in_tray(ARM)[played].sum()) if played else 0
            played.append(i)
            lay_alone(world, i, rng)
            outcomes = []
            for _ in range(3):
                r = cycle.run_once(n)
                n += 1
                outcomes.append(r.outcome)
                if not world.parts_in_bin()[i] or r.outcome == "fault":
                    break
            pos = world.part_positions()[played]
            keep = (world.parts_in_bin() | world.parts_in_tray(ARM) | at_staging(world, ARM))
            out = [p for p in played if not keep[p] and p not in lost]  # new this delivery
            lost |= set(out)
            hanging = [p for p, z in zip(played, pos[:, 2], strict=True)
                       if z > tray.rim_z + HANG_ABOVE_RIM and p in out]
            rows.append({"seed": seed, "part": i, "kind": kinds[i], "fill_before": fill,
                         "outcomes": outcomes, "in_tray": int(world.parts_in_tray(ARM)[played]
                                                             .sum()),
                         "lost": len(out) - len(hanging), "hanging": len(hanging),
                         "on_staging": int(at_staging(world, ARM)[played].sum()),
                         "out_xyz": [[round(float(v), 3) for v in world.part_positions()[p]]
                                     for p in out]})
            print(json.dumps(rows[-1]), flush=True)
            if outcomes[-1] == "fault":
                break
    return rows


def summarize(rows: list[dict[str, object]]) -> str:
    """Lost and hanging parts per tray fill (parts already in the tray), as a table."""
    by: dict[str, list[dict[str, object]]] = defaultdict(list)
    for r in rows:
        f = int(r["fill_before"])  # type: ignore[call-overload]
        by["0-3" if f <= 3 else "4-6" if f <= 6 else "7+"].append(r)
    lines = ["| tray fill before | deliveries | ended lost | ended hanging on the hand |",
             "|---|---|---|---|"]
    for key in ("0-3", "4-6", "7+"):
        rs = by.get(key, [])
        lines.append(f"| {key} | {len(rs)} | {sum(int(r['lost']) > 0 for r in rs)} | "  # type: ignore[call-overload]
                     f"{sum(int(r['hanging']) > 0 for r in rs)} |")  # type: ignore[call-overload]
    lost = sum(int(r["lost"]) > 0 or int(r["hanging"]) > 0 for r in rows)  # type: ignore[call-overload]
    lines.append(f"| all | {len(rows)} | {lost} (lost or hanging) | |")
    left = sum(int(r["on_staging"]) > 0 for r in rows)  # type: ignore[call-overload]
    lines.append(f"\nDeliveries after which a part lay on the staging area (the next cycle "
                 f"clears it first): {left}")
    return "\n".join(lines)


def lost_per_trial(rows: list[dict[str, object]]) -> tuple[dict[int, int], dict[int, int], int]:
    """(trial seed -> parts lost, trial seed -> of them on the floor, deliveries) of ``rows``;
    a part is one position, however many rows list it."""
    lost: dict[int, list[list[float]]] = defaultdict(list)
    for r in rows:
        seed = int(r["seed"])  # type: ignore[call-overload]
        lost.setdefault(seed, [])
        for xyz in r["out_xyz"]:  # type: ignore[attr-defined]
            if not any(abs(a[0] - xyz[0]) < 0.01 and abs(a[1] - xyz[1]) < 0.01
                       for a in lost[seed]):
                lost[seed].append(xyz)
    floor = {s: sum(p[2] < 0.5 for p in ps) for s, ps in lost.items()}
    return {s: len(ps) for s, ps in lost.items()}, floor, len(rows)


def compare(before: list[dict[str, object]], after: list[dict[str, object]]) -> str:
    """Parts lost before and after, and the sign test over the trials both ran (paired by
    seed: the same parts laid at the same places)."""
    lb, fb, nb = lost_per_trial(before)
    la, fa, na = lost_per_trial(after)
    both = sorted(set(lb) & set(la))
    better = sum(la[s] < lb[s] for s in both)
    worse = sum(la[s] > lb[s] for s in both)
    return (f"before: {sum(lb.values())} lost ({sum(fb.values())} on the floor) in {nb} "
            f"deliveries; after: {sum(la.values())} lost ({sum(fa.values())} on the floor) in "
            f"{na}; {len(both)} paired trials: after better in {better}, worse in {worse}, "
            f"sign test p = {sign_test(better, worse):.3f}")


def read_rows(path: Path) -> list[dict[str, object]]:
    """The rows of a ``--out`` file (JSON lines)."""
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--parts", type=int, default=10, help="deliveries per trial (default 10)")
    ap.add_argument("--seed", type=int, default=84000, help="first trial's seed (84000)")
    ap.add_argument("--height", type=float, default=None,
                    help="release height over an empty tray's floor [m] (the cycle's default)")
    ap.add_argument("--out", type=Path, default=None, help="write the rows here (JSON lines)")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"),
                    help="compare two --out files (no run)")
    args = ap.parse_args()
    if args.compare:
        print(compare(read_rows(args.compare[0]), read_rows(args.compare[1])))
        return
    rows: list[dict[str, object]] = []
    for t in range(args.trials):
        rows += run_trial(args.seed + t, args.parts, args.height)
        if args.out:
            args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    print(summarize(rows))


if __name__ == "__main__":
    main()
