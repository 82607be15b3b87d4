"""Inverse kinematics of the NEXTAGE arm chains (torso + 6 arm joints) for parallel-jaw grasps.

The planner must stay pure (numpy in, numpy out; no MuJoCo), so we cannot use mink, which solves
IK on a MuJoCo model. This module is a small, deterministic damped-least-squares solver on the
analytic Jacobian of ``planner.motion.kinematics``:

* Levenberg-Marquardt step with error-dependent damping (Sugihara 2011, ``planner.motion.ik_lm``):
  ``dq = (J^T W J + diag(E + damping + joint_damping))^-1 J^T W e``, ``E = e^T W e / 2``.
* Joint limits: every iterate is clamped to the limits shrunk by ``limit_margin``; joints
  pinned at a limit and pushed outward are frozen for that step and the step is re-solved.
  The torso's limits are ``IKConfig.torso_range`` (the chest never turns beyond it).
* Deterministic restarts: the seed first, then the ``init`` pose, then fixed pseudo-random seeds
  (``planner.motion.ik_seeds``).
* A parallel-jaw grasp is symmetric under a 180 deg turn about the approach axis, so the target
  and its flipped twin are both solved; the solution closer to the seed with more joint-limit
  margin wins.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from planner.errors import UnreachableError
from planner.gripper import GRIPPER
from planner.motion.ik_lm import LMProblem, lm_problem, lm_step, residual, solver_bounds
from planner.motion.ik_seeds import check_reach, restart_seeds, selection_cost
from planner.motion.kinematics import WORLD_T_WAIST, waist_from_world
from planner.nextage import JOINT_BY_NAME, TCP_OFFSET, ArmName, arm_pose
from planner.types import JointVector, Transform

logger = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

_STALL_ITERATIONS = 8  # stop when the error has not dropped by 2 % for this long
_FLIP_ABOUT_TCP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])  # 180 deg about the approach axis


@dataclass(frozen=True, slots=True, kw_only=True)
class IKConfig:
    """Settings of the grasp IK solver.

    Attributes:
        position_tolerance: accepted TCP position error [m].
        rotation_tolerance: accepted TCP orientation error [rad].
        converged_position: position error at which iterating stops [m].
        converged_rotation: orientation error at which iterating stops [rad].
        path_tolerance: accepted error per sample of ``planner.motion.cartesian.track_path``
            [m], [rad].
        max_iterations: iterations per seed.
        random_restarts: number of fixed pseudo-random seeds after the seed and ``init`` pose.
        restart_seed: seed of the generator that draws the restart configurations.
        damping: constant LM damping [m^2].
        torso_damping: extra damping on CHEST_JOINT0 so the arm joints do most of the work [m^2].
        rotation_length: length that converts orientation error to position error [m/rad].
        limit_margin: distance kept from every joint limit [rad].
        max_step: largest joint step per iteration (inf-norm) [rad].
        margin_comfort: joint-limit margin below which a solution is penalised [rad].
        allow_flip: also try the target turned by 180 deg about the approach axis.
        torso_range: (lower, upper) CHEST_JOINT0 range IK may use [rad], inside the joint
            limits; it replaces them as the torso's limits (solver and restart seeds). Without
            it, targets near the edge of reach turned the chest by 80-110 deg, swinging the
            other arm and the head.
    """

    position_tolerance: float = 1e-3
    rotation_tolerance: float = math.radians(1.0)
    converged_position: float = 1e-5
    converged_rotation: float = 1e-4
    path_tolerance: float = 1e-4
    max_iterations: int = 60
    random_restarts: int = 6
    restart_seed: int = 0
    damping: float = 1e-5
    torso_damping: float = 1e-3
    rotation_length: float = 0.1
    limit_margin: float = 1e-3
    max_step: float = 0.4
    margin_comfort: float = 0.1
    allow_flip: bool = True
    torso_range: tuple[float, float] = (-1.0, 1.0)

    def __post_init__(self) -> None:
        positive = ("position_tolerance", "rotation_tolerance", "converged_position",
                    "converged_rotation", "path_tolerance",
                    "rotation_length", "max_step", "margin_comfort")  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"IKConfig.{name} must be finite and > 0, got {value}")
        if self.max_iterations < 1 or self.random_restarts < 0:
            raise ValueError("IKConfig.max_iterations must be >= 1 and random_restarts >= 0")
        if self.damping < 0 or self.torso_damping < 0 or self.limit_margin < 0:
            raise ValueError("IKConfig damping terms and limit_margin must be >= 0")
        lower, upper = (float(v) for v in self.torso_range)  # a tuple, so the config hashes
        chest = JOINT_BY_NAME["CHEST_JOINT0"]
        if not chest.lower <= lower < upper <= chest.upper:
            raise ValueError(
                f"IKConfig.torso_range must satisfy {chest.lower} <= lower < upper <= "
                f"{chest.upper} (CHEST_JOINT0 limits) [rad], got {self.torso_range}"
            )
        object.__setattr__(self, "torso_range", (lower, upper))


@dataclass(frozen=True, slots=True, kw_only=True)
class IKSolution:
    """Result of an IK solve.

    Attributes:
        q: (7,) joint positions [torso, J0..J5] [rad].
        position_error: TCP position error [m].
        rotation_error: TCP orientation error [rad].
        iterations: solver iterations summed over all seeds and both yaws tried.
        flipped: True if the target was turned by 180 deg about the approach axis.
        world_T_tcp: (4, 4) the target that was solved (after any flip) [m].
    """

    q: JointVector
    position_error: float
    rotation_error: float
    iterations: int
    flipped: bool
    world_T_tcp: Transform


def top_down_grasp_pose(position: npt.ArrayLike, yaw: float) -> Transform:
    """World TCP pose of a top-down grasp.

    Args:
        position: (3,) TCP position in the world [m].
        yaw: angle of the closing direction (tcp x) from world x about world z [rad].

    Returns:
        (4, 4) world_T_tcp with tcp z = world -z.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    pose[:3, 3] = np.asarray(position, dtype=np.float64)
    return pose


def leaned_grasp_pose(world_T_grasp: Transform, angle: float) -> Transform:
    """A grasp pose turned by ``angle`` about its closing direction (tcp x), raised so that no
    fingertip corner goes lower than the fingertips did before the turn.

    Both fingers stay at one height (they lie along tcp x), so a wire lying flat between them
    is closed on as before; the hand leans, which brings a grasp past the top-down reach
    (further from the shoulder) in range, or takes the hand's body off a wall beside the part.

    Args:
        world_T_grasp: (4, 4) TCP grasp pose in the world [m] (``top_down_grasp_pose``).
        angle: lean about tcp x [rad], either sign; 0 returns a copy.

    Returns:
        (4, 4) the leaned TCP pose, its position raised by the finger's half length across the
        closing direction x |sin(angle)| [m].
    """
    c, s = math.cos(angle), math.sin(angle)
    turn = np.eye(4)
    turn[1:3, 1:3] = [[c, -s], [s, c]]
    pose = np.asarray(world_T_grasp, dtype=np.float64) @ turn
    pose[2, 3] += GRIPPER.finger_half[1] * abs(s)
    return pose


@functools.cache
def _problem(arm: ArmName, use_torso: bool, config: IKConfig) -> LMProblem:
    """The cached LM constants of one (arm, use_torso, config)."""
    return lm_problem(
        arm, use_torso, torso_range=config.torso_range, limit_margin=config.limit_margin,
        damping=config.damping, torso_damping=config.torso_damping,
        rotation_length=config.rotation_length, max_step=config.max_step,
    )  # fmt: skip


def ik_step(
    arm: ArmName,
    waist_T_tcp: Transform,
    q: FloatArray,
    *,
    use_torso: bool = True,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> tuple[FloatArray, float]:
    """One damped least-squares step from q (for path tracking from a close seed).

    Args:
        arm: "larm" or "rarm".
        waist_T_tcp: (4, 4) target TCP pose in the WAIST frame [m].
        q: (7,) configuration to step from [rad], inside the solver bounds.
        use_torso: if False, CHEST_JOINT0 is not moved.
        config: solver settings.
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        The next iterate (7,) [rad], clamped to the bounds, and the error at q,
        ``|e_p|^2 + rotation_length^2 |e_r|^2`` [m^2].
    """
    problem = _problem(arm, use_torso, config)
    error, pos_sq, rot_sq, jac = residual(arm, q, waist_T_tcp, tcp_offset)
    return lm_step(problem, q, jac, error), pos_sq + problem.length_sq * rot_sq


def solve_ik_local(
    arm: ArmName,
    waist_T_tcp: Transform,
    q_start: FloatArray,
    *,
    use_torso: bool = True,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> tuple[FloatArray, float, float, int]:
    """Damped least squares from one start configuration, no restarts, no flip.

    Args:
        arm: "larm" or "rarm".
        waist_T_tcp: (4, 4) target TCP pose in the WAIST frame [m].
        q_start: (7,) start configuration [rad]; clamped to the bounds (torso range).
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        config: solver settings.
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        q (7,) with the lowest error seen [rad], its position error [m], rotation error [rad],
        and the iterations used.
    """
    problem = _problem(arm, use_torso, config)
    q = np.minimum(np.maximum(np.asarray(q_start, dtype=np.float64), problem.lower), problem.upper)
    q[0] = q[0] if use_torso else q_start[0]
    pos_tol_sq, rot_tol_sq = config.converged_position**2, config.converged_rotation**2
    iterations = last_improvement = 0
    best_cost, best = math.inf, (q, math.inf, math.inf)
    while True:
        error, pos_sq, rot_sq, jac = residual(arm, q, waist_T_tcp, tcp_offset)
        cost = pos_sq + problem.length_sq * rot_sq
        if cost < best_cost:
            if cost < 0.98 * best_cost:
                last_improvement = iterations
            best_cost, best = cost, (q, math.sqrt(pos_sq), math.sqrt(rot_sq))
        if (pos_sq < pos_tol_sq and rot_sq < rot_tol_sq) or iterations >= config.max_iterations:
            break
        if iterations - last_improvement > _STALL_ITERATIONS:
            break
        iterations += 1
        q = lm_step(problem, q, jac, error)
    q, pos_err, rot_err = best
    return q, pos_err, rot_err, iterations


def solve_grasp_ik(
    arm: ArmName,
    world_T_tcp_target: Transform,
    q_seed: npt.ArrayLike,
    use_torso: bool = True,
    *,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> IKSolution:
    """IK for a TCP pose, e.g. a top-down parallel-jaw grasp (see ``top_down_grasp_pose``).

    Args:
        arm: "larm" or "rarm".
        world_T_tcp_target: (4, 4) target TCP pose in the world frame [m].
        q_seed: (7,) seed [torso, J0..J5] [rad]; also the reference for choosing the yaw.
        use_torso: if False, CHEST_JOINT0 is held at ``q_seed[0]`` (which must be within the
            joint limits, not necessarily ``config.torso_range``); if True it moves within
            ``config.torso_range``.
        config: solver settings.
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        The accepted solution (position error < ``position_tolerance``, rotation error <
        ``rotation_tolerance``, all joints within limits, a free torso within the torso range).

    Raises:
        UnreachableError: no solution within the joint limits; the message says why.
        ValueError: malformed inputs (shapes, NaN).
    """
    target = np.asarray(world_T_tcp_target, dtype=np.float64)
    q_seed = np.asarray(q_seed, dtype=np.float64).copy()
    if target.shape != (4, 4) or q_seed.shape != (7,):
        raise ValueError(f"need a (4, 4) target, (7,) seed; got {target.shape}, {q_seed.shape}")
    if not (np.all(np.isfinite(target)) and np.all(np.isfinite(q_seed))):
        raise ValueError("IK target or seed contains NaN or inf")
    chest = JOINT_BY_NAME["CHEST_JOINT0"]
    if not use_torso and not chest.lower <= q_seed[0] <= chest.upper:
        raise ValueError(f"held torso angle {q_seed[0]:.4f} is outside its joint limits")
    offset = TCP_OFFSET[arm] if tcp_offset is None else float(tcp_offset)
    waist_target = waist_from_world(target)
    check_reach(arm, waist_target[:3, 3], q_seed[0], use_torso, offset, target)
    problem = _problem(arm, use_torso, config)
    seeds = restart_seeds(q_seed, arm_pose("init", arm), problem.lower, problem.upper,
                          count=config.random_restarts, rng_seed=config.restart_seed)  # fmt: skip
    margin_lower, margin_upper = solver_bounds(arm, use_torso, config.torso_range, 0.0)

    yaws = (False, True) if config.allow_flip else (False,)
    total_iterations = 0
    best_miss = (math.inf, math.inf, math.inf)  # (score, position error, rotation error)
    for restart, seed in enumerate(seeds):
        found: list[tuple[float, IKSolution]] = []
        for flipped in yaws:
            goal = waist_target @ _FLIP_ABOUT_TCP_Z if flipped else waist_target
            q, pos_err, rot_err, its = solve_ik_local(
                arm, goal, seed, use_torso=use_torso, config=config, tcp_offset=offset
            )
            total_iterations += its
            if pos_err < config.position_tolerance and rot_err < config.rotation_tolerance:
                solution = IKSolution(
                    q=q, position_error=pos_err, rotation_error=rot_err, iterations=0,
                    flipped=flipped, world_T_tcp=WORLD_T_WAIST @ goal,
                )  # fmt: skip
                cost = selection_cost(q, q_seed, margin_lower, margin_upper, config.margin_comfort)
                found.append((cost, solution))
            elif pos_err + config.rotation_length * rot_err < best_miss[0]:
                best_miss = (pos_err + config.rotation_length * rot_err, pos_err, rot_err)
        if found:
            if restart:
                logger.debug("%s IK needed %d restarts", arm, restart)
            best = min(found, key=lambda item: item[0])[1]
            return replace(best, iterations=total_iterations)
    logger.debug("%s IK failed at world %s", arm, target[:3, 3])
    lower, upper = config.torso_range
    torso = f"torso in [{lower:.2f}, {upper:.2f}] rad" if use_torso else "torso fixed"
    raise UnreachableError(
        f"no IK solution for {arm} at world {np.round(target[:3, 3], 4).tolist()} within joint "
        f"limits ({torso}): best error {best_miss[1] * 1e3:.1f} mm, "
        f"{math.degrees(best_miss[2]):.2f} deg after {total_iterations} iterations "
        f"(tolerance {config.position_tolerance * 1e3:.1f} mm, "
        f"{math.degrees(config.rotation_tolerance):.1f} deg)"
    )
