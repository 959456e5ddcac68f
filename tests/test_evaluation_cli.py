"""The classifier training and every evaluate.py task end to end, on tiny real data."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONF, ROOT
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from distinct.checkpointing import CheckpointError
from distinct.classifier import load_classifier
from distinct.detector import Detector
from distinct.evaluation.app import evaluate

MODELNET = ["data=modelnet10", "data.max_shapes=24", "data.num_points=128",
            "data.batch_size=8", "trainer.max_epochs=1", "trainer.enable_progress_bar=false",
            "trainer.enable_model_summary=false", "logger=csv"]


def run(script, args, cwd=ROOT):
    # launched from the project root, as a user does (configs use ../shared/data paths)
    return subprocess.run([sys.executable, str(ROOT / script), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def evaluate_in_process(overrides, output_dir):
    """``python evaluate.py <overrides>`` without a new interpreter (faster)."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("evaluate", overrides=[*overrides, f"paths.output_dir={output_dir}"])
    return evaluate(cfg)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory, modelnet10):
    """A tiny ModelNet10 classifier and a tiny distinct checkpoint (train.py CLI)."""
    root = tmp_path_factory.mktemp("cli")
    paths = {}
    for name, extra in (("classifier", ["experiment=classifier"]),
                        ("a", ["num_clusters=3", "callbacks.render.every_n_epochs=0"])):
        proc = run("train.py", [*extra, *MODELNET, f"hydra.run.dir={root / name}"])
        assert proc.returncode == 0, proc.stderr[-3000:]
        paths[name] = root / name / "checkpoints" / "last.ckpt"
    paths["metrics"] = json.loads((root / "classifier" / "metrics.json").read_text())
    return paths


def test_classifier_training_and_checkpoint(checkpoints):
    metrics = checkpoints["metrics"]
    assert 0 <= metrics["val/acc"] <= 1 and metrics["epochs"] == 1
    assert "nmi" not in metrics and "gt_auroc" not in metrics  # no recluster, no report
    net = load_classifier(checkpoints["classifier"])  # weights_only load
    assert net.num_classes == 10
    with pytest.raises(CheckpointError, match="not a distinct checkpoint"):
        Detector.from_checkpoint(checkpoints["classifier"])
    with pytest.raises(CheckpointError, match="not a classifier checkpoint"):
        load_classifier(checkpoints["a"])


def test_downsample_task(checkpoints, tmp_path):
    out = tmp_path / "ds"
    proc = run("evaluate.py", ["task=downsample", f"classifier.ckpt={checkpoints['classifier']}",
                               f"task.checkpoints={{ours:{checkpoints['a']}}}",
                               "task.collection.max_shapes=12", "task.sizes=[256,16]",
                               "task.seeds=[0,1]", f"hydra.run.dir={out}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "downsample.csv")))
    providers = {r["provider"] for r in rows}
    assert len(providers) == 6 and "ours" in providers
    assert len(rows) == 6 * 2 * 2
    assert all(0 <= float(r["accuracy"]) <= 1 for r in rows)
    table = (out / "downsample.md").read_text()
    assert "| ours |" in table and "saliency [supervised, reads the classifier]" in table
    assert "circular" in table
    assert (out / "downsample.png").stat().st_size > 0
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))
    assert json.loads((out / "metrics.json").read_text())["wall_time_s"] > 0


def test_single_importance_and_missing_classifier(checkpoints, tmp_path):
    evaluate_in_process(["task=downsample", "importance=curvature", "importance.k=8",
                         f"classifier.ckpt={checkpoints['classifier']}",
                         "task.collection.max_shapes=8", "task.sizes=[64]", "task.seeds=[0]"],
                        tmp_path / "one")
    rows = list(csv.DictReader(open(tmp_path / "one" / "downsample.csv")))
    assert {r["provider"] for r in rows} == {"curvature"}
    with pytest.raises(ValueError, match="classifier.ckpt"):
        evaluate_in_process(["task=downsample"], tmp_path / "x")
    with pytest.raises(ValueError, match="unknown importance provider 'nope'"):
        evaluate_in_process(["task=gt", "task.providers=[nope]"], tmp_path / "y")
    with pytest.raises(ValueError, match="importance distinct"):  # no importance.ckpt
        evaluate_in_process(["task=gt", "importance=distinct"], tmp_path / "z")


def test_gt_fne_fpe_and_clusters_tasks(checkpoints, tmp_path):
    metrics = evaluate_in_process(["task=gt", f"task.checkpoints={{ours:{checkpoints['a']}}}",
                                   "task.collection.num_shapes=6", "task.num_points=128"],
                                  tmp_path / "gt")
    assert {"ours/auroc", "curvature/auroc", "random/auroc", "rarity/auroc", "ours/ap"} <= set(metrics)
    # training-free population rarity finds the extra parts of the synthetic planes
    assert metrics["rarity/auroc"] > 0.7
    assert (tmp_path / "gt" / "gt.md").is_file() and (tmp_path / "gt" / "gt.csv").is_file()

    # a detector against itself: Q = Q^, every point covers itself even at r = 0
    evaluate_in_process(["task=fne_fpe", f"task.tested={checkpoints['a']}",
                         f"task.reference={checkpoints['a']}", "task.num_shapes=4",
                         "task.num_points=256"], tmp_path / "fne")
    rows = list(csv.DictReader(open(tmp_path / "fne" / "fne_fpe.csv")))
    assert [float(r["r"]) for r in rows][::5] == [0.0, 0.05, 0.1]
    assert all(float(r["fne"]) == 0 and float(r["fpe"]) == 0 for r in rows)
    assert (tmp_path / "fne" / "fne_fpe.png").is_file()
    with pytest.raises(ValueError, match="task.reference"):
        evaluate_in_process(["task=fne_fpe", f"task.tested={checkpoints['a']}"], tmp_path / "x")

    metrics = evaluate_in_process(["task=clusters", f"task.ckpt={checkpoints['a']}",
                                   "task.collection.max_shapes=24",
                                   "task.eval_collection.max_shapes=8"], tmp_path / "cl")
    assert 0 < metrics["train/cluster_acc"] <= 1 and "eval/nmi" in metrics
    with pytest.raises(ValueError, match="clusters of 24 shapes"):
        evaluate_in_process(["task=clusters", f"task.ckpt={checkpoints['a']}",
                             "task.collection.max_shapes=20"], tmp_path / "bad")


def test_distinct_fps_provider_is_fps_at_strength_zero(checkpoints):
    from distinct.evaluation.importance import (
        DistinctFPSImportance,
        DistinctImportance,
        FPSImportance,
    )

    rng = np.random.default_rng(0)
    points = rng.uniform(-1, 1, (3, 300, 3)).astype(np.float32)
    plain = FPSImportance(max_points=100)(points, seed=4)
    zero = DistinctFPSImportance(checkpoints["a"], strength=0.0, max_points=100)
    np.testing.assert_array_equal(zero(points, seed=4), plain)
    strong = DistinctFPSImportance(checkpoints["a"], strength=3.0, max_points=100,
                                   d_rule="network")
    imp = strong(points, seed=4)
    assert ((imp > 0).sum(1) == 100).all() and strong.rule == "top" and strong.seeded
    d = DistinctImportance(checkpoints["a"], d_rule="network").score(points, None, 4)
    first32 = np.argsort(-imp, axis=1)[:, :32]
    # weighting by d pulls the first samples toward high d (vs plain FPS from the same start)
    assert np.take_along_axis(d, first32, 1).mean() > \
        np.take_along_axis(d, np.argsort(-plain, axis=1)[:, :32], 1).mean()
    with pytest.raises(ValueError, match="strength must be >= 0"):
        DistinctFPSImportance(checkpoints["a"], strength=-1)
