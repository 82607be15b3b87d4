"""Does E tell dragging grasps from single ones, on clean depth and under the twin's noise?

On fresh twin piles (held-out seeds, kinds c / s / mixed in turn) each pile state is captured
once, clean, and the twin's depth noise model is applied to that very frame (exactly what
``SimDepthCamera.capture`` does with ``CameraConfig(noise=DepthNoiseConfig())``, one noise
generator per pile seeded with the pile seed), so the clean and the noisy frame show the same
physical state. The candidates are the best ``--n`` graspability grasps of the CLEAN frame;
each is tried from a snapshot of the state and labelled by the oracle (dragged: two or more
parts lifted; single: exactly one; empty, unreachable, no-grasp and faulted tries give no
label), then the snapshot is restored; one candidate, uniform (seeded), is picked for real and
the lifted parts are redropped (as ``twin dataset`` does), which makes the next state.

For every preset and both frames the topology plan is made and E is read at each candidate's
centre (``twin.learn.dataset.entanglement_at``; NaN when the pile's writhe was under
``w_tangle`` and the plan has no E map). The oracle only labels: no method sees it.

Reported per (preset, frame): labelled candidates, single / dragged counts, median E at each,
the ROC-AUC of E for "dragged" (Mann-Whitney U / (n1 n0), pooled over states, with the U-test
p-value and a 95 % bootstrap CI over piles), the within-state AUC (only pairs of one state:
what a selection among the candidates can use) and the share of NaN E. Per preset: Spearman
rho of E clean vs noisy at the same candidates, median segments clean vs noisy, and how often
the top topology grasp changes under noise. The base rate is the share dragged among the
candidates. With ``--probe-top`` each method's own pick on each frame is also tried from the
snapshot as the cycle would make it (first reachable grasp of the plan; the topology method
with its fallback to plain graspability): graspability and both presets' topology, clean vs
noisy, on the same states. (The noise is applied to the clean frame rather than rendered by a
second camera: two renderers differ by up to 0.7 mm on a few thousand pixels.)

Run: MUJOCO_GL=egl python benchmarks/e_study.py [--seeds 60000:60012] [--picks 4] [--n 6]
[--workers 1] [--probe-top] [--out logs/e_study]. Writes ``<out>/e_study.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from scipy.stats import mannwhitneyu, spearmanr  # noqa: E402

from planner.config import PlannerConfig  # noqa: E402
from planner.grasp.grasps import Grasp, PlanResult  # noqa: E402
from planner.presets import PRESETS  # noqa: E402
from planner.types import DepthFrame  # noqa: E402
from twin.cell.cycle import PickCycle  # noqa: E402
from twin.cell.outcome import CycleResult  # noqa: E402
from twin.cli.common import seed_range  # noqa: E402
from twin.learn.dataset import SKIPPED, entanglement_at  # noqa: E402
from twin.sim.pile import PILE_KINDS  # noqa: E402

FRAMES = ("clean", "noisy")
NO_LABEL = (*SKIPPED, "empty_grasp")  # tries that say nothing about dragging


def _cfg(name: str, n: int) -> PlannerConfig:
    base = PRESETS[name]  # type: ignore[index]
    return dataclasses.replace(base, select=dataclasses.replace(base.select, n_grasps=n))


def _same(a: Grasp, b: Grasp, tol_m: float = 0.0) -> bool:
    """Same grasp: centres within 0.5 px (or ``tol_m`` in the world) and the same angle."""
    d_ang = abs(a.angle - b.angle)
    if min(d_ang, math.pi - d_ang) > 1e-6:
        return False
    if abs(a.u - b.u) < 0.5 and abs(a.v - b.v) < 0.5:
        return True
    if tol_m > 0 and a.world_T_grasp is not None and b.world_T_grasp is not None:
        return float(np.linalg.norm(a.world_T_grasp[:3, 3] - b.world_T_grasp[:3, 3])) < tol_m
    return False


def _index(grasps: list[Grasp], b: Grasp | None, tol_m: float = 0.0) -> int:
    """Index of ``b`` among ``grasps`` (-1: not there or None)."""
    return -1 if b is None else next((j for j, g in enumerate(grasps) if _same(g, b, tol_m)),
                                     -1)


def _verdict(r: CycleResult) -> list[Any]:
    return [r.outcome, r.n_lifted or 0]


def run_pile(seed: int, kind: str, picks: int, n: int, probe_top: bool) -> dict[str, Any]:
    """One pile's candidate rows and per-state records (runs in this process)."""
    from planner.grasp.plan import plan
    from twin.cell.poses import observe_pose_full
    from twin.cell.run import move_to
    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.driver import SimDriver
    from twin.sim.noise import DepthNoiseConfig, apply_depth_noise
    from twin.sim.pile import PileConfig, new_pile
    from twin.sim.redrop import redrop_parts

    cand_cfg = _cfg("metric", n)  # graspability is the same in both presets
    world, _ = new_pile(PileConfig(kind=kind, count=10, seed=seed))  # type: ignore[arg-type]
    noise, noise_rng = DepthNoiseConfig(), np.random.default_rng(seed)
    choose, drop = np.random.default_rng([seed, 11]), np.random.default_rng([seed, 7])
    rows: list[dict[str, Any]] = []
    states: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def probe(cycle: PickCycle, result: PlanResult, j: int | None, k: int,
              frame: DepthFrame | None = None) -> CycleResult:
        """Try grasp ``j`` alone, or (None) the plan as the cycle would: first reachable."""
        snap = world.snapshot()
        try:
            one = result if j is None else dataclasses.replace(result, grasps=[result.grasps[j]])
            return cycle.pick_from(one, k, frame=frame, probe=True)
        finally:  # whatever the probe did, the pile state is the one before it
            world.restore(snap)

    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, "graspability", planner=cand_cfg, verify=False)
        for k in range(picks):
            clean = driver.capture()
            noisy = dataclasses.replace(clean, depth=apply_depth_noise(clean.depth, noise_rng,
                                                                       noise))
            frames = {"clean": clean, "noisy": noisy}
            cands = plan(clean, "graspability", cand_cfg)
            if not cands.grasps:
                break
            topo = {(p, f): plan(frames[f], "topology", _cfg(p, n)) for p in PRESETS
                    for f in FRAMES}
            index = int(choose.integers(len(cands.grasps)))
            outcomes: list[CycleResult | None] = [None] * len(cands.grasps)
            for j in range(len(cands.grasps)):
                if j != index:
                    outcomes[j] = probe(cycle, cands, j, k)
            state: dict[str, Any] = {"seed": seed, "kind": kind, "state": k,
                                     "n_candidates": len(cands.grasps)}
            for p in PRESETS:
                tc, tn = topo[(p, "clean")], topo[(p, "noisy")]
                bc = tc.grasps[0] if tc.grasps else None
                bn = tn.grasps[0] if tn.grasps else None
                top: dict[str, Any] = {
                    "segments": [tc.n_segments, tn.n_segments],
                    "segments_found": [tc.n_segments_found, tn.n_segments_found],
                    "writhe": [tc.writhe, tn.writhe],
                    "tangle_free": [tc.tangle_free, tn.tangle_free],
                    "fallback": [tc.fallback, tn.fallback],
                    "has_top": [bc is not None, bn is not None],
                    "top_same": bc is not None and bn is not None and _same(bc, bn),
                    "top_same_1cm": bc is not None and bn is not None and _same(bc, bn, 0.01),
                    "top_is_candidate": [_index(cands.grasps, b) for b in (bc, bn)],
                    "top_is_candidate_1cm": [_index(cands.grasps, b, 0.01) for b in (bc, bn)],
                }
                if probe_top:  # what the cycle's topology pick would do: first reachable grasp
                    top["top_verdict"] = [
                        _verdict(probe(cycle, topo[(p, f)], None, k, frames[f]))
                        for f in FRAMES]
                state[p] = top
            if probe_top:  # graspability on the noisy frame, as the cycle picks
                g_noisy = _verdict(probe(cycle, plan(noisy, "graspability", cand_cfg), None, k,
                                         noisy))
            real = cycle.pick_from(dataclasses.replace(cands, grasps=[cands.grasps[index]]), k)
            outcomes[index] = real
            if probe_top:  # on the clean frame the cycle would pick the first reachable one
                first = next((o for o in outcomes if o is not None
                              and o.outcome != "unreachable"), None)
                state["graspability"] = {"top_verdict": [
                    _verdict(first) if first is not None else ["unreachable", 0], g_noisy]}
            for j, (g, res) in enumerate(zip(cands.grasps, outcomes, strict=True)):
                assert res is not None
                row: dict[str, Any] = {"seed": seed, "kind": kind, "state": k, "rank": j,
                                       "real": j == index, "outcome": res.outcome,
                                       "n_lifted": res.n_lifted or 0,
                                       "graspability": g.graspability}
                for p in PRESETS:
                    for f in FRAMES:
                        row[f"E_{p}_{f}"] = entanglement_at(topo[(p, f)], g)
                rows.append(row)
            states.append(state)
            if real.outcome == "fault":  # the operator clears the fault and resets the arm
                world.set_robot_pose(observe_pose_full())
                world.step(10)
            redrop_parts(world, drop)
    return {"seed": seed, "kind": kind, "rows": rows, "states": states,
            "wall_s": time.perf_counter() - t0}


def _job(item: tuple[int, str, int, int, bool]) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")  # spawn workers: before mujoco is imported
    return run_pile(*item)


def auc(pos: np.ndarray, neg: np.ndarray) -> tuple[float, float]:
    """(AUC of a score for ``pos`` over ``neg``, two-sided Mann-Whitney p); NaN if empty."""
    if pos.size == 0 or neg.size == 0:
        return math.nan, math.nan
    u, p = mannwhitneyu(pos, neg, alternative="two-sided")
    return float(u) / (pos.size * neg.size), float(p)


def within_state_auc(e: np.ndarray, dragged: np.ndarray, key: np.ndarray) -> tuple[float, int]:
    """P(E dragged > E single) over (dragged, single) pairs of one state (ties 1/2); pairs."""
    wins, pairs = 0.0, 0
    for k in np.unique(key):
        m = key == k
        d, s = e[m & dragged], e[m & ~dragged]
        if d.size and s.size:
            diff = d[:, None] - s[None, :]
            wins += float((diff > 0).sum() + 0.5 * (diff == 0).sum())
            pairs += d.size * s.size
    return (wins / pairs if pairs else math.nan), pairs


def bootstrap_auc(e: np.ndarray, dragged: np.ndarray, pile: np.ndarray, reps: int,
                  rng: np.random.Generator) -> tuple[float, float]:
    """95 % percentile CI of the pooled AUC, resampling whole piles."""
    piles = np.unique(pile)
    idx = {p: np.flatnonzero(pile == p) for p in piles}
    vals = []
    for _ in range(reps):
        take = np.concatenate([idx[p] for p in rng.choice(piles, piles.size)])
        a, _ = auc(e[take][dragged[take]], e[take][~dragged[take]])
        if np.isfinite(a):
            vals.append(a)
    if not vals:
        return math.nan, math.nan
    lo, hi = np.percentile(vals, [2.5, 97.5])
    return float(lo), float(hi)


def summarize(rows: list[dict[str, Any]], states: list[dict[str, Any]], reps: int
              ) -> dict[str, Any]:
    """The report's numbers (JSON-able)."""
    lab = [r for r in rows if r["outcome"] not in NO_LABEL and r["n_lifted"] >= 1]
    dragged = np.array([r["n_lifted"] >= 2 for r in lab], bool)
    pile = np.array([r["seed"] for r in lab])
    key = np.array([r["seed"] * 1000 + r["state"] for r in lab])
    rng = np.random.default_rng(0)
    out: dict[str, Any] = {
        "states": len(states), "candidates": len(rows), "labelled": len(lab),
        "unlabelled": {o: sum(r["outcome"] == o for r in rows) for o in NO_LABEL},
        "single": int((~dragged).sum()), "dragged": int(dragged.sum()),
        "base_rate_dragged": float(dragged.mean()) if lab else math.nan,
        "per_frame": {}, "per_preset": {}}
    for p in PRESETS:
        for f in FRAMES:
            e = np.array([r[f"E_{p}_{f}"] for r in lab], float)
            ok = np.isfinite(e)
            d, s = e[ok & dragged], e[ok & ~dragged]
            a, pval = auc(d, s)
            lo, hi = bootstrap_auc(e[ok], dragged[ok], pile[ok], reps, rng)
            w, pairs = within_state_auc(e[ok], dragged[ok], key[ok])
            out["per_frame"][f"{p}/{f}"] = {
                "n_single": int(s.size), "n_dragged": int(d.size),
                "median_E_single": float(np.median(s)) if s.size else math.nan,
                "median_E_dragged": float(np.median(d)) if d.size else math.nan,
                "auc": a, "auc_ci95": [lo, hi], "mwu_p": pval,
                "within_state_auc": w, "within_state_pairs": pairs,
                "nan_share": float((~ok).mean()) if lab else math.nan,
                "n_nan": int((~ok).sum())}
        ec = np.array([r[f"E_{p}_clean"] for r in rows], float)
        en = np.array([r[f"E_{p}_noisy"] for r in rows], float)
        both = np.isfinite(ec) & np.isfinite(en)
        rho = float(spearmanr(ec[both], en[both])[0]) if both.sum() > 2 else math.nan
        st = [s[p] for s in states]
        seg = np.array([s["segments"] for s in st], float).reshape(-1, 2)
        has_both = [s for s in st if all(s["has_top"])]
        pp: dict[str, Any] = {
            "spearman_E_clean_noisy": rho, "n_pairs": int(both.sum()),
            "median_abs_dE": float(np.median(np.abs(ec[both] - en[both]))) if both.any()
            else math.nan,
            "median_segments": [float(np.median(seg[:, 0])), float(np.median(seg[:, 1]))]
            if len(seg) else [math.nan, math.nan],
            "tangle_free_states": [sum(s["tangle_free"][0] for s in st),
                                   sum(s["tangle_free"][1] for s in st)],
            "top_changed": sum(not s["top_same"] for s in has_both),
            "top_changed_1cm": sum(not s["top_same_1cm"] for s in has_both),
            "states_with_both_tops": len(has_both),
            "top_is_candidate": [sum(s["top_is_candidate"][i] >= 0 for s in st)
                                 for i in range(2)],
            "top_is_candidate_1cm": [sum(s["top_is_candidate_1cm"][i] >= 0 for s in st)
                                     for i in range(2)]}
        out["per_preset"][p] = pp
    if states and "graspability" in states[0]:
        out["method_picks"] = {}
        for m in ("graspability", *PRESETS):
            for i, f in enumerate(FRAMES):
                v = [s[m]["top_verdict"][i] for s in states]
                lab_v = [x for x in v if x[0] not in NO_LABEL and x[1] >= 1]
                one = sum(x[1] == 1 for x in lab_v)
                out["method_picks"][f"{m}/{f}"] = {
                    "tries": len(v), "labelled": len(lab_v), "single": one,
                    "dragged": len(lab_v) - one,
                    "single_share_of_tries": one / len(v) if v else math.nan,
                    "outcomes": {o: sum(x[0] == o for x in v) for o in sorted({x[0] for x in v})}}
    return out


def _f(x: float, fmt: str = ".3f") -> str:
    return "nan" if x is None or not np.isfinite(x) else format(x, fmt)


def print_report(s: dict[str, Any]) -> None:
    print(f"\n{s['states']} states, {s['candidates']} candidates, {s['labelled']} labelled "
          f"({s['single']} single, {s['dragged']} dragged; base rate dragged "
          f"{_f(s['base_rate_dragged'])}); unlabelled {s['unlabelled']}\n")
    print("| preset/frame | n single | n dragged | med E single | med E dragged | AUC (95% CI "
          "piles) | MWU p | within-state AUC (pairs) | NaN E |")
    print("|---|---|---|---|---|---|---|---|---|")
    for k, v in s["per_frame"].items():
        lo, hi = v["auc_ci95"]
        print(f"| {k} | {v['n_single']} | {v['n_dragged']} | {_f(v['median_E_single'])} | "
              f"{_f(v['median_E_dragged'])} | {_f(v['auc'], '.2f')} ({_f(lo, '.2f')}-"
              f"{_f(hi, '.2f')}) | {_f(v['mwu_p'], '.3g')} | "
              f"{_f(v['within_state_auc'], '.2f')} ({v['within_state_pairs']}) | "
              f"{v['n_nan']} ({_f(v['nan_share'], '.0%')}) |")
    print("\n| preset | Spearman E clean-noisy (n) | median abs dE | segments clean -> noisy | "
          "tangle-free states c/n | top grasp changed (exact / >1 cm) | top is a candidate c/n |")
    print("|---|---|---|---|---|---|---|")
    for p, v in s["per_preset"].items():
        n = v["states_with_both_tops"]
        print(f"| {p} | {_f(v['spearman_E_clean_noisy'], '.2f')} ({v['n_pairs']}) | "
              f"{_f(v['median_abs_dE'])} | {_f(v['median_segments'][0], '.0f')} -> "
              f"{_f(v['median_segments'][1], '.0f')} | {v['tangle_free_states'][0]}/"
              f"{v['tangle_free_states'][1]} | {v['top_changed']}/{n}, "
              f"{v['top_changed_1cm']}/{n} | {v['top_is_candidate'][0]}/"
              f"{v['top_is_candidate'][1]} |")
    if "method_picks" in s:
        print("\n| method/frame (cycle's pick: first reachable) | tries | single | dragged | "
              "single share of tries | outcomes |")
        print("|---|---|---|---|---|---|")
        for k, v in s["method_picks"].items():
            print(f"| {k} | {v['tries']} | {v['single']} | {v['dragged']} | "
                  f"{_f(v['single_share_of_tries'], '.0%')} | {v['outcomes']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seed_range, default=seed_range("60000:60012"))
    ap.add_argument("--picks", type=int, default=4, help="pile states (real picks) per pile")
    ap.add_argument("--n", type=int, default=6, help="graspability candidates per state")
    ap.add_argument("--probe-top", action="store_true",
                    help="also try each preset's top topology grasp on both frames")
    ap.add_argument("--workers", type=int, default=1, help="processes, one pile per job")
    ap.add_argument("--bootstrap", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--out", type=Path, default=Path("logs/e_study"))
    args = ap.parse_args()
    if min(args.picks, args.n, args.workers) < 1:
        ap.error("--picks, --n and --workers must be >= 1")
    jobs = [(seed, PILE_KINDS[k % len(PILE_KINDS)], args.picks, args.n, args.probe_top)
            for k, seed in enumerate(args.seeds)]
    t0 = time.perf_counter()
    piles: list[dict[str, Any]] = []

    def done(res: dict[str, Any]) -> None:
        piles.append(res)
        print(f"pile {res['seed']} {res['kind']:5s}: {len(res['states'])} states, "
              f"{len(res['rows'])} candidates, {res['wall_s']:.0f} s", flush=True)

    if args.workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            done(_job(job))
    else:
        ctx = mp.get_context("spawn")  # fresh interpreters: no inherited GL or MuJoCo state
        with ctx.Pool(min(args.workers, len(jobs))) as pool:
            for res in pool.imap_unordered(_job, jobs):
                done(res)
    piles.sort(key=lambda r: r["seed"])
    rows = [r for p in piles for r in p["rows"]]
    states = [s for p in piles for s in p["states"]]
    summary = summarize(rows, states, args.bootstrap)
    wall = time.perf_counter() - t0
    print_report(summary)
    print(f"\nwall time {wall:.0f} s")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "e_study.json"
    path.write_text(json.dumps({
        "config": {"seeds": [args.seeds.start, args.seeds.stop], "picks": args.picks,
                   "n": args.n, "probe_top": args.probe_top, "count": 10,
                   "kinds": list(PILE_KINDS), "workers": args.workers},
        "wall_s": wall, "summary": summary, "states": states, "rows": rows},
        indent=1, default=float) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
