"""Soak test of the twin: N consecutive pick cycles, the pile repoured whenever the bin empties.

Run: python benchmarks/soak.py --cycles 1000 [--parts mixed --count 10 --method topology]
                               [--no-verify] [--trails] [--set KEY=JSON ...]

The cycle is the product's default one (as `twin pick`: the camera check at the staging spot
unless --no-verify); ``--set`` changes ``CycleConfig`` fields for the whole soak (values in
JSON, e.g. ``--set tray_release_lowest=0.06``), recorded in the figures as ``settings``.

Every cycle is recorded with the product's RunRecorder (one ``cycle_XXXX.rrd`` each); every
``--verify-every``-th recording (and the last one) is checked with ``rerun rrd verify`` and the
unchecked ones are deleted unless ``--keep`` (1000 recordings would fill the disk). Reported:

* NaN/inf in the state and MuJoCo solver warnings (``data.warning`` counters, summed over
  every pile, read before each repour resets them);
* parts outside the bin, either output tray and the staging area after a cycle (counted once
  per pile), and how many of them fell below the table top; parts left at the staging spot
  (a failed re-pick, which the next cycle's start check clears) are counted apart;
* where each escaped part left: after every executed phase and gripper stroke the parts that
  lie outside those areas, neither held nor in the air, are charged to that step (stage:
  bin pick, re-pick, clear, deliver by load, drop back; and the phase), ``escaped_during``;
* repours by the "operator": after 3 failed cycles in a row (where ``twin pick`` stops) the
  pile is repoured, as after a fault, a ``no_grasp`` or an empty bin; ``operator_stops``
  counts every time a person had to come (faults, those repours, and a ``no_grasp`` with
  parts left in the bin);
* memory: RSS (``/proc/self/status`` VmRSS) sampled after every cycle; growth per 100 cycles
  is the least-squares slope after the first 10 % of cycles (warm-up: caches, the renderer);
* cycle wall time: median, 95th percentile, maximum (repours not included);
* throughput in robot time: every cycle's robot time (``CycleResult.sim_s``) over the cycles
  that delivered one part (as ``twin pick``'s "robot time per part"), parts per hour, grasp
  tries, and how many single-part cycles had no camera verdict at all (delivered by their
  weight alone, never laid on the staging spot);
* the share of checked recordings that verify.

The figures are written to ``<out>/soak.json`` every 10 cycles, so an interrupted run still
leaves the figures at the cycle count reached. Exit 1 if NaN, a warning, an escaped part or a
recording that does not verify was seen.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from drivers.base import ExecutionReport, GripperState  # noqa: E402
from planner.grasp.methods import METHODS  # noqa: E402
from planner.motion.pick import PickPlan  # noqa: E402
from planner.nextage import ArmName  # noqa: E402
from planner.types import JointGroup, JointTrajectory  # noqa: E402
from planner.verify.config import VerifyConfig  # noqa: E402
from twin.cell.cycle_config import CycleConfig  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.recovery import Recovery  # noqa: E402
from twin.cell.run import SINGLE_OUTCOMES, move_to  # noqa: E402
from twin.cell.telemetry import RunRecorder  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.camera import CameraConfig  # noqa: E402
from twin.sim.census import at_staging, escaped_parts, fell_off_table  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.noise import DepthNoiseConfig  # noqa: E402
from twin.sim.oracle import held_parts  # noqa: E402
from twin.sim.pile import PileConfig, make_pile, new_pile, pile_kind  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402


def settings(pairs: list[str]) -> dict[str, object]:
    """``KEY=JSON`` pairs -> a dict of ``CycleConfig`` fields; ``staging.KEY`` names a field
    of its camera-check settings (``VerifyConfig``).

    Raises:
        ValueError: a pair without ``=``, a value that is not JSON, or no such field.
    """
    fields = {f.name for f in dataclasses.fields(CycleConfig)}
    staging = {f"staging.{f.name}" for f in dataclasses.fields(VerifyConfig)}
    out: dict[str, object] = {}
    for p in pairs:
        key, eq, value = p.partition("=")
        if not eq or key not in fields | staging:
            raise ValueError(f"{p!r}: expected KEY=JSON with KEY a CycleConfig field, or "
                             "staging.KEY with KEY a VerifyConfig field")
        out[key] = json.loads(value)
    return out


def with_settings(cfg: CycleConfig, changes: Mapping[str, object]) -> CycleConfig:
    """``cfg`` with the ``settings`` ``changes`` made (``staging.KEY`` in its ``staging``)."""
    top = {k: v for k, v in changes.items() if not k.startswith("staging.")}
    staging = {k.removeprefix("staging."): v for k, v in changes.items()
               if k.startswith("staging.")}
    if staging:
        top["staging"] = dataclasses.replace(cfg.staging, **staging)  # type: ignore[arg-type]
    return dataclasses.replace(cfg, **top)  # type: ignore[arg-type]


def stuck(outcome: str, failures: int) -> bool:
    """``failures`` failed cycles in a row, the last with ``outcome``, reach MAX_FAILURES,
    where ``twin pick`` stops (a ``no_grasp`` is a stop of its own)."""
    return failures >= MAX_FAILURES and outcome != "no_grasp"


def repour_needed(outcome: str, failures: int, in_bin: int) -> bool:
    """The "operator" repours after a cycle with ``outcome``: a fault, a ``no_grasp``, an
    empty bin (``in_bin`` parts left), or ``stuck``."""
    return outcome in ("no_grasp", "fault") or in_bin == 0 or stuck(outcome, failures)


def rss_mib() -> float:
    """Resident set size of this process [MiB] (Linux /proc; 0 elsewhere)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def rerun_binary() -> str | None:
    """The ``rerun`` CLI next to this interpreter (the venv), else on PATH."""
    here = Path(sys.executable).with_name("rerun")
    return str(here) if here.exists() else shutil.which("rerun")


def verify_rrd(path: Path, rerun: str | None) -> tuple[bool, str]:
    """(ok, message) of ``rerun rrd verify path``."""
    if rerun is None:
        return False, "rerun binary not found"
    try:
        out = subprocess.run([rerun, "rrd", "verify", str(path)], capture_output=True,
                             text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, f"{type(e).__name__}: {e}"
    text = (out.stderr or out.stdout).strip().splitlines()
    return out.returncode == 0, (text[-1] if text else f"exit {out.returncode}")


def warning_counts(world: TwinWorld) -> dict[str, int]:
    """MuJoCo warning counters since the last reset, by warning name (non-zero only)."""
    return {mujoco.mjtWarning(i).name: int(world.data.warning[i].number)
            for i in range(len(world.data.warning)) if world.data.warning[i].number > 0}




MAX_FAILURES = 3  # failed cycles in a row before an "operator" repours (twin pick stops there)


AIRBORNE_ABOVE_RIM = 0.03  # m; a part this far above the bin rim is in the hand or falling


class Trail(CycleObserverBase):
    """One cycle's steps, for the cycles where a part escaped or the cycle faulted
    (``--trails``): every event, check, recovery step and gripper stroke, and after each
    executed phase the TCP, the parts held and the parts out of place, with their places."""

    def __init__(self, world: TwinWorld, arm: ArmName) -> None:
        self.world = world
        self.arm = arm
        self.lines: list[str] = []

    def on_cycle_start(self, cycle: int) -> None:
        """A new cycle: a new trail."""
        self.lines = []

    def on_event(self, text: str) -> None:
        """An event line of the cycle."""
        self.lines.append(f"event {text}")

    def on_recovery(self, step: Recovery) -> None:
        """A recovery step."""
        self.lines.append(f"recovery {step.action}: {step.reason}")

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        """A stroke and the gap it reached."""
        self.lines.append(f"gripper {command} {state.width * 1e3:.1f} mm, held "
                          f"{list(held_parts(self.world, self.arm))}")

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """A phase, where the TCP ended and what is out of place."""
        w = self.world
        tcp = np.round(w.data.site_xpos[w.tcp_site[self.arm]], 3).tolist()
        pos = w.part_positions()
        out = {i: np.round(pos[i], 3).tolist() for i in sorted(escaped_parts(w, (self.arm,)))}
        self.lines.append(f"{phase} {report.duration:.2f} s, tcp {tcp}, held "
                          f"{list(held_parts(w, self.arm))}, out of place {out}")

    def text(self, cycle: int, outcome: str, new: set[int]) -> str:
        """The trail as one block of text."""
        head = f"cycle {cycle}: {outcome}, escaped {sorted(new)}"
        return "\n".join([head, *("  " + line for line in self.lines)]) + "\n"


class EscapeWatch(CycleObserverBase):
    """Where each part that left the cell was first seen out.

    After every executed phase and gripper stroke: the parts outside the bin, the trays and
    the staging area, not held by the hand and not in the air (above the rim), are noted with
    the step, "<stage>/<phase or stroke>" (the stage follows the cycle's own reports). The
    soak charges a part that is still out at the end of its cycle to the step it was first
    seen out at (``first_out``).
    """

    def __init__(self, world: TwinWorld, arm: ArmName) -> None:
        self.world = world
        self.arm = arm
        self.stage = "bin pick"
        self.first_out: dict[int, str] = {}  # part -> step it was first seen out (this cycle)

    def on_cycle_start(self, cycle: int) -> None:
        """A new cycle: parts out since earlier cycles are the soak's already."""
        self.first_out = {}
        self.stage = "start"

    def on_motion(self, pick: PickPlan) -> None:
        """A new bin pick was planned."""
        self.stage = "bin pick"

    def on_recovery(self, step: Recovery) -> None:
        """The next motions belong to a re-pick, a clearing or a delivery by load."""
        self.stage = {"repick": "re-pick", "deliver": "deliver by load"}.get(
            step.action, "clear" if step.reason.startswith("to the bin") else self.stage)

    def on_event(self, text: str) -> None:
        """The load check's drop back over the bin."""
        if text.startswith("load check:") and "opens over the bin" in text:
            self.stage = "drop back"

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """After a phase."""
        self._note(phase)

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        """After a stroke."""
        self._note(command)

    def _note(self, step: str) -> None:
        z = self.world.part_positions()[:, 2]
        rim = self.world.layout.bin.rim_z
        held = set(held_parts(self.world, self.arm))
        for i in escaped_parts(self.world, (self.arm,)):
            if z[i] < rim + AIRBORNE_ABOVE_RIM and i not in held:
                self.first_out.setdefault(i, f"{self.stage}/{step}")


@dataclass
class SoakFigures:
    """What the soak measured (written as soak.json)."""

    cycles_requested: int
    cycles_run: int = 0
    piles: int = 1
    outcomes: dict[str, int] = field(default_factory=dict)
    nan_cycles: list[int] = field(default_factory=list)
    mujoco_warnings: dict[str, int] = field(default_factory=dict)
    escaped_parts: int = 0
    escaped_at: list[int] = field(default_factory=list)  # cycle of each escape
    escaped_to_floor: int = 0  # of escaped_parts: below the table top (the rest lie on it)
    escaped_during: dict[str, int] = field(default_factory=dict)  # "<stage>/<step>" -> parts
    escapes: list[dict[str, object]] = field(default_factory=list)  # cycle, step, xyz [m]
    faults: list[dict[str, object]] = field(default_factory=list)  # cycle, reason
    staging_leftovers: int = 0  # parts left at the staging spot after a cycle (summed)
    operator_repours: int = 0  # repours after MAX_FAILURES failed cycles in a row
    no_grasp_stops: int = 0  # repours after a no_grasp with parts still in the bin
    rss_start_mib: float = 0.0
    rss_end_mib: float = 0.0
    rss_growth_mib_per_100: float = 0.0
    cycle_s_median: float = 0.0
    cycle_s_p95: float = 0.0
    cycle_s_max: float = 0.0
    repour_s_median: float = 0.0
    robot_s: float = 0.0  # robot time of every cycle [s] (repours take none)
    singles: int = 0  # cycles that delivered exactly one part (success, success_after_retry)
    singles_without_camera: int = 0  # of them: no camera verdict in the cycle (by load alone)
    tries: int = 0  # grasp attempts, retries included
    robot_s_per_single: float = 0.0
    parts_per_hour: float = 0.0
    settings: dict[str, object] = field(default_factory=dict)  # CycleConfig fields set
    noise: bool = False  # depth sensor noise on every frame
    recordings_checked: int = 0
    recordings_verified: int = 0
    verify_failures: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def operator_stops(self) -> int:
        """Times a person had to come: faults, and the repours after failed cycles in a row
        or a no_grasp with parts left (where ``twin pick`` stops for an operator)."""
        return len(self.faults) + self.operator_repours + self.no_grasp_stops

    def as_json(self) -> dict[str, object]:
        """The figures, with ``clean`` and ``operator_stops``."""
        return {**asdict(self), "clean": self.clean, "operator_stops": self.operator_stops}

    @property
    def clean(self) -> bool:
        """No NaN, no warning, no escape, every checked recording verified."""
        return (not self.nan_cycles and not self.mujoco_warnings and not self.escaped_parts
                and self.recordings_verified == self.recordings_checked)


def summarize(fig: SoakFigures, cycle_s: list[float], repour_s: list[float],
              rss: list[float]) -> None:
    """Fill the timing and memory figures from the per-cycle samples."""
    if cycle_s:
        a = np.asarray(cycle_s)
        fig.cycle_s_median = round(float(np.median(a)), 3)
        fig.cycle_s_p95 = round(float(np.percentile(a, 95)), 3)
        fig.cycle_s_max = round(float(a.max()), 3)
    if repour_s:
        fig.repour_s_median = round(float(np.median(repour_s)), 3)
    if fig.singles:
        fig.robot_s_per_single = round(fig.robot_s / fig.singles, 2)
        fig.parts_per_hour = round(3600.0 / fig.robot_s_per_single, 1)
    if rss:
        fig.rss_end_mib = round(rss[-1], 1)
        skip = len(rss) // 10
        tail = np.asarray(rss[skip:])
        if len(tail) >= 2:
            slope = np.polyfit(np.arange(len(tail), dtype=float), tail, 1)[0]
            fig.rss_growth_mib_per_100 = round(float(slope * 100), 2)


def run_soak(cycles: int, out: Path, *, parts: str = "mixed", count: int = 10, seed: int = 0,
             method: str = "topology", arm: ArmName = "larm", verify_every: int = 10,
             keep: bool = False, progress: bool = True, verify: bool = True,
             trails: bool = False, cycle_settings: Mapping[str, object] | None = None,
             noise: bool = False) -> SoakFigures:
    """Run the soak; returns (and writes ``out/soak.json``) the figures. ``trails``: also
    write the trail of every cycle where a part escaped, the cycle faulted or it delivered
    more than one part to ``out/trails.txt`` (``Trail``). ``cycle_settings``: ``CycleConfig``
    fields to change (``settings``). ``noise``: the depth sensor noise of ``twin pick --noise``
    on every frame (seeded by ``seed``)."""
    out.mkdir(parents=True, exist_ok=True)
    kind = pile_kind(parts)
    t_start = time.perf_counter()
    world, _ = new_pile(PileConfig(kind=kind, count=count, seed=seed))
    recorder = RunRecorder(out, out.name, world, arm)
    watch = EscapeWatch(world, arm)
    trail = Trail(world, arm)
    trail_file = out / "trails.txt"
    if trails:
        trail_file.write_text("")
    camera = CameraConfig(noise=DepthNoiseConfig() if noise else None, noise_seed=seed)
    driver = SimDriver(world, camera, on_step=recorder.sample_bodies)
    fig = SoakFigures(cycles_requested=cycles)
    warnings: Counter[str] = Counter()
    outcomes: Counter[str] = Counter()
    cycle_s: list[float] = []
    repour_s: list[float] = []
    rss: list[float] = []
    escaped: set[int] = set()
    rerun = rerun_binary()
    fig.rss_start_mib = round(rss_mib(), 1)

    def repour(k: int) -> None:
        nonlocal escaped
        warnings.update(warning_counts(world))  # mj_resetData zeroes the counters
        t0 = time.perf_counter()
        world.reset(observe_pose_full())
        make_pile(world, PileConfig(kind=kind, count=count, seed=seed + k))
        repour_s.append(time.perf_counter() - t0)
        escaped = set()
        fig.piles += 1

    def write() -> None:
        fig.mujoco_warnings = dict(warnings + Counter(warning_counts(world)))
        fig.outcomes = dict(outcomes)
        fig.escaped_during = dict(Counter(str(e["step"]) for e in fig.escapes).most_common())
        fig.wall_s = round(time.perf_counter() - t_start, 1)
        summarize(fig, cycle_s, repour_s, rss)
        (out / "soak.json").write_text(json.dumps(fig.as_json(),
                                                  indent=2) + "\n")

    with driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, method, arm,
                           observers=(recorder, watch, *((trail,) if trails else ())),
                           verify=verify)
        if cycle_settings:
            cycle.ops.cfg = with_settings(cycle.ops.cfg, cycle_settings)
            fig.settings = dict(cycle_settings)
        fig.noise = noise
        failures = 0
        for i in range(cycles):
            r = cycle.run_once(i)
            outcomes[r.outcome] += 1
            fig.robot_s = round(fig.robot_s + r.sim_s, 3)
            fig.tries += r.tries
            if r.outcome in SINGLE_OUTCOMES:
                fig.singles += 1
                fig.singles_without_camera += int(r.verdict is None)
            if r.outcome == "fault":
                fig.faults.append({"cycle": i, "reason": r.reason})
            failures = 0 if r.outcome in SINGLE_OUTCOMES else failures + 1
            fig.cycles_run = i + 1
            if r.outcome != "no_grasp":
                cycle_s.append(r.cycle_s)
            d = world.data
            if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
                fig.nan_cycles.append(i)
            new = escaped_parts(world, (arm,)) - escaped
            if trails and (new or r.outcome in ("fault", "multi_delivered")):
                with trail_file.open("a") as f:
                    f.write(trail.text(i, f"{r.outcome} ({r.reason})", new))
            fig.staging_leftovers += int(at_staging(world, arm).sum())
            if new:
                escaped |= new
                fig.escaped_parts += len(new)
                fig.escaped_at.extend([i] * len(new))
                fig.escaped_to_floor += fell_off_table(world, new)
                xyz = world.part_positions()
                for p in sorted(new):
                    fig.escapes.append({"cycle": i,
                                        "step": watch.first_out.get(p, "between steps"),
                                        "xyz": [round(float(v), 3) for v in xyz[p]]})
            rss.append(rss_mib())
            rrd = out / f"cycle_{i:04d}.rrd"
            if rrd.exists():
                if i % verify_every == 0 or i == cycles - 1:
                    ok, msg = verify_rrd(rrd, rerun)
                    fig.recordings_checked += 1
                    fig.recordings_verified += ok
                    if not ok:
                        fig.verify_failures.append(f"{rrd.name}: {msg}")
                    elif not keep:
                        rrd.unlink()
                elif not keep:
                    rrd.unlink()
            in_bin = int(world.parts_in_bin().sum())
            if repour_needed(r.outcome, failures, in_bin) and i < cycles - 1:
                fig.operator_repours += int(stuck(r.outcome, failures) and r.outcome != "fault"
                                            and in_bin > 0)
                fig.no_grasp_stops += int(r.outcome == "no_grasp" and in_bin > 0)
                failures = 0
                repour(i + 1)
                move_to(driver, observe_pose_full())
            if progress and (i + 1) % 10 == 0:
                write()
                print(f"cycle {i + 1}/{cycles}: {dict(outcomes)}, RSS {rss[-1]:.0f} MiB, "
                      f"piles {fig.piles}", flush=True)
    write()
    return fig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=100)
    ap.add_argument("--parts", default="mixed", choices=["c", "s", "mixed"])
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", default="topology", choices=[m for m in METHODS
                                                                  if m != "cnn"])
    ap.add_argument("--verify-every", type=int, default=10,
                    help="check every Nth recording with `rerun rrd verify` (default 10)")
    ap.add_argument("--keep", action="store_true", help="keep every recording")
    ap.add_argument("--trails", action="store_true",
                    help="write each escape's, fault's or two-part delivery's cycle, step by "
                         "step, to trails.txt")
    ap.add_argument("--noise", action="store_true",
                    help="depth sensor noise on every frame, as twin pick --noise")
    ap.add_argument("--no-verify", dest="verify", action="store_false",
                    help="skip the camera check at the staging spot (default: on, as twin pick)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default logs/soak-<date>-<time>)")
    ap.add_argument("--set", dest="settings", nargs="*", default=[], metavar="KEY=JSON",
                    help="CycleConfig fields for the whole soak, e.g. tray_release_lowest=0.06 "
                         "(staging.KEY: a VerifyConfig field)")
    args = ap.parse_args()
    if args.cycles < 1 or args.verify_every < 1:
        ap.error("--cycles and --verify-every must be >= 1")
    try:
        cycle_settings = settings(args.settings)
    except ValueError as e:
        ap.error(str(e))
    out = args.out or Path("logs") / time.strftime("soak-%Y%m%d-%H%M%S")
    fig = run_soak(args.cycles, out, parts=args.parts, count=args.count, seed=args.seed,
                   method=args.method, verify_every=args.verify_every, keep=args.keep,
                   verify=args.verify, trails=args.trails, cycle_settings=cycle_settings,
                   noise=args.noise)
    print(json.dumps(fig.as_json(), indent=2))
    print(f"figures: {out / 'soak.json'}")
    sys.exit(0 if fig.clean else 1)


if __name__ == "__main__":
    main()
