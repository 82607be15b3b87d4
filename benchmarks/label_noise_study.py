"""How repeatable is a grasp's label, and what first-try rate could any ranker reach?

The ranker's data labels each graspability candidate by one try from a snapshot. The twin is
deterministic, so that try always gives the same answer, but the real cell never places the
hand exactly where the plan says (hand-eye calibration, a few mm; the jaws' angle, a degree
or two), and contact between tangled wires is chaotic. This study tries every candidate of a
pile state ``--tries`` times from the same snapshot: first as planned (the label the data set
stores), then shifted by up to ``--shift-mm`` in x and y and turned by up to ``--turn-deg``
about the vertical (uniform, seeded). Each candidate gets an estimate p of its chance to lift
exactly one part.

    python benchmarks/label_noise_study.py --piles 12 --seed 17000 --out DIR [--noise]
    python benchmarks/label_noise_study.py --report DIR     # the tables again, from DIR
    python benchmarks/label_noise_study.py --report docs/results/label-noise-rows/clean-17000.jsonl

Per state it reports the first-try single rate of:
- the best candidate by its one planned try (``any labelled 1``: the "best of 5" headroom
  figure of selection_study.py, which counts luck as headroom);
- a ranker that knew every candidate's p (the candidate with the highest p measured on the
  perturbed tries, scored on its planned try, so its own luck is not counted twice): the
  ceiling of any ranker of these candidates;
- graspability's order, the shipped learned model, G (1 - E) (topology-rerank), and a uniform
  choice, each scored by the mean p of its choice (and by the planned try).

The pile evolves as in ``twin dataset``: a uniformly chosen candidate is picked for real, and
the operator redrop puts the lifted parts back. Piles run on ``--workers`` processes; each
pile's rows go to ``DIR/pile_<seed>.jsonl`` when it finishes (a rerun skips those piles).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from twin.bench.bench import sign_test, wilson  # noqa: E402

KINDS = ("mixed", "s", "mixed", "c")  # as twin dataset's default piles (half mixed)


@dataclass(frozen=True)
class StudyConfig:
    seed: int
    picks: int
    tries: int
    shift_m: float
    turn_rad: float
    noise: bool
    top_n: int = 5
    count: int = 10


def _perturbed(T: np.ndarray, rng: np.random.Generator, cfg: StudyConfig) -> np.ndarray:  # noqa: N803
    """``T`` (4, 4) shifted in world x, y and turned about world z (the hand's placement error)."""
    a = rng.uniform(-cfg.turn_rad, cfg.turn_rad)
    c, s = math.cos(a), math.sin(a)
    out = T.copy()
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T[:3, :3]
    out[:2, 3] += rng.uniform(-cfg.shift_m, cfg.shift_m, 2)
    return out


def run_pile(args: tuple[StudyConfig, int]) -> list[dict[str, Any]]:
    """Rows (one per candidate and state) of pile ``i``."""
    cfg, i = args
    from planner.config import PlannerConfig, SelectConfig
    from planner.grasp.grasps import Grasp
    from planner.grasp.plan import plan
    from planner.grasp.ranker_model import SHIPPED_MODEL, MlpRanker
    from twin.cell.poses import observe_pose_full
    from twin.cell.run import move_to
    from twin.cell.twin_wiring import twin_cycle
    from twin.learn.context import twin_context
    from twin.learn.dataset import entanglement_at
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver
    from twin.sim.noise import DepthNoiseConfig
    from twin.sim.pile import PileConfig, new_pile
    from twin.sim.redrop import redrop_parts

    seed, kind = cfg.seed + i, KINDS[i % len(KINDS)]
    planner = PlannerConfig(select=SelectConfig(n_grasps=cfg.top_n))
    ranker = MlpRanker.load(SHIPPED_MODEL, twin_context("metric", kind))
    world, _ = new_pile(PileConfig(kind=kind, count=cfg.count, seed=seed))
    driver = SimDriver(world, CameraConfig(noise=DepthNoiseConfig() if cfg.noise else None,
                                           noise_seed=seed))
    choose, drop = np.random.default_rng([seed, 11]), np.random.default_rng([seed, 7])
    shake = np.random.default_rng([seed, 23])
    rows: list[dict[str, Any]] = []
    with driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, "graspability", "larm", planner=planner, verify=False)
        for k in range(cfg.picks):
            frame = driver.capture()
            result = plan(frame, "graspability", planner)
            if not result.grasps:
                break
            topo = plan(frame, "topology", planner)
            prob = ranker.predict(result)
            for j, g in enumerate(result.grasps[:cfg.top_n]):
                assert g.world_T_grasp is not None
                outcomes: list[str] = []
                for t in range(cfg.tries):
                    pose = g.world_T_grasp if t == 0 else _perturbed(g.world_T_grasp, shake, cfg)
                    tried: Grasp = replace(g, world_T_grasp=pose)
                    state = world.snapshot()
                    try:
                        r = cycle.pick_from(replace(result, grasps=[tried]), k, probe=True)
                    finally:
                        world.restore(state)
                    outcomes.append(r.outcome)
                rows.append({"pile_seed": seed, "kind": kind, "state": k, "rank": j,
                             "graspability": g.graspability,
                             "entanglement": entanglement_at(topo, g),
                             "learned_p": float(prob[j]) if j < prob.size else None,
                             "outcomes": outcomes})
            index = int(choose.integers(min(cfg.top_n, len(result.grasps))))
            r = cycle.pick_from(replace(result, grasps=[result.grasps[index]]), k)
            if r.outcome == "fault":
                world.set_robot_pose(observe_pose_full())
                world.step(10)
            redrop_parts(world, drop)
    return rows


LABELLED = ("success", "multi_pick", "empty_grasp")  # outcomes that give a label


def _states(rows: list[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """Candidates grouped by state, each with ``single`` (planned try, 1/0) and ``p`` (mean
    over the perturbed tries) when the planned try and at least one perturbed try gave a
    label; states with fewer than 2 such candidates are dropped."""
    by: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r in rows:
        labelled = [o for o in r["outcomes"] if o in LABELLED]
        if r["outcomes"][0] not in LABELLED or len(labelled) < 2:
            continue
        rest = [o == "success" for o in r["outcomes"][1:] if o in LABELLED]
        by.setdefault((r["pile_seed"], r["state"]), []).append(
            {**r, "single": int(r["outcomes"][0] == "success"), "p": float(np.mean(rest)),
             "p_all": float(np.mean([o == "success" for o in labelled]))})
    return [s for s in by.values() if len(s) >= 2]


def _rate(k: int, n: int) -> str:
    """k of n states as a percentage with its Wilson 95 % interval."""
    if n == 0:
        return "-"
    lo, hi = wilson(k, n)
    return f"{100 * k / n:.1f} % ({100 * lo:.0f}-{100 * hi:.0f} %)"


def report(rows: list[dict[str, Any]], title: str) -> str:
    states = _states(rows)
    n = len(states)
    cand = [c for s in states for c in s]
    flips = sum(len({o == "success" for o in c["outcomes"] if o in LABELLED}) > 1 for c in cand)
    unsure = sum(0.2 < c["p_all"] < 0.8 for c in cand)

    def pick(rule: str, s: list[dict[str, Any]]) -> dict[str, Any]:
        if rule == "graspability":
            return min(s, key=lambda c: c["rank"])
        if rule == "learned":
            return max(s, key=lambda c: (c["learned_p"] or 0.0, -c["rank"]))
        if rule == "G (1 - E)":
            return max(s, key=lambda c: (c["graspability"]
                                         * (1 - (0.0 if c["entanglement"] is None
                                                 or math.isnan(c["entanglement"])
                                                 else c["entanglement"])), -c["rank"]))
        if rule == "knows p":
            return max(s, key=lambda c: (c["p"], -c["rank"]))
        raise ValueError(rule)

    lines = [f"## {title}", "",
             f"{n} pile states, {len(cand)} candidates with a planned and a perturbed label; "
             f"{flips} candidates ({100 * flips / max(1, len(cand)):.0f} %) gave both outcomes "
             f"(one part, and not one) over their tries; {unsure} "
             f"({100 * unsure / max(1, len(cand)):.0f} %) have 0.2 < p < 0.8.", "",
             "| choice | first try single, planned try (Wilson 95 %) | mean p of the choice |",
             "|---|---|---|"]
    best = sum(max(c["single"] for c in s) for s in states)
    lines.append(f"| best candidate by its planned try (the old headroom) | {_rate(best, n)} "
                 f"| {100 * np.mean([max(c['p'] for c in s) for s in states]):.1f} % (max p, "
                 "biased up) |")
    scores: dict[str, list[int]] = {}
    for rule in ("knows p", "learned", "G (1 - E)", "graspability"):
        chosen = [pick(rule, s) for s in states]
        scores[rule] = [c["single"] for c in chosen]
        lines.append(f"| {rule} | {_rate(sum(scores[rule]), n)} | "
                     f"{100 * np.mean([c['p'] for c in chosen]):.1f} % |")
    uni = np.mean([np.mean([c["single"] for c in s]) for s in states])
    # an expected rate over a uniform draw, not a count of states: no interval
    lines.append(f"| uniform among the candidates | {100 * uni:.1f} % (expected) | "
                 f"{100 * np.mean([np.mean([c['p'] for c in s]) for s in states]):.1f} % |")
    lines += ["", "Paired against `knows p` on the planned try (+ / -, sign test):", ""]
    for rule in ("learned", "G (1 - E)", "graspability"):
        a, b = np.array(scores["knows p"]), np.array(scores[rule])
        plus, minus = int(np.sum(a > b)), int(np.sum(a < b))
        lines.append(f"- knows p vs {rule}: +{plus} / -{minus}, "
                     f"p = {sign_test(plus, minus):.3g}")
    return "\n".join(lines) + "\n"


def load_rows(out: Path) -> list[dict[str, Any]]:
    """The rows of a study folder's ``pile_*.jsonl``, or of one ``.jsonl`` file."""
    rows: list[dict[str, Any]] = []
    for f in [out] if out.is_file() else sorted(out.glob("pile_*.jsonl")):
        rows += [json.loads(line) for line in f.read_text().splitlines() if line]
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--piles", type=int, default=12)
    ap.add_argument("--seed", type=int, default=17000)
    ap.add_argument("--picks", type=int, default=8, help="pile states per pile")
    ap.add_argument("--tries", type=int, default=5, help="tries per candidate (1 planned)")
    ap.add_argument("--shift-mm", type=float, default=1.5)
    ap.add_argument("--turn-deg", type=float, default=2.0)
    ap.add_argument("--noise", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--report", type=Path,
                    help="only print the tables of a finished DIR (or one rows .jsonl file)")
    a = ap.parse_args()
    if a.report:
        rows = load_rows(a.report)
        if not rows:
            print(f"no pile_*.jsonl rows in {a.report}", file=sys.stderr)
            return 2
        print(report(rows, str(a.report)))
        return 0
    if a.out is None or a.tries < 2:
        ap.error("--out is needed, and --tries must be >= 2")
    a.out.mkdir(parents=True, exist_ok=True)
    cfg = StudyConfig(seed=a.seed, picks=a.picks, tries=a.tries, shift_m=a.shift_mm / 1e3,
                      turn_rad=math.radians(a.turn_deg), noise=a.noise)
    (a.out / "config.json").write_text(json.dumps(vars(cfg) | {"piles": a.piles}) + "\n")
    todo = [i for i in range(a.piles) if not (a.out / f"pile_{a.seed + i}.jsonl").exists()]
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        for i, rows in zip(todo, pool.map(run_pile, [(cfg, i) for i in todo]), strict=True):
            path = a.out / f"pile_{a.seed + i}.jsonl"
            path.write_text("".join(json.dumps(r) + "\n" for r in rows))
            print(f"pile {a.seed + i}: {len(rows)} candidates", flush=True)
    text = report(load_rows(a.out), f"{a.out} (shift {a.shift_mm} mm, turn {a.turn_deg} deg, "
                  f"{'noise' if a.noise else 'clean'})")
    (a.out / "report.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
