"""Rerun recordings of pick cycles: one self-contained .rrd file per cycle.

All files of a run share one recording id, so ``rerun logs/<run>/*.rrd`` opens them as one
recording on the ``cycle`` and ``sim_time`` timelines. Each file is flushed and closed at the
end of its cycle (footer written), so a run killed mid-cycle leaves every earlier cycle
readable (sim-pitfalls 2.5).

Entity paths (stable):
    world/camera                    Transform3D (static), OpenCV camera frame
    world/camera/image              Pinhole (static) + DepthImage (mm) + overlays:
      .../segments                  detected line segments
      .../entanglement, .../graspability   maps as translucent images over the depth
      .../grasps/ranked, .../grasps/chosen finger closing lines, best first
    world/grasps/ranked|chosen      3-D grasp positions / chosen grasp pose with axes
    world/bodies/<body>             primitive geoms (static) + pose over sim_time
    world/tcp_path                  executed TCP path
    plan/q/<joint>, exec/q/<joint>  planned and executed joint positions [rad]
    events                          TextLog of outcomes; metrics/* running rates and times
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from planner.grasps import PlanResult
from planner.types import DepthFrame
from twin.world import TwinWorld

APP_ID = "tangle_twin"
BODY_SAMPLE_PERIOD = 0.04  # s of sim time between recorded body poses (25 Hz)


def blueprint() -> rrb.Blueprint:
    """Default layout: 3-D cell, camera image with overlays, joint plots, event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="cell"),
            rrb.Vertical(
                rrb.Spatial2DView(origin="world/camera/image", name="camera + plan"),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="exec/q", name="executed joints [rad]"),
                    rrb.TimeSeriesView(origin="metrics", name="metrics"),
                ),
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[3, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _colormap(values: npt.NDArray[np.floating], alpha: float) -> npt.NDArray[np.uint8]:
    """(h, w) values in [0, 1] -> (h, w, 4) RGBA turbo colours, transparent where 0."""
    v = np.clip(np.nan_to_num(values), 0.0, 1.0)
    rgb = cv2.applyColorMap((v * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    a = np.where(v > 0, int(alpha * 255), 0).astype(np.uint8)
    return np.dstack([rgb, a])


def _to_input_image(plan: PlanResult, work_map: npt.NDArray[np.floating],
                    shape: tuple[int, int]) -> npt.NDArray[np.float32]:
    """Paste a working-image map back into an input-sized (H, W) image (0 outside the crop)."""
    out = np.zeros(shape, np.float32)
    w = plan.working
    if w is None or work_map is None:
        return out
    h, wd = work_map.shape
    crop_w, crop_h = round(wd / w.scale[0]), round(h / w.scale[1])
    u0, v0 = w.origin_px
    u1, v1 = min(u0 + crop_w, shape[1]), min(v0 + crop_h, shape[0])
    resized = cv2.resize(work_map.astype(np.float32), (crop_w, crop_h),
                         interpolation=cv2.INTER_LINEAR)
    out[v0:v1, u0:u1] = resized[: v1 - v0, : u1 - u0]
    return out


def _geom_archetype(m: mujoco.MjModel, geoms: list[int]) -> list[rr.AsComponents]:
    """Rerun shapes for MuJoCo primitive geoms, in their body frame."""
    boxes, caps, cyls = [], [], []
    for g in geoms:
        pos, quat = m.geom_pos[g], m.geom_quat[g]
        xyzw = [quat[1], quat[2], quat[3], quat[0]]
        rgba = (np.clip(m.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        kind = m.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append((m.geom_size[g], pos, xyzw, rgba))
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            caps.append((2 * m.geom_size[g, 1], m.geom_size[g, 0], pos, xyzw, rgba))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            cyls.append((2 * m.geom_size[g, 1], m.geom_size[g, 0], pos, xyzw, rgba))
    out: list[rr.AsComponents] = []
    if boxes:
        hs, c, q, col = zip(*boxes)
        out.append(rr.Boxes3D(half_sizes=hs, centers=c, quaternions=q, colors=col,
                              fill_mode="solid"))
    if caps:
        ln, r, c, q, col = zip(*caps)
        # rerun capsules run along +z from the translation; MuJoCo's are centred on pos.
        starts = [np.asarray(p) - _rot(qq)[:, 2] * length / 2
                  for p, length, qq in zip(c, ln, q, strict=True)]
        out.append(rr.Capsules3D(lengths=ln, radii=r, translations=starts, quaternions=q,
                                 colors=col))
    if cyls:
        ln, r, c, q, col = zip(*cyls)
        out.append(rr.Cylinders3D(lengths=ln, radii=r, centers=c, quaternions=q, colors=col,
                                  fill_mode="solid"))
    return out


def _rot(xyzw: tuple[float, float, float, float]) -> npt.NDArray[np.float64]:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]))
    return mat.reshape(3, 3)


@dataclass
class BodyTrack:
    """Body poses sampled during execution, sent as columns at the end of a cycle."""

    bodies: list[int]
    t: list[float] = field(default_factory=list)
    pos: list[npt.NDArray[np.float64]] = field(default_factory=list)
    quat: list[npt.NDArray[np.float64]] = field(default_factory=list)
    tcp: list[npt.NDArray[np.float64]] = field(default_factory=list)


class CycleRecorder:
    """Writes one pick cycle to ``<run_dir>/cycle_XXXX.rrd`` (and to a live viewer if asked)."""

    def __init__(self, run_dir: Path, run_id: str, cycle: int, world: TwinWorld, arm: str,
                 view: bool = False) -> None:
        self.path = run_dir / f"cycle_{cycle:04d}.rrd"
        run_dir.mkdir(parents=True, exist_ok=True)
        self.world = world
        self.arm = arm
        self.cycle = cycle
        self.rec = rr.RecordingStream(APP_ID, recording_id=run_id)
        sinks: list[rr.FileSink | rr.GrpcSink] = [rr.FileSink(str(self.path))]
        if view:
            sinks.append(rr.GrpcSink())
        self.rec.set_sinks(*sinks, default_blueprint=blueprint())
        m = world.model
        moving = [b for b in range(1, m.nbody) if m.body_weldid[b] != 0 or m.body_mocapid[b] >= 0]
        self.track = BodyTrack(bodies=[b for b in moving if self._visible_geoms(b)])
        self._last_sample = -np.inf
        self._log_static()

    def _visible_geoms(self, body: int) -> list[int]:
        m = self.world.model
        return [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_group[g] <= 2
                and m.geom_rgba[g, 3] > 0 and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]

    def _body_path(self, body: int) -> str:
        name = self.world.model.body(body).name or f"body{body}"
        return "world/bodies/" + name.strip("/").replace("/", "_")

    def _log_static(self) -> None:
        rec, m = self.rec, self.world.model
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for b in range(1, m.nbody):
            geoms = self._visible_geoms(b)
            if not geoms:
                continue
            path = self._body_path(b)
            for i, arch in enumerate(_geom_archetype(m, geoms)):
                rec.log(f"{path}/shape{i}", arch, static=True)
            if b not in self.track.bodies:
                d = self.world.data
                q = d.xquat[b]
                rec.log(path, rr.Transform3D(translation=d.xpos[b],
                                             quaternion=[q[1], q[2], q[3], q[0]]), static=True)

    # ---- during the cycle ------------------------------------------------------------------
    def sample_bodies(self, sim_time: float) -> None:
        """Record body poses (called by the sim driver while stepping)."""
        if sim_time - self._last_sample < BODY_SAMPLE_PERIOD:
            return
        self._last_sample = sim_time
        d = self.world.data
        mujoco.mj_kinematics(self.world.model, d)
        self.track.t.append(sim_time)
        self.track.pos.append(d.xpos[self.track.bodies].copy())
        self.track.quat.append(d.xquat[self.track.bodies].copy())
        self.track.tcp.append(d.site_xpos[self.world.tcp_site[self.arm]].copy())

    def log_frame(self, frame: DepthFrame) -> None:
        """Camera pose, intrinsics and the depth image."""
        rec = self.rec
        rec.set_time("cycle", sequence=self.cycle)
        rec.set_time("sim_time", duration=float(self.world.data.time))
        if frame.world_T_cam is not None:
            rec.log("world/camera", rr.Transform3D(translation=frame.world_T_cam[:3, 3],
                                                   mat3x3=frame.world_T_cam[:3, :3]), static=True)
        k = frame.intrinsics
        if k is not None:
            mat = k.matrix.copy()
            mat[0, 2] += 0.5  # rerun puts pixel centres at +0.5 (rerun #3896)
            mat[1, 2] += 0.5
            rec.log("world/camera/image", rr.Pinhole(image_from_camera=mat, width=k.width,
                                                     height=k.height,
                                                     camera_xyz=rr.ViewCoordinates.RDF),
                    static=True)
        depth_mm = np.round(frame.depth * 1000.0).astype(np.uint16)  # half the size of float32
        rec.log("world/camera/image/depth", rr.DepthImage(depth_mm, meter=1000.0))

    def log_plan(self, plan: PlanResult, frame: DepthFrame, chosen: int | None,
                 plan_ms: float) -> None:
        """Segments, maps over the depth, ranked and chosen grasps, in 2-D and 3-D."""
        rec = self.rec
        shape = frame.depth.shape
        seg = plan.segments_input_px() + 0.5
        if len(seg):
            rec.log("world/camera/image/segments",
                    rr.LineStrips2D(seg.reshape(-1, 2, 2), radii=0.8, colors=[255, 255, 0]))
        if plan.E is not None:
            emap = _to_input_image(plan, plan.E, shape)
            rec.log("world/camera/image/entanglement", rr.Image(_colormap(emap, 0.45)))
        if plan.graspability is not None:
            gmax = np.max(np.asarray(plan.graspability.G), axis=0)
            rec.log("world/camera/image/graspability",
                    rr.Image(_colormap(_to_input_image(plan, gmax, shape), 0.45)))
        lines, labels = [], []
        k = frame.intrinsics
        for rank, g in enumerate(plan.grasps):
            half = 0.5 * g.width * (k.fx if k else 1.0) / max(g.depth, 1e-6)
            d = np.array([np.cos(g.angle), np.sin(g.angle)]) * half
            c = np.array([g.u, g.v]) + 0.5
            lines.append([c - d, c + d])
            labels.append(f"#{rank + 1} {g.score:.2f}")
        if lines:
            rec.log("world/camera/image/grasps/ranked",
                    rr.LineStrips2D(lines, labels=labels, radii=1.5, colors=[0, 200, 255]))
        if chosen is not None:
            rec.log("world/camera/image/grasps/chosen",
                    rr.LineStrips2D([lines[chosen]], radii=3.0, colors=[255, 40, 40],
                                    labels=[labels[chosen]]))
        pts = [g.world_T_grasp[:3, 3] for g in plan.grasps if g.world_T_grasp is not None]
        if pts:
            rec.log("world/grasps/ranked", rr.Points3D(pts, radii=0.004, colors=[0, 200, 255],
                                                       labels=labels[: len(pts)]))
        if chosen is not None and plan.grasps[chosen].world_T_grasp is not None:
            pose = plan.grasps[chosen].world_T_grasp
            rec.log("world/grasps/chosen", rr.Transform3D(translation=pose[:3, 3],
                                                          mat3x3=pose[:3, :3]),
                    rr.TransformAxes3D(axis_length=0.05))
        rec.log("metrics/plan_ms", rr.Scalars(plan_ms))
        text = (f"plan {plan.method}: {len(plan.grasps)} grasps, {plan.n_segments} segments, "
                f"writhe {plan.writhe}, reason {plan.reason}, fallback {plan.fallback}")
        rec.log("events", rr.TextLog(text, level=rr.TextLogLevel.DEBUG))

    def log_trajectory(self, prefix: str, joint_names: tuple[str, ...],
                       t: npt.NDArray[np.float64], q: npt.NDArray[np.float64]) -> None:
        """Joint positions (N, dof) [rad] at sim times ``t`` (N,) [s], as plot columns."""
        for j, name in enumerate(joint_names):
            self.rec.send_columns(f"{prefix}/{name}",
                                  indexes=[rr.TimeColumn("sim_time", duration=t)],
                                  columns=rr.Scalars.columns(scalars=q[:, j]))

    def log_event(self, text: str, level: str = rr.TextLogLevel.INFO) -> None:
        """A log line at the current sim time."""
        self.rec.set_time("sim_time", duration=float(self.world.data.time))
        self.rec.log("events", rr.TextLog(text, level=level))

    def finish(self, outcome: str, success_rate: float, cycle_s: float) -> Path:
        """Log the outcome, body tracks and TCP path; flush and close the file."""
        rec = self.rec
        rec.set_time("sim_time", duration=float(self.world.data.time))
        level = rr.TextLogLevel.INFO if outcome == "success" else rr.TextLogLevel.WARN
        rec.log("events", rr.TextLog(f"cycle {self.cycle}: {outcome}", level=level))
        rec.log("metrics/success_rate", rr.Scalars(success_rate))
        rec.log("metrics/cycle_s", rr.Scalars(cycle_s))
        tr = self.track
        if tr.t:
            t = np.asarray(tr.t)
            pos, quat = np.stack(tr.pos), np.stack(tr.quat)
            for i, b in enumerate(tr.bodies):
                xyzw = quat[:, i][:, [1, 2, 3, 0]]
                rec.send_columns(self._body_path(b),
                                 indexes=[rr.TimeColumn("sim_time", duration=t)],
                                 columns=rr.Transform3D.columns(translation=pos[:, i],
                                                                quaternion=xyzw))
            rec.log("world/tcp_path", rr.LineStrips3D([np.stack(tr.tcp)], radii=0.0015,
                                                      colors=[255, 80, 200]))
        rec.flush()
        rec.disconnect()
        return self.path
