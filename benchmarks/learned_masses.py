"""Learned part masses on whole piles: `twin pick` runs with and without them, paired by pile.

Run: python benchmarks/learned_masses.py --seeds 7000:7012 [--physics-jitter] [--noise]
         [--cycles 20] --out DIR

The bench (`twin bench --protocol repour`) pours a fresh pile for every pick, so a cell that
learns over a run barely shows there, and with ``--physics-jitter`` every one of its piles is
another material and the learned masses are dropped at each repour. Here each seed is one
pile of 10 mixed parts (its own jitter draw, kept for the whole run), emptied by verified
cycles as ``twin pick`` runs them (up to ``--cycles``), once with the learned masses and once
without (``--no-learned-masses``). Per condition: robot time per delivered single part (all
cycles' robot time over the cycles that delivered one part), deliveries by load alone, the
twin's count of deliveries of more than one part (false accepts; the oracle measures, the
cell never sees it), operator stops (faults). Piles are paired: the sign test is over the
piles' robot time per delivered part (lower is better).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from twin.bench.bench import sign_test  # noqa: E402
from twin.cli.main import main  # noqa: E402


def run_pile(seed: int, learned: bool, args: argparse.Namespace, out: Path) -> dict[str, object]:
    """One `twin pick` run on pile ``seed``; its summary's figures."""
    logs = out / ("learned" if learned else "nominal") / str(seed)
    if not (logs.exists() and any(logs.rglob("summary.json"))):
        argv = ["pick", "--parts", "mixed", "--seed", str(seed), "--cycles", str(args.cycles),
                "--method", "topology-rerank", "--logs", str(logs)]
        argv += [] if learned else ["--no-learned-masses"]
        argv += ["--physics-jitter"] if args.physics_jitter else []
        argv += ["--noise"] if args.noise else []
        main(argv)
    summary = json.loads(next(logs.rglob("summary.json")).read_text())
    cycles = summary["cycles"]
    singles = [c for c in cycles if c["outcome"] in ("success", "success_after_retry")]
    return {"seed": seed, "learned": learned, "cycles": len(cycles),
            "robot_s": round(sum(c["sim_s"] for c in cycles), 3), "singles": len(singles),
            "by_load": sum("no lay-down" in (c["reason"] or "") for c in singles),
            "false_accepts": sum(c["outcome"] == "multi_delivered" for c in cycles),
            "stops": sum(c["outcome"] == "fault" for c in cycles)}


def per_part(row: dict[str, object]) -> float:
    """Robot s per delivered single of a pile (inf without any)."""
    singles = int(row["singles"])  # type: ignore[call-overload]
    return float(row["robot_s"]) / singles if singles else float("inf")  # type: ignore[arg-type]


def main_() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="7000:7012", help="pile seeds A:B (B excluded)")
    p.add_argument("--cycles", type=int, default=20)
    p.add_argument("--physics-jitter", action="store_true")
    p.add_argument("--noise", action="store_true")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    a, b = (int(v) for v in args.seeds.split(":"))
    rows = [run_pile(s, learned, args, args.out) for s in range(a, b) for learned in (False, True)]
    (args.out / "rows.json").write_text(json.dumps(rows, indent=1))
    print("| learned masses | piles | cycles | robot s per delivered single | delivered single "
          "| by load alone | false accepts | operator stops |")
    print("|---|---|---|---|---|---|---|---|")
    for learned in (False, True):
        rs = [r for r in rows if r["learned"] is learned]
        tot = {k: sum(int(r[k]) for r in rs) for k in  # type: ignore[call-overload]
               ("cycles", "singles", "by_load", "false_accepts", "stops")}
        robot = sum(float(r["robot_s"]) for r in rs)  # type: ignore[arg-type]
        print(f"| {'on' if learned else 'off'} | {len(rs)} | {tot['cycles']} | "
              f"{robot / max(tot['singles'], 1):.1f} | {tot['singles']} | {tot['by_load']} | "
              f"{tot['false_accepts']} | {tot['stops']} |")
    off = {r["seed"]: per_part(r) for r in rows if not r["learned"]}
    on = {r["seed"]: per_part(r) for r in rows if r["learned"]}
    wins = sum(on[s] < off[s] for s in on)
    losses = sum(on[s] > off[s] for s in on)
    print(f"\npiles faster with learned masses {wins}, slower {losses} "
          f"(sign test p = {sign_test(wins, losses):.3g})")


if __name__ == "__main__":
    main_()
