"""How the hand turns over the output tray (planner.verify.tray_fit)."""

import math

import pytest

from planner.verify.tray_fit import long_side_yaw


def test_the_closing_direction_goes_along_the_longer_side():
    assert long_side_yaw((0.065, 0.08)) == pytest.approx(math.pi / 2)  # the shipped trays
    assert long_side_yaw((0.08, 0.065)) == 0.0
    assert long_side_yaw((0.07, 0.07)) == 0.0
