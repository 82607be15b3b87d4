"""Rerun recordings of pick cycles: one self-contained .rrd file per cycle.

All files of a run share one recording id, so ``rerun logs/<run>/*.rrd`` opens them as one
recording on the ``cycle`` and ``sim_time`` timelines. Each file is flushed and closed at the
end of its cycle (footer written), so a run killed mid-cycle leaves every earlier cycle
readable (docs/twin-physics.md §11); a cycle's file is named ``.rrd.partial`` until it is
closed, so a run killed mid-cycle leaves that one clearly marked.

Entity paths (stable):
    world/camera                    Transform3D (static), OpenCV camera frame
    world/camera/image              Pinhole (static) + DepthImage (mm) + overlays:
      .../segments                  detected line segments
      .../entanglement, .../graspability   maps as translucent images over the depth
      .../grasps/ranked, .../grasps/chosen finger closing lines, best first
    world/grasps/ranked|chosen      3-D grasp positions / chosen grasp pose with axes
    world/bodies/<body>             primitive geoms (static) + pose over sim_time
    world/tcp_path                  executed TCP path
    plan/q/<joint>, exec/q/<joint>  planned (before the driver's limiter) and measured joint
                                    positions [rad]
    verify/before, verify/after     the depth frames a staging check compared (mm)
    world/camera/image/verify/changed   the pixels the check counted as parts (overlay)
    verify/verdict                  TextLog: the verdict and the counter's measurements
    events                          TextLog of outcomes and recovery steps; metrics/* running
                                    rates and times, plottable over cycles
    cycle/result                    AnyValues: outcome, reason, n_lifted, tries, verdict,
                                    delivered (-1 = unknown) of each cycle
"""

from __future__ import annotations

import logging
import socket
import urllib.parse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from drivers.base import ExecutionReport
from planner.grasp.grasps import PlanResult
from planner.nextage import JOINT_NAMES
from planner.types import DepthFrame, JointGroup, JointTrajectory
from twin.cell.observer import CycleObserverBase
from twin.cell.outcome import OUTCOMES, CycleResult
from twin.cell.recovery import Recovery
from twin.cell.rerun_shapes import colormap, geom_archetype, to_input_image
from twin.cell.run import success_rate
from twin.cell.staging_check import StagingCheck
from twin.errors import RecordingError
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)

APP_ID = "tangle_twin"
DEFAULT_STREAM = "rerun+http://127.0.0.1:9876/proxy"  # where a local viewer listens


def check_stream(url: str, timeout: float = 5.0) -> None:
    """Fail before the run when nothing listens at a ``--connect`` URL's host and port.

    Raises:
        RecordingError: no TCP connection within ``timeout`` [s] (rerun's client would retry
            for 20 s per cycle, then fail the cycle's flush).
    """
    parts = urllib.parse.urlsplit(url)
    host, port = parts.hostname or "", parts.port or 0
    try:
        with socket.create_connection((host, port), timeout):
            pass
    except OSError as e:
        raise RecordingError(f"--connect {url}: nothing listens at {host}:{port} "
                             f"({e.strerror or e}); start the viewer (rerun) or server first, "
                             "or leave --connect out (the .rrd files are written either way)",
                             None) from None
BODY_SAMPLE_PERIOD = 0.04  # s of sim time between recorded body poses (25 Hz)


def blueprint() -> rrb.Blueprint:
    """Default layout: 3-D cell, camera image with overlays, joint plots, event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="cell"),
            rrb.Vertical(
                rrb.Tabs(
                    rrb.Spatial2DView(origin="world/camera/image", name="camera + plan"),
                    rrb.Spatial2DView(origin="verify/after", name="staging check (after)"),
                    rrb.Spatial2DView(origin="verify/before", name="staging check (before)"),
                ),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="plan/q", name="planned joints [rad]"),
                    rrb.TimeSeriesView(origin="exec/q", name="executed joints [rad]"),
                    rrb.TimeSeriesView(origin="metrics", name="metrics"),
                ),
                rrb.Horizontal(
                    rrb.TextLogView(origin="events", name="events"),
                    rrb.TextLogView(origin="verify/verdict", name="verdicts"),
                ),
                row_shares=[3, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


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
                 stream: str | None = None, clock: Callable[[], float] | None = None,
                 rec: rr.RecordingStream | None = None, with_blueprint: bool = True) -> None:
        self.path = run_dir / f"cycle_{cycle:04d}.rrd"
        # written under a ".partial" name until the cycle is closed: a run killed mid-cycle
        # leaves its last file clearly marked, and every *.rrd is a complete cycle
        self.partial = run_dir / f"cycle_{cycle:04d}.rrd.partial"
        run_dir.mkdir(parents=True, exist_ok=True)
        self.world = world
        # the sim_time timeline: sim time in the twin, run wall time on a real cell
        self.clock = clock or (lambda: float(world.data.time))
        self.arm = arm
        self.cycle = cycle
        self.stream = stream
        self.stream_lost = False  # the live stream failed; the file is complete
        # A run passes its one stream to every cycle, and the blueprint only to its first:
        # rerun-sdk 0.46 never frees a RecordingStream (two threads and ~2 MB each, even
        # after disconnect()), and every default blueprint is one more stream, so a stream
        # and a blueprint per cycle grew a long run by ~9 MB a cycle. Switching the sinks of
        # one stream starts a clean file that holds only what is logged after the switch.
        self.owns_stream = rec is None
        self.rec = rec if rec is not None else rr.RecordingStream(APP_ID, recording_id=run_id)
        sinks: list[rr.FileSink | rr.GrpcSink] = [rr.FileSink(str(self.partial))]
        if stream is not None:  # a live viewer or server, besides the file
            sinks.append(rr.GrpcSink(stream))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint() if with_blueprint else None)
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
            for i, arch in enumerate(geom_archetype(m, geoms)):
                rec.log(f"{path}/shape{i}", arch, static=True)
            if b not in self.track.bodies:
                d = self.world.data
                q = rr.Quaternion(xyzw=d.xquat[b][[1, 2, 3, 0]])
                rec.log(path, rr.Transform3D(translation=d.xpos[b], quaternion=q), static=True)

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
        rec.set_time("sim_time", duration=self.clock())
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
                    rr.LineStrips2D(list(seg.reshape(-1, 2, 2)), radii=0.8,
                                    colors=[255, 255, 0]))
        if plan.E is not None:
            emap = to_input_image(plan, plan.E, shape)
            rec.log("world/camera/image/entanglement", rr.Image(colormap(emap, 0.45)))
        if plan.graspability is not None:
            gmax = np.max(np.asarray(plan.graspability.G), axis=0)
            rec.log("world/camera/image/graspability",
                    rr.Image(colormap(to_input_image(plan, gmax, shape), 0.45)))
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
        pose = plan.grasps[chosen].world_T_grasp if chosen is not None else None
        if pose is not None:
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

    def log_check(self, check: StagingCheck) -> None:
        """A staging check: both frames, the counted pixels over the camera image, the verdict."""
        rec = self.rec
        rec.set_time("sim_time", duration=self.clock())
        if check.before is not None:
            rec.log("verify/before", rr.DepthImage(np.round(check.before.depth * 1000.0)
                                                   .astype(np.uint16), meter=1000.0))
        rec.log("verify/after", rr.DepthImage(np.round(check.after.depth * 1000.0)
                                              .astype(np.uint16), meter=1000.0))
        rgba = np.zeros((*check.changed.shape, 4), np.uint8)
        rgba[check.changed] = (255, 0, 255, 160)
        rec.log("world/camera/image/verify/changed", rr.Image(rgba))
        d = check.detail
        level = rr.TextLogLevel.INFO if check.verdict == "one" else rr.TextLogLevel.WARN
        rec.log("verify/verdict", rr.TextLog(
            f"{check.stage}: {check.verdict} ({d.voxels} voxels, top {d.top * 1e3:.0f} mm, "
            f"{d.area * 1e4:.1f} cm2, {len(d.components)} blobs)", level=level))

    def log_event(self, text: str, level: str = str(rr.TextLogLevel.INFO)) -> None:
        """A log line at the current sim time."""
        self.rec.set_time("sim_time", duration=self.clock())
        self.rec.log("events", rr.TextLog(text, level=level))

    def log_result(self, result: CycleResult) -> None:
        """The cycle's typed result as values a viewer can plot over cycles."""
        rec = self.rec
        rec.set_time("cycle", sequence=self.cycle)
        rec.log("cycle/result", rr.AnyValues(
            outcome=result.outcome, reason=result.reason or "",
            n_lifted=-1 if result.n_lifted is None else result.n_lifted,
            tries=result.tries, verdict=result.verdict or "",
            delivered=-1 if result.delivered is None else result.delivered))
        for name in ("plan_ms", "motion_ms", "capture_ms", "sim_s", "cycle_s"):
            rec.log(f"metrics/{name}", rr.Scalars(float(getattr(result, name))))
        rec.log("metrics/outcome_index", rr.Scalars(float(OUTCOMES.index(result.outcome))))

    def finish(self, outcome: str, success_rate: float) -> Path:
        """Log the outcome, body tracks and TCP path; flush and close the file."""
        rec = self.rec
        rec.set_time("sim_time", duration=self.clock())
        level = rr.TextLogLevel.INFO if outcome.startswith("success") else rr.TextLogLevel.WARN
        rec.log("events", rr.TextLog(f"cycle {self.cycle}: {outcome}", level=level))
        rec.log("metrics/success_rate", rr.Scalars(success_rate))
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
        try:
            rec.flush()
        except RuntimeError as e:  # rerun's writer or its gRPC client gave up
            if not self._stream_failed(e):
                self._close(rec)
                raise
            self.stream_lost = True
        self._close(rec)
        self.partial.replace(self.path)
        return self.path

    def _stream_failed(self, error: RuntimeError) -> bool:
        """True if ``error`` is the live stream's (the file is still complete)."""
        return self.stream is not None and "grpc" in str(error).lower()

    def _close(self, rec: rr.RecordingStream) -> None:
        if self.owns_stream:
            rec.disconnect()
        else:  # dropping the sink writes the file's footer: a complete file now
            rec.set_sinks()


class RunRecorder(CycleObserverBase):
    """The rerun recorder as a cycle observer: one ``cycle_XXXX.rrd`` per cycle of a run.

    The viewer layout (blueprint) is in the run's first cycle file and in
    ``blueprint.rbl``: ``rerun <run>/*.rrd`` shows the whole run in it, and
    ``rerun <run>/blueprint.rbl <run>/cycle_0042.rrd`` one cycle.

    The same class records sim and real runs. In the twin the sim driver calls
    :meth:`sample_bodies` while it steps (parts move too); on a real cell ``replay=True``
    plays the measured joints of every executed phase into the twin's robot, and ``sync``
    (if given) sets the twin to the measured joints before each frame and outcome.

    Args:
        run_dir: folder of the run's recordings.
        run_id: recording id shared by every file of the run.
        world: the twin that provides geometry (and, in sim, the state).
        arm: the picking arm.
        stream: also stream every cycle to this rerun gRPC URL (a viewer or a server).
        clock: time [s] on the ``sim_time`` timeline (default: the world's sim time).
        sync: called before logging a frame or an outcome (real cell: mirror the robot).
        replay: replay measured joints into the twin for body tracks (real cell).
    """

    def __init__(self, run_dir: Path, run_id: str, world: TwinWorld, arm: str, *,
                 stream: str | None = None, clock: Callable[[], float] | None = None,
                 sync: Callable[[], None] | None = None, replay: bool = False) -> None:
        self.run_dir, self.run_id, self.world, self.arm = run_dir, run_id, world, arm
        self.stream, self.replay = stream, replay
        self.clock = clock or (lambda: float(world.data.time))
        self.sync = sync or (lambda: None)
        self.current: CycleRecorder | None = None
        self.rec = rr.RecordingStream(APP_ID, recording_id=run_id)
        self.layout = run_dir / "blueprint.rbl"
        self.results: list[CycleResult] = []
        self._recovery_line = ""  # logged as a WARN; its on_event twin is not logged again

    def sample_bodies(self, sim_time: float) -> None:
        """Record body poses now (the sim driver's ``on_step``); no-op between cycles."""
        if self.current is not None:
            self.current.sample_bodies(sim_time)

    def on_cycle_start(self, cycle: int) -> None:
        """Open the cycle's file."""
        first = not self.layout.exists()
        self.current = CycleRecorder(self.run_dir, self.run_id, cycle, self.world, self.arm,
                                     stream=self.stream, clock=self.clock, rec=self.rec,
                                     with_blueprint=first)
        if first:  # the layout for any one cycle file: rerun blueprint.rbl cycle_0042.rrd
            blueprint().save(APP_ID, str(self.layout))

    def on_frame(self, frame: DepthFrame) -> None:
        """Camera pose, intrinsics and depth."""
        if self.current is not None:
            self.sync()
            self.current.log_frame(frame)

    def on_plan(self, result: PlanResult, frame: DepthFrame | None, chosen: int | None,
                plan_ms: float) -> None:
        """Segments, maps and grasps over the frame."""
        if self.current is not None and frame is not None:
            self.current.log_plan(result, frame, chosen, plan_ms)

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """Planned joints (the plan itself) and measured joints of one phase."""
        rec = self.current
        if rec is None:
            return
        t_end = self.clock()
        t0 = t_end - report.duration
        t = t0 + report.t
        if self.replay:  # a real cell: the twin's bodies follow the measured joints
            w = self.world
            for ti, q in zip(t, report.q_measured, strict=True):
                w.data.qpos[w.robot_qpos] = q
                rec.sample_bodies(float(ti))
        for traj in planned.values():
            rec.log_trajectory("plan/q", traj.joint_names, t0 + traj.t, traj.q)
        rec.log_trajectory("exec/q", JOINT_NAMES, t, report.q_measured)
        rec.log_event(f"{phase}: {report.duration:.2f} s (planned "
                      f"{report.planned_duration:.2f} s), tracking error "
                      f"{report.max_tracking_error * 1000:.2f} mrad")

    def on_check(self, check: StagingCheck) -> None:
        """The frames a staging check compared, the counted pixels and the verdict."""
        if self.current is not None:
            self.current.log_check(check)

    def on_recovery(self, step: Recovery) -> None:
        """A recovery step, as a warning in the event log."""
        self._recovery_line = f"recovery: {step.action} ({step.reason})"
        if self.current is not None:
            self.current.log_event(self._recovery_line, level=str(rr.TextLogLevel.WARN))

    def on_event(self, text: str) -> None:
        """A line in the event log (not the event line of the recovery just logged as a WARN:
        issue 23.15, each recovery was in the log twice)."""
        if text == self._recovery_line:
            self._recovery_line = ""
            return
        if self.current is not None:
            self.current.log_event(text)

    def on_outcome(self, result: CycleResult) -> None:
        """Log the outcome and close the cycle's file.

        A live stream that cannot reach its viewer is dropped with a warning (the files go
        on). A file that cannot be written (a full disk) raises ``RecordingError`` carrying
        ``result``: the run stops after this cycle, which has ended (issue 23.10, 23.11).
        """
        self.results.append(result)
        if self.current is None:
            return
        current, self.current = self.current, None
        self.sync()
        try:
            current.log_result(result)
            current.finish(result.outcome + (f" ({result.reason})" if result.reason else ""),
                           success_rate(self.results))
        except RuntimeError as e:
            raise RecordingError(f"cannot write the recording {current.partial}: {e} (a full "
                                 "disk?); the run stops after this cycle", result) from None
        if self.stream is not None and current.stream_lost:
            log.warning("live stream to %s lost (nothing listens there?); the .rrd files are "
                        "still written, streaming stops", self.stream)
            self.stream = None
