"""Checkpoint files: atomic writes, safe loads, and the check that a resume file is ours.

Lightning writes checkpoints through a :class:`CheckpointIO`; ours writes to a temporary
file in the same folder, fsyncs it and renames it over the target (``os.replace`` is atomic
on POSIX and Windows), so a process killed mid-write leaves the previous ``last.ckpt``
intact. Loads always use ``torch.load(weights_only=True)``: a checkpoint cannot execute code.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from distinct.module import CHECKPOINT_KEY
from distinct.scoring import Clustering, ScoreSettings

RESUME_KEYS = ("state_dict", "optimizer_states", "loops", "callbacks")


class CheckpointError(ValueError):
    """A file that is missing, unreadable, or not a distinct checkpoint."""


def read_checkpoint(path: str | Path, key: str = CHECKPOINT_KEY, kind: str = "distinct",
                    hint: str = "train one with `python train.py`") -> dict:
    """Load a checkpoint safely (tensors and plain containers only) and check it is ours.

    ``key`` is the entry our modules write (``kind`` names it in errors, ``hint`` says how to
    make one).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{kind} checkpoint not found: {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # pickle, zip and unsafe-global errors all mean "not ours"
        raise CheckpointError(f"{path}: not a readable {kind} checkpoint ({err})") from err
    if not isinstance(checkpoint, dict) or key not in checkpoint \
            or "state_dict" not in checkpoint:
        raise CheckpointError(f"{path}: not a {kind} checkpoint (no '{key}' entry; {hint})")
    return checkpoint


def load_net_weights(net: torch.nn.Module, checkpoint: dict, path: str | Path) -> None:
    """Load the ``net.*`` weights of a LightningModule checkpoint into ``net``."""
    weights = {k.removeprefix("net."): v for k, v in checkpoint["state_dict"].items()
               if k.startswith("net.")}
    try:
        net.load_state_dict(weights)
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not match the stored network "
                              f"config ({err})") from err


class AtomicCheckpointIO(TorchCheckpointIO):
    """``torch.save`` to ``.<name>.<pid>.tmp`` + fsync + rename; ``weights_only`` loads."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: str | Path,
                        storage_options: Any | None = None) -> None:
        if storage_options is not None:
            raise TypeError("AtomicCheckpointIO does not take storage_options")
        import torch

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as f:
                torch.save(checkpoint, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)  # only exists when the write failed
        for stale in path.parent.glob(f".{path.name}.*.tmp"):  # left by a killed writer
            stale.unlink(missing_ok=True)

    def load_checkpoint(self, path: str | Path, map_location: Callable | None = None,
                        weights_only: bool | None = None) -> dict[str, Any]:
        return super().load_checkpoint(path, map_location=map_location or "cpu",
                                       weights_only=True)


def check_resume_checkpoint(path: str | Path) -> Path:
    """Fail early and clearly unless ``path`` is a complete distinct training checkpoint.

    Raises :class:`CheckpointError` for a missing file, a file that is not
    a (safe) torch checkpoint, a checkpoint of another program, or one without the training
    state (optimiser, loops, memory bank) needed to continue.
    """
    path = Path(path).expanduser()
    checkpoint = read_checkpoint(path)
    missing = [k for k in RESUME_KEYS if k not in checkpoint]
    if "ReclusterCallback" not in checkpoint.get("callbacks", {}):
        missing.append("callbacks.ReclusterCallback (memory bank)")
    if missing:
        raise CheckpointError(f"ckpt_path={path}: cannot resume training from it, it lacks "
                              f"{', '.join(missing)}")
    return path.resolve()


INFERENCE_CALLBACK_KEYS = ("centroids", "assignments", "num_clusters")


def export_inference_checkpoint(src: str | Path, dst: str | Path,
                                metadata: dict[str, Any] | None = None) -> Path:
    """Write a small copy of a ``train.py`` checkpoint that only serves inference.

    Keeps the weights (fp32), the network config (``"distinct"``), the cluster centroids and
    final assignments; drops optimizer and scheduler states, loop progress, RNG states and
    the memory bank, so the file is about the size of the weights. ``metadata`` (data,
    epochs, metrics, ...) is stored under ``"distinct"]["model_card"]``. The copy loads with
    :meth:`distinct.detector.Detector.from_checkpoint`, not as a resume point.
    """

    checkpoint = read_checkpoint(src)
    recluster = checkpoint.get("callbacks", {}).get("ReclusterCallback", {})
    card = dict(checkpoint[CHECKPOINT_KEY])
    if metadata:
        card["model_card"] = dict(metadata)
    slim = {"state_dict": {k: v.float() if v.is_floating_point() else v
                           for k, v in checkpoint["state_dict"].items() if k.startswith("net.")},
            CHECKPOINT_KEY: card,
            "callbacks": {"ReclusterCallback": {k: recluster[k] for k in INFERENCE_CALLBACK_KEYS
                                                if k in recluster}}}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    AtomicCheckpointIO().save_checkpoint(slim, dst)
    return dst


CLUSTERING_KEY = "clustering"  # checkpoint["distinct"]["clustering"]: the final clustering
SCORING_KEY = "scoring"        # checkpoint["distinct"]["scoring"]: the run's ScoreSettings


def _array(value: Any, dtype) -> np.ndarray | None:
    if value is None:
        return None
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=dtype)


def attach_final_clustering(path: str | Path, clustering: Clustering,
                            settings: ScoreSettings) -> None:
    """Store a run's final clustering and its d settings in a checkpoint (rewritten
    atomically), so every tool scores new shapes as the run's report did.

    The clustering is the one of ``on_fit_end``, not the last epoch's callback state: the
    final re-clustering may number the clusters differently.
    """
    checkpoint = read_checkpoint(path)

    def tensor(x, dtype):
        return None if x is None else torch.from_numpy(np.ascontiguousarray(x, dtype=dtype))

    checkpoint[CHECKPOINT_KEY][CLUSTERING_KEY] = {
        "centroids": tensor(clustering.centroids, np.float32),
        "assignments": tensor(clustering.assignments, np.int64),
        "reference_points": tensor(clustering.reference_points, np.float32),
        "reference_clusters": tensor(clustering.reference_clusters, np.int64),
    }
    checkpoint[CHECKPOINT_KEY][SCORING_KEY] = settings.to_dict()
    checkpoint[CHECKPOINT_KEY].pop("contrast_reference", None)
    AtomicCheckpointIO().save_checkpoint(checkpoint, path)


def read_clustering(checkpoint: dict) -> Clustering | None:
    """The final clustering of a checkpoint read with :func:`read_checkpoint`.

    Checkpoints written before the final clustering had its own entry carry it in two
    places (the geometric contrast's reference and the recluster callback's state of the
    last epoch): the reference's centroids are the final ones and win.
    """
    card = checkpoint.get(CHECKPOINT_KEY, {})
    stored = card.get(CLUSTERING_KEY)
    if stored is not None:
        return Clustering(centroids=_array(stored["centroids"], np.float32),
                          assignments=_array(stored.get("assignments"), np.int64),
                          reference_points=_array(stored.get("reference_points"), np.float32),
                          reference_clusters=_array(stored.get("reference_clusters"), np.int64))
    callback = checkpoint.get("callbacks", {}).get("ReclusterCallback", {})
    reference = card.get("contrast_reference")
    if reference is not None and "centroids" in reference:
        return Clustering(centroids=_array(reference["centroids"], np.float32),
                          assignments=_array(callback.get("assignments"), np.int64),
                          reference_points=_array(reference["points"], np.float32),
                          reference_clusters=_array(reference["clusters"], np.int64))
    if callback.get("centroids") is not None:
        return Clustering(centroids=_array(callback["centroids"], np.float32),
                          assignments=_array(callback.get("assignments"), np.int64))
    return None


def read_score_settings(checkpoint: dict) -> ScoreSettings:
    """The d settings a checkpoint was reported with (older files: their stored rule and
    channel reduction, single pass)."""
    card = checkpoint.get(CHECKPOINT_KEY, {})
    if card.get(SCORING_KEY) is not None:
        return ScoreSettings.from_dict(card[SCORING_KEY])
    reference = card.get("contrast_reference") or {}
    rule = str(reference.get("rule", "geometric_contrast")) if "centroids" in reference \
        else "network"
    return ScoreSettings(rule=rule, reduce=card.get("config", {}).get("reduce") or "max")
