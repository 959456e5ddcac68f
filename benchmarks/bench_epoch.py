"""Time of one training epoch on ModelNet10 train (3,928 shapes, triplets, pointnet2).

    flock /tmp/distinct-cpu.lock python benchmarks/bench_epoch.py [--quick]
        [--batches 20] [--backbone pointnet2] [--points 1024] [overrides ...]

Runs the real pipeline (``conf/train.yaml`` with ``preset=modelnet10``: triplet DataLoader,
DistinctNet, joint loss, Adam, ReclusterCallback) in Lightning for one epoch limited to
``--batches`` training batches (``trainer.limit_train_batches``), and times its parts:
the re-clustering at the epoch start, every training batch (data loading included) and the
bank refresh at the epoch end (always over every shape).  A full epoch would hold the
shared CPU lock for several minutes, so the epoch time is *extrapolated*:
``clustering + mean batch time x batches per epoch + bank refresh`` (``extrapolated: true``
in the row; ``--batches 0`` runs the full epoch).  Extra Hydra overrides may follow.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import _common
import lightning as L
from _common import emit, machine
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from distinct.runtime import keep_freed_memory
from distinct.train import build_module

DATA = _common.ROOT.parent / "shared" / "data" / "modelnet10"


class _Mark(L.Callback):
    """Timestamps of the epoch and batch hooks (one instance before, one after the others)."""

    def __init__(self, events: list, tag: str) -> None:
        self.events, self.tag = events, tag

    def _mark(self, what: str) -> None:
        self.events.append((self.tag, what, time.perf_counter()))

    def on_train_epoch_start(self, *_):
        self._mark("epoch_start")

    def on_train_batch_start(self, *_):
        self._mark("batch_start")

    def on_train_batch_end(self, *_):
        self._mark("batch_end")

    def on_train_epoch_end(self, *_):
        self._mark("epoch_end")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="40 shapes, 256 points, 2 batches")
    parser.add_argument("--batches", type=int, default=20, help="0: the full epoch")
    parser.add_argument("--backbone", default="pointnet2")
    parser.add_argument("--points", type=int, default=1024)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides")
    args = parser.parse_args(argv)
    overrides = [
        "preset=modelnet10", f"data.path={DATA / 'train.h5'}", "data.eval_path=null",
        f"backbone={args.backbone}", f"data.num_points={args.points}", "paths.output_dir=.",
        "trainer.max_epochs=1", "trainer.enable_progress_bar=false",
        "trainer.enable_model_summary=false", "+trainer.enable_checkpointing=false",
    ]
    if args.quick:
        args.batches, args.points = 2, 256
        overrides += ["data.max_shapes=40", "data.batch_size=4", "num_clusters=4"]
    overrides += args.overrides
    with initialize_config_dir(config_dir=str(_common.ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    if cfg.get("keep_freed_memory"):  # what train.py does (earlier runs of this script did not)
        keep_freed_memory()
    machine("epoch")
    L.seed_everything(cfg.seed, workers=True)
    datamodule = instantiate(cfg.data)
    recluster = instantiate(cfg.callbacks.recluster)
    module = build_module(cfg)
    events: list = []
    trainer = instantiate(
        cfg.trainer, callbacks=[_Mark(events, "pre"), recluster, _Mark(events, "post")],
        logger=False, limit_train_batches=args.batches or None,
    )
    t0 = time.perf_counter()
    trainer.fit(module, datamodule=datamodule)
    wall = time.perf_counter() - t0

    def at(tag: str, what: str) -> list[float]:
        return [t for g, w, t in events if g == tag and w == what]

    cluster_s = at("post", "epoch_start")[0] - at("pre", "epoch_start")[0]
    starts, ends = at("post", "batch_start"), at("pre", "batch_end")
    # a batch = data loading since the previous batch ended + the step itself
    prev = [at("post", "epoch_start")[0], *ends[:-1]]
    batch_s = [e - p for p, e in zip(prev, ends, strict=True)]
    step_s = [e - s for s, e in zip(starts, ends, strict=True)]
    bank_s = at("post", "epoch_end")[0] - at("pre", "epoch_end")[0]
    shapes = len(datamodule.train_set)
    per_epoch = max(1, shapes // datamodule.batch_size)  # drop_last
    measured = len(batch_s)
    mean_batch = statistics.fmean(batch_s[1:] if measured > 2 else batch_s)
    epoch_s = cluster_s + mean_batch * per_epoch + bank_s
    clouds = len(module.clouds) * datamodule.batch_size
    emit(bench="epoch", data="modelnet10", shapes=shapes, backbone=args.backbone,
         points=args.points, batch=datamodule.batch_size, clouds_per_batch=clouds,
         batches_measured=measured, batches_per_epoch=per_epoch,
         extrapolated=measured < per_epoch, cluster_s=cluster_s,
         batch_s=mean_batch, step_s=statistics.fmean(step_s),
         ms_per_cloud=mean_batch / clouds * 1e3, bank_refresh_s=bank_s,
         epoch_s=epoch_s, epoch_min=epoch_s / 60, wall_s=wall,
         target_min=12, meets_target=bool(math.isfinite(epoch_s) and epoch_s <= 720))


if __name__ == "__main__":
    main()
