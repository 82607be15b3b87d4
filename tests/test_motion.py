"""Ruckig segments, Cartesian lines, chaining, full picks (test-plan IDs M1, M3, M4, M9, M10:
docs/twin-physics.md §9).

Covers planner.motion.trajectory, planner.motion.cartesian and planner.motion.pick.
"""

import ast
import math
import pathlib
import socket

import numpy as np
import pytest
import ruckig

from planner.errors import PlanningError, UnreachableError
from planner.motion import trajectory as motion
from planner.motion.cartesian import CartesianLimits, GentleZone, plan_cartesian_line
from planner.motion.ik import IKConfig, solve_grasp_ik, top_down_grasp_pose
from planner.motion.kinematics import tcp_poses, waist_from_world
from planner.motion.pick import PICK_PHASES, LineSpeeds, plan_pick
from planner.motion.trajectory import JointLimits, arm_limits, chain, plan_segment, split_groups
from planner.nextage import arm_pose

ARMS = ["larm", "rarm"]
DT = 0.005
SLACK = 1 + 1e-9
# docs/cell.md §1.2 uvlimit [rad/s]: CHEST, J0..J5 per arm (left elbow 3.9968, right 3.7525).
VELOCITY = {
    "larm": (1.9199, 3.0020, 2.3213, 3.9968, 4.6077, 3.9095, 5.2360),
    "rarm": (1.9199, 3.0020, 2.3213, 3.7525, 4.6077, 3.9095, 5.2360),
}
LOWER = {
    "larm": (-2.84489, -1.53589, -2.44346, -2.75762, -1.83260, -1.74533, -2.84489),
    "rarm": (-2.84489, -1.53589, -2.44346, -2.75762, -2.87979, -1.74533, -2.84489),
}
UPPER = {
    "larm": (2.84489, 1.53589, 1.04720, 0.0, 2.87979, 1.74533, 2.84489),
    "rarm": (2.84489, 1.53589, 1.04720, 0.0, 1.83260, 1.74533, 2.84489),
}
SIDE = {"larm": 1.0, "rarm": -1.0}


@pytest.fixture(scope="module")
def homes() -> dict[str, np.ndarray]:
    """Observe poses: TCP high over the bin's side, torso straight."""
    return {
        arm: solve_grasp_ik(
            arm, top_down_grasp_pose((0.30, SIDE[arm] * 0.35, 1.20), math.pi / 2),
            arm_pose("init", arm), use_torso=False,
        ).q
        for arm in ARMS
    }  # fmt: skip


def _check_limits(segment: motion.Segment, limits: JointLimits) -> None:
    assert np.all(np.abs(segment.qd) <= limits.velocity * SLACK)
    assert np.all(np.abs(segment.qdd) <= limits.acceleration * SLACK)
    jerk = np.diff(segment.qdd, axis=0) / DT  # piecewise-constant jerk: mean over a period
    assert np.all(np.abs(jerk) <= limits.jerk * SLACK)
    assert np.all(segment.q >= limits.lower - 1e-9) and np.all(segment.q <= limits.upper + 1e-9)


@pytest.mark.parametrize("arm", ARMS)
def test_arm_limits_equal_the_table(arm: str) -> None:
    limits = arm_limits(arm)
    np.testing.assert_allclose(limits.velocity, VELOCITY[arm], rtol=0, atol=1e-12)
    np.testing.assert_allclose(limits.lower, LOWER[arm], atol=1e-12)
    np.testing.assert_allclose(limits.upper, UPPER[arm], atol=1e-12)
    np.testing.assert_allclose(limits.acceleration, 2 * np.array(VELOCITY[arm]))
    np.testing.assert_allclose(limits.jerk, 20 * np.array(VELOCITY[arm]))
    assert limits.joint_names[0] == "CHEST_JOINT0" and limits.dof == 7


@pytest.mark.parametrize("field", ["velocity", "acceleration", "jerk"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_limits_reject_zero_negative_nan(field: str, bad: float) -> None:
    values = {"lower": [-1.0], "upper": [1.0], "velocity": [1.0], "acceleration": [2.0],
              "jerk": [10.0]}  # fmt: skip
    values[field] = [bad]
    with pytest.raises(ValueError, match=field):
        JointLimits(joint_names=("j",), **values)
    with pytest.raises(ValueError):
        JointLimits(joint_names=("j",), lower=[1.0], upper=[-1.0], velocity=[1.0],
                    acceleration=[1.0], jerk=[1.0])  # fmt: skip


def test_segment_respects_limits_and_reaches_target() -> None:  # M4
    limits = arm_limits("larm")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q0, q1 = (rng.uniform(limits.lower * 0.8, limits.upper * 0.8) for _ in range(2))
        segment = plan_segment(q0, q1, limits, DT)
        _check_limits(segment, limits)
        np.testing.assert_allclose(segment.q[-1], q1, atol=1e-8)
        np.testing.assert_allclose(segment.qd[-1], 0, atol=1e-8)
        np.testing.assert_allclose(segment.t, np.arange(len(segment.t)) * DT, atol=1e-12)
        assert 0 < segment.duration <= 7e3


def test_speed_scale_slows_down() -> None:
    limits = arm_limits("rarm")
    q0, q1 = np.zeros(7) - 0.1, np.full(7, -0.5)
    fast, slow = plan_segment(q0, q1, limits), plan_segment(q0, q1, limits, speed_scale=0.5)
    assert slow.duration == pytest.approx(2 * fast.duration, abs=2 * DT)
    with pytest.raises(PlanningError, match="speed_scale"):
        plan_segment(q0, q1, limits, speed_scale=0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nan_target_is_rejected_before_ruckig(bad: float, monkeypatch) -> None:  # M3
    monkeypatch.setattr(motion, "Ruckig", None)  # would fail loudly if reached
    q1 = np.full(7, -0.2)
    q1[3] = bad
    with pytest.raises(PlanningError, match="NaN or inf"):
        plan_segment(np.full(7, -0.2), q1, arm_limits("larm"))


def test_target_outside_limits_is_rejected() -> None:  # M1
    q1 = np.full(7, -0.2)
    q1[3] = 0.3  # elbow upper limit is 0
    with pytest.raises(PlanningError, match="LARM_JOINT2"):
        plan_segment(np.full(7, -0.2), q1, arm_limits("larm"))


def test_target_velocity_above_vmax_is_rejected() -> None:  # M3
    v1 = np.zeros(7)
    v1[1] = 5.0  # J0 limit 3.0020 rad/s
    with pytest.raises(PlanningError, match="velocity"):
        plan_segment(np.full(7, -0.2), np.full(7, -0.3), arm_limits("larm"), v1=v1)


def test_ruckig_errors_become_planning_errors() -> None:  # M3: zero limits reaching ruckig
    zero = np.zeros(1)
    with pytest.raises(PlanningError, match="ruckig"):
        motion._ruckig((zero, zero, zero), (np.ones(1), zero, zero), (zero, zero, zero), DT)


def test_too_long_duration_is_rejected() -> None:  # M4: ruckig supports <= 7e3 s
    slow = JointLimits(joint_names=("j",), lower=[-2.0], upper=[2.0], velocity=[1e-4],
                       acceleration=[1e-4], jerk=[1e-4])  # fmt: skip
    with pytest.raises(PlanningError, match="duration"):
        plan_segment([-1.5], [1.5], slow)


def test_overshoot_past_a_limit_is_rejected_via_extrema() -> None:  # M1
    limits = arm_limits("larm")
    q0 = np.full(7, -0.2)
    q0[1] = 1.45  # LARM_JOINT0, upper limit 1.53589
    v0 = np.zeros(7)
    v0[1] = 2.5  # moving toward the limit: braking needs v^2 / 2a ~ 0.5 rad
    with pytest.raises(PlanningError, match="LARM_JOINT0 would leave its limits"):
        plan_segment(q0, q0, limits, v0=v0)
    plan_segment(q0, q0 - np.array([0, 0.1, 0, 0, 0, 0, 0]), limits, v0=-v0)  # away: fine


def test_chain_keeps_velocity_and_acceleration_continuous() -> None:  # M10
    limits = arm_limits("rarm")
    q0, via, q2 = np.full(7, -0.1), np.full(7, -0.5), np.full(7, -1.0)
    via_velocity = np.full(7, -0.8)
    first = plan_segment(q0, via, limits, v1=via_velocity)
    second = plan_segment(via, q2, limits, v0=via_velocity)
    joined = chain([first, second])
    k = len(first.t) - 1
    assert np.all(np.abs(first.qd[-1] - second.qd[0]) < 1e-9)
    assert np.all(np.abs(first.qdd[-1] - second.qdd[0]) < 1e-9)
    np.testing.assert_allclose(np.diff(joined.t), DT, atol=1e-9)
    np.testing.assert_allclose(joined.qd[k], via_velocity, atol=1e-9)
    _check_limits(joined, limits)
    with pytest.raises(PlanningError, match="discontinuous qd"):
        chain([first, plan_segment(via, q2, limits)])


def test_split_groups_share_the_time_base() -> None:
    segment = plan_segment(np.full(7, -0.1), np.full(7, -0.4), arm_limits("larm"))
    groups = split_groups(segment, "larm")
    assert set(groups) == {"torso", "larm"}
    assert groups["torso"].joint_names == ("CHEST_JOINT0",) and groups["torso"].q.shape[1] == 1
    assert groups["larm"].joint_names[0] == "LARM_JOINT0" and groups["larm"].q.shape[1] == 6
    np.testing.assert_array_equal(groups["torso"].t, groups["larm"].t)
    with pytest.raises(PlanningError):
        split_groups(segment, "rarm")


@pytest.mark.parametrize("arm", ARMS)
def test_vertical_descent_stays_on_the_line(arm: str, homes) -> None:
    limits = arm_limits(arm)
    grasp = top_down_grasp_pose((0.5, 0.05, 0.94), 0.7)
    start = solve_grasp_ik(arm, grasp @ _up(0.10), homes[arm])
    goal = start.world_T_tcp @ _up(-0.10)  # note: +z of the tcp is world -z
    line = plan_cartesian_line(arm, start.q, goal, limits)
    tcp = tcp_poses(arm, line.q)
    a, b = tcp[0, :3, 3], waist_from_world(goal)[:3, 3]
    along = np.clip((tcp[:, :3, 3] - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    deviation = np.linalg.norm(tcp[:, :3, 3] - (a + along[:, None] * (b - a)), axis=1).max()
    assert deviation < 2e-3 and line.max_tcp_deviation == pytest.approx(deviation, abs=1e-9)
    np.testing.assert_allclose(tcp[-1, :3, 3], b, atol=1e-3)
    np.testing.assert_allclose(tcp[:, :3, :3], np.broadcast_to(tcp[0, :3, :3], (len(tcp), 3, 3)),
                               atol=1e-3)  # fmt: skip
    speed = np.linalg.norm(np.diff(tcp[:, :3, 3], axis=0), axis=1) / DT
    assert speed.max() <= 0.1 * (1 + 1e-3)
    assert np.all(np.abs(np.diff(line.q, axis=0)) / DT <= limits.velocity)
    assert np.all(line.qd[[0, -1]] == 0)


def test_line_velocity_excess_slows_down_or_raises() -> None:
    limits = arm_limits("larm")
    start = top_down_grasp_pose((0.5, 0.1, 1.05), 0.0)
    q = solve_grasp_ik("larm", start, arm_pose("init", "larm")).q
    fast = CartesianLimits(speed=5.0, acceleration=50.0, jerk=500.0)
    slow = JointLimits(joint_names=limits.joint_names, lower=limits.lower, upper=limits.upper,
                       velocity=limits.velocity * 0.05, acceleration=limits.acceleration,
                       jerk=limits.jerk)  # fmt: skip
    target = top_down_grasp_pose((0.5, 0.1, 0.95), 0.0)
    line = plan_cartesian_line("larm", q, target, slow, line_limits=fast)
    assert np.all(np.abs(np.diff(line.q, axis=0)) / DT <= slow.velocity)


def _tcp_speed(arm: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N-1,) TCP speed [m/s] between samples, (N-1,) distance [m] travelled by then."""
    p = tcp_poses(arm, q)[:, :3, 3]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return step / DT, np.cumsum(step)


@pytest.mark.parametrize("at", ["end", "start"])
def test_gentle_zone_is_slow_near_the_grasp_and_fast_elsewhere(at: str, homes) -> None:
    """A 0.17 m line at 0.3 m/s with a 5 cm zone at 0.1 m/s: one rest-to-rest motion, never
    above 0.1 m/s inside the zone, well above it outside, shorter than all at 0.1 m/s."""
    limits = arm_limits("larm")
    low = solve_grasp_ik("larm", top_down_grasp_pose((0.5, 0.05, 0.95), 0.3), homes["larm"])
    high = solve_grasp_ik("larm", low.world_T_tcp @ _up(0.17), low.q)
    start, goal = (high, low) if at == "end" else (low, high)
    fast = CartesianLimits(speed=0.3, acceleration=1.0, jerk=10.0)
    zone = GentleZone(length=0.05, speed=0.1, at=at, acceleration=0.5)  # type: ignore[arg-type]
    line = plan_cartesian_line("larm", start.q, goal.world_T_tcp, limits, line_limits=fast,
                               gentle=zone)
    speed, travelled = _tcp_speed("larm", line.q)
    in_zone = travelled > 0.17 - 0.05 + 1e-4 if at == "end" else travelled < 0.05 - 1e-4
    assert speed[in_zone].max() <= 0.1 * (1 + 1e-3)
    assert speed[~in_zone].max() > 0.2
    assert np.all(line.qd[[0, -1]] == 0) and line.max_tcp_deviation < 2e-3
    assert np.all(np.abs(np.diff(line.q, axis=0)) / DT <= limits.velocity * SLACK)
    np.testing.assert_allclose(tcp_poses("larm", line.q[-1])[0, :3, 3],
                               waist_from_world(goal.world_T_tcp)[:3, 3], atol=1e-3)
    slow = plan_cartesian_line("larm", start.q, goal.world_T_tcp, limits)  # 0.1 m/s throughout
    assert line.duration < 0.8 * slow.duration
    # a line hardly longer than the zone is gentle all along
    short = plan_cartesian_line("larm", low.q, low.world_T_tcp @ _up(0.055), limits,
                                line_limits=fast, gentle=GentleZone(length=0.05, speed=0.1,
                                                                    at="start"))
    assert _tcp_speed("larm", short.q)[0].max() <= 0.1 * (1 + 1e-3)
    with pytest.raises(ValueError, match="GentleZone"):
        GentleZone(length=0.0, speed=0.1, at="end")


def test_line_speeds_per_phase_and_bad_values(homes) -> None:
    """The pick's descent is fast above the zone and 0.1 m/s in it; the raise is fast."""
    lines = LineSpeeds()
    assert lines.limits("descend").speed == 0.30 and lines.limits("lift").acceleration == 0.5
    grasp, drop = _pick_targets("larm")
    plan = plan_pick("larm", homes["larm"], grasp, drop, arm_limits("larm"), 0.17,
                     transfer_height=grasp[2, 3] + 0.25, lines=lines)
    speed, travelled = _tcp_speed("larm", plan.phases["descend"].q)
    assert speed[travelled > 0.17 - lines.gentle_zone + 1e-4].max() <= 0.1 * (1 + 1e-3)
    lift_speed, lifted = _tcp_speed("larm", plan.phases["lift"].q)
    assert lift_speed[lifted < lines.gentle_zone - 1e-4].max() <= 0.1 * (1 + 1e-3)
    assert _tcp_speed("larm", plan.phases["raise"].q)[0].max() > 0.1
    with pytest.raises(ValueError, match="LineSpeeds.lift"):
        LineSpeeds(lift=0.0)


def _up(height: float) -> np.ndarray:
    """Translation along the tcp z axis by -height (= world up for a top-down grasp)."""
    pose = np.eye(4)
    pose[2, 3] = -height
    return pose


def _pick_targets(arm: str) -> tuple[np.ndarray, np.ndarray]:
    grasp = top_down_grasp_pose((0.55, 0.06, 0.94), 0.4)
    drop = top_down_grasp_pose((0.45, SIDE[arm] * 0.40, 1.15), math.pi / 2)
    return grasp, drop


@pytest.mark.parametrize("arm", ARMS)
def test_both_arms_plan_a_full_pick_with_the_same_code(arm: str, homes) -> None:
    limits = arm_limits(arm)
    grasp, drop = _pick_targets(arm)
    lift_top_z = grasp[2, 3] + 0.15
    plan = plan_pick(arm, homes[arm], grasp, drop, limits, transfer_height=lift_top_z + 0.05)
    assert tuple(plan.phases) == PICK_PHASES  # with a raise phase up to the transfer height
    no_raise = plan_pick(arm, homes[arm], grasp, drop, limits)
    assert tuple(no_raise.phases) == tuple(p for p in PICK_PHASES if p != "raise")
    for phase in PICK_PHASES:
        segment = plan.phases[phase]
        if phase in ("approach", "transfer", "retreat"):  # ruckig phases: v, a, j limits
            _check_limits(segment, limits)
        assert np.all(np.abs(np.diff(segment.q, axis=0)) / DT <= limits.velocity * SLACK)
        groups = plan.trajectories(phase)
        assert set(groups) == {"torso", arm}
        np.testing.assert_array_equal(groups[arm].q, segment.q[:, 1:])
    full = chain(list(plan.phases.values()))  # also asserts continuity at every junction
    assert full.duration == pytest.approx(plan.duration)
    np.testing.assert_allclose(full.q[0], homes[arm], atol=1e-12)
    np.testing.assert_allclose(full.q[-1], homes[arm], atol=1e-8)
    for phase in ("descend", "lift", "raise"):
        assert plan.phases[phase].max_tcp_deviation < 2e-3
    at_grasp = tcp_poses(arm, plan.phases["descend"].q[-1])[0]
    np.testing.assert_allclose(at_grasp[:3, 3], waist_from_world(grasp)[:3, 3], atol=1e-3)
    at_lift = tcp_poses(arm, plan.phases["lift"].q[-1])[0]
    assert at_lift[2, 3] - at_grasp[2, 3] == pytest.approx(0.15, abs=1e-3)
    at_drop = tcp_poses(arm, plan.phases["transfer"].q[-1])[0]
    np.testing.assert_allclose(at_drop[:3, 3], waist_from_world(drop)[:3, 3], atol=1e-3)
    assert set(plan.ik) == {"grasp", "pregrasp", "drop"}


@pytest.mark.parametrize("scale", [0.1, 0.25])
def test_every_phase_honours_the_speed_scale(scale: float, homes) -> None:
    """Issue 23.1: the straight lines (descend, lift, raise) are slowed by the scale too."""
    limits = arm_limits("larm")
    grasp, drop = _pick_targets("larm")
    plan = plan_pick("larm", homes["larm"], grasp, drop, limits, speed_scale=scale,
                     transfer_height=grasp[2, 3] + 0.20)
    fast = plan_pick("larm", homes["larm"], grasp, drop, limits,
                     transfer_height=grasp[2, 3] + 0.20)
    for phase, segment in plan.phases.items():
        peak = np.abs(np.diff(segment.q, axis=0)) / DT
        assert np.all(peak <= limits.velocity * scale * SLACK), phase
        assert segment.duration > fast.phases[phase].duration, phase
    with pytest.raises(PlanningError, match="speed_scale"):
        plan_cartesian_line("larm", homes["larm"], grasp, limits, speed_scale=0.0)


def test_pick_with_unreachable_grasp_raises(homes) -> None:
    grasp = top_down_grasp_pose((2.0, 0.0, 0.95), 0.0)
    drop = top_down_grasp_pose((0.45, 0.40, 1.15), 0.0)
    with pytest.raises(UnreachableError):
        plan_pick("larm", homes["larm"], grasp, drop, arm_limits("larm"))


def test_planning_needs_no_network_and_no_waypoints(monkeypatch, homes) -> None:  # M9
    def no_socket(*args, **kwargs):
        raise AssertionError("planning opened a socket")

    monkeypatch.setattr(socket, "socket", no_socket)
    monkeypatch.setattr(socket, "create_connection", no_socket)
    constructed = []

    def guarded_ruckig(*args):
        assert len(args) <= 2, f"Ruckig built with waypoints: {args}"
        constructed.append(args)
        return ruckig.Ruckig(*args)

    class GuardedInput(ruckig.InputParameter):
        def __setattr__(self, name, value):
            assert name != "intermediate_positions", "intermediate_positions go to the cloud"
            super().__setattr__(name, value)

    monkeypatch.setattr(motion, "Ruckig", guarded_ruckig)
    monkeypatch.setattr(motion, "InputParameter", GuardedInput)
    for arm in ARMS:
        grasp, drop = _pick_targets(arm)
        plan_pick(arm, homes[arm], grasp, drop, arm_limits(arm))
    assert constructed


def test_pick_with_torso_held_still(homes) -> None:
    grasp = top_down_grasp_pose((0.45, 0.15, 0.95), -0.3)
    drop = top_down_grasp_pose((0.45, 0.40, 1.15), math.pi / 2)
    plan = plan_pick("larm", homes["larm"], grasp, drop, arm_limits("larm"), use_torso=False)
    for segment in plan.phases.values():
        np.testing.assert_allclose(segment.q[:, 0], homes["larm"][0], atol=1e-12)


def test_only_motion_imports_ruckig() -> None:
    package = pathlib.Path(motion.__file__).parents[1]  # all of planner/
    importers = set()
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            if any(name.split(".")[0] == "ruckig" for name in names):
                importers.add(path.relative_to(package).as_posix())
    assert importers == {"motion/trajectory.py"}


def test_pick_keeps_the_torso_in_the_ik_range(homes) -> None:
    grasp, drop = _pick_targets("rarm")  # needs ~0.72 rad of torso with the default range
    config = IKConfig(torso_range=(-0.2, 0.5))
    plan = plan_pick("rarm", homes["rarm"], grasp, drop, arm_limits("rarm"), ik_config=config)
    for segment in plan.phases.values():
        assert np.all((segment.q[:, 0] >= -0.2) & (segment.q[:, 0] <= 0.5))
    assert plan.ik["grasp"].q[0] == pytest.approx(0.5, abs=1e-2)  # pinned at the range edge
