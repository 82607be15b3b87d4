"""How the hand is turned when it opens over the output tray with a part it has not seen.

A part hangs off the fingers on one side: a C-ring's centre lies on the closing direction,
4 cm from the strip the fingers hold, so the ring reaches 8 cm from the TCP along that
direction and 4 cm across it. Opened over the centre of a 13 x 16 cm tray with the closing
direction across the short side, 35 of 41 C-rings delivered by load reached more than 5 mm
over a wall at the moment the hand opened (by a median 1.2 cm;
``benchmarks/tray_overhang.py --fixed-yaw``), and in the soaks such rings came to rest on the
front wall, half outside, or bounced over it onto the floor. Along the long side, 2 of 40 did.

A re-pick from the staging spot keeps the fixed yaw. Fitting its release to the footprint
the camera had just counted (the best yaw along the tray's axes, the TCP moved to centre the
footprint's box) was tried and dropped: an S-hook grasped across a hook swings and turns in
the fingers as it is lifted, the rigid-footprint model was wrong, and the shifted release put
more parts over a wall (9 of 16 against 4 of 32 on the same seeds).

A delivery by load knows more than a re-pick: at the top of the lift the wrist measured the
load's lever arm, the offset of its centre of mass from the TCP across its weight
(``planner.verify.laydown.load_lever_arm``; an S-hook held by a wire: about 3.4 cm across
the fingers, a C-ring held on its band: about 4 cm along the closing direction). Opened at
the tray's centre, that side of the part reaches the wall first. ``centred_release_xy`` moves
the release point back by that offset, so that the centre of mass is over the centre.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def long_side_yaw(inner_half: tuple[float, float]) -> float:
    """The hand yaw [rad] that puts the closing direction along the tray's longer inner side
    (``inner_half`` (x, y) [m], an axis-aligned tray): 0 along x, pi/2 along y."""
    return 0.0 if inner_half[0] >= inner_half[1] else math.pi / 2


def centred_release_xy(world_t_tcp: npt.ArrayLike, lever: npt.ArrayLike,
                       max_shift: float) -> npt.NDArray[np.float64]:
    """The TCP's xy [m] for a release whose load's centre of mass is over the point where
    ``world_t_tcp`` ((4, 4), a top-down TCP pose over the tray) puts the fingers.

    Args:
        world_t_tcp: (4, 4) the release pose as planned, the fingers over the tray's centre.
        lever: (3,) the load's lever arm [m] in the TCP frame, as measured at the lift (the
            part is taken to keep its place in the fingers when the hand turns).
        max_shift: the largest move [m]; a longer offset is shortened to it.

    Returns:
        (2,) world xy [m] of the TCP: the planned one minus the lever arm's horizontal part
        in the world.
    """
    pose = np.asarray(world_t_tcp, dtype=np.float64)
    offset = (pose[:3, :3] @ np.asarray(lever, dtype=np.float64))[:2]
    norm = float(np.linalg.norm(offset))
    if norm > max_shift:
        offset *= max_shift / norm
    return pose[:2, 3] - offset
