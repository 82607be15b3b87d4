"""Parameters of the grasp planner: frozen, keyword-only dataclasses, validated on construction.

Every length is in metres and every angle in radians unless the name carries a unit suffix.
Defaults follow the project's algorithm spec (Zhang et al. CASE 2021, Domae et al. ICRA 2014) and
the twin cell (camera 1.0 m above the bin floor, Ø7 mm wire parts, SMC parallel gripper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from planner.gripper import GRIPPER

Combine = Literal["product", "weighted_sum", "region_only"]
Search = Literal["regions", "candidates"]


def _positive(owner: object, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{type(owner).__name__}.{name} must be finite and > 0, got {value}")


@dataclass(frozen=True, kw_only=True, slots=True)
class DepthConfig:
    """Sanitizing the depth image and building the working image.

    Attributes:
        min_depth, max_depth: valid depth range [m]. Pixels outside are invalid; a frame with
            (almost) no depth in range whose median lies in [1000 min_depth, 1000 max_depth]
            is rejected as millimetres.
        pitch: working pixel pitch [m/px] at the bin floor. 1.5 mm/px keeps a Ø7 mm wire
            ~5 px wide and an 8 mm finger ~5 px wide, while a 0.4 x 0.48 m bin stays ~260 x 320 px
            (the paper's 250 x 250 image, but with square, ROI-independent pixels).
        floor_percentile: the bin floor depth is this percentile of valid depth in the ROI.
        empty_height: pile pixels are higher than this above the floor [m].
        min_pile_area: a bin with less pile area than this [m^2] is empty.
        max_pile_height: anything higher above the floor is wall/obstacle [m]: never a contact,
            always a collision (the twin's walls are 0.12 m).
        wall_band: pixels this close to an obstacle do not count for the empty test [m].
        median_ksize: optional median filter on the working image (0 = off, 3 or 5 px).
        min_valid_fraction: below this share of valid ROI pixels the frame is invalid.
        nominal_px_per_mm: image scale at the floor for frames without intrinsics (plain PNGs);
            the default is the twin camera at 1.0 m (f = 0.5 * 772 / tan(37.6 deg / 2) = 1134 px).
        fill_max_width: thin invalid structures (specks, dropout bands along depth edges) up to
            about this width [m] are filled with the highest valid height around them
            (conservative: they can only look taller); thicker blobs stay invalid in full, i.e.
            infinitely tall for the fingers. Structured-light sensors drop pixels along every
            depth edge; without filling, the twin's PhoXi-like noise left no collision-free
            finger placement anywhere (0 grasps on 360 noisy frames).
        valid_if_any_input: a working pixel (1.5 mm) pools about 3 x 3 input pixels. True:
            it is valid when any of them is, with the highest valid height; False: invalid
            when any is. A structured-light sensor drops about a fifth of the pixels along
            every depth edge, so with False nearly every working pixel along a wire's edges
            was invalid: bands too wide to fill stayed unknown depth, which no finger enters,
            and the others were filled with the wire's height. The hand kept a fraction of a
            clean frame's room (a quarter in the test), its best candidates were marginal
            ones, and 40 % of the noisy tries closed on nothing (5 % with True, as on clean
            frames). Frames without invalid pixels give the same image either way.
    """

    min_depth: float = 0.1
    max_depth: float = 5.0
    pitch: float = 0.0015
    floor_percentile: float = 90.0
    empty_height: float = 0.003
    min_pile_area: float = 2.0e-5
    max_pile_height: float = 0.09
    wall_band: float = 0.03
    median_ksize: Literal[0, 3, 5] = 0
    min_valid_fraction: float = 0.05
    nominal_px_per_mm: float = 1.134
    fill_max_width: float = 0.006
    valid_if_any_input: bool = True

    def __post_init__(self) -> None:
        if self.fill_max_width < 0:
            raise ValueError(f"fill_max_width must be >= 0, got {self.fill_max_width}")
        _positive(self, min_depth=self.min_depth, pitch=self.pitch,
                  empty_height=self.empty_height, min_pile_area=self.min_pile_area,
                  max_pile_height=self.max_pile_height, nominal_px_per_mm=self.nominal_px_per_mm)
        if not self.min_depth < self.max_depth:
            raise ValueError(f"need min_depth < max_depth, got {self.min_depth}, {self.max_depth}")
        if not 50.0 <= self.floor_percentile <= 100.0:
            raise ValueError(f"floor_percentile must be in [50, 100], got {self.floor_percentile}")
        if self.median_ksize not in (0, 3, 5):
            raise ValueError(f"median_ksize must be 0, 3 or 5, got {self.median_ksize}")
        if not 0.0 <= self.min_valid_fraction <= 1.0 or self.wall_band < 0:
            raise ValueError("min_valid_fraction must be in [0, 1] and wall_band >= 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class SegmentConfig:
    """Edge segments and their 3-D lift.

    Two pipelines share these settings (``planner.presets`` names a full configuration of each):

    - metric (``detector_side_px = 0``): the detector sees the working image, heights quantised
      at ``height_level`` per grey level; lengths and the lift window are in metres, and the
      lifted segments are metres with heights times ``height_gain``.
    - the authors' (``detector_side_px > 0``): the ROI's heights are stretched so that the
      highest point in the ROI is grey 255 (one stretch per image), the ROI is resized to
      ``detector_side_px`` x ``detector_side_px`` px (non-square pixels when the ROI is not
      square), and segments are filtered and lifted in that image's pixels
      (``min_length_px``, ``lift_px``): 3-D endpoints are (detector px, detector px,
      ``height_gain`` x grey level), the units the authors' writhe is computed in.

    Attributes:
        detector: "contour" (Canny + edge chains + approxPolyDP, FLD-like) or "lsd"
            (OpenCV's Line Segment Detector, ``cv2.createLineSegmentDetector``).
        detector_side_px: side of the square detector image [px]; 0 = the working image.
        min_length_px: shortest kept segment in detector-image pixels (0 = no such filter).
        lift_px: side of the lift max filter in detector-image pixels (used when
            ``detector_side_px > 0``; the authors: 21).
        lsd_scale, lsd_angle_deg, lsd_refine: LSD's internal image scale, its angle
            tolerance [deg] and whether it refines (splits) segments (OpenCV's
            ``LSD_REFINE_STD``) or not (``LSD_REFINE_NONE``).
        edge_step: smallest height step taken as an edge [m] (sets the Canny thresholds).
        approx_tolerance: largest distance of an edge pixel from its segment [m].
        min_length: shortest kept segment [m] (0 = no metric filter).
        height_level: height per grey level of the image given to the line detector [m].
        lift_size: side of the max filter that lifts endpoints to the local top height [m].
        height_gain: factor on heights before the GLI. The reference mixes pixels (x, y) with
            8-bit grey levels (z): with its default band (132.6 mm over 255 levels, 0.52 mm per
            level) and its 250 px image of a 526 x 437 mm ROI (2.1 / 1.75 mm/px) a height is
            exaggerated 3.4-4.0 times. T is invariant to uniform scale, so a gain of 4 reproduces
            the reference's writhe on the same image.
        max_segments: more segments than this are reported as a flood (parts with many edges,
            where the method does not apply) and only the longest are kept.
        wall_band: no edges within this distance of a wall [m]. Seen from 1 m, the inner wall
            faces of a 120 mm bin ramp up over ~25 mm of image; their edges are not parts but
            filled T with bogus writhe along the bin border (seen in the twin).
    """

    detector: Literal["contour", "lsd"] = "contour"
    detector_side_px: int = 0
    min_length_px: float = 0.0
    lift_px: int = 21
    lsd_scale: float = 1.0
    lsd_angle_deg: float = 22.5
    lsd_refine: bool = True
    edge_step: float = 0.004
    approx_tolerance: float = 0.0015
    min_length: float = 0.010
    height_level: float = 0.0005
    lift_size: float = 0.010
    height_gain: float = 4.0
    max_segments: int = 400
    wall_band: float = 0.03

    def __post_init__(self) -> None:
        if self.wall_band < 0:
            raise ValueError(f"wall_band must be >= 0, got {self.wall_band}")
        if self.detector not in ("contour", "lsd"):
            raise ValueError(f"detector must be 'contour' or 'lsd', got {self.detector!r}")
        _positive(self, edge_step=self.edge_step, approx_tolerance=self.approx_tolerance,
                  height_level=self.height_level, lift_size=self.lift_size,
                  height_gain=self.height_gain)
        if not (self.min_length >= 0 and self.min_length_px >= 0):
            raise ValueError(f"min_length and min_length_px must be >= 0, got "
                             f"{self.min_length}, {self.min_length_px}")
        if self.detector_side_px != 0 and not 16 <= self.detector_side_px <= 4096:
            raise ValueError(f"detector_side_px must be 0 or in [16, 4096], got "
                             f"{self.detector_side_px}")
        if not (0 < self.lsd_scale <= 1 and 0 < self.lsd_angle_deg < 90):
            raise ValueError(f"need 0 < lsd_scale <= 1 and 0 < lsd_angle_deg < 90, got "
                             f"{self.lsd_scale}, {self.lsd_angle_deg}")
        if self.lift_px < 1 or self.lift_px % 2 == 0:
            raise ValueError(f"lift_px must be odd and >= 1, got {self.lift_px}")
        if self.max_segments < 2:
            raise ValueError(f"max_segments must be >= 2, got {self.max_segments}")


@dataclass(frozen=True, kw_only=True, slots=True)
class TopologyConfig:
    """Topology coordinates and the entanglement map (paper Eq. 4-5).

    Attributes:
        window, stride: sliding window side and stride [m]; the window must exceed one part
            (S-hook ~100 mm, C-ring 80 mm). Unused when ``window_of_roi`` is set.
        window_of_roi, stride_of_roi: window side and stride as fractions of the ROI side,
            per axis (the authors: 1/2 and 1/10 of their 250 px image, i.e. 6 x 6 windows);
            0 = use the metric ``window`` and ``stride``.
        density_adjust: raise the density weight when the windows are denser than the whole
            image (paper Eq. 5); the authors' code has no such adjustment.
        sigma_w, sigma_d, sigma_c: weights of writhe, density and center mask.
        w_tangle: below this global writhe the pile counts as untangled and the topology method
            ranks by plain graspability. Calibrated on synthetic images (planner.grasp.synthetic,
            1.5 mm/px, height_gain 4): one part alone 0 (noise-free) to 0.01-0.04 (0.3-1 mm
            depth noise); one crossing pair 0.07-0.12; a twisted pair 0.23-0.25; the benchmark's
            10-part piles 0.17-0.21.
        center_width: width of the center mask drawn over the two center segments [m].
    """

    window: float = 0.12
    stride: float = 0.02
    window_of_roi: float = 0.0
    stride_of_roi: float = 0.0
    density_adjust: bool = True
    sigma_w: float = 0.8
    sigma_d: float = 0.15
    sigma_c: float = 0.05
    w_tangle: float = 0.05
    center_width: float = 0.007

    def __post_init__(self) -> None:
        _positive(self, window=self.window, stride=self.stride, center_width=self.center_width)
        weights = (self.sigma_w, self.sigma_d, self.sigma_c)
        if min(weights) < 0 or abs(sum(weights) - 1.0) > 1e-9:
            raise ValueError(f"sigma_w + sigma_d + sigma_c must be 1 with each >= 0, got {weights}")
        if self.stride > self.window or self.w_tangle < 0:
            raise ValueError("need stride <= window and w_tangle >= 0")
        if (self.window_of_roi == 0) != (self.stride_of_roi == 0):
            raise ValueError("window_of_roi and stride_of_roi are both 0 or both set")
        if self.window_of_roi and not (0 < self.stride_of_roi <= self.window_of_roi <= 1):
            raise ValueError(f"need 0 < stride_of_roi <= window_of_roi <= 1, got "
                             f"{self.stride_of_roi}, {self.window_of_roi}")


@dataclass(frozen=True, kw_only=True, slots=True)
class HandConfig:
    """Top-down parallel-jaw hand (defaults: the lab's SMC gripper, ``planner.gripper.GRIPPER``).

    Attributes:
        finger_length: finger extent across the closing direction [m].
        finger_width: finger thickness along the closing direction [m].
        max_opening: gap between the open fingers [m]; the reported grasp width.
        hand_depth: material must rise at least this much above the fingertips inside the
            closing region for a contact [m].
        collision_margin: finger footprints are grown by this on every side [m].
        n_orientations: closing directions k * 180 / n deg (the paper: 4; 8 or 16 also work).
        finger_height: finger extent along the approach axis, fingertips to the hand body [m].
        body_width: hand body extent along the closing direction [m].
        body_depth: hand body extent across it [m] (covers the 60 mm mount cylinder too).
        contact_length: extent across the closing direction, centred on the fingers, of the
            part of the closing region where material counts as a contact [m]; None = the
            whole finger length. Material that only crosses a corner of the closing region is
            pushed out as the fingers close: in noisy frames such grasps were mostly empty
            (preset ``metric-central`` uses 12.5 mm, half the finger).

    hand_depth 4 mm, with the fingertips 2 mm above the floor (floor and tip clearance), puts
    them below the centreline of a 7 mm wire lying on the floor, so the closing fingers squeeze
    it from below its equator instead of popping it out (3 mm let wires slip out of the grip
    in the twin). 4.5 mm was one height level too deep: a lone S part on the floor, whose
    rendered top reads 6.99 mm, had no valid grasp at all.
    """

    finger_length: float = GRIPPER.finger_length
    finger_width: float = GRIPPER.finger_width
    max_opening: float = GRIPPER.max_opening
    hand_depth: float = 0.004
    collision_margin: float = 0.001
    n_orientations: int = 4
    finger_height: float = GRIPPER.finger_height
    body_width: float = GRIPPER.body_width
    body_depth: float = GRIPPER.body_depth
    contact_length: float | None = None

    def __post_init__(self) -> None:
        if self.contact_length is not None and not 0 < self.contact_length <= self.finger_length:
            raise ValueError(f"contact_length must be in (0, finger_length = "
                             f"{self.finger_length}] m or None, got {self.contact_length}")
        _positive(self, finger_length=self.finger_length, finger_width=self.finger_width,
                  max_opening=self.max_opening, hand_depth=self.hand_depth,
                  finger_height=self.finger_height, body_width=self.body_width,
                  body_depth=self.body_depth)
        if self.collision_margin < 0 or not 1 <= self.n_orientations <= 64:
            raise ValueError("need collision_margin >= 0 and 1 <= n_orientations <= 64")


@dataclass(frozen=True, kw_only=True, slots=True)
class GraspabilityConfig:
    """Graspability maps (Domae 2014).

    Attributes:
        height_step: spacing of the fingertip height levels [m].
        floor_clearance: lowest fingertip height above the floor [m].
        tip_clearance: fingertips stop this far above the highest point under the finger
            footprints [m] (arm accuracy; the camera cannot see the rounded undersides).
        blur_sigma: Gaussian blur of the valid map [m] (reference: sigma 25 px at ~2 px/mm).
    """

    height_step: float = 0.001
    floor_clearance: float = 0.001
    tip_clearance: float = 0.0015
    blur_sigma: float = 0.010

    def __post_init__(self) -> None:
        _positive(self, height_step=self.height_step, blur_sigma=self.blur_sigma)
        if self.floor_clearance < 0 or self.tip_clearance < 0:
            raise ValueError("floor_clearance and tip_clearance must be >= 0, got "
                             f"{self.floor_clearance}, {self.tip_clearance}")


@dataclass(frozen=True, kw_only=True, slots=True)
class SelectConfig:
    """Ranking grasps and combining them with the entanglement map (docs/algorithm.md §7).

    Attributes:
        n_grasps: number of ranked grasps returned.
        min_distance: minimum distance between returned grasp centres [m].
        border_margin: grasp centres keep this distance from the ROI border [m].
        invalid_margin: grasp centres keep this distance from invalid pixels [m].
        k_regions: number of lowest-E windows searched at once.
        e_tolerance: window E values closer than this rank equal; ties go to the window with
            the most graspability.
        combine: "product" G * (1 - E) (default), "weighted_sum" alpha G + (1 - alpha)(1 - E),
            or "region_only" G inside the regions (the authors' 2023 variant).
        alpha: weight of G for "weighted_sum".
        min_relative_graspability: the topology method only takes grasps whose graspability is
            at least this share of the image's best; a low-E window whose grasps are all worse
            counts as having none, and the search moves to the next windows
            (docs/algorithm.md §7). Without it the method picked barely graspable wire tips in
            untangled corners, and the fingers closed on nothing (seen in the twin).
        search: where the topology method looks. "regions" (the paper's): the best grasps
            inside the ``k_regions`` lowest-E windows. "candidates": graspability's own best
            ``n_grasps`` grasps over the whole bin, re-ranked by G * (1 - E) with E at each
            grasp centre (always the product: ``combine`` and ``alpha`` apply to "regions");
            on the same twin pile states this picked one part more often (README).
    """

    n_grasps: int = 5
    min_distance: float = 0.025
    border_margin: float = 0.005
    invalid_margin: float = 0.004
    k_regions: int = 3
    e_tolerance: float = 0.05
    combine: Combine = "product"
    alpha: float = 0.5
    min_relative_graspability: float = 0.6
    search: Search = "regions"

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_relative_graspability <= 1.0:
            raise ValueError("min_relative_graspability must be in [0, 1], got "
                             f"{self.min_relative_graspability}")
        if self.n_grasps < 1 or self.k_regions < 1:
            raise ValueError("n_grasps and k_regions must be >= 1")
        if not 0 < self.e_tolerance <= 1:
            raise ValueError(f"e_tolerance must be in (0, 1], got {self.e_tolerance}")
        if min(self.min_distance, self.border_margin, self.invalid_margin) < 0:
            raise ValueError("distances must be >= 0")
        if self.combine not in ("product", "weighted_sum", "region_only"):
            raise ValueError(f"combine must be product, weighted_sum or region_only, "
                             f"got {self.combine!r}")
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if self.search not in ("regions", "candidates"):
            raise ValueError(f"search must be regions or candidates, got {self.search!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class PlannerConfig:
    """Root configuration of :func:`planner.grasp.plan.plan`."""

    depth: DepthConfig = field(default_factory=DepthConfig)
    segments: SegmentConfig = field(default_factory=SegmentConfig)
    topology: TopologyConfig = field(default_factory=TopologyConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    grasp: GraspabilityConfig = field(default_factory=GraspabilityConfig)
    select: SelectConfig = field(default_factory=SelectConfig)

    def __post_init__(self) -> None:
        if self.topology.window < self.depth.pitch * 4:
            raise ValueError("topology.window must span at least 4 working pixels")
