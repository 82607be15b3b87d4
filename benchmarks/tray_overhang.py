"""How far the parts the hand releases over the output tray reach beyond its walls.

Run: python benchmarks/tray_overhang.py [--cycles 80] [--seed 90000] [--fixed-yaw] [--out rows.json]

Verified cycles (topology-rerank, left arm) on fresh mixed piles of 10 parts (a new pile every
10 cycles, or when the bin is empty or a cycle faults). At every opening of the hand over the
left tray, for each part it held at its last close: how far the part's geoms (capsule ends and
box corners) reach beyond the tray's inner walls along world x and y, at that moment, and
whether the part lies in the tray at the end of the cycle. A part that reaches over a wall
when let go can come to rest on the wall, half outside, or bounce over it: the soaks' lost
parts at the tray's front wall were C-rings delivered by load and S-hooks re-picked from the
staging spot. ``--fixed-yaw`` releases deliveries by load as before
(``VerifyConfig.load_release_along_tray`` False: the closing direction along world x, across
the tray's short side, as re-picks do).

Prints, per part kind and per way the part came (delivered by load, re-picked from the staging
spot): releases, how many reached over a wall (by more than 5 mm), the median of the larger
overhang [m] (negative: room left), and the parts not in the tray after their cycle.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.recovery import Recovery  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.oracle import held_parts  # noqa: E402
from twin.sim.pile import PileConfig, make_pile, new_pile  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

CAPSULE = 3  # mjtGeom.mjGEOM_CAPSULE
RELEASE_ABOVE_FLOOR = 0.2  # m; an opening lower than this over the tray is a release into it


def part_extent_xy(world: TwinWorld, part: int) -> npt.NDArray[np.float64]:
    """(M, 2) world xy [m] of the extreme points of ``part``'s geoms: capsule ends widened by
    the radius, box corners."""
    m, d = world.model, world.data
    geoms = np.flatnonzero(m.body_rootid[m.geom_bodyid] == world.parts[part].body)
    pts = []
    for g in geoms:
        pos, rot, size = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        if m.geom_type[g] == CAPSULE:
            for end in (-1, 1):
                c = pos + end * size[1] * rot[:, 2]
                pts += [c[:2] + off for off in size[0] * np.array([[1, 0], [-1, 0], [0, 1],
                                                                   [0, -1]])]
        else:
            for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
                pts.append((pos + rot @ (corner * size[:3]))[:2])
    return np.array(pts)


class ReleaseWatch(CycleObserverBase):
    """At each opening over the left tray: the overhang of every part held at the last close."""

    def __init__(self, world: TwinWorld) -> None:
        self.world = world
        self.tray = world.layout.trays["larm"]
        self.how = "bin pick"
        self.held: list[int] = []
        self.rows: list[dict[str, object]] = []

    def on_motion(self, pick: object) -> None:
        """A bin pick."""
        self.how = "bin pick"

    def on_recovery(self, step: Recovery) -> None:
        """A re-pick or a delivery by load follows."""
        self.how = {"repick": "re-pick", "deliver": "by load"}.get(step.action, step.action)

    def on_gripper(self, arm: str, command: str, state: object) -> None:
        """Remember what a close took; measure what an opening over the tray lets go."""
        w, t = self.world, self.tray
        if command == "close":
            self.held = list(held_parts(w, "larm"))
            return
        tcp = w.data.site_xpos[w.tcp_site["larm"]]
        over = np.all(np.abs(tcp[:2] - np.asarray(t.center_xy)) <= np.asarray(t.inner_half))
        if over and tcp[2] < t.floor_z + RELEASE_ABOVE_FLOOR:
            for i in self.held:
                reach = np.abs(part_extent_xy(w, i) - np.asarray(t.center_xy)).max(axis=0)
                over_xy = reach - np.asarray(t.inner_half)
                self.rows.append({"part": i, "kind": w.parts[i].kind, "how": self.how,
                                  "over_x": float(over_xy[0]), "over_y": float(over_xy[1])})
        self.held = []


def run(cycles: int, seed: int, along_tray: bool) -> list[dict[str, object]]:
    """The rows of ``cycles`` verified cycles from pile ``seed`` on."""
    world, _ = new_pile(PileConfig(kind="mixed", count=10, seed=seed))
    watch = ReleaseWatch(world)
    driver = SimDriver(world)
    piles = 0
    with driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, "topology-rerank", "larm", observers=(watch,),
                           verify=True)
        if not along_tray:
            cfg = cycle.ops.cfg
            cycle.ops.cfg = replace(cfg, staging=replace(cfg.staging,
                                                         load_release_along_tray=False))
        for i in range(cycles):
            first = len(watch.rows)
            r = cycle.run_once(i)
            in_tray = world.parts_in_tray("larm")
            for row in watch.rows[first:]:
                row["in_tray"] = bool(in_tray[int(row["part"])])  # type: ignore[call-overload]
            if r.outcome in ("no_grasp", "fault") or not world.parts_in_bin().any() \
                    or i % 10 == 9:
                piles += 1
                world.reset(observe_pose_full())
                make_pile(world, PileConfig(kind="mixed", count=10, seed=seed + piles))
    return watch.rows


def table(rows: list[dict[str, object]]) -> str:
    """Markdown table: per kind and way, releases, over a wall, median overhang, not in tray."""
    out = ["| part | came by | releases | over a wall by > 5 mm | median overhang [mm] | "
           "not in the tray after |", "|---|---|---|---|---|---|"]
    for kind in sorted({str(r["kind"]) for r in rows}):
        for how in sorted({str(r["how"]) for r in rows if r["kind"] == kind}):
            sub = [r for r in rows if r["kind"] == kind and r["how"] == how]
            worst = np.array([max(float(r["over_x"]), float(r["over_y"]))  # type: ignore[arg-type]
                              for r in sub])
            out.append(f"| {kind} | {how} | {len(sub)} | {int(np.sum(worst > 0.005))} | "
                       f"{np.median(worst) * 1e3:+.0f} | "
                       f"{sum(not r.get('in_tray', True) for r in sub)} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=80)
    ap.add_argument("--seed", type=int, default=90000)
    ap.add_argument("--fixed-yaw", action="store_true",
                    help="deliveries by load open with the closing direction along x")
    ap.add_argument("--out", type=Path, default=None, help="write the rows as JSON")
    args = ap.parse_args()
    rows = run(args.cycles, args.seed, not args.fixed_yaw)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
