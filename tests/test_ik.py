"""Grasp IK: round trips over the bin, limits, the yaw flip, unreachable targets, speed."""

import logging
import math
import time

import numpy as np
import pytest

from planner.errors import UnreachableError
from planner.motion.ik import IKConfig, solve_grasp_ik, top_down_grasp_pose
from planner.motion.kinematics import tcp_pose, world_from_waist
from planner.nextage import arm_chain, arm_pose

logger = logging.getLogger(__name__)

# Bin inner floor in the world (docs/cell.md §5.1) and grasp heights.
BIN_X, BIN_Y, GRASP_Z = (0.3325, 0.7275), (-0.179, 0.299), (0.92, 1.0)
ARMS = ["larm", "rarm"]
TORSO_RANGE = IKConfig().torso_range
CHEST = arm_chain("larm")[0]
# Measured with 200 samples per arm (seed 0), TCP 0.158 m on both arms: with the torso in the
# default torso_range of +-1 rad larm 83 %, rarm 77 % (90 % and 90.5 % when the chest could turn
# through its full +-163 deg: every target lost needed 59-105 deg); without the torso 46.5 % and
# 36.5 %. The band x > ~0.69 m is out of reach; without the torso each arm reaches mostly its
# own half.
MIN_RATE = {True: 0.72, False: 0.33}


def _limits(arm: str) -> tuple[np.ndarray, np.ndarray]:
    chain = arm_chain(arm)
    return np.array([j.lower for j in chain]), np.array([j.upper for j in chain])


def _pose_error(arm: str, q: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    reached = world_from_waist(tcp_pose(arm, q[0], q[1:]))
    pos = float(np.linalg.norm(reached[:3, 3] - target[:3, 3]))
    cos = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2
    return pos, math.acos(min(1.0, max(-1.0, cos)))


def _random_bin_grasps(rng: np.random.Generator, count: int) -> list[np.ndarray]:
    return [
        top_down_grasp_pose(
            (rng.uniform(*BIN_X), rng.uniform(*BIN_Y), rng.uniform(*GRASP_Z)),
            rng.uniform(-math.pi, math.pi),
        )
        for _ in range(count)
    ]


@pytest.mark.parametrize("use_torso", [True, False])
@pytest.mark.parametrize("arm", ARMS)
def test_round_trip_over_the_bin(arm: str, use_torso: bool, record_property) -> None:
    rng = np.random.default_rng(0)
    lower, upper = _limits(arm)
    seed = arm_pose("init", arm)
    solved = 0
    targets = _random_bin_grasps(rng, 200)
    for target in targets:
        try:
            sol = solve_grasp_ik(arm, target, seed, use_torso)
        except UnreachableError:
            continue
        solved += 1
        assert np.all(sol.q >= lower) and np.all(sol.q <= upper)
        if use_torso:
            assert TORSO_RANGE[0] <= sol.q[0] <= TORSO_RANGE[1]
        else:
            assert sol.q[0] == seed[0]
        pos, rot = _pose_error(arm, sol.q, sol.world_T_tcp)
        assert pos < 1e-3 and rot < math.radians(1.0)
        assert sol.position_error == pytest.approx(pos, abs=1e-9)
        # The solved target is the requested one, or it turned by pi about the approach axis.
        flip = np.diag([-1.0, -1.0, 1.0, 1.0]) if sol.flipped else np.eye(4)
        np.testing.assert_allclose(sol.world_T_tcp, target @ flip, atol=1e-12)
    rate = solved / len(targets)
    record_property("ik_success_rate", rate)
    logger.warning("IK success over the bin: %s torso=%s %.1f %%", arm, use_torso, 100 * rate)
    assert rate >= MIN_RATE[use_torso], f"{arm} torso={use_torso}: success rate {rate:.2f}"


@pytest.mark.parametrize("arm", ARMS)
def test_bin_centre_is_reachable_at_all_heights_and_yaws(arm: str) -> None:
    for z in (0.92, 0.96, 1.0):
        for yaw in np.linspace(-math.pi, math.pi, 8, endpoint=False):
            target = top_down_grasp_pose((0.53, 0.06, z), yaw)
            sol = solve_grasp_ik(arm, target, arm_pose("init", arm))
            assert sol.position_error < 1e-3


@pytest.mark.parametrize("arm", ARMS)
def test_far_target_raises_with_reason(arm: str) -> None:
    target = top_down_grasp_pose((2.0, 0.0, 1.0), 0.0)
    with pytest.raises(UnreachableError, match="maximum reach"):
        solve_grasp_ik(arm, target, arm_pose("init", arm))


def test_out_of_workspace_within_reach_bound_raises() -> None:
    # Opposite bin side with the torso held still: inside the crude reach bound, no solution.
    target = top_down_grasp_pose((0.55, -0.10, 0.92), 0.0)
    with pytest.raises(UnreachableError, match="no IK solution"):
        solve_grasp_ik("larm", target, arm_pose("init", "larm"), use_torso=False)


@pytest.mark.parametrize("arm", ARMS)
def test_yaw_and_yaw_plus_pi_give_the_same_grasp(arm: str) -> None:
    seed = arm_pose("init", arm)
    first = solve_grasp_ik(arm, top_down_grasp_pose((0.5, 0.05, 0.95), 0.3), seed)
    second = solve_grasp_ik(arm, top_down_grasp_pose((0.5, 0.05, 0.95), 0.3 + math.pi), seed)
    np.testing.assert_allclose(first.q, second.q, atol=1e-6)
    assert first.flipped != second.flipped


def test_flip_prefers_the_solution_near_the_seed() -> None:
    seed = arm_pose("init", "larm")
    no_flip = IKConfig(allow_flip=False)
    target = top_down_grasp_pose((0.45, 0.15, 0.95), 0.0)
    both = solve_grasp_ik("larm", target, seed)
    for flipped_target in (target, target @ np.diag([-1.0, -1.0, 1.0, 1.0])):
        try:
            single = solve_grasp_ik("larm", flipped_target, seed, config=no_flip)
        except UnreachableError:
            continue
        assert np.linalg.norm(both.q - seed) <= np.linalg.norm(single.q - seed) + 0.5


def test_deterministic() -> None:
    target = top_down_grasp_pose((0.6, 0.0, 0.93), 1.0)  # y = 0.2 needs > 1 rad of torso
    runs = [solve_grasp_ik("rarm", target, arm_pose("init", "rarm")).q for _ in range(2)]
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bad_input() -> None:
    target = top_down_grasp_pose((0.5, 0.0, 0.95), 0.0)
    target[0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        solve_grasp_ik("larm", target, arm_pose("init", "larm"))
    with pytest.raises(ValueError, match="shape|need"):
        solve_grasp_ik("larm", np.eye(4), np.zeros(6))


def test_solve_time_median_under_5_ms() -> None:
    """CPU time of this thread, not wall time: a busy machine's waits for a core are not the
    solver's cost (issue 23.16)."""
    rng = np.random.default_rng(1)
    positions = np.column_stack([rng.uniform(0.4, 0.6, 30), rng.uniform(-0.1, 0.2, 30),
                                 np.full(30, 0.95)])  # fmt: skip
    yaws = rng.uniform(-3, 3, 30)
    targets = [top_down_grasp_pose(p, yaw) for p, yaw in zip(positions, yaws, strict=True)]
    seed = arm_pose("init", "larm")
    durations = []
    for target in targets:
        start = time.thread_time()
        solve_grasp_ik("larm", target, seed)
        durations.append(time.thread_time() - start)
    assert float(np.median(durations)) < 5e-3


def test_default_torso_range() -> None:
    assert IKConfig().torso_range == (-1.0, 1.0)


@pytest.mark.parametrize(
    "torso_range", [(0.5, 0.5), (1.0, -1.0), (-3.0, 1.0), (-1.0, 3.0), (math.nan, 1.0)]
)
def test_torso_range_is_validated(torso_range: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match="torso_range"):
        IKConfig(torso_range=torso_range)
    IKConfig(torso_range=(CHEST.lower, CHEST.upper))  # the full chest range is allowed


@pytest.mark.parametrize("arm", ARMS)
def test_torso_never_turns_beyond_its_range(arm: str) -> None:
    # Far, opposite-side targets: with the full chest range the IK turns it by 60-105 deg.
    full = IKConfig(torso_range=(CHEST.lower, CHEST.upper))
    narrow = IKConfig(torso_range=(-0.3, 0.2))
    seed = arm_pose("init", arm)
    side = 1.0 if arm == "larm" else -1.0
    turned = 0
    for x in (0.45, 0.55, 0.65):
        for y in (-0.15, 0.0, 0.15, 0.25):
            target = top_down_grasp_pose((x, -side * y, 0.94), 0.5)
            try:
                turned += abs(solve_grasp_ik(arm, target, seed, config=full).q[0]) > 1.0
            except UnreachableError:
                pass
            for config in (IKConfig(), narrow):
                lower, upper = config.torso_range
                for torso in (0.0, -1.5, 1.5):  # seeds inside and outside the range
                    try:
                        sol = solve_grasp_ik(arm, target, np.r_[torso, seed[1:]], config=config)
                    except UnreachableError:
                        continue
                    assert lower <= sol.q[0] <= upper
                    assert _pose_error(arm, sol.q, sol.world_T_tcp)[0] < 1e-3
    assert turned > 0, "no target needed the chest beyond 1 rad: the test lost its point"


def test_held_torso_may_lie_outside_the_range() -> None:
    # use_torso=False holds the torso where it is; the range only bounds a free torso.
    seed = arm_pose("init", "larm")
    config = IKConfig(torso_range=(0.2, 0.5))
    target = top_down_grasp_pose((0.45, 0.15, 0.95), 0.0)
    sol = solve_grasp_ik("larm", target, seed, use_torso=False, config=config)
    assert sol.q[0] == seed[0] == 0.0
    free = solve_grasp_ik("larm", target, seed, config=config)
    assert 0.2 <= free.q[0] <= 0.5


@pytest.mark.parametrize("angle", [0.0, 0.26, -0.52])
def test_a_leaned_grasp_keeps_both_fingertips_at_one_height_and_none_lower(angle):
    """Leaning turns the hand about its closing direction (tcp x): the fingers, which lie
    along x, stay at one height, and no fingertip corner goes below the top-down fingertips."""
    from planner.gripper import GRIPPER
    from planner.motion.ik import leaned_grasp_pose

    grasp = top_down_grasp_pose((0.5, 0.4, 0.913), 0.7)
    leaned = leaned_grasp_pose(grasp, angle)
    rot = leaned[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[:, 0], grasp[:3, 0])  # the closing direction is kept
    assert np.isclose(np.degrees(np.arccos(-rot[2, 2])), abs(math.degrees(angle)))
    half_open, half_len = GRIPPER.half_opening, GRIPPER.finger_half[1]
    corners = [leaned @ [sx * half_open, sy * half_len, 0.0, 1.0]
               for sx in (-1, 1) for sy in (-1, 1)]
    lowest = min(c[2] for c in corners)
    assert lowest >= grasp[2, 3] - 1e-12
    assert np.isclose(lowest, grasp[2, 3])  # raised just enough, not more
    left = min(c[2] for c in corners[:2])
    right = min(c[2] for c in corners[2:])
    assert np.isclose(left, right)  # both fingers at one height
