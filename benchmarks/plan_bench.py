"""Planner speed on a drawn 10-part tangled pile in the twin bin (a script, not a test).

Scene: the twin camera (1032 x 772 px, fovy 37.6 deg, 1.0 m above the bin floor, so
0.88 mm/px), the bin (inner floor 478 x 395 mm = 542 x 448 px, 120 mm walls) and ten parts
(C-rings R40 and S-hooks drawn as 7 mm wire) dropped around the bin centre so that they tangle.
The plan gets the full frame and the bin floor as ROI, so it works on the ROI plus a hand-sized
margin (~600 x 500 input px -> ~310 x 370 working px at 1.5 mm/px).

Usage: python benchmarks/plan_bench.py [--repeats N] [--piles K] [--presets metric paper] [--twin]

``--twin``: the frames are rendered by the twin instead (10 mixed parts settled by MuJoCo in
the twin bin, seeds 0..K-1).
Prints medians per preset (planner.presets); writes nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planner.grasp import synthetic as syn
from planner.grasp.plan import plan
from planner.grasp.writhe import writhe_matrix
from planner.presets import PRESET_NAMES, preset


def pile_frame(seed: int):
    intr = syn.twin_intrinsics()
    px_per_mm = intr.fx / 1000.0 / syn.TWIN_FLOOR_DEPTH
    heights, roi = syn.bin_heights((intr.height, intr.width), px_per_mm)
    origin = (roi[0] / px_per_mm, roi[1] / px_per_mm)
    wires = syn.random_pile(10, np.random.default_rng(seed), syn.TWIN_BIN_MM, origin_mm=origin,
                            spread=0.3, ring_wire=7.0)
    heights = syn.render_heights(wires, heights.shape, px_per_mm, heights)
    return syn.to_frame(heights, intr, roi=roi)


def twin_frame(seed: int):
    """A rendered twin frame (1032 x 772 px) of a 10-part mixed pile of ``seed``."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from twin.sim.camera import CameraConfig, SimDepthCamera
    from twin.sim.pile import PileConfig, new_pile

    world, _ = new_pile(PileConfig(kind="mixed", count=10, seed=seed))
    with SimDepthCamera(world, CameraConfig()) as cam:
        return cam.capture()


def median_ms(fn, repeats: int, cpu: list[float] | None = None) -> float:
    """Median wall time of ``fn`` [ms]; appends the median process CPU time to ``cpu``.

    On a shared machine the wall time includes waiting for a core; the CPU time (all threads of
    this process) does not, so the two together tell load from work.
    """
    fn()  # warm-up
    times, cpu_times = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
        cpu_times.append((time.process_time() - c0) * 1e3)
    if cpu is not None:
        cpu.append(statistics.median(cpu_times))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--piles", type=int, default=5)
    parser.add_argument("--presets", nargs="+", choices=PRESET_NAMES, default=list(PRESET_NAMES))
    parser.add_argument("--twin", action="store_true",
                        help="rendered twin frames of 10-part mixed piles instead of drawn piles")
    args = parser.parse_args()
    for name in args.presets:
        bench_preset(name, args)
    rng = np.random.default_rng(0)
    for n in (100, 200, 500):
        seg = rng.uniform(0.0, 0.4, (n, 2, 3)) * np.array([1.0, 1.0, 0.1])
        ms = median_ms(lambda s=seg: writhe_matrix(s), args.repeats)
        print(f"writhe matrix T, n = {n:3d} segments: {ms:6.2f} ms")


def bench_preset(name: str, args: argparse.Namespace) -> None:
    cfg = preset(name)
    print(f"preset {name}")
    topo_ms, grasp_ms, topo_cpu = [], [], []
    print(f"{'pile':>4s} {'roi px':>10s} {'work px':>10s} {'segments':>8s} {'writhe':>7s} "
          f"{'topology ms':>11s} {'graspab. ms':>11s}  stages (topology, ms)")
    for seed in range(args.piles):
        frame = twin_frame(seed) if args.twin else pile_frame(seed)
        t = median_ms(lambda f=frame: plan(f, "topology", cfg), args.repeats, topo_cpu)
        g = median_ms(lambda f=frame: plan(f, "graspability", cfg), args.repeats)
        result = plan(frame, "topology", cfg)  # warm: its stage times are typical
        topo_ms.append(t)
        grasp_ms.append(g)
        u0, v0, u1, v1 = frame.roi
        h, w = result.working.height.shape
        stages = " ".join(f"{k}={v:.1f}" for k, v in result.timings_ms.items())
        print(f"{seed:>4d} {f'{u1 - u0}x{v1 - v0}':>10s} {f'{w}x{h}':>10s} "
              f"{result.n_segments:>8d} {result.writhe:>7.3f} {t:>11.1f} {g:>11.1f}  {stages}")
    print(f"preset {name}: median full topology plan: {statistics.median(topo_ms):.1f} ms; "
          f"graspability alone: {statistics.median(grasp_ms):.1f} ms; topology CPU time "
          f"{statistics.median(topo_cpu):.1f} ms "
          f"(over {args.piles} piles x {args.repeats} runs; median of per-pile medians)")


if __name__ == "__main__":
    main()
