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

Moving a delivery by load's release back by the lever arm the wrist measured at the top of the
lift (so that the load's centre of mass, not the fingers, is over the tray's centre; at most
4 cm) was tried too and dropped: on 80 verified cycles of tuning seed 96100 it put 15 of 39
C-rings and 20 of 37 S-hooks more than 5 mm over a wall, against 2 of 40 and 11 of 34 without,
and 8 parts ended outside the tray against 1 (``docs/results/tray-overhang-96100-centred.md``).
A part carried from the bin swings and turns in the fingers; what the wrist felt at the lift
no longer says where it hangs at the release.
"""

from __future__ import annotations

import math


def long_side_yaw(inner_half: tuple[float, float]) -> float:
    """The hand yaw [rad] that puts the closing direction along the tray's longer inner side
    (``inner_half`` (x, y) [m], an axis-aligned tray): 0 along x, pi/2 along y."""
    return 0.0 if inner_half[0] >= inner_half[1] else math.pi / 2
