"""Where a pick cycle's time goes: robot (sim) time against wall time, per motion phase and arm,
split by the cycle's outcome, for verified (camera-checked) and unverified cycles.

Run: python benchmarks/cycle_breakdown.py [--seeds 80000:80003] [--cycles 8]
                                          [--methods graspability topology-rerank ...]
                                          [--modes verify plain]
                                          [--noise] [--physics-jitter] [--out DIR]

Every (seed, method, mode) starts from the same fresh held-out pile and repours a fresh one
before every later cycle (``twin bench --protocol repour``: pick ``k`` pours seed
``pour_seed(seed, k)``), so verified and unverified cycles meet the very same piles. The time
is measured from outside, through the cycle's observer seam (``CycleObserverBase``): every
event closes a span, labelled by the step it reports (a gripper stroke, an executed phase, a
camera check), and the span's robot time is the twin's clock advance (``data.time``), its wall
time ``perf_counter``'s. Spans are grouped by stage: the bin pick (bin -> staging spot, or bin
-> tray unverified), the re-pick (staging -> tray), clearing (staging -> bin) and observe
(capture, planning, counting: wall time only in the twin, where the camera takes no robot time).

It also records, per cycle, the start-state gaps that the driver checks (tolerance 10 mrad):
where the descend ended against its plan, how far closing the gripper moved the arm, and how far
the lift's planned start then was from the measured joints (the lift is never settled: above 8 mrad
it is re-planned from the measured joints, ``CellOps.execute``; before that, this gap was what a
``TrajectoryRejectedError ... starts 0.0108 rad away`` reported).

Writes ``<out>/breakdown.json`` (every cycle's spans, gaps and trail of checks and recovery
steps) and ``<out>/breakdown.md`` (the tables), and prints the tables.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from drivers.base import ExecutionReport, GripperState  # noqa: E402
from planner.grasp.grasps import PlanResult  # noqa: E402
from planner.grasp.methods import METHODS  # noqa: E402
from planner.motion.pick import PickPlan  # noqa: E402
from planner.nextage import GROUPS, JOINT_NAMES, ArmName  # noqa: E402
from planner.types import DepthFrame, JointGroup, JointTrajectory  # noqa: E402
from twin.bench.bench import pour_seed  # noqa: E402
from twin.cell.judges import LiftVerdict  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.outcome import CycleResult  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.recovery import Recovery  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.staging_check import StagingCheck  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.camera import CameraConfig  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.jitter import jitter_or_none  # noqa: E402
from twin.sim.noise import DepthNoiseConfig  # noqa: E402
from twin.sim.pile import PileConfig, make_pile, new_pile  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

STAGES = ("observe", "bin pick", "re-pick", "clear")
# executed phase -> label in the table (the verified transfer ends with the straight lowering
# onto the staging spot, so "transfer" holds the lay-down too)
PHASE_LABEL = {"approach": "approach", "descend": "descend", "lift": "lift", "raise": "lift",
               "transfer": "transfer", "rise": "return", "retreat": "return", "home": "return",
               "settle": "settle"}
ORDER = ("plan", "capture/plan/count", "open", "approach", "descend", "close", "lift", "transfer",
         "release", "return", "settle")
START_TOLERANCE = 0.01  # rad, the driver's (drivers.base.START_TOLERANCE)


@dataclass
class Span:
    """One step of a cycle: robot (sim), wall and process CPU time [s] ("-": no arm moved).

    On a loaded machine the wall time includes waiting for a core; the CPU time does not."""

    stage: str
    label: str
    arm: str
    sim_s: float
    wall_s: float
    cpu_s: float


@dataclass
class Gap:
    """Start-state gaps around one close of the gripper [rad] (max over the 7 joints).

    Attributes:
        stage: "bin pick", "re-pick" or "clear".
        descend_end: measured against planned end of the descend, before closing.
        close_push: how far closing the gripper moved the arm.
        lift_start: planned start of the lift against the measured joints (None: no lift ran
            or was planned in view).
        joint: the joint of ``lift_start``'s maximum.
    """

    stage: str
    descend_end: float
    close_push: float
    lift_start: float | None = None
    joint: str = ""


@dataclass
class CycleRecord:
    """One cycle: its outcome, every span, the gaps and the trail of checks and recoveries."""

    seed: int
    pour: int
    method: str
    mode: str
    cycle: int
    outcome: str = ""
    klass: str = ""
    reason: str = ""
    tries: int = 0
    delivered: int = 0
    reported_sim_s: float = 0.0
    spans: list[Span] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    trail: list[str] = field(default_factory=list)
    fault_after: str = ""
    physics: dict[str, float] | None = None


def outcome_class(r: CycleResult, verified: bool) -> str:
    """The table's outcome columns: first-try success, after retry, returned, faults by kind."""
    if r.outcome == "fault":
        reason = r.reason or ""
        if "staging spot cannot be cleared" in reason:
            return "fault: staging"
        if "TrajectoryRejectedError" in reason:
            return "fault: start gap"
        return "fault: other"
    if r.outcome == "success":
        return "success 1st try" if verified else "success (1 lifted)"
    return r.outcome


class PhaseClock(CycleObserverBase):
    """Closes one span per observer event; spans and gaps go into the current record."""

    def __init__(self, world: TwinWorld, arm: ArmName) -> None:
        self.world = world
        self.arm = arm
        self.names = GROUPS["torso"] + GROUPS[arm]
        self._idx = [JOINT_NAMES.index(n) for n in self.names]
        self.record: CycleRecord | None = None
        self.stage = "bin pick"
        self._sim = 0.0
        self._wall = 0.0
        self._cpu = 0.0
        self._pick: PickPlan | None = None
        self._descend_end: np.ndarray | None = None
        self._after_close: np.ndarray | None = None
        self._before_close = np.zeros(7)
        self._descend_gap = 0.0
        self.last = ""
        self.last_step = ""

    def begin(self, record: CycleRecord) -> None:
        """Start timing a new cycle into ``record``."""
        self.record = record
        self.stage = "bin pick"
        self._pick = None
        self._descend_end = None
        self._after_close = None
        self.last = "start"
        self._sim = float(self.world.data.time)
        self._wall = time.perf_counter()
        self._cpu = time.process_time()

    def _q7(self) -> np.ndarray:
        return self.world.robot_q()[self._idx]

    def _close(self, stage: str, label: str, arm: str = "-") -> None:
        assert self.record is not None
        now_sim, now_wall, now_cpu = (float(self.world.data.time), time.perf_counter(),
                                      time.process_time())
        self.record.spans.append(Span(stage, label, arm, now_sim - self._sim,
                                      now_wall - self._wall, now_cpu - self._cpu))
        self._sim, self._wall, self._cpu = now_sim, now_wall, now_cpu
        self.last = f"{stage}/{label}"

    # ---- the observer seam --------------------------------------------------------------
    def on_frame(self, frame: DepthFrame) -> None:
        """A capture (and, unverified, the planning before the plan event)."""
        self._close("observe", "capture/plan/count")

    def on_plan(self, result: PlanResult, frame: DepthFrame | None, chosen: int | None,
                plan_ms: float) -> None:
        """Grasp planning."""
        self._close("observe", "plan")

    def on_check(self, check: StagingCheck) -> None:
        """A camera count of the staging spot (the capture before it included)."""
        self._close("observe", "capture/plan/count")
        assert self.record is not None
        self.record.trail.append(f"check {check.stage}:{check.verdict}")

    def on_motion(self, pick: PickPlan) -> None:
        """The bin pick's motion was planned (IK, ruckig, collision check)."""
        self.stage = "bin pick"
        self._pick = pick
        self._close(self.stage, "plan")

    def on_recovery(self, step: Recovery) -> None:
        """A recovery step: the next motions belong to the re-pick or to clearing."""
        assert self.record is not None
        self.record.trail.append(f"{step.action}: {step.reason}")
        if step.action == "repick":
            self.stage = "re-pick"
            self._pick = None
            self._close(self.stage, "plan")  # staging grasps + motion planning ran just before
        elif step.action == "return_to_bin" and step.reason.startswith("to the bin"):
            self.stage = "clear"
            self._pick = None
            self._close(self.stage, "plan")
        else:
            self._close("observe", "plan")

    def on_event(self, text: str) -> None:
        """Only the reasons that explain a failed clearing or re-pick, and what a shake over
        the bin made of a clump, go to the trail."""
        if ("no reachable grasp" in text or text.startswith("re-pick")
                or text.startswith("load check after shake")):
            assert self.record is not None
            self.record.trail.append(text)

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        """A pneumatic stroke: robot time passes while the fingers move."""
        if command == "close":
            self._close(self.stage, "close", arm)
            self._after_close = self._q7()
            if self._descend_end is not None:
                assert self.record is not None
                push = float(np.max(np.abs(self._after_close - self._before_close)))
                gap = Gap(self.stage, self._descend_gap, push)
                if self._pick is not None and "lift" in self._pick.phases:
                    d = np.abs(self._pick.phases["lift"].q[0] - self._after_close)
                    gap.lift_start, gap.joint = float(d.max()), self.names[int(d.argmax())]
                self.record.gaps.append(gap)
        else:
            self._close(self.stage, "open" if self.last.endswith(("plan", "count", "start"))
                        else "release", arm)

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """An executed phase; records the gaps around the close."""
        arm = next((g for g in planned if g != "torso"), "torso")
        self._close(self.stage, PHASE_LABEL.get(phase, phase), arm)
        if phase == "descend":
            plan_end = _q7_of(planned, self.names, -1)
            self._before_close = self._q7()
            self._descend_end = plan_end
            self._descend_gap = float(np.max(np.abs(self._before_close - plan_end)))
        elif phase == "lift" and self.record is not None and self.record.gaps:
            gap = self.record.gaps[-1]
            if self._after_close is not None:
                d = np.abs(_q7_of(planned, self.names, 0) - self._after_close)
                gap.lift_start, gap.joint = float(d.max()), self.names[int(d.argmax())]

    def on_verdict(self, verdict: LiftVerdict, width: float) -> None:
        """The oracle's count (the twin only): part of the lift."""
        self._close(self.stage, "lift", self.arm)

    def on_outcome(self, result: CycleResult) -> None:
        """The cycle's bookkeeping after its last step (``last_step``: the step before it)."""
        self.last_step = self.last
        self._close("observe", "plan")


def _q7_of(planned: Mapping[JointGroup, JointTrajectory], names: list[str] | tuple[str, ...],
           row: int) -> np.ndarray:
    """(7,) [torso, J0..J5] of sample ``row`` of a phase's group trajectories [rad]."""
    q = {}
    for traj in planned.values():
        for col, n in enumerate(traj.joint_names):
            q[n] = traj.q[row, col]
    return np.array([q[n] for n in names])


def run_series(seed: int, method: str, verify: bool, cycles: int, noise: bool,
               jitter: bool, arm: ArmName = "larm") -> list[CycleRecord]:
    """``cycles`` cycles of one method and mode on the repoured piles of ``seed``."""
    physics = jitter_or_none(jitter)
    world, report = new_pile(PileConfig(kind="mixed", count=10, seed=seed, jitter=physics))
    clock = PhaseClock(world, arm)
    camera = CameraConfig(noise=DepthNoiseConfig() if noise else None, noise_seed=seed)
    records: list[CycleRecord] = []
    mode = "verify" if verify else "plain"
    with SimDriver(world, camera) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, method, arm, verify=verify, observers=(clock,))
        for k in range(cycles):
            pour = seed if k == 0 else pour_seed(seed, k)
            if k > 0:
                world.reset(observe_pose_full())
                report = make_pile(world, PileConfig(kind="mixed", count=10, seed=pour,
                                                     jitter=physics))
            rec = CycleRecord(seed=seed, pour=pour, method=method, mode=mode, cycle=k,
                              physics=report.physics.as_dict() if report.physics else None)
            clock.begin(rec)
            r = cycle.run_once(k)
            rec.outcome, rec.klass = r.outcome, outcome_class(r, verify)
            rec.reason, rec.tries = r.reason or "", r.tries
            rec.delivered, rec.reported_sim_s = r.delivered or 0, r.sim_s
            if r.outcome == "fault":
                rec.fault_after = clock.last_step
                world.set_robot_pose(observe_pose_full())  # the operator resets the arm
                world.step(10)
            records.append(rec)
            print(f"seed {seed} {method} {mode} cycle {k}: {r.outcome} "
                  f"{sum(s.sim_s for s in rec.spans):.1f} s robot, "
                  f"{sum(s.wall_s for s in rec.spans):.1f} s wall "
                  f"{'(' + rec.reason[:90] + ')' if r.outcome == 'fault' else ''}", flush=True)
    return records


# ---- tables -------------------------------------------------------------------------------
def _order(key: tuple[str, str]) -> tuple[int, int]:
    stage, label = key
    return (STAGES.index(stage) if stage in STAGES else 9,
            ORDER.index(label) if label in ORDER else 99)


def breakdown_table(records: list[CycleRecord]) -> str:
    """Markdown: per (stage, phase, arm) the mean robot / wall seconds per cycle, per outcome."""
    classes = sorted({r.klass for r in records})
    by_class = {c: [r for r in records if r.klass == c] for c in classes}
    cells: dict[tuple[str, str, str], dict[str, tuple[float, float, float]]] = defaultdict(dict)
    for c, recs in by_class.items():
        sums: dict[tuple[str, str, str], list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
        for r in recs:
            for s in r.spans:
                acc = sums[(s.stage, s.label, s.arm)]
                acc[0] += s.sim_s
                acc[1] += s.wall_s
                acc[2] += s.cpu_s
        for key, (sim, wall, cpu) in sums.items():
            cells[key][c] = (sim / len(recs), wall / len(recs), cpu / len(recs))
    head = "| stage | phase | arm | " + " | ".join(
        f"{c} (n={len(by_class[c])}) robot / wall / cpu s" for c in classes) + " |"
    lines = [head, "|" + "---|" * (3 + len(classes))]
    keys = sorted(cells, key=lambda k: (*_order((k[0], k[1])), k[2]))
    for key in keys:
        row = ["{:.2f} / {:.2f} / {:.2f}".format(*cells[key][c]) if c in cells[key] else "-"
               for c in classes]
        if all(v == "-" or v == "0.00 / 0.00 / 0.00" for v in row):
            continue
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(row) + " |")
    tot = []
    for c in classes:
        recs = by_class[c]
        sim = float(np.mean([sum(s.sim_s for s in r.spans) for r in recs]))
        wall = float(np.mean([sum(s.wall_s for s in r.spans) for r in recs]))
        cpu = float(np.mean([sum(s.cpu_s for s in r.spans) for r in recs]))
        rep = float(np.mean([r.reported_sim_s for r in recs]))
        tot.append(f"**{sim:.2f} / {wall:.2f} / {cpu:.2f}** (CycleResult.sim_s {rep:.2f})")
    lines.append("| total | | | " + " | ".join(tot) + " |")
    return "\n".join(lines)


def gap_table(records: list[CycleRecord]) -> str:
    """Markdown: the start-state gaps around closing the gripper, per stage [mrad]."""
    lines = ["| stage | closes | descend end gap median / max | close push median / max | "
             "lift start gap median / max | lift starts > 10 mrad | joint of the max |",
             "|---|---|---|---|---|---|---|"]
    for stage in ("bin pick", "re-pick", "clear"):
        gaps = [g for r in records for g in r.gaps if g.stage == stage]
        if not gaps:
            continue
        de = np.array([g.descend_end for g in gaps]) * 1e3
        cp = np.array([g.close_push for g in gaps]) * 1e3
        ls = [g for g in gaps if g.lift_start is not None]
        lsa = np.array([g.lift_start for g in ls]) * 1e3 if ls else np.zeros(1)
        worst = max(ls, key=lambda g: g.lift_start or 0.0).joint if ls else ""
        over = sum((g.lift_start or 0.0) > START_TOLERANCE for g in ls)
        lines.append(f"| {stage} | {len(gaps)} | {np.median(de):.1f} / {de.max():.1f} | "
                     f"{np.median(cp):.1f} / {cp.max():.1f} | {np.median(lsa):.1f} / "
                     f"{lsa.max():.1f} | {over} | {worst} |")
    return "\n".join(lines)


def fault_lines(records: list[CycleRecord]) -> list[str]:
    """One line per fault: where it happened and the trail of checks and recoveries."""
    out = []
    for r in records:
        if r.outcome != "fault":
            continue
        m = re.search(r"(\w+) starts ([\d.]+) rad", r.reason)
        what = f"{m.group(1)} {float(m.group(2)) * 1e3:.1f} mrad" if m else r.reason[:70]
        out.append(f"- seed {r.seed} pour {r.pour} {r.method} {r.mode} cycle {r.cycle}: "
                   f"{r.klass} after {r.fault_after} ({what}); trail: "
                   + " -> ".join(r.trail))
    return out


def main() -> None:
    from twin.cli.common import seed_range

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seed_range, default=range(80000, 80003),
                    help="pile seeds A:B (default 80000:80003, held out)")
    ap.add_argument("--cycles", type=int, default=8, help="cycles per pile (default 8)")
    ap.add_argument("--methods", nargs="+", default=["graspability"],
                    choices=sorted(METHODS))
    ap.add_argument("--modes", nargs="+", default=["verify", "plain"],
                    choices=["verify", "plain"])
    ap.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    ap.add_argument("--physics-jitter", action="store_true",
                    help="perturb friction and masses per pile (twin.sim.jitter)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default logs/breakdown-<date>-<time>)")
    args = ap.parse_args()
    out = args.out or Path("logs") / time.strftime("breakdown-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    records: list[CycleRecord] = []
    for seed in args.seeds:
        for method in args.methods:
            for mode in args.modes:
                records += run_series(seed, method, mode == "verify", args.cycles, args.noise,
                                      args.physics_jitter)
    (out / "breakdown.json").write_text(json.dumps([asdict(r) for r in records], indent=1))
    cmd = (f"benchmarks/cycle_breakdown.py --seeds {args.seeds.start}:{args.seeds.stop} "
           f"--cycles {args.cycles} --methods {' '.join(args.methods)} --modes "
           f"{' '.join(args.modes)}{' --noise' if args.noise else ''}"
           f"{' --physics-jitter' if args.physics_jitter else ''}")
    parts = [f"# {cmd}", f"{len(records)} cycles in {time.perf_counter() - t0:.0f} s wall"]
    for method in args.methods:
        for mode in args.modes:
            recs = [r for r in records if r.method == method and r.mode == mode]
            counts: dict[str, int] = defaultdict(int)
            for r in recs:
                counts[r.klass] += 1
            parts += [f"\n## {method}, {mode}: {dict(counts)}", breakdown_table(recs),
                      "\nStart-state gaps around the close [mrad]:", gap_table(recs),
                      *(["\nFaults:", *fault_lines(recs)] if any(
                          r.outcome == "fault" for r in recs) else [])]
    text = "\n".join(parts) + "\n"
    (out / "breakdown.md").write_text(text)
    print(text)
    print(f"wrote {out}/breakdown.json, breakdown.md")


if __name__ == "__main__":
    main()
