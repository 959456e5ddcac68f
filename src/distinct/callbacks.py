"""Training callbacks besides the memory bank's (:mod:`distinct.recluster`): the run's
checkpointing, RNG state in checkpoints, epoch summaries, TensorBoard renders of d and the
code's BatchNorm momentum schedule."""

from __future__ import annotations

import logging
import random
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint

from distinct.cluster_evidence import agreement
from distinct.cluster_quality import resolve_thresholds
from distinct.ddp import tensorboard
from distinct.recluster import ReclusterCallback
from distinct.rendering import render_point_views
from distinct.scoring import Clustering, Scorer, ScoreSettings
from distinct.viewer import add_point_clouds

log = logging.getLogger(__name__)


def run_checkpoint(dirpath: str | Path, every_n_epochs: int = 1,
                   keep_all: bool = False) -> ModelCheckpoint:
    """The run's checkpointing: ``last.ckpt`` (re)written at the end of every
    ``every_n_epochs``-th epoch, so a killed run resumes from it, and when training ends;
    never on an exception, so a NaN state cannot overwrite the last good one.
    ``keep_all``: also keep ``epoch<NNN>.ckpt`` of every checkpointed epoch."""
    return ModelCheckpoint(dirpath=dirpath, filename="epoch{epoch:03d}" if keep_all else "last",
                           auto_insert_metric_name=False, enable_version_counter=False,
                           save_top_k=-1 if keep_all else 1, save_last=True,
                           every_n_epochs=int(every_n_epochs))


class RNGStateCallback(Callback):
    """Stores the Python, NumPy and torch (CPU + CUDA) RNG states in every checkpoint.

    Restoring them on resume makes a resumed run draw the same dropout masks (and any other
    global random numbers) as an uninterrupted one. Everything is a tensor or a plain
    number, so checkpoints stay loadable with ``torch.load(weights_only=True)``.
    """

    def state_dict(self) -> dict:
        kind, keys, pos, has_gauss, cached = np.random.get_state()
        version, internal, gauss = random.getstate()
        state = {"torch": torch.get_rng_state(),
                 "numpy": {"kind": kind, "keys": torch.from_numpy(keys.astype(np.int64)),
                           "pos": int(pos), "has_gauss": int(has_gauss), "cached": float(cached)},
                 "python": {"version": version, "internal": list(internal), "gauss": gauss}}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        torch.set_rng_state(state_dict["torch"])
        n = state_dict["numpy"]
        np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"],
                             n["has_gauss"], n["cached"]))
        p = state_dict["python"]
        random.setstate((p["version"], tuple(p["internal"]), p["gauss"]))
        if "cuda" in state_dict and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state_dict["cuda"])


class EpochSummaryCallback(Callback):
    """One log line per epoch: losses, cluster metrics, time."""

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        m = trainer.callback_metrics
        parts = [f"epoch {trainer.current_epoch + 1}/{trainer.max_epochs}"]
        for key in sorted(m):
            if key.startswith(("train/", "cluster/nmi", "cluster/cluster_acc", "cluster/min",
                               "cluster/silhouette", "cluster/stability")):
                parts.append(f"{key.split('/')[-1]} {float(m[key]):.4f}")
        parts.append(f"{time.perf_counter() - getattr(self, '_t0', time.perf_counter()):.1f}s")
        if trainer.is_global_zero:
            log.info(" | ".join(parts))


@dataclass(frozen=True)
class NextAttempt:
    """What the run trains after an attempt the types check stopped: a new start from
    ``seed``, or (``resume`` set) the stopped attempt ``resume`` continued from its checkpoint;
    ``figures`` go to ``metrics.json``, ``reason`` to the log."""

    seed: int
    resume: int | None = None
    figures: dict = field(default_factory=dict)
    reason: str = ""


class TypesCheckCallback(Callback):
    """Checks after ``at_epoch`` epochs whether the clusters are types and, with restarts
    left, stops a run whose clusters are not, so that
    :func:`distinct.train.train` restarts it from another seed: deep clustering from random
    clusters can settle on a split that is not the collection's types, as k-means can from
    one start, and the label-free verdict of the run's own thresholds
    (:meth:`~distinct.recluster.ReclusterCallback.check_types`) tells the two apart.

    Args:
        at_epoch: epochs trained when the clusters are checked.
        max_restarts: further attempts after the first (0: the check is only logged). The
            last attempt is trained to the end whatever its check says: the figures of clusters
            still forming rank attempts poorly, so none is picked on them.
        seed_stride: attempt ``k`` runs with ``seed + k * seed_stride``.
        thresholds: ``{figure: threshold}`` the check needs (default: the run's
            ``clustered_thresholds``); a run's final verdict keeps its own.
    """

    resumes_attempts = False  # whether next_attempt may continue a stopped attempt

    def __init__(self, at_epoch: int = 15, max_restarts: int = 1, seed_stride: int = 1000,
                 thresholds: dict[str, float] | None = None) -> None:
        if at_epoch < 2 or max_restarts < 0:
            raise ValueError(f"callbacks.types_check: at_epoch must be >= 2 and max_restarts "
                             f">= 0, got {at_epoch} and {max_restarts}")
        self.at_epoch, self.max_restarts = int(at_epoch), int(max_restarts)
        self.may_stop = self.max_restarts > 0  # begin_attempt: False for the last attempt
        self.seed_stride = int(seed_stride)
        self.thresholds = resolve_thresholds(thresholds) if thresholds else None
        self.figures: dict | None = None

    @property
    def stopped(self) -> bool:
        """Whether the check found no types and stopped the run for a restart."""
        return self.may_stop and self.figures is not None and not self.figures["clustered"]

    def begin_attempt(self, attempts: list[dict], resumed: bool) -> None:
        """Before an attempt: ``attempts`` are the ones stopped so far; a ``resumed`` attempt
        is trained to the end."""
        self.may_stop = not resumed and len(attempts) < self.max_restarts

    def next_attempt(self, attempts: list[dict], seed: int) -> NextAttempt:
        """After the check stopped ``attempts[-1]``: a new start from ``seed + k * stride``."""
        return NextAttempt(seed + self.seed_stride * len(attempts), reason=(
            f"the clusters are not types ({attempts[-1]['types_figures']})"))

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch + 1 != self.at_epoch:
            return
        recluster = next(c for c in trainer.callbacks if isinstance(c, ReclusterCallback))
        self.figures = recluster.check_types(trainer, self.thresholds)
        log.info("epoch %d: types check: %s", self.at_epoch, self.figures["types_figures"])
        if self.stopped:
            trainer.should_stop = True


class SeedAgreementCheck(TypesCheckCallback):
    """Types are what independent starts agree on: trains ``at_epoch`` epochs from up to
    ``max_seeds`` seeds (``seed + k * seed_stride``) until two of them cluster the collection
    alike (NMI of their clusterings >= ``min_agreement``), then continues the first of the two
    that agree best from its checkpoint to the end. A split that is not the types (a start's
    own split of a continuous variation) is drawn differently by every seed, while the
    collection's types are found again; a single start's separation figures cannot tell the
    two apart while the clusters still form (docs/RESULTS.md, "Real airplanes"). When no two
    starts agree the first is continued, and ``metrics.json`` says so.

    Args:
        at_epoch: epochs each start trains before the starts are compared.
        max_seeds: starts at most (>= 2).
        min_agreement: NMI two starts' clusterings need to count as the same clusters.
        seed_stride: start ``k`` runs with ``seed + k * seed_stride``.
    """

    resumes_attempts = True

    def __init__(self, at_epoch: int = 20, max_seeds: int = 3, min_agreement: float = 0.3,
                 seed_stride: int = 1000) -> None:
        if max_seeds < 2 or not 0.0 < min_agreement <= 1.0:
            raise ValueError(f"callbacks.types_check: max_seeds must be >= 2 and min_agreement "
                             f"in (0, 1], got {max_seeds} and {min_agreement}")
        super().__init__(at_epoch=at_epoch, max_restarts=max_seeds - 1, seed_stride=seed_stride)
        self.max_seeds, self.min_agreement = int(max_seeds), float(min_agreement)

    @property
    def stopped(self) -> bool:
        """Every start stops at ``at_epoch`` until one is chosen to be continued."""
        return self.may_stop and self.figures is not None

    def begin_attempt(self, attempts: list[dict], resumed: bool) -> None:
        self.may_stop = not resumed

    def next_attempt(self, attempts: list[dict], seed: int) -> NextAttempt:
        """The first of the best-agreeing pair of starts if it agrees enough; else a new start
        while starts are left; else the first start."""
        pairs = {(i, j): agreement(attempts[i]["assignments"], attempts[j]["assignments"])
                 for i in range(len(attempts)) for j in range(i + 1, len(attempts))}
        best = max(pairs, key=pairs.get) if pairs else None
        agreed = best is not None and pairs[best] >= self.min_agreement
        shown = {f"{attempts[i]['seed']}-{attempts[j]['seed']}": round(v, 4)
                 for (i, j), v in pairs.items()}
        if not agreed and len(attempts) < self.max_seeds:
            return NextAttempt(seed + self.seed_stride * len(attempts), reason=(
                f"no two starts agree yet (NMI {shown or '-'}, needs {self.min_agreement})"))
        chosen = best[0] if agreed else 0
        return NextAttempt(attempts[chosen]["seed"], resume=chosen,
                           figures={"seed_agreement": shown, "seeds_agree": agreed},
                           reason=f"starts agree: NMI {shown}" if agreed else
                           f"no two starts agree (NMI {shown}): continuing the first")


class DistinctivenessRenderCallback(Callback):
    """Every few epochs, render a few fixed shapes coloured by the network's d (the run's
    ``scoring`` settings with the network rule and this epoch's clusters) into TensorBoard;
    :meth:`render_final` draws the final report's d (of its rule) at the end."""

    def __init__(self, every_n_epochs: int = 5, num_shapes: int = 4):
        self.every_n_epochs = int(every_n_epochs)
        self.num_shapes = int(num_shapes)

    def _render(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        tb = tensorboard(trainer)
        if tb is None or self.every_n_epochs <= 0:
            return
        dm = trainer.datamodule
        ds = dm.eval_set or dm.bank_set
        n = min(self.num_shapes, len(ds))
        # spread over the collection so several types appear
        idx = np.linspace(0, len(ds) - 1, n).round().astype(int)
        points = np.stack([ds[int(i)]["points"].numpy() for i in idx])
        # the network rule with this epoch's clusters (the final clustering does not exist yet)
        recluster = next((c for c in trainer.callbacks if isinstance(c, ReclusterCallback)
                          and c.centroids is not None), None)
        clustering = None if recluster is None else Clustering(centroids=recluster.centroids)
        settings = ScoreSettings.from_dict(getattr(pl_module, "score_settings", None))
        if clustering is None and settings.reduce == "contrast":
            settings = replace(settings, reduce="max")
        res = Scorer(pl_module.net, replace(settings, rule="network"), clustering,
                     device=pl_module.device).score(points, pools=ds.collection.points[idx])
        for k, i in enumerate(idx):
            fig = render_point_views(points[k], res["d"][k], title=ds.collection.names[i])
            tb.add_figure(f"distinctiveness/{ds.collection.names[i]}", fig,
                          trainer.current_epoch)

    def render_final(self, trainer: L.Trainer, arrays: dict, rule: str) -> None:
        """Render the final report's d (``arrays``: ``points``, ``d``, ``names``) of a few
        shapes, spread over the collection, as ``final_d/<name>`` images and as coloured
        point clouds of TensorBoard's mesh plugin, ``final_d_3d/<name>``."""
        tb = tensorboard(trainer)
        if tb is None or self.num_shapes <= 0:
            return
        n = min(self.num_shapes, len(arrays["points"]))
        for i in np.linspace(0, len(arrays["points"]) - 1, n).round().astype(int):
            name = str(arrays["names"][i])
            fig = render_point_views(arrays["points"][i], arrays["d"][i],
                                     title=f"{name}: d ({rule})")
            tb.add_figure(f"final_d/{name}", fig, trainer.current_epoch)
            add_point_clouds(tb, "final_d_3d", arrays["points"][i][None], arrays["d"][i][None],
                             [name], trainer.current_epoch)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        last = trainer.current_epoch + 1 == trainer.max_epochs
        if self.every_n_epochs > 0 and ((trainer.current_epoch + 1) % self.every_n_epochs == 0
                                        or last):
            self._render(trainer, pl_module)


class BatchNormMomentumScheduler(Callback):
    """The code's BatchNorm schedule: TF decay from ``initial_decay`` up to ``final_decay``.

    ``decay = min(final_decay, 1 - (1 - initial_decay) * decay_rate ** floor(samples /
    decay_samples))`` with ``samples = step * samples_per_step``; PyTorch momentum is
    ``1 - decay`` (0.5 at the start, 0.01 at the end). Applied to every BatchNorm of the net.
    """

    def __init__(
        self,
        samples_per_step: int,
        initial_decay: float = 0.5,
        final_decay: float = 0.99,
        decay_rate: float = 0.5,
        decay_samples: int = 200_000,
    ) -> None:
        self.samples_per_step = int(samples_per_step)
        self.initial_decay, self.final_decay = float(initial_decay), float(final_decay)
        self.decay_rate, self.decay_samples = float(decay_rate), int(decay_samples)

    def momentum(self, step: int) -> float:
        """PyTorch BatchNorm momentum at optimiser step ``step``."""
        k = (step * self.samples_per_step) // self.decay_samples
        decay = min(self.final_decay, 1.0 - (1.0 - self.initial_decay) * self.decay_rate**k)
        return 1.0 - decay

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule,
                             batch: object, batch_idx: int) -> None:
        m = self.momentum(trainer.global_step)
        for module in pl_module.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.momentum = m
