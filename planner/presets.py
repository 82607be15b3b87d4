"""Named planner configurations: ``metric`` (this project's), ``paper`` (the authors' pipeline)
and ``metric-central`` (``metric`` with contact only under the fingers' central half).

Both share the depth handling, the hand, graspability and the selection; they differ in how the
entanglement map is built (docs/algorithm.md §2, §5 and §12):

- ``metric``: segments from Canny + contour chains on the working image (1.5 mm/px), lengths in
  metres, heights in metres times ``height_gain`` 4; 120 mm windows with a 20 mm stride; the
  paper's weights 0.8 / 0.15 / 0.05 with the density adjustment of Eq. 5.
- ``paper``: the choices of the authors' code: the ROI's heights stretched so that the highest
  point is grey 255, the ROI resized to 250 x 250 px, line segments from OpenCV's LSD (the
  authors' Fast Line Detector is in the contrib build only), segments of at least 15 px of that
  image, endpoints lifted with a 21 x 21 px max filter, the writhe in (px, px, grey level)
  units; windows of half the ROI side with a stride of a tenth (6 x 6 windows); the code's
  weights 0.8 / 0.199 / 0.001 without the density adjustment.

``DEFAULT_PRESET`` is what ``twin plan/pick/bench`` and :func:`planner.grasp.plan.plan` use
when no preset is named; switching the default is this one line.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, get_args

from planner.config import PlannerConfig, SegmentConfig, TopologyConfig

PresetName = Literal["metric", "paper", "metric-central"]
PRESET_NAMES: tuple[PresetName, ...] = get_args(PresetName)

DEFAULT_PRESET: PresetName = "metric"

_METRIC = PlannerConfig()

_PAPER = dataclasses.replace(
    _METRIC,
    segments=SegmentConfig(
        detector="lsd",
        lsd_refine=False,  # FLD fits lines to Canny chains; it has no refinement step
        lsd_scale=0.8,  # OpenCV's default Gaussian sub-sampling
        lsd_angle_deg=40.0,  # chosen by measurement against FLD (docs/algorithm.md §2)
        detector_side_px=250,  # the authors resize the bin crop to 250 x 250 px
        min_length_px=15.0,  # their FLD length threshold, px of that image
        min_length=0.0,  # no metric length filter
        lift_px=21,  # their 21 x 21 px endpoint neighbourhood
        height_gain=1.0,  # grey levels as they are: the authors' anisotropic units
        wall_band=_METRIC.segments.wall_band,  # see docs/algorithm.md §12: the twin's walls
        max_segments=_METRIC.segments.max_segments,
    ),
    topology=TopologyConfig(
        window_of_roi=0.5,  # 125 px of 250
        stride_of_roi=0.1,  # 25 px of 250
        sigma_w=0.8,
        sigma_d=0.199,
        sigma_c=0.001,
        density_adjust=False,
        w_tangle=_METRIC.topology.w_tangle,
        center_width=_METRIC.topology.center_width,
    ),
)

# metric, with contact counted only under the central half of the fingers' length: grasps
# whose material only crosses a corner of the closing region are dropped. Measured on noisy
# fresh pours (README "Planner presets"); not the default until the learned ranker and the
# unattended cell are measured on it (a model trained for "metric" is refused here).
_METRIC_CENTRAL = dataclasses.replace(
    _METRIC, hand=dataclasses.replace(_METRIC.hand, contact_length=_METRIC.hand.finger_length / 2))

PRESETS: dict[PresetName, PlannerConfig] = {"metric": _METRIC, "paper": _PAPER,
                                            "metric-central": _METRIC_CENTRAL}


def preset(name: str = DEFAULT_PRESET) -> PlannerConfig:
    """The planner configuration named ``name`` ("metric" or "paper").

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    try:
        return PRESETS[name]  # type: ignore[index]
    except KeyError:
        raise ValueError(f"preset must be one of {PRESET_NAMES}, got {name!r}") from None
