"""Typed driver errors (mink/exceptions.py style); messages list the valid options."""


class DriverError(Exception):
    """Base class for driver errors."""


class NotConnectedError(DriverError):
    """A command was sent before connect() or after disconnect()."""


class ConnectionFailedError(DriverError):
    """The robot or its bridge could not be reached; nothing was initialised."""


class TrajectoryRejectedError(DriverError):
    """A trajectory was refused before any motion (limits, start mismatch, bad groups)."""


class ExecutionFault(DriverError):
    """Motion stopped abnormally (overrun, lost connection, stale state, abort).

    The driver has stopped the robot; it does not resume by itself.
    """


class SensorUnavailableError(DriverError):
    """A sensor the cycle asked for is not fitted, or sent no reading in time."""
