"""Typed errors of the planning core (mirrors mink/exceptions.py)."""


class PlannerError(Exception):
    """Base class for planner errors."""


class InvalidDepthError(PlannerError, ValueError):
    """The depth input has the wrong shape, dtype, units or no valid pixels."""


class PlanningError(PlannerError):
    """A motion could not be planned (ruckig failure, limits violated, bad target)."""


class UnreachableError(PlanningError):
    """Inverse kinematics found no solution within the joint limits."""
