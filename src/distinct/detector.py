"""Load a trained checkpoint and score point clouds: the prediction API.

    det = Detector.from_checkpoint("outputs/train/<run>/checkpoints/last.ckpt")
    out = det.predict_batch(clouds)        # (B, N, 3) -> d, raw, g (+ refined)

Checkpoints are read with ``torch.load(weights_only=True)``, so a file cannot execute code
when loaded; a file that is not a distinct checkpoint raises :class:`CheckpointError`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

from distinct.distinctiveness import predict_distinctiveness
from distinct.models.network import DistinctNet
from distinct.module import CHECKPOINT_KEY


class CheckpointError(ValueError):
    """A file that is missing, unreadable, or not a distinct checkpoint."""


def read_checkpoint(path: str | Path) -> dict:
    """Load a distinct checkpoint safely (tensors and plain containers only)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # pickle, zip and unsafe-global errors all mean "not ours"
        raise CheckpointError(f"{path}: not a readable distinct checkpoint ({err})") from err
    if not isinstance(checkpoint, dict) or CHECKPOINT_KEY not in checkpoint \
            or "state_dict" not in checkpoint:
        raise CheckpointError(f"{path}: not a distinct checkpoint (no '{CHECKPOINT_KEY}' entry; "
                              "train one with `python train.py`)")
    return checkpoint


class Detector:
    """A trained distinctiveness network ready for inference.

    Args:
        net: the :class:`DistinctNet` (put in eval mode here).
        num_points: points per cloud the network was trained with.
        centroids: (C, M) cluster centroids of the checkpoint (for ``reduce="contrast"``).
        config: the settings stored in the checkpoint.
        device: where the network runs.
    """

    def __init__(self, net: torch.nn.Module, num_points: int = 1024,
                 centroids: np.ndarray | None = None, config: dict | None = None,
                 device: str | torch.device = "cpu") -> None:
        self.device = torch.device(device)
        self.net = net.to(self.device).eval()
        self.num_points = int(num_points)
        self.centroids = centroids
        self.config = config or {}

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str | torch.device | None = None
                        ) -> Detector:
        """Rebuild the network of a ``train.py`` checkpoint (``last.ckpt``)."""
        checkpoint = read_checkpoint(path)
        config = checkpoint[CHECKPOINT_KEY]["config"]
        net = DistinctNet(backbone=instantiate(config["backbone"]),
                          attention=instantiate(config["attention"]))
        weights = {k.removeprefix("net."): v for k, v in checkpoint["state_dict"].items()
                   if k.startswith("net.")}
        try:
            net.load_state_dict(weights)
        except RuntimeError as err:
            raise CheckpointError(f"{path}: weights do not match the stored network "
                                  f"config ({err})") from err
        recluster = checkpoint.get("callbacks", {}).get("ReclusterCallback", {})
        centroids = recluster.get("centroids")
        if isinstance(centroids, torch.Tensor):
            centroids = centroids.numpy()
        device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        return cls(net, num_points=config.get("num_points") or 1024, centroids=centroids,
                   config=config, device=device)

    def predict_batch(self, points: np.ndarray, reduce: str = "max", batch_size: int = 32,
                      keep_refined: bool = False) -> dict[str, np.ndarray]:
        """Score (B, N, 3) clouds (or one (N, 3) cloud).

        Returns ``d`` (B, N) min-max normalised per shape, ``raw`` (B, N), ``g`` (B, M),
        ``spatial_weights`` (B, N) when the network has attention, and ``refined``
        (B, N, M) when ``keep_refined``. A single (N, 3) cloud gives arrays without the
        batch axis.
        """
        points = np.asarray(points, dtype=np.float32)
        single = points.ndim == 2
        if single:
            points = points[None]
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3) or (N, 3), got {points.shape}")
        out = predict_distinctiveness(self.net, points, reduce=reduce, batch_size=batch_size,
                                      device=self.device, centroids=self.centroids,
                                      keep_refined=keep_refined)
        return {k: v[0] for k, v in out.items()} if single else out
