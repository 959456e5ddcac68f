"""Point-cloud augmentation, as in the authors' code (values from method-notes)."""

from __future__ import annotations

import numpy as np


def euler_rotation(angles: np.ndarray) -> np.ndarray:
    """Rotation matrix R = Rz @ Ry @ Rx from three angles (x, y, z) in radians."""
    ax, ay, az = angles
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


class Augmentation:
    """Random rotation, rotation perturbation, scale, shift and clipped jitter.

    Args:
        rotation: ``"so3"`` (three uniform Euler angles, the code), ``"z"`` (about the up
            axis only, keeps upright data upright) or ``"none"``.
        scale: (low, high) of a uniform isotropic scale.
        shift: per-axis uniform shift in [-shift, shift].
        jitter_sigma, jitter_clip: per-point Gaussian noise, clipped.
        perturb_sigma, perturb_clip: small extra rotation, Gaussian angles (rad), clipped.
    """

    ROTATIONS = ("so3", "z", "none")

    def __init__(
        self,
        rotation: str = "so3",
        scale: tuple[float, float] = (0.8, 1.2),
        shift: float = 0.2,
        jitter_sigma: float = 0.005,
        jitter_clip: float = 0.015,
        perturb_sigma: float = 0.03,
        perturb_clip: float = 0.09,
    ) -> None:
        if rotation not in self.ROTATIONS:
            raise ValueError(f"data.augmentation.rotation must be one of {self.ROTATIONS}, "
                             f"got {rotation!r}")
        self.rotation = rotation
        self.scale = tuple(scale)
        self.shift, self.jitter_sigma, self.jitter_clip = shift, jitter_sigma, jitter_clip
        self.perturb_sigma, self.perturb_clip = perturb_sigma, perturb_clip

    def __call__(self, points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Augment one (N, 3) cloud; returns a new float32 array."""
        rot = np.eye(3)
        if self.rotation == "so3":
            rot = euler_rotation(rng.uniform(0, 2 * np.pi, 3))
        elif self.rotation == "z":
            rot = euler_rotation(np.array([0.0, 0.0, rng.uniform(0, 2 * np.pi)]))
        if self.perturb_sigma > 0:
            angles = np.clip(rng.normal(0, self.perturb_sigma, 3),
                             -self.perturb_clip, self.perturb_clip)
            rot = euler_rotation(angles) @ rot
        out = points @ rot.T
        out = out * rng.uniform(*self.scale) + rng.uniform(-self.shift, self.shift, 3)
        if self.jitter_sigma > 0:
            out = out + np.clip(rng.normal(0, self.jitter_sigma, out.shape),
                                -self.jitter_clip, self.jitter_clip)
        return out.astype(np.float32)


class NoAugmentation(Augmentation):
    """Identity augmentation."""

    def __init__(self) -> None:
        super().__init__(rotation="none", scale=(1.0, 1.0), shift=0.0, jitter_sigma=0.0,
                         perturb_sigma=0.0)
