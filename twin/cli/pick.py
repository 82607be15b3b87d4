"""``twin pick``: pick cycles on the twin (default) or a real cell, each recorded for rerun."""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import urllib.parse
from pathlib import Path

from tqdm import tqdm

from drivers.nextage.config import HandIOConfig, NextageConfig
from planner.grasp.methods import METHOD_NAMES, METHODS, grasp_method, load_ranker
from planner.layout import default_cell_file, load_cell_layout
from twin.cell.observer import CycleObserverBase
from twin.cell.outcome import CycleResult
from twin.cell.real import CONFIRM_FLAG
from twin.cell.registry import DEFAULT_DRIVER, DRIVERS, run_pick
from twin.cell.run import INTERRUPTED, delivered_single
from twin.cell.run_config import DEFAULT_VERIFY, PickRunConfig, RealCellConfig
from twin.cell.telemetry import APP_ID, DEFAULT_STREAM, check_stream
from twin.cli.common import (
    ARMS,
    add_pile_args,
    add_preset_arg,
    count_int,
    positive_int,
    print_summary,
    usage,
)
from twin.errors import UsageError
from twin.learn.context import twin_context
from twin.sim.part_set import part_set_kind, pile_label

log = logging.getLogger(__name__)
ROBOT = NextageConfig(host="robot-pc")  # the driver's defaults, shown in --help
RUN = PickRunConfig.__dataclass_fields__  # the run's defaults


STATE_AGE_RANGE = (0.02, 2.0)
"""Accepted ``--state-max-age`` [s]. Below 0.02 s (two periods of hrpsys' 100 Hz joint
states) every state would count as stale. Above 2 s the watchdog no longer watches: an arm at
the default 0.25 speed scale could move its fastest joint 2.6 rad, and finish most of a
cycle's motions, without one joint state seen (issue 23.8)."""


def _state_max_age(text: str) -> float:
    lo, hi = STATE_AGE_RANGE
    try:
        value = float(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(
            f"expected the watchdog age in seconds, got {text!r}") from e
    if not lo <= value <= hi:  # NaN fails too
        raise argparse.ArgumentTypeError(
            f"{text} s is outside {lo}..{hi} s: a larger value switches the joint-state "
            "watchdog off in practice, a smaller one calls every state stale")
    return value


def _pins(text: str) -> tuple[int, int]:
    try:
        close, open_ = (int(x) for x in text.split(","))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"pins are CLOSE,OPEN DO numbers, got {text!r}") from e
    return close, open_


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin pick``."""
    p = sub.add_parser("pick", help="run pick cycles (the main job)")
    add_pile_args(p)
    p.add_argument("--cycles", type=positive_int, default=20, help="maximum cycles (default 20)")
    p.add_argument("--method", default=RUN["method"].default, choices=METHOD_NAMES)
    p.add_argument("--model", type=Path, default=None, help="trained model for --method cnn, or "
                   "another model for --method learned (default: the shipped one)")
    add_preset_arg(p)
    p.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    p.add_argument("--verify", action=argparse.BooleanOptionalAction, default=DEFAULT_VERIFY,
                   help="count every pick with the bin camera at the staging spot and recover "
                        f"(default {'on' if DEFAULT_VERIFY else 'off'}; --no-verify drops "
                        "whatever was lifted into the tray)")
    p.add_argument("--load-check", action=argparse.BooleanOptionalAction, default=True,
                   help="with --verify: weigh each lift with the wrist force sensor and drop "
                        "nothing-or-several back into the bin at once (default on; needs a "
                        "sensor on the picking arm, see docs/real-robot.md)")
    p.add_argument("--learned-masses", action=argparse.BooleanOptionalAction, default=True,
                   help="with --load-check: learn each part kind's mass from the run's own "
                        "single lifts and send a lift that weighs one part by it to the tray "
                        "without the camera (default on; start a new run when parts of "
                        "another batch are poured; docs/verify.md)")
    p.add_argument("--masses", type=Path, default=None, metavar="FILE",
                   help="with --learned-masses: start from the part masses an earlier run "
                        "learned, read from FILE (when it exists), and write this run's back "
                        "to it at the end, so a restarted cell need not learn them again; use "
                        "another file when parts of another batch are poured (a file learned "
                        "for other part kinds is refused)")
    p.add_argument("--clump-shakes", type=count_int, default=0, metavar="N",
                   help="with --load-check: shake the wrist over the bin up to N times when a "
                        "lift weighs more than one part, before dropping it back (default 0: "
                        "in the twin it did not pay, see docs/verify.md)")
    p.add_argument("--cell", type=Path, default=None, metavar="FILE",
                   help="cell layout TOML: bin, table, trays, staging spots (default "
                        f"{default_cell_file().name}, the twin's cell; format: "
                        "config/cell.toml)")
    p.add_argument("--driver", default=DEFAULT_DRIVER, choices=sorted(DRIVERS))
    p.add_argument("--arm", default="left", choices=[*sorted(ARMS), "both"],
                   help="picking arm; both: the two arms pick at once, each to its own tray "
                        "(twin only; with --cell config/cell-both-arms.toml the bin is in the "
                        "straight torso's reach, docs/cell.md §7)")
    p.add_argument("--max-failures", type=positive_int, default=3,
                   help="stop after K failed cycles in a row (K >= 1, default 3)")
    live = p.add_mutually_exclusive_group()
    live.add_argument("--view", action="store_true",
                      help="spawn a rerun viewer and stream every cycle to it live")
    live.add_argument("--connect", nargs="?", const=DEFAULT_STREAM, default=None, metavar="URL",
                      type=stream_url,
                      help="stream every cycle live to a running rerun viewer or server "
                           f"(default URL {DEFAULT_STREAM}); .rrd files are written either way")
    p.add_argument("--logs", type=Path, default=Path("logs"), help="recordings folder")
    g = p.add_argument_group("real robot (--driver nextage)")
    g.add_argument("--host", help="robot PC running rosbridge_server and hrpsys_ros_bridge")
    g.add_argument("--port", type=int, default=None,
                   help=f"rosbridge websocket port ({ROBOT.port})")
    cam = g.add_mutually_exclusive_group()
    cam.add_argument("--camera-topic", help="ROS depth image topic (32FC1 m or 16UC1 mm)")
    cam.add_argument("--camera-dir", type=Path, help="replay depth files from this folder")
    g.add_argument("--camera-loop", action="store_true", help="replay the folder in a loop")
    g.add_argument("--handeye", type=Path,
                   help="hand-eye TOML with world_T_cam (see config/handeye.example.toml)")
    g.add_argument("--speed-scale", type=float, default=None,
                   help=f"joint speed scale in (0, 1] (default {ROBOT.speed_scale})")
    g.add_argument(CONFIRM_FLAG, dest="confirm_real", action="store_true",
                   help="required: confirms that the cell is clear and the e-stop at hand")
    hand = ROBOT.hand
    g.add_argument("--dio-service", default=None,
                   help=f"digital-output service ({hand.service})")
    g.add_argument("--dio-left-pins", type=_pins, default=None,
                   help="CLOSE,OPEN ({},{})".format(*hand.pins["larm"]))
    g.add_argument("--dio-right-pins", type=_pins, default=None,
                   help="CLOSE,OPEN ({},{})".format(*hand.pins["rarm"]))
    g.add_argument("--dio-bytes", type=int, default=None,
                   help=f"digital-output bytes ({hand.n_bytes})")
    g.add_argument("--gripper-settle", type=float, default=None,
                   help=f"valve stroke time [s] ({hand.settle})")
    g.add_argument("--state-max-age", type=_state_max_age, default=None,
                   help="joint-state watchdog [s]: older states stop the robot (default "
                        f"{ROBOT.state_max_age}, {STATE_AGE_RANGE[0]}..{STATE_AGE_RANGE[1]})")
    g.add_argument("--wrench-topic", action="append", default=None, metavar="ARM=TOPIC",
                   type=_wrench_topic,
                   help="geometry_msgs/WrenchStamped topic of an arm's wrist force sensor, e.g. "
                        "rarm=/rhsensor (repeatable); with it, --verify weighs each lift "
                        "(docs/real-robot.md)")
    g.add_argument("--proxy", default=None,
                   help="reach the robot PC through this HTTP/SOCKS proxy URL (default: none, "
                        "whatever the environment's proxy variables say)")
    p.set_defaults(run=run)


def viewer_executable() -> Path:
    """The rerun viewer: beside the running interpreter first (a venv's ``bin/rerun``, also
    when the venv is not activated), then on PATH (issue 23.10).

    Raises:
        ValueError: neither has one.
    """
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file() and os.access(beside, os.X_OK):
        return beside
    found = shutil.which("rerun")
    if found is None:
        raise ValueError(f"--view needs the rerun viewer: not in {beside.parent} nor on PATH "
                         "(pip install rerun-sdk), or open the .rrd files later")
    return Path(found)


def stream_url(text: str) -> str:
    """``--connect URL``: a rerun gRPC proxy URL, ``rerun+http(s)://HOST:PORT/proxy``."""
    try:
        url = urllib.parse.urlsplit(text)
        port = url.port
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"not a URL {text!r}: {e}") from None
    if url.scheme not in ("rerun+http", "rerun+https", "rerun") or not url.hostname or not port:
        raise argparse.ArgumentTypeError(
            f"expected rerun+http://HOST:PORT/proxy (e.g. {DEFAULT_STREAM}), got {text!r}")
    return text


def _stream(args: argparse.Namespace) -> str | None:
    """The gRPC URL to stream to: a spawned viewer's (``--view``), ``--connect``'s, or none."""
    return DEFAULT_STREAM if args.view else args.connect


def _given(**fields: object) -> dict[str, object]:
    """The options the user gave (argparse default None: keep the config's own default)."""
    return {k: v for k, v in fields.items() if v is not None}


def _wrench_topic(text: str) -> tuple[str, str]:
    arm, sep, topic = text.partition("=")
    arm = ARMS.get(arm, arm)
    if not sep or arm not in ("larm", "rarm") or not topic.startswith("/"):
        raise argparse.ArgumentTypeError(f"expected ARM=/topic with ARM larm or rarm, got "
                                         f"{text!r}")
    return arm, topic


def robot_config(args: argparse.Namespace) -> NextageConfig | None:
    """The real driver's settings: its defaults, overridden by the options given (None: no
    ``--host``)."""
    if not args.host:
        return None
    pins = dict(ROBOT.hand.pins)
    pins.update(_given(larm=args.dio_left_pins, rarm=args.dio_right_pins))  # type: ignore[arg-type]
    hand = HandIOConfig(pins=pins, **_given(service=args.dio_service,  # type: ignore[arg-type]
                                          n_bytes=args.dio_bytes, settle=args.gripper_settle))
    return NextageConfig(host=args.host, hand=hand, **_given(  # type: ignore[arg-type]
        port=args.port, speed_scale=args.speed_scale, proxy=args.proxy,
        state_max_age=args.state_max_age,
        wrench_topics=dict(args.wrench_topic) if args.wrench_topic else None))


def run_config(args: argparse.Namespace) -> PickRunConfig:
    """The typed run settings of the parsed ``twin pick`` arguments."""
    real = RealCellConfig(
        robot=robot_config(args), camera_topic=args.camera_topic,
        camera_dir=args.camera_dir, camera_loop=args.camera_loop, handeye=args.handeye,
        confirmed=args.confirm_real)
    layout = {"layout": load_cell_layout(args.cell)} if args.cell is not None else {}
    # the twin's parts, checked against the run's bin and hand (unused on a real cell)
    parts = part_set_kind(args.parts, layout.get("layout")) if args.driver == "sim" else "mixed"
    return PickRunConfig(driver=args.driver, method=args.method, preset=args.preset,
                         arm=ARMS.get(args.arm, "larm"), both_arms=args.arm == "both",
                         cycles=args.cycles, max_failures=args.max_failures, logs=args.logs,
                         stream=_stream(args), parts=parts, count=args.count, seed=args.seed,
                         noise=args.noise, verify=args.verify, real=real,
                         physics_jitter=args.physics_jitter, load_check=args.load_check,
                         learned_masses=args.learned_masses, masses_file=args.masses,
                         clump_shakes=args.clump_shakes, **layout)


class ProgressBar(CycleObserverBase):
    """A tqdm bar over the cycles, with the last outcome and the success count."""

    def __init__(self, total: int, label: str) -> None:
        self.bar = tqdm(total=total, unit="cycle", desc=label)
        self.done: list[CycleResult] = []

    def on_outcome(self, result: CycleResult) -> None:
        """Advance the bar."""
        self.done.append(result)
        self.bar.update(1)
        ok = sum(delivered_single(d) for d in self.done)
        self.bar.set_postfix(last=result.outcome, ok=f"{ok}/{len(self.done)}")

    def close(self) -> None:
        """End the bar."""
        self.bar.close()


def _check_logs(folder: Path) -> None:
    """Fail before anything moves when the recordings folder cannot be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"--logs {folder}: cannot write recordings there ({e})") from e


def run(args: argparse.Namespace) -> int:
    """Build the cell, run the cycles, print the summary; exit code 0 unless a fault."""
    with usage():
        cfg = run_config(args)
        if args.model is not None and not grasp_method(args.method).needs_model:
            needing = "/".join(m.name for m in METHODS.values() if m.needs_model)
            raise UsageError(f"--model is only used by --method {needing}, not {args.method}")
        _check_logs(cfg.logs)
        # a bad model fails before anything moves; on a real cell the camera size is checked
        # at the first frame, and the parts are the user's
        ctx = (twin_context(cfg.preset, cfg.parts) if cfg.driver == "sim" else
               twin_context(cfg.preset, None, camera=None))
        ranker = load_ranker(args.method, args.model, ctx)
        if args.connect is not None:
            check_stream(args.connect)  # before the pile is poured or anything moves
    if args.view:  # the viewer listens on the default port; the recorder streams to it
        import rerun as rr

        rr.init(APP_ID, spawn=False)
        rr.spawn(port=9876, connect=False, executable_path=str(viewer_executable()))
    label = (f"pick {pile_label(cfg.parts)}/{args.method}" if cfg.driver == "sim"
             else f"pick {cfg.driver}")
    bar = ProgressBar(args.cycles, label)
    try:
        report = run_pick(cfg, ranker.rank if ranker is not None else None, (bar,))
    finally:
        bar.close()
    if report.summary is not None:
        if cfg.driver == "sim":
            header = (f"twin pick --parts {' '.join(args.parts)} --count {args.count} --method "
                      f"{args.method} --preset {args.preset} --seed {args.seed} --arm {args.arm}"
                      f"{' --noise' if args.noise else ''}"
                      f"{' --physics-jitter' if args.physics_jitter else ''}"
                      f"{f' --cell {args.cell}' if args.cell is not None else ''}")
        else:
            header = (f"twin pick --driver {cfg.driver} --host {args.host} --method "
                      f"{args.method} --preset {args.preset} --arm {args.arm} --speed-scale "
                      f"{cfg.real.speed_scale}")
        print_summary(report.summary, header)
    if report.run_dir is not None:
        rrd = f"{report.run_dir}/{'*/' if cfg.both_arms else ''}"
        print(f"recordings: {rrd}cycle_*.rrd  (open: rerun {rrd}*.rrd)")
    if report.summary is not None and report.summary.stop_reason == INTERRUPTED:
        return 130  # the shell's code for a run ended by Ctrl-C
    return report.exit_code
