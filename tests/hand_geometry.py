"""Shared test geometry: where a planned grasp's fingers land in the input image."""

import math

import numpy as np

from planner.config import PlannerConfig

HAND = PlannerConfig().hand


def finger_pixels(grasp, shape, px_per_mm: float):
    """(rows, cols) of input pixels whose centres lie inside the two finger rectangles."""
    c, s = math.cos(grasp.angle), math.sin(grasp.angle)
    half_open = HAND.max_opening / 2 * 1000 * px_per_mm
    fw, fl = (x * 1000 * px_per_mm for x in (HAND.finger_width, HAND.finger_length))
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    a = (u - grasp.u) * c + (v - grasp.v) * s
    b = -(u - grasp.u) * s + (v - grasp.v) * c
    inside = (np.abs(a) >= half_open) & (np.abs(a) <= half_open + fw) & (np.abs(b) <= fl / 2)
    return np.nonzero(inside)
