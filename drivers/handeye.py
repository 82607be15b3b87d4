"""Hand-eye calibration ``world_T_cam`` from a small TOML file (units in the key names).

Format (see config/handeye.example.toml)::

    [world_T_cam]
    translation_m = [0.53, 0.06, 1.919]        # camera origin in the world frame [m]
    quaternion_wxyz = [0.0, 0.70710678, 0.70710678, 0.0]   # or: rotation_matrix = [[...] x3]

The camera frame is OpenCV's optical frame (x right, y down, z forward); the world frame is
the cell's (floor at z = 0, robot WAIST at (0, 0, 0.97), x forward, y to the robot's left).
Exactly one rotation form is allowed; a quaternion is normalised (it must have unit norm
within 1e-3), a matrix must be a rotation within 1e-3. Degrees are not accepted: convert a
calibration tool's rpy output explicitly.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from planner.types import Transform

TOLERANCE = 1e-3


class HandEyeError(ValueError):
    """The calibration file is missing, malformed or not a rigid transform."""


@dataclass(frozen=True, slots=True)
class HandEye:
    """A loaded calibration.

    Attributes:
        world_T_cam: (4, 4) pose of the OpenCV camera frame in the world [m].
        source: the file it came from.
        note: free text from the file (method, date, residual).
    """

    world_T_cam: Transform
    source: Path
    note: str = ""


def quaternion_matrix(wxyz: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(3, 3) rotation of a unit quaternion (w, x, y, z)."""
    matrix: npt.NDArray[np.float64] = Rotation.from_quat(wxyz, scalar_first=True).as_matrix()
    return matrix


def _array(table: dict[str, Any], key: str, shape: tuple[int, ...], path: Path) -> np.ndarray:
    try:
        value = np.array(table[key], dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise HandEyeError(f"{path}: {key} must be numbers: {e}") from e
    if value.shape != shape or not np.all(np.isfinite(value)):
        raise HandEyeError(f"{path}: {key} must be {shape} finite numbers, got {table[key]!r}")
    return value


def load_handeye(path: str | Path) -> HandEye:
    """Read ``[world_T_cam]`` from a TOML file.

    Raises:
        HandEyeError: missing or unreadable file (a folder, binary), missing table, unknown
            keys, both or no rotation given, a non-unit quaternion or a non-rotation matrix.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as e:
        raise HandEyeError(f"no hand-eye file {path}") from e
    except IsADirectoryError:
        raise HandEyeError(f"{path} is a folder: --handeye names the TOML file itself") from None
    except UnicodeDecodeError as e:
        raise HandEyeError(f"{path}: not a text (UTF-8) TOML file: byte {e.start} is "
                           f"0x{e.object[e.start]:02x}") from None
    except OSError as e:
        raise HandEyeError(f"{path}: cannot read it ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise HandEyeError(f"{path}: not valid TOML: {e}") from e
    table = data.get("world_T_cam")
    if not isinstance(table, dict):
        raise HandEyeError(f"{path}: needs a [world_T_cam] table")
    known = {"translation_m", "quaternion_wxyz", "rotation_matrix", "note"}
    unknown = set(table) - known
    if unknown:
        raise HandEyeError(f"{path}: unknown keys {sorted(unknown)}; valid: {sorted(known)} "
                           f"(units are in the names: metres, unit quaternion w x y z)")
    if "translation_m" not in table:
        raise HandEyeError(f"{path}: translation_m = [x, y, z] (metres) is required")
    forms = [k for k in ("quaternion_wxyz", "rotation_matrix") if k in table]
    if len(forms) != 1:
        raise HandEyeError(f"{path}: give exactly one of quaternion_wxyz, rotation_matrix")
    if forms[0] == "quaternion_wxyz":
        quat = _array(table, "quaternion_wxyz", (4,), path)
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > TOLERANCE:
            raise HandEyeError(f"{path}: quaternion norm {norm:.4f} is not 1")
        rot = quaternion_matrix(quat / norm)
    else:
        rot = _array(table, "rotation_matrix", (3, 3), path)
        if (np.abs(rot @ rot.T - np.eye(3)).max() > TOLERANCE
                or abs(np.linalg.det(rot) - 1.0) > TOLERANCE):
            raise HandEyeError(f"{path}: rotation_matrix is not a rotation (orthonormal, det +1)")
        u, _, vt = np.linalg.svd(rot)
        rot = u @ vt  # re-orthonormalise within the tolerance
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = _array(table, "translation_m", (3,), path)
    pose.setflags(write=False)
    return HandEye(world_T_cam=pose, source=path, note=str(table.get("note", "")))
