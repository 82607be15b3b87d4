"""Where the MJCF models live, resolved once (mjlab-style constants)."""

from __future__ import annotations

from pathlib import Path

from twin.errors import ModelNotFoundError

# The repo root holds models/; an installed wheel puts models/ beside the packages.
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"

NEXTAGE_XML = MODELS_DIR / "kawada_nextage" / "nextage.xml"
GRIPPER_XML = MODELS_DIR / "parallel_gripper" / "gripper.xml"
CELL_XML = MODELS_DIR / "cell" / "cell.xml"
PARTS_DIR = MODELS_DIR / "parts"


def require(path: Path) -> Path:
    """Return ``path`` if it exists, else raise ModelNotFoundError naming what is there."""
    if not path.is_file():
        parent = path.parent
        have = sorted(p.name for p in parent.glob("*")) if parent.is_dir() else []
        raise ModelNotFoundError(
            f"model file not found: {path} (models dir {MODELS_DIR}; files there: {have or 'none'})"
        )
    return path
