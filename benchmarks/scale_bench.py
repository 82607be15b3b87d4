"""Engines compared: per-job overhead of Ray against the local pool, a 120-pick sweep on 1 and 2
workers of each, and what a 10,000-pick sweep would take on 64 cores.

    python benchmarks/scale_bench.py [--picks 10] [--out logs/scale_bench.json]

The Ray runs use a Ray instance started here with as many CPUs as workers (the start-up is
timed apart). The sweep is ``twin bench --piles c s mixed --methods graspability topology
--trials 2 --picks 10`` (12 jobs of 10 picks); every run's rows are checked equal to the first
run's, except the wall-clock columns.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from twin.bench.bench import trials_for
from twin.bench.sweep import run_sweep
from twin.scale.engine import Engine, EngineConfig, run_jobs
from twin.scale.jobs import Job
from twin.scale.ray_engine import import_ray

TIMING = ("plan_ms", "motion_ms", "cycle_wall_s")


def trivial_wall(engine: Engine, workers: int, n: int) -> float:
    """Wall time [s] of ``n`` jobs that do nothing (``abs``), engine start-up excluded for Ray."""
    jobs = [Job(name=f"noop {i}", seed=i, fn=abs, arg=-i) for i in range(n)]
    t0 = time.perf_counter()
    stats = run_jobs(jobs, EngineConfig(engine=engine, workers=workers))
    assert not stats.failed and len(stats.job_wall_s) == n
    return time.perf_counter() - t0


def overhead(engine: Engine, workers: int, repeats: int = 3) -> dict[str, float]:
    """Per-job overhead [ms] (slope between 100 and 1000 trivial jobs) and fixed cost [s]."""
    small, large = 100, 1000
    per, fixed = [], []
    for _ in range(repeats):
        a, b = trivial_wall(engine, workers, small), trivial_wall(engine, workers, large)
        slope = (b - a) / (large - small)
        per.append(slope * 1e3)
        fixed.append(a - small * slope)
    return {"per_job_ms": float(np.median(per)), "fixed_s": float(np.median(fixed))}


def sweep(engine: Engine, workers: int, picks: int) -> dict[str, object]:
    """One 12-job sweep: wall [s], median job wall [s], its rows without timings."""
    trials = trials_for(["c", "s", "mixed"], ["graspability", "topology"], 2, picks, 0)
    t0, c0 = time.perf_counter(), os.times()
    result = run_sweep(trials, EngineConfig(engine=engine, workers=workers))
    wall, c1 = time.perf_counter() - t0, os.times()
    # CPU of this process and its waited-for children: the whole sweep for local/1 (in process)
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    result.raise_failures()
    rows = [{k: v for k, v in dataclasses.asdict(r).items() if k not in TIMING}
            for r in result.rows]
    return {"wall_s": wall, "median_job_s": float(np.median(result.stats.job_wall_s)),
            "driver_cpu_s": cpu,
            "jobs": len(trials), "picks": len(rows), "rows": rows}


def main() -> None:
    """Measure, print a table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--picks", type=int, default=10, help="picks per job (12 jobs)")
    ap.add_argument("--out", type=Path, default=Path("logs/scale_bench.json"))
    args = ap.parse_args()
    ray = import_ray()
    res: dict[str, object] = {"load_avg_at_start": os.getloadavg()}
    over: dict[str, dict[str, float]] = {}
    runs: dict[str, dict[str, object]] = {}
    for workers in (1, 2):
        over[f"local/{workers}"] = overhead("local", workers)
        runs[f"local/{workers}"] = sweep("local", workers, args.picks)
        t0 = time.perf_counter()
        ray.init(num_cpus=workers, include_dashboard=False, logging_level="WARNING")
        over[f"ray/{workers}"] = {**overhead("ray", workers),
                                  "start_s": time.perf_counter() - t0}
        runs[f"ray/{workers}"] = sweep("ray", workers, args.picks)
        ray.shutdown()
    first = runs["local/1"]["rows"]
    same = {k: r["rows"] == first for k, r in runs.items()}
    t1, t2 = runs["local/1"]["wall_s"], runs["local/2"]["wall_s"]
    assert isinstance(t1, float) and isinstance(t2, float)
    efficiency = t1 / (2 * t2)  # 1.0: the second core halves the wall time
    # 10,000 picks as 500 jobs of 20 picks on 64 cores: 8 rounds of one job each, every job
    # as slow as on the 2-core runs (cores shared as there), plus Ray's per-job overhead.
    per_pick = float(runs["ray/2"]["median_job_s"]) / args.picks
    jobs, cores = 10_000 // 20, 64
    rounds = math.ceil(jobs / cores)
    est = over["ray/2"]["start_s"] + rounds * (20 * per_pick + over["ray/2"]["per_job_ms"] / 1e3)
    # Lower bound: the CPU-seconds a pick costs (local/1 runs in this process), spread over 64
    # cores with nothing else on them.
    cores_per_job = float(runs["local/1"]["driver_cpu_s"]) / t1
    cpu_per_pick = float(runs["local/1"]["driver_cpu_s"]) / int(runs["local/1"]["picks"])
    est_cpu = over["ray/2"]["start_s"] + 10_000 * cpu_per_pick / cores
    serial = 10_000 * float(runs["local/1"]["median_job_s"]) / args.picks
    res |= {"overhead": over,
            "sweeps": {k: {kk: vv for kk, vv in r.items() if kk != "rows"}
                       for k, r in runs.items()},
            "rows_equal_to_local_1": same, "two_core_efficiency": efficiency,
            "estimate_10k_picks_64_cores_s": est, "estimate_10k_picks_1_core_s": serial,
            "per_pick_s_at_2_workers": per_pick, "cores_busy_per_job": cores_per_job,
            "cpu_s_per_pick": cpu_per_pick, "estimate_10k_picks_64_cores_cpu_bound_s": est_cpu,
            "load_avg_at_end": os.getloadavg()}
    print("| engine/workers | per-job overhead | fixed start | sweep wall | median job | rows |")
    print("|---|---|---|---|---|---|")
    for k in runs:
        o, r = over[k], runs[k]
        start = o.get("start_s", o["fixed_s"])
        print(f"| {k} | {o['per_job_ms']:.2f} ms | {start:.1f} s | {r['wall_s']:.0f} s "
              f"({r['picks']} picks) | {r['median_job_s']:.1f} s | "
              f"{'equal' if same[k] else 'DIFFER'} |")
    print(f"2nd core: local {t1 / t2:.2f}x, ray "
          f"{float(runs['ray/1']['wall_s']) / float(runs['ray/2']['wall_s']):.2f}x "
          f"(efficiency {efficiency:.0%}); ray/local at 2 workers "
          f"{float(runs['ray/2']['wall_s']) / t2:.2f}")
    print(f"one job keeps {cores_per_job:.2f} cores busy ({cpu_per_pick:.2f} CPU-s per pick)")
    print(f"10,000 picks: {serial / 3600:.1f} h at 1 worker here; on 64 cores "
          f"~{est / 60:.0f} min with jobs as slow as at 2 workers here ({jobs} jobs of 20 "
          f"picks, {rounds} rounds of {20 * per_pick:.0f} s), ~{est_cpu / 60:.0f} min if "
          f"bound by CPU-seconds alone")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
