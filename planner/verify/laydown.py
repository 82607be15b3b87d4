"""Where and how the hand lays a lifted part down on the staging spot, from what the wrist felt.

A part lifted flat from the bin is held by one wire and stays flat in the hand, its body on
one side of the fingers: an S-hook's centre of mass lies about 3.4 cm from the TCP, and the
hook reaches 5-6 cm beyond it. Laid down at one fixed yaw, that side of the part pointed at
the bin's outer wall, beside which the staging spot lies: in 60 of 60 isolated lay-downs the
S-hook came to rest partly on the 4 cm strip of table that the wall hides from the bin
camera (``benchmarks/laydown_study.py``), where the camera neither counts it nor lets a
grasp avoid it, and in the soaks the spot then could not be cleared (an operator stop).

The part's length lies across the fingers (TCP y), so the hand is turned with its closing
direction across the wall: the part then lies along it. Of the two such yaws, the wrist sensor
tells which one turns the part's body away from the wall. Weighed at the top of the lift
against the open hand's tare at the same pose, the load's force ``dF`` and torque ``dT`` about
the sensor give the lever arm of its weight, ``r = dF x dT / |dF|^2`` (the part of the centre
of mass's offset across the weight's line); the hand's closing direction is pointed so that
``r`` points away from the wall.

Turning the hand so that ``r`` itself lay along the wall, with the centre of mass over the
place point, was tried first and dropped: an S-hook's length is 35-45 deg off its lever arm
(the hook is held, the centre of mass is between the hooks), and the long turn in the transfer
swung parts round in the fingers, so 12 of 60 came to rest standing against the wall
(``benchmarks/laydown_study.py``).

The sensor's axes are taken to be the TCP's (the twin's gripper mounts it so; on a real cell
the hand's F/T sensor must be mounted square to the hand, or its readings turned first).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from planner.verify.config import VerifyConfig

MIN_OFFSET = 0.005  # m; a smaller lever arm across the wall gives no side
MIN_FORCE = 0.05  # N; a lighter load's torque is noise


def load_lever_arm(tare_force: npt.ArrayLike, tare_torque: npt.ArrayLike,
                   force: npt.ArrayLike, torque: npt.ArrayLike) -> npt.NDArray[np.float64] | None:
    """The lifted load's centre-of-mass offset across its weight, in the sensor frame.

    Args:
        tare_force, tare_torque: (3,) the open, empty hand's reading [N], [Nm].
        force, torque: (3,) the loaded hand's reading at the same pose [N], [Nm].

    Returns:
        (3,) lever arm [m] (perpendicular to the load's force), or None when the load is
        lighter than ``MIN_FORCE`` or a reading is not finite.
    """
    f0, t0, f1, t1 = (np.asarray(v, dtype=np.float64) for v in
                      (tare_force, tare_torque, force, torque))
    if any(v.shape != (3,) or not np.isfinite(v).all() for v in (f0, t0, f1, t1)):
        return None
    df, dt = f1 - f0, t1 - t0
    f2 = float(df @ df)
    if f2 < MIN_FORCE ** 2:
        return None
    return np.cross(df, dt) / f2


def away_from_wall(cfg: VerifyConfig) -> tuple[float, float]:
    """(2,) unit world direction from the bin's wall that the staging spot lies beside (the
    wall nearest the place point) towards the place point: across that wall."""
    (px, py), (bx, by), (hx, hy) = cfg.place_xy, cfg.bin_xy, cfg.bin_outer_half
    beyond_x, beyond_y = abs(px - bx) - hx, abs(py - by) - hy
    if beyond_y >= beyond_x:
        return (0.0, 1.0 if py >= by else -1.0)
    return (1.0 if px >= bx else -1.0, 0.0)


def laydown_yaw(cfg: VerifyConfig, lever_tcp: npt.ArrayLike) -> float | None:
    """The yaw of a top-down hand that lays a held part down with its body away from the bin's
    wall.

    The closing direction (TCP x) goes across the wall, so the part's length (across the
    fingers: TCP y) lies along it; of the two such yaws, the one that turns the load's lever
    arm away from the wall.

    Args:
        cfg: the staging spot (``place_xy``) and the bin.
        lever_tcp: (3,) the load's lever arm in the TCP frame of a top-down hand [m]
            (``load_lever_arm``, the sensor square to the TCP).

    Returns:
        Yaw [rad] of the closing direction from world x, as
        ``planner.motion.ik.top_down_grasp_pose`` takes it; None when the lever arm across
        the wall is shorter than ``MIN_OFFSET`` (no side to tell).
    """
    r = np.asarray(lever_tcp, dtype=np.float64)
    ax, ay = away_from_wall(cfg)
    yaw = math.atan2(ay, ax)
    # at yaw psi, TCP x points along (cos psi, sin psi): r_x is the part's reach across the wall
    if not abs(float(r[0])) >= MIN_OFFSET:
        return None
    return yaw if r[0] > 0 else math.remainder(yaw + math.pi, 2 * math.pi)


def turned_laydown_xy(cfg: VerifyConfig) -> tuple[float, float]:
    """(2,) world x, y [m] of the TCP for a lay-down turned along the wall (``laydown_yaw``):
    ``place_xy`` moved ``along_wall_shift`` towards the wall."""
    ax, ay = away_from_wall(cfg)
    return (cfg.place_xy[0] - cfg.along_wall_shift * ax,
            cfg.place_xy[1] - cfg.along_wall_shift * ay)
