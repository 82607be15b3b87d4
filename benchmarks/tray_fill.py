"""What a filling output tray does to the parts released into it: the product's verified cycle
delivers one part after another into the left tray, and after each delivery the benchmark
counts the parts that left the cell and the parts left hanging on the open hand.

Run: python benchmarks/tray_fill.py [--trials 4] [--parts 10] [--seed 84000] [--height 0.10]
                                    [--out rows.jsonl]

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

Why this exists: in 1 000-cycle soaks the parts lost most often lay just outside the tray's
walls or hung on the open hand after a release onto a tray holding 7 or more parts.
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

from soak import at_staging  # noqa: E402

from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import settle  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

ARM = "larm"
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
            cycle.ops.cfg = replace(cycle.ops.cfg, tray_release_height=height)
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--parts", type=int, default=10, help="deliveries per trial (default 10)")
    ap.add_argument("--seed", type=int, default=84000, help="first trial's seed (84000)")
    ap.add_argument("--height", type=float, default=None,
                    help="release height over an empty tray's floor [m] (the cycle's default)")
    ap.add_argument("--out", type=Path, default=None, help="write the rows here (JSON lines)")
    args = ap.parse_args()
    rows: list[dict[str, object]] = []
    for t in range(args.trials):
        rows += run_trial(args.seed + t, args.parts, args.height)
        if args.out:
            args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    print(summarize(rows))


if __name__ == "__main__":
    main()
