"""Typed errors of the twin (each message names the valid choices)."""


class TwinError(Exception):
    """Base class for errors of the simulated cell."""


class ModelNotFoundError(TwinError, FileNotFoundError):
    """An MJCF model or part data file is missing."""


class PileConfigError(TwinError, ValueError):
    """A pile request is invalid (unknown part kind, count, seed)."""


class PartFileError(PileConfigError):
    """A part file cannot be used: unreadable, missing keys, or geometry the twin or the hand
    cannot take (self-intersecting, too short, too big for the bin or the hand)."""


class CameraConfigError(TwinError, ValueError):
    """A camera request is invalid (resolution over the framebuffer, unknown camera)."""


class SimulationError(TwinError, RuntimeError):
    """The physics went wrong (NaN state, solver warnings)."""


class UsageError(TwinError, ValueError):
    """The command line asks for something invalid: a bad option value, a file that cannot be
    used, an option without the extra it needs (``twin`` exits with 2 on this one only)."""


class RecordingError(TwinError):
    """A cycle's recording could not be written (a full disk): the run stops after the cycle.

    Attributes:
        result: the cycle's result (a ``CycleResult``), which the run keeps in its summary.
    """

    def __init__(self, message: str, result: object) -> None:
        super().__init__(message)
        self.result = result
