"""How often the camera check at the staging spot is right, against the twin's oracle.

Each job pours a fresh mixed pile (one seed). Mode "candidates" (the default) takes the
method's ranked grasps on it and, for each reachable one, from one exact twin snapshot: picks,
lays what came up on the staging spot, counts it with the camera, records the verdict next to
the truth (how many parts the oracle finds lying on the watched staging area), and restores
the snapshot. Mode "cycles" runs one whole verified cycle per pile (``twin.cell.verified``:
lay down, count, recover) and records every check of it. The oracle only measures.

    python benchmarks/verifier_study.py --seeds 50000:50100 --workers 2 [--noise]

Prints the confusion matrix (truth 0 / 1 / 2+ against verdict none / one / several) for the
checks after a lay-down, precision and recall for "more than one part", and the same over
every check. Seeds 30000-30999 are the tuning seeds of the verifier's thresholds: do not
report on them.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TUNING = range(30000, 31000)


def _seeds(text: str) -> range:
    a, b = (int(x) for x in text.split(":"))
    return range(a, b)


def run_job(job: tuple[int, bool, str, str, str]) -> list[dict[str, object]]:
    """One fresh pile; a row per staging check."""
    seed, noise, method, mode, kind = job
    from twin.cell.observer import CycleObserverBase
    from twin.cell.poses import observe_pose_full
    from twin.cell.run import move_to
    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver
    from twin.sim.noise import DepthNoiseConfig
    from twin.sim.pile import PileConfig, new_pile

    world, _ = new_pile(PileConfig(kind=kind, count=10, seed=seed))
    rows: list[dict[str, object]] = []

    class Truth(CycleObserverBase):
        def on_check(self, check) -> None:  # noqa: ANN001
            v = cycle.cfg.staging
            pos = world.part_positions()
            on = (np.abs(pos[:, 0] - v.staging_xy[0]) <= v.staging_half[0] + 0.01) \
                & (np.abs(pos[:, 1] - v.staging_xy[1]) <= v.staging_half[1] + 0.01) \
                & (pos[:, 2] < v.surface_z + 0.06)
            rows.append({"seed": seed, "noise": noise, "stage": check.stage,
                         "verdict": check.verdict, "truth": int(on.sum()),
                         "n_estimate": round(check.detail.n_estimate, 3),
                         "voxels": check.detail.voxels,
                         "volume": float(check.detail.volume),
                         "top_mm": round(check.detail.top * 1000, 2),
                         "area_cm2": round(check.detail.area * 1e4, 2)})

    camera = CameraConfig(noise=DepthNoiseConfig() if noise else None, noise_seed=seed)
    with SimDriver(world, camera) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, method, "larm", observers=(Truth(),), verify=True)
        if mode == "cycles":
            r = cycle.run_once(0)
            for row in rows:
                row.update(outcome=r.outcome, delivered=r.delivered, tries=r.tries,
                           robot_s=round(r.sim_s, 2))
            return rows
        from drivers.errors import DriverError
        from planner.errors import PlannerError
        from planner.grasp.plan import plan
        from twin.cell.verified import VerifiedCycle

        frame = driver.capture()
        result = plan(frame, cycle.cfg.method, cycle.cfg.planner)
        verified = VerifiedCycle(cycle.ops)
        for rank, grasp in enumerate(result.grasps[: cycle.cfg.max_candidates]):
            chosen = verified.first_plan([grasp], verified.staging_above(),
                                          cycle.cfg.staging.lower, [])
            if chosen is None:
                continue
            snap = world.snapshot()
            try:
                verified.lay_down(chosen[2])
                verified.check("laid", frame, verified.capture())
                rows[-1].update(rank=rank, n_lifted=verified.n_lifted)
            except (DriverError, PlannerError) as e:  # a blocked arm: count it, go on
                print(f"seed {seed} rank {rank}: {type(e).__name__}: {e}", file=sys.stderr)
            world.restore(snap)
    return rows


def confusion(rows: list[dict[str, object]]) -> str:
    """Markdown confusion matrix and precision / recall of "more than one part"."""
    names = ("none", "one", "several")
    m = np.zeros((3, 3), int)
    for r in rows:
        m[min(int(r["truth"]), 2), names.index(str(r["verdict"]))] += 1  # type: ignore[call-overload]
    tp, fp = m[2, 2], m[0, 2] + m[1, 2]
    fn = m[2, 0] + m[2, 1]
    prec = tp / (tp + fp) if tp + fp else float("nan")
    rec = tp / (tp + fn) if tp + fn else float("nan")
    lines = ["| truth \\ verdict | none | one | several |", "|---|---|---|---|"]
    for i, t in enumerate(("0 parts", "1 part", "2+ parts")):
        lines.append(f"| {t} | {m[i, 0]} | {m[i, 1]} | {m[i, 2]} |")
    lines.append(f"\n{m.sum()} checks; 'more than one': precision {prec:.3f}, recall {rec:.3f}; "
                 f"accepted as one but not one: {m[0, 1] + m[2, 1]}")
    return "\n".join(lines)


def main() -> int:
    """Run the study and print the tables."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=_seeds, default=range(50000, 50200), help="A:B pile seeds")
    p.add_argument("--noise", action="store_true", help="PhoXi-like depth noise")
    p.add_argument("--method", default="topology-rerank")
    p.add_argument("--mode", choices=("candidates", "cycles"), default="candidates")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--parts", nargs="+", default=["mixed"], metavar="KIND_OR_FILE",
                   help="pile kind or part files, as twin pile --parts (default mixed)")
    p.add_argument("--out", type=Path, default=Path("logs/verifier_study"))
    args = p.parse_args()
    if set(args.seeds) & set(TUNING):
        print("warning: these seeds overlap the tuning seeds 30000-30999", file=sys.stderr)
    from twin.sim.part_set import part_set_kind, pile_label

    kind = part_set_kind(args.parts)
    jobs = [(s, args.noise, args.method, args.mode, kind) for s in args.seeds]
    t0 = time.perf_counter()
    rows: list[dict[str, object]] = []
    args.out.mkdir(parents=True, exist_ok=True)
    tag = (f"{'' if kind == 'mixed' else pile_label(kind) + '_'}{args.seeds.start}_"
           f"{args.seeds.stop}{'_noise' if args.noise else ''}")
    partial = args.out / f"checks_{tag}.partial.jsonl"
    with mp.get_context("spawn").Pool(args.workers) as pool, partial.open("w") as sink:
        for i, part in enumerate(pool.imap(run_job, jobs)):
            rows.extend(part)
            sink.writelines(json.dumps(r) + "\n" for r in part)
            sink.flush()
            if (i + 1) % 20 == 0:
                print(f"{i + 1}/{len(jobs)} piles, {len(rows)} checks, "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    partial.replace(args.out / f"checks_{tag}.jsonl")
    laid = [r for r in rows if r["stage"] == "laid"]
    print(f"## Verifier study ({args.mode}), seeds {args.seeds.start}-{args.seeds.stop - 1}, "
          f"{'noise' if args.noise else 'clean depth'}, {args.method}, {pile_label(kind)} piles, "
          f"{time.perf_counter() - t0:.0f} s\n")
    print("### Checks after a lay-down\n")
    print(confusion(laid))
    if args.mode == "cycles":
        cycles = {r["seed"]: r for r in rows}
        delivered = [c for c in cycles.values() if c["delivered"]]
        false = [c for c in delivered if int(c["delivered"]) > 1]  # type: ignore[call-overload]
        print("\n### Every check (lay-down, start, cleared)\n")
        print(confusion(rows))
        print(f"\n{len(cycles)} cycles, {len(delivered)} delivered, {len(false)} delivered "
              f"more than one part")
    return 0


if __name__ == "__main__":
    sys.exit(main())
