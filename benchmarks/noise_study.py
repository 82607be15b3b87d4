"""Clean against noisy depth on the same twin piles: segments and E statistics per preset.

For each pile (twin seeds, kinds c / s / mixed in turn) one clean frame is rendered with the
robot at its observe pose, and the twin's PhoXi-like noise model (``twin.sim.noise``) is applied
to that very frame ``--draws`` times with different noise seeds. Both presets plan every frame.
Per preset it prints the median number of segments (clean, noisy), the global writhe, and how far
the noisy E map moves from the clean one: Pearson r of E (on the input grid) over the bin ROI
and the mean absolute difference |E_noisy - E_clean|. A map that is robust to the sensor keeps
its segments and its E; one that turns noise into segments does not.

Usage: MUJOCO_GL=egl python benchmarks/noise_study.py [--seeds 30000:30006] [--draws 2]
Writes nothing. Seeds default to a range no benchmark or tuning run uses.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import numpy as np

from planner.grasp.maps import input_grid_maps
from planner.grasp.plan import plan
from planner.presets import PRESET_NAMES, preset
from planner.types import DepthFrame
from twin.cell.poses import observe_pose_full
from twin.cli.common import seed_range
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.noise import DepthNoiseConfig, apply_depth_noise
from twin.sim.pile import PILE_KINDS, PileConfig, new_pile


def clean_frame(seed: int, kind: str) -> DepthFrame:
    """A settled 10-part pile's clean depth frame, robot at the observe pose."""
    world, _ = new_pile(PileConfig(kind=kind, count=10, seed=seed))  # type: ignore[arg-type]
    world.set_robot_pose(observe_pose_full())
    world.step(10)
    with SimDepthCamera(world, CameraConfig()) as cam:
        return cam.capture()


def stats(frame: DepthFrame, name: str) -> tuple[int, float, np.ndarray | None, tuple]:
    """(segments, writhe, E over the bin ROI on the input grid or None, ROI)."""
    cfg = preset(name)
    r = plan(frame, "topology", cfg)
    e, _ = input_grid_maps(r, frame.depth.shape, cfg.topology)  # noisy frames resample apart
    roi = tuple(frame.roi) if frame.roi is not None else ()
    if e is not None and roi:
        u0, v0, u1, v1 = roi
        e = e[v0:v1, u0:u1].astype(np.float64)
    return r.n_segments, float(r.writhe or 0.0), e, roi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=seed_range("30000:30006"))
    parser.add_argument("--draws", type=int, default=2, help="noise draws per pile")
    args = parser.parse_args()
    rows: dict[str, list[tuple[int, int, float, float, float, float]]] = {
        n: [] for n in PRESET_NAMES}
    for k, seed in enumerate(args.seeds):
        kind = PILE_KINDS[k % len(PILE_KINDS)]
        clean = clean_frame(seed, kind)
        for name in PRESET_NAMES:
            n0, w0, e0, roi0 = stats(clean, name)
            for d in range(args.draws):
                rng = np.random.default_rng([seed, d, 13])
                noisy = dataclasses.replace(
                    clean, depth=apply_depth_noise(clean.depth, rng, DepthNoiseConfig()))
                n1, w1, e1, roi1 = stats(noisy, name)
                r = mad = float("nan")
                if e0 is not None and e1 is not None and roi0 == roi1 and e0.std() > 0 \
                        and e1.std() > 0:
                    r = float(np.corrcoef(e0.ravel(), e1.ravel())[0, 1])
                    mad = float(np.abs(e1 - e0).mean())
                rows[name].append((n0, n1, w0, w1, r, mad))
                print(f"seed {seed} {kind:5s} {name:6s} draw {d}: segments {n0:4d} -> {n1:4d}, "
                      f"writhe {w0:.3f} -> {w1:.3f}, E r {r:.2f}, mean |dE| {mad:.3f}")
    print()
    print("preset  segments clean  noisy  ratio  writhe clean  noisy   E r (median)  mean |dE|")
    for name, rs in rows.items():
        med = [statistics.median(x) for x in zip(*rs, strict=True)]
        ratio = statistics.median(b / max(a, 1) for a, b, *_ in rs)
        rr = [x[4] for x in rs if np.isfinite(x[4])]
        dd = [x[5] for x in rs if np.isfinite(x[5])]
        print(f"{name:6s}  {med[0]:14.0f} {med[1]:6.0f} {ratio:6.2f} {med[2]:13.3f} {med[3]:6.3f} "
              f"{statistics.median(rr) if rr else float('nan'):13.2f} "
              f"{statistics.median(dd) if dd else float('nan'):10.3f}")


if __name__ == "__main__":
    main()
