"""Two-process DDP on CPU (gloo): every rank holds the same complete bank and clusters.

The bank of a DDP run must be exactly what one process computes from the same weights
(each rank embeds only its shard; the rows are gathered), and the clusters must be the
ones rank 0 computes from that bank (broadcast), so negatives come from the whole dataset.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import torch
from conftest import ROOT, compose_config
from hydra.utils import instantiate

from distinct.ddp import shard_indices
from distinct.detector import Detector
from distinct.distinctiveness import predict_distinctiveness

# 13 shapes: the two shards are unequal (7 + 6), so padding in the gather is exercised
DDP_TINY = ["data.num_shapes=13", "data.num_eval_shapes=4", "data.num_points=128",
            "data.pool_size=256", "data.batch_size=4", "trainer.max_epochs=2",
            "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
            "callbacks.render.every_n_epochs=0", "logger=csv", "seed=3"]


def test_shard_indices_cover_every_shape_once():
    for n, world in [(13, 2), (8, 4), (3, 4)]:
        parts = [shard_indices(n, world, r) for r in range(world)]
        assert np.array_equal(np.concatenate(parts), np.arange(n))


def test_ranks_split_the_anchors_but_draw_negatives_from_everything():
    from types import SimpleNamespace

    from distinct.data.datamodule import ShapeDataModule
    from distinct.data.sources import load_synthetic

    dm = ShapeDataModule(load_synthetic(num_shapes=12, pool_size=64), num_points=32,
                         batch_size=3)
    dm.train_set.set_assignments(np.arange(12) % 2)
    anchors, negatives = {}, {}
    for rank in (0, 1):
        dm.trainer = SimpleNamespace(world_size=2, global_rank=rank)
        loader = dm.train_dataloader()
        loader.sampler.set_epoch(1)  # what Lightning does every epoch
        batches = list(loader)
        anchors[rank] = np.concatenate([b["index"].numpy() for b in batches])
        negatives[rank] = np.concatenate([b["neg_index"].numpy() for b in batches])
        assert (negatives[rank] % 2 != anchors[rank] % 2).all()  # another cluster
    assert len(anchors[0]) == len(anchors[1]) == 6  # 2 batches of 3 per rank
    assert sorted(np.concatenate([anchors[0], anchors[1]])) == list(range(12))
    # negatives are not confined to the rank's own shard
    assert set(negatives[0]) - set(anchors[0]) and set(negatives[1]) - set(anchors[1])


def test_ddp_cpu_two_ranks_agree_with_one_process(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "trainer=ddp_cpu", *DDP_TINY,
         "+callbacks.recluster.dump_rank_state=true", "hydra.run.dir=outputs/ddp"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "outputs" / "ddp"
    assert "Starting with 2 processes" in proc.stdout + proc.stderr

    def state(rank, tag):
        with np.load(run_dir / "rank_state" / f"rank{rank}_{tag}.npz") as f:
            return {k: f[k] for k in f.files}

    cfg = compose_config(DDP_TINY, tmp_path / "single")
    recluster = instantiate(cfg.callbacks.recluster)
    tags = ("epoch0", "epoch1", "final")
    states = {tag: (state(0, tag), state(1, tag)) for tag in tags}
    for tag, (r0, r1) in states.items():
        assert r0["bank"].shape == (13, 128) and r0["assignments"].shape == (13,)
        assert np.isfinite(r0["bank"]).all() and (np.linalg.norm(r0["bank"], axis=1) > 0).all()
        for key in ("bank", "assignments", "centroids"):  # identical on both ranks
            assert np.array_equal(r0[key], r1[key]), (tag, key)
    # the clusters used in epoch 1 / reported at the end are what one process computes from
    # the complete bank of the epoch before
    # (epoch 1 may still train the descriptor's first clusters: init_bank=descriptor holds
    # them until the bank's own clustering reproduces them)
    for bank_tag, assign_tag in (("epoch0", "epoch1"), ("final", "final")):
        bank = states[bank_tag][0]["bank"]
        single = recluster.method(bank, recluster.num_clusters, seed=recluster.seed)
        used = states[assign_tag][0]["assignments"]
        held = assign_tag == "epoch1" and np.array_equal(used, states["epoch0"][0]["assignments"])
        assert held or np.array_equal(single, used), assign_tag

    # the final bank = one process's eval pass over all shapes with the checkpoint's weights
    final = state(0, "final")
    det = Detector.from_checkpoint(run_dir / "checkpoints" / "last.ckpt", device="cpu")
    dm = instantiate(cfg.data)
    expected = predict_distinctiveness(det.net, dm.bank_set.all_points())["g"]
    assert np.allclose(final["bank"], expected, atol=1e-5), np.abs(final["bank"] - expected).max()
    ckpt = torch.load(run_dir / "checkpoints" / "last.ckpt", weights_only=True)
    saved = ckpt["callbacks"]["ReclusterCallback"]
    assert np.array_equal(saved["bank"].numpy(), final["bank"])


# train.py whose loss turns NaN on rank 1 only, in the second epoch
NAN_ON_RANK_1 = """
import os
from distinct.losses import JointLoss

forward = JointLoss.forward

def nan_on_rank_1(self, outputs, batch, centroids, assignments):
    terms = forward(self, outputs, batch, centroids, assignments)
    if os.environ.get("LOCAL_RANK") == "1" and self.calls_seen >= 1:
        terms["loss"] = terms["loss"] * float("nan")
    self.calls_seen += 1
    return terms

JointLoss.calls_seen = 0
JointLoss.forward = nan_on_rank_1
from distinct.train import main
main()
"""


def test_ddp_nan_on_one_rank_stops_every_rank(tmp_path):
    script = tmp_path / "nan_train.py"
    script.write_text(NAN_ON_RANK_1)
    proc = subprocess.run(
        [sys.executable, str(script), "trainer=ddp_cpu", *DDP_TINY, "trainer.max_epochs=3",
         "hydra.run.dir=outputs/nan"],
        cwd=tmp_path, capture_output=True, text=True, timeout=240)  # a hang would time out
    assert proc.returncode != 0
    last = tmp_path / "outputs" / "nan" / "checkpoints" / "last.ckpt"
    # both ranks stop on the NaN with the message (not rank 0 on a dead peer's connection)
    assert proc.stderr.count("FloatingPointError: training stopped: non-finite loss") == 2
    assert f"last good checkpoint is {last}" in proc.stderr
    assert torch.load(last, weights_only=True)["epoch"] == 0
