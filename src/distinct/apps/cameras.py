"""Pinhole cameras on the upper hemisphere around a scene, looking at it (z up), and the
projection of points into their images."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def hemisphere_directions(num: int) -> np.ndarray:
    """(num, 3) unit vectors spread uniformly over the upper hemisphere (z > 0).

    Equal-area Fibonacci spiral: heights uniform in (0, 1) (Archimedes), golden-angle azimuth.
    """
    k = np.arange(num) + 0.5
    z = k / num
    r = np.sqrt(1 - z**2)
    phi = k * GOLDEN_ANGLE
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass(eq=False)
class Camera:
    """A pinhole camera looking at ``look_at`` with z up."""

    eye: np.ndarray
    look_at: np.ndarray
    fov_deg: float

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from the look-at point to the eye."""
        v = self.eye - self.look_at
        return v / np.linalg.norm(v)

    @property
    def elevation_azimuth(self) -> tuple[float, float]:
        """Degrees, matplotlib's ``view_init`` convention."""
        x, y, z = self.direction
        return float(np.degrees(np.arcsin(np.clip(z, -1, 1)))), float(np.degrees(np.arctan2(y, x)))

    def as_dict(self) -> dict:
        elev, azim = self.elevation_azimuth
        return {"eye": self.eye, "look_at": self.look_at, "up": [0.0, 0.0, 1.0],
                "fov_deg": self.fov_deg, "elevation_deg": elev, "azimuth_deg": azim}


def hemisphere_cameras(look_at: np.ndarray, radius: float, num: int = 50, fov_deg: float = 60.0
                       ) -> list[Camera]:
    """Cameras on the upper hemisphere, far enough that a sphere of ``radius`` fills the view."""
    distance = radius / np.sin(np.radians(fov_deg) / 2)
    return [Camera(look_at + distance * v, np.asarray(look_at, dtype=np.float64), fov_deg)
            for v in hemisphere_directions(num)]


def camera_basis(camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of the camera (z up; straight down: x right)."""
    forward = -camera.direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right = right / max(np.linalg.norm(right), 1e-12) if np.linalg.norm(right) > 1e-9 \
        else np.array([1.0, 0.0, 0.0])
    return forward, right, np.cross(right, forward)


def project(camera: Camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection: (N, 2) image coordinates in [-1, 1] over the field of view and
    (N,) depth along the viewing direction."""
    forward, right, up = camera_basis(camera)
    v = points - camera.eye
    depth = v @ forward
    scale = np.tan(np.radians(camera.fov_deg) / 2) * np.maximum(depth, 1e-9)
    return np.stack([v @ right, v @ up], axis=1) / scale[:, None], depth
