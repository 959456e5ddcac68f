"""One checkpoint, one input: every entry point reports the same d.

The training report (``distinctiveness_eval.npz`` / ``metrics.json``), ``Detector`` (the
Python API), ``predict.py``, ``evaluate.py``'s ``distinct`` importance provider and the
applications' point scorer all go through :class:`distinct.scoring.Scorer` with the settings
the checkpoint stores.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import TINY, TINY_SYNTHETIC, compose_config
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from distinct.apps.io import predict_points
from distinct.config import CONFIG_DIR
from distinct.data.sources import unit_sphere_transform
from distinct.detector import Detector
from distinct.evaluation.importance import DistinctImportance
from distinct.evaluation.metrics import gt_auroc
from distinct.predict import run_prediction
from distinct.train import train


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    metrics = train(compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=2",
                                    "trainer.limit_train_batches=2"], out))
    return out, metrics


def test_report_and_detector_agree(run):
    out, metrics = run
    det = Detector.from_checkpoint(out / "checkpoints" / "last.ckpt", device="cpu")
    with np.load(out / "distinctiveness_eval.npz") as held:
        points, d, masks = held["points"], held["d"], held["gt_mask"]
    assert det.settings.rule == metrics["d_rule"] == "geometric_contrast"
    # the report drew its views from the held-out pools, with seed 0
    from hydra.utils import instantiate

    pools = instantiate(compose_config([*TINY, *TINY_SYNTHETIC], out).data.eval).points
    np.testing.assert_allclose(det.predict_batch(points, pools=pools)["d"], d, atol=1e-6)
    assert metrics["gt_auroc"] == pytest.approx(gt_auroc(d, masks))


def unit_cloud(points: np.ndarray) -> np.ndarray:
    centre, scale = unit_sphere_transform(points)
    return ((points - centre) / scale).astype(np.float32)


def test_every_entry_point_gives_the_same_d(run, tmp_path):
    out, _ = run
    ckpt = out / "checkpoints" / "last.ckpt"
    det = Detector.from_checkpoint(ckpt, device="cpu")
    with np.load(out / "distinctiveness_eval.npz") as held:
        # one cloud of exactly the network's size, already in the unit sphere, so that no
        # entry point subsamples or rescales it
        cloud = unit_cloud(held["points"][0])
    assert len(cloud) == det.num_points
    want = det.predict_batch(cloud)["d"]
    assert want.std() > 0

    # Detector.predict (the cloud path predict.py takes)
    np.testing.assert_allclose(det.predict(cloud).d, want, atol=1e-5)
    # predict.py on a file
    np.save(tmp_path / "cloud.npy", cloud)
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("predict", overrides=[f"ckpt={ckpt}", f"input={tmp_path / 'cloud.npy'}",
                                            f"out={tmp_path / 'pred'}", "progress=false",
                                            "export.outputs=[npz]",
                                            f"paths.output_dir={tmp_path / 'pred'}"])
    run_prediction(cfg)
    with np.load(tmp_path / "pred" / "cloud.npz") as pred:
        np.testing.assert_allclose(pred["d"], want, atol=1e-5)
    summary = json.loads((tmp_path / "pred" / "summary.json").read_text())
    assert summary["settings"]["rule"] == det.settings.rule
    # evaluate.py's distinct importance provider
    provider = DistinctImportance(ckpt, device="cpu")
    np.testing.assert_allclose(provider.score(cloud[None], None, 0)[0], want, atol=1e-5)
    # the applications' point scorer
    np.testing.assert_allclose(predict_points(det, cloud), want, atol=1e-5)


def test_epoch_checkpoints_score_with_the_run_settings(tmp_path):
    """A checkpoint written before the end (an epoch's, an interrupted run's last.ckpt)
    scores with the run's d settings, not the library defaults; the geometric contrast,
    whose reference clouds only the final file carries, becomes the network rule there."""
    from distinct.checkpointing import read_checkpoint, read_score_settings
    from distinct.scoring import ScoreSettings

    train(compose_config([*TINY, *TINY_SYNTHETIC, "scoring=network_contrast",
                          "scoring.passes=3", "trainer.max_epochs=2",
                          "trainer.limit_train_batches=1", "callbacks.checkpoint.keep_all=true"],
                         tmp_path))
    first = read_score_settings(read_checkpoint(tmp_path / "checkpoints" / "epoch000.ckpt"))
    final = read_score_settings(read_checkpoint(tmp_path / "checkpoints" / "last.ckpt"))
    assert first == final
    assert (first.reduce, first.passes, first.smooth_k, first.temperature) == \
        ("contrast", 3, 64, 0.07)
    assert first != ScoreSettings()

    out = tmp_path / "geometric"
    train(compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=2",
                          "trainer.limit_train_batches=1", "callbacks.checkpoint.keep_all=true"],
                         out))
    first = read_score_settings(read_checkpoint(out / "checkpoints" / "epoch000.ckpt"))
    final = read_score_settings(read_checkpoint(out / "checkpoints" / "last.ckpt"))
    assert final.rule == "geometric_contrast" and first.rule == "network"
    assert (first.reduce, first.passes, first.smooth_k) == (final.reduce, final.passes,
                                                            final.smooth_k)
    Detector.from_checkpoint(out / "checkpoints" / "epoch000.ckpt", device="cpu")
