"""The up axis of a collection's files and the rotation into the z-up frame the project
trains, augments, scores and draws in (``data.up_axis``; ShapeNet is y-up, ModelNet z-up)."""

from __future__ import annotations

import numpy as np

__all__ = ["UP_AXES", "UP_AXIS_TO_Z", "check_up_axis", "to_z_up"]

UP_AXIS_TO_Z: dict[str, np.ndarray] = {
    "z": np.eye(3),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "x": np.array([[0, 1.0, 0], [0, 0, 1], [1, 0, 0]]),
}
"""Rotations (not mirrors) taking a frame whose up axis is the key to the z-up frame:
``points @ UP_AXIS_TO_Z[up].T``."""
UP_AXES: tuple[str, ...] = tuple(UP_AXIS_TO_Z)


def check_up_axis(up_axis: str, key: str = "data.up_axis") -> str:
    """``up_axis`` when it is one of :data:`UP_AXES`, else a ``ValueError`` naming ``key``."""
    if up_axis not in UP_AXIS_TO_Z:
        raise ValueError(f"{key}={up_axis!r}: must be one of {', '.join(UP_AXES)}")
    return up_axis


def to_z_up(points: np.ndarray, up_axis: str) -> np.ndarray:
    """(..., 3) points of a frame whose up axis is ``up_axis``, rotated into the z-up frame
    (the same array dtype; a copy unless ``up_axis`` is z)."""
    if check_up_axis(up_axis) == "z":
        return points
    rotation = UP_AXIS_TO_Z[up_axis].astype(points.dtype)
    return points @ rotation.T
