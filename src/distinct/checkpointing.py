"""Checkpoint files: atomic writes, safe loads, and the check that a resume file is ours.

Lightning writes checkpoints through a :class:`CheckpointIO`; ours writes to a temporary
file in the same folder, fsyncs it and renames it over the target (``os.replace`` is atomic
on POSIX and Windows), so a process killed mid-write leaves the previous ``last.ckpt``
intact (its temporary is removed on the next save or resume there). Loads always use
``torch.load(weights_only=True)``, and a network is rebuilt from a checkpoint's config only
out of registered building blocks (:func:`build_network`), so a checkpoint cannot execute code.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from distinct.checkpoint_keys import CHECKPOINT_KEY, SCORING_KEY
from distinct.config_schema import resume_mismatch
from distinct.models import attention as attention_blocks
from distinct.models import backbones
from distinct.models import classifier as classifier_blocks
from distinct.models import pooling as pooling_blocks
from distinct.models.network import DistinctNet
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


# The only callables a checkpoint's config may name: the project's own building blocks, by
# their ``_target_`` as the configs spell it. A checkpoint is data from anywhere; Hydra's
# ``instantiate`` would call whatever it names (``pathlib.Path.write_text``, ``shutil.copyfile``).
BLOCK_ROLES = ("backbone", "attention", "pooling", "classifier")
_SPECIAL_KEYS = ("_target_", "_args_")
_blocks: dict[str, dict[str, type]] | None = None


def network_blocks() -> dict[str, dict[str, type]]:
    """role -> {``_target_`` -> class} of every block a checkpoint may build."""
    global _blocks
    if _blocks is None:
        roles = {"backbone": [getattr(backbones, n) for n in backbones.__all__
                              if n.endswith("Backbone")],
                 "attention": [attention_blocks.CBAMAttention, attention_blocks.NoAttention],
                 "pooling": [getattr(pooling_blocks, n) for n in pooling_blocks.__all__
                             if n.endswith("Pooling")],
                 "classifier": [classifier_blocks.PointNetClassifier]}
        public = {"backbone": "distinct.models.backbones"}  # the configs' re-exported names
        _blocks = {role: {} for role in BLOCK_ROLES}
        for role, classes in roles.items():
            for cls in classes:
                _blocks[role][f"{cls.__module__}.{cls.__qualname__}"] = cls
                if role in public:
                    _blocks[role][f"{public[role]}.{cls.__qualname__}"] = cls
    return _blocks


def register_block(role: str, cls: type, target: str | None = None) -> None:
    """Allow checkpoints to build ``cls`` as a ``role`` block (your own backbone, say);
    ``target``: the ``_target_`` your configs give it (default ``module.QualName``)."""
    if role not in BLOCK_ROLES:
        raise ValueError(f"role={role!r}: choose one of {', '.join(BLOCK_ROLES)}")
    network_blocks()[role][target or f"{cls.__module__}.{cls.__qualname__}"] = cls


def _check_block_config(node: Any, where: str, allowed: dict[str, type]) -> None:
    """Raise :class:`CheckpointError` unless every ``_target_`` below ``node`` is allowed and
    every value is plain data (the whole tree is checked before anything is built)."""
    if isinstance(node, dict):
        for key in node:
            if not isinstance(key, str):
                raise CheckpointError(f"{where}: non-string key {key!r}")
            if key.startswith("_") and key.endswith("_") and key not in _SPECIAL_KEYS:
                raise CheckpointError(f"{where}.{key}: not allowed in a checkpoint's network "
                                      "config")
        if "_target_" in node:
            target = node["_target_"]
            if not isinstance(target, str) or target not in allowed:
                names = sorted({cls.__qualname__ for cls in allowed.values()})
                raise CheckpointError(f"{where}._target_={target!r} is not a registered "
                                      f"network block (allowed: {', '.join(names)})")
            all_blocks = {t: c for blocks in network_blocks().values() for t, c in blocks.items()}
            allowed = all_blocks  # nested blocks: any registered one
        elif "_args_" in node:
            raise CheckpointError(f"{where}._args_ without a _target_")
        for key, value in node.items():
            if key != "_target_":
                _check_block_config(value, f"{where}.{key}", allowed)
    elif isinstance(node, list | tuple):
        for i, value in enumerate(node):
            _check_block_config(value, f"{where}[{i}]", allowed)
    elif not isinstance(node, str | int | float | bool | type(None)):
        raise CheckpointError(f"{where}: {type(node).__name__} is not plain config data")


def _build(node: Any) -> Any:
    if isinstance(node, list | tuple):
        return [_build(v) for v in node]
    if not isinstance(node, dict):
        return node
    kwargs = {k: _build(v) for k, v in node.items() if k not in _SPECIAL_KEYS}
    if "_target_" not in node:
        return kwargs
    cls = next(blocks[node["_target_"]] for blocks in network_blocks().values()
               if node["_target_"] in blocks)
    return cls(*_build(node.get("_args_", [])), **kwargs)


def build_block(config: Any, role: str, where: str | None = None) -> torch.nn.Module:
    """The ``role`` block (:data:`BLOCK_ROLES`) a checkpoint's config describes.

    Only registered classes (:func:`network_blocks`, :func:`register_block`) are built, with
    plain values as arguments; any other ``_target_`` anywhere in the tree (``_args_``
    included) raises :class:`CheckpointError` naming it before anything is called.
    """
    where = where or role
    if not isinstance(config, dict) or "_target_" not in config:
        raise CheckpointError(f"{where}: the stored network config has no _target_ "
                              f"(got {type(config).__name__})")
    _check_block_config(config, where, network_blocks()[role])
    try:
        return _build(config)
    except (TypeError, ValueError) as err:  # wrong or missing arguments of a known block
        raise CheckpointError(f"{where}: the stored config does not build a "
                              f"{config['_target_']} ({err})") from err


def build_network(config: dict, source: str | Path | None = None) -> torch.nn.Module:
    """The :class:`~distinct.models.network.DistinctNet` of a ``train.py`` checkpoint's
    config (``checkpoint["distinct"]["config"]``), from registered blocks only; errors
    name ``source`` (the file)."""
    where = f"{source}: config" if source else "config"
    if not isinstance(config, dict):
        raise CheckpointError(f"{where} is a {type(config).__name__}, not a mapping")
    backbone = config.get("backbone")
    attention = config.get("attention")
    pooling = config.get("pooling")  # absent in checkpoints from before pooling was a block
    # all checked before any is built: a bad attention must not follow a built backbone
    for node, role in ((backbone, "backbone"), (attention, "attention"), (pooling, "pooling")):
        if isinstance(node, dict):
            _check_block_config(node, f"{where}.{role}", network_blocks()[role])
    return DistinctNet(backbone=build_block(backbone, "backbone", f"{where}.backbone"),
                       attention=build_block(attention, "attention", f"{where}.attention"),
                       pooling=None if pooling is None
                       else build_block(pooling, "pooling", f"{where}.pooling"))


def _pid_alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill would terminate the process there: keep its files
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def remove_stale_temp_files(folder: str | Path) -> list[Path]:
    """Delete ``.<name>.<pid>.tmp`` files (our atomic writes' temporaries) in ``folder``
    whose writing process is gone; returns the removed paths."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for tmp in folder.glob(".*.*.tmp"):
        pid = tmp.name[:-len(".tmp")].rpartition(".")[2]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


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
        remove_stale_temp_files(path.parent)  # of saves killed mid-write

    def load_checkpoint(self, path: str | Path, map_location: Callable | None = None,
                        weights_only: bool | None = None) -> dict[str, Any]:
        return super().load_checkpoint(path, map_location=map_location or "cpu",
                                       weights_only=True)


def check_resume_checkpoint(path: str | Path, run_config: dict | None = None) -> Path:
    """Fail early and clearly unless ``path`` is a complete distinct training checkpoint.

    Raises :class:`CheckpointError` for a missing file, a file that is not
    a (safe) torch checkpoint, a checkpoint of another program, one without the training
    state (optimiser, loops, memory bank) needed to continue, or, given this run's
    ``run_config`` (:func:`distinct.train.checkpoint_config`), one trained with another
    network or ``data.num_points`` (the message names the option).
    """
    path = Path(path).expanduser()
    remove_stale_temp_files(path.parent)  # the killed run's half-written saves
    checkpoint = read_checkpoint(path)
    missing = [k for k in RESUME_KEYS if k not in checkpoint]
    if "ReclusterCallback" not in checkpoint.get("callbacks", {}):
        missing.append("callbacks.ReclusterCallback (memory bank)")
    if missing:
        raise CheckpointError(f"ckpt_path={path}: cannot resume training from it, it lacks "
                              f"{', '.join(missing)}")
    stored = checkpoint[CHECKPOINT_KEY].get("config") if isinstance(
        checkpoint[CHECKPOINT_KEY], dict) else None
    if run_config is not None and isinstance(stored, dict):
        differs = resume_mismatch(stored, run_config)
        if differs:
            raise CheckpointError(f"ckpt_path={path}: {differs}")
    return path.resolve()


INFERENCE_CALLBACK_KEYS = ("centroids", "assignments", "num_clusters")


def export_inference_checkpoint(src: str | Path, dst: str | Path,
                                metadata: dict[str, Any] | None = None) -> Path:
    """Write a small copy of a ``train.py`` checkpoint that only serves inference.

    Keeps the weights (fp32), the network config (``"distinct"``), the cluster centroids and
    final assignments (once: the stored final clustering, or the recluster callback's state
    in files that have none); drops optimizer and scheduler states, loop progress, RNG states and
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
            CHECKPOINT_KEY: card}
    if CLUSTERING_KEY not in card:  # older files: the callback state is their only clustering
        slim["callbacks"] = {"ReclusterCallback": {k: recluster[k] for k in
                                                   INFERENCE_CALLBACK_KEYS if k in recluster}}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    AtomicCheckpointIO().save_checkpoint(slim, dst)
    return dst


CLUSTERING_KEY = "clustering"  # checkpoint["distinct"]["clustering"]: the final clustering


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
