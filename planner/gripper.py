"""The parallel-jaw hand, described once: opening, finger and body boxes, TCP offset, MJCF.

The planner's hand (``planner.config.HandConfig``), the TCP offset of the kinematics
(``planner.nextage.TCP_OFFSET``), the robot mask's hand primitives
(``planner.verify.robot_geometry``) and the twin's open command are derived from
:data:`GRIPPER`; tests/test_gripper_spec.py compiles the MJCF and checks it against this.

Frame (as in the MJCF): origin at the tool flange (the ``*_JOINT5`` origin), +z the approach
direction (towards the fingertips), +x the closing direction. Lengths in metres; sizes are
half extents, as MJCF writes them.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class GripperSpec:
    """A two-finger parallel gripper mounted on the flange.

    Attributes:
        name: model name.
        max_opening: gap between the finger pads fully open [m]; each finger slides 0 to
            ``max_opening / 2`` from the centre (its inner face at x = +-q).
        finger_half: (3,) half extents of a finger box: along the closing direction (its
            thickness), across it (its length), along the approach axis [m].
        finger_center_z: the finger box's centre along the approach axis [m].
        body_half: (3,) half extents of the hand body box [m].
        body_center_z: the body box's centre along the approach axis [m].
        mount_radius, mount_half_length: the cylinder between flange and body (tool changer,
            flanges, compliance unit) [m].
        mount_center_z: its centre along the approach axis [m].
        tcp_offset: the TCP (between the fingertips) along the approach axis [m].
        mjcf: the MJCF, relative to the models folder.
    """

    name: str
    max_opening: float
    finger_half: Vec3
    finger_center_z: float
    body_half: Vec3
    body_center_z: float
    mount_radius: float
    mount_half_length: float
    mount_center_z: float
    tcp_offset: float
    mjcf: str

    def __post_init__(self) -> None:
        sizes = (self.max_opening, *self.finger_half, *self.body_half, self.mount_radius,
                 self.mount_half_length, self.tcp_offset)
        if not all(v > 0 for v in sizes):
            raise ValueError(f"GripperSpec {self.name}: every size and the TCP offset must be > 0")
        tips = self.finger_center_z + self.finger_half[2]
        if abs(tips - self.tcp_offset) > 0.01:
            raise ValueError(f"GripperSpec {self.name}: the TCP ({self.tcp_offset} m) must sit "
                             f"at the fingertips ({tips} m) within 1 cm")

    @property
    def half_opening(self) -> float:
        """Travel of each finger from the centre [m] (the slide joints' upper limit)."""
        return self.max_opening / 2

    @property
    def finger_width(self) -> float:
        """Finger thickness along the closing direction [m]."""
        return 2 * self.finger_half[0]

    @property
    def finger_length(self) -> float:
        """Finger extent across the closing direction [m]."""
        return 2 * self.finger_half[1]

    @property
    def finger_height(self) -> float:
        """Finger extent along the approach axis, fingertips to the hand body [m]."""
        return 2 * self.finger_half[2]

    @property
    def body_width(self) -> float:
        """Extent of the hand above the fingers along the closing direction [m] (body or
        mount, whichever is wider)."""
        return max(2 * self.body_half[0], 2 * self.mount_radius)

    @property
    def body_depth(self) -> float:
        """Extent of the hand above the fingers across the closing direction [m] (the 60 mm
        mount cylinder is deeper than the SMC body)."""
        return max(2 * self.body_half[1], 2 * self.mount_radius)


SMC_RCC = GripperSpec(
    # The Harada lab's SMC pneumatic hand on NEXTAGE (bpbot hand.yaml, type smc_rcc).
    name="smc_rcc",
    max_opening=0.048,
    finger_half=(0.004, 0.0125, 0.033),
    finger_center_z=0.125,
    body_half=(0.042, 0.02, 0.0125),
    body_center_z=0.0795,
    mount_radius=0.03,
    mount_half_length=0.0335,
    mount_center_z=0.0335,
    tcp_offset=0.158,
    mjcf="parallel_gripper/gripper.xml",
)

GRIPPER = SMC_RCC
"""The hand of the twin, on both arms."""
