"""Helpers of the experiment scripts that turn logs into table rows (no training)."""

from __future__ import annotations

import importlib.util

import pytest
from conftest import ROOT


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def readme():
    return load("readme_commands")


def test_training_progress_from_epoch_lines(readme, tmp_path):
    log = tmp_path / "run.log"
    log.write_text("[x][distinct.callbacks][INFO] - epoch 1/30 | nmi 0.01 | loss 7.5 | 420.0s\n"
                   "noise\n"
                   "[x][distinct.callbacks][INFO] - epoch 2/30 | nmi 0.32 | loss 3.9 | 410.0s\n")
    assert readme.training_progress(log) == {"epochs_done": 2, "epochs_total": 30,
                                             "epoch_s": 415.0}


def test_training_progress_inside_the_first_epoch(readme, tmp_path):
    # the rich progress bar rewrites one line with \r: elapsed 0:01:10, left 0:08:05
    log = tmp_path / "run.log"
    log.write_text("Epoch 0/29 ━━      10/246 0:00:20 • 0:09:00 0.4it/s\r"
                   "Epoch 0/29 ━━━━    30/246 0:01:10 • 0:08:05 0.4it/s loss: 7.1")
    progress = readme.training_progress(log)
    assert progress["epochs_done"] == 0 and progress["epochs_total"] == 30
    assert progress["epoch_s"] == 70 + 485
    assert readme.training_progress(tmp_path / "missing.log") == {}


def test_sweep_jobs(readme):
    assert readme.sweep_jobs(["-m", "loss.alpha=0.1,3,10", "optim.weight_decay=1e-4,1e-5,1e-6"]) == 9
    assert readme.sweep_jobs(["-m", "hydra/launcher=slurm", "seed=0,1,2",
                              "views.target=[-2,-1,0]", "hydra.launcher.x=a,b"]) == 3
    assert readme.sweep_jobs(["trainer.max_epochs=2"]) == 1


def test_missing_hardware_names_what_is_needed(readme, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(readme.shutil, "which", lambda name: None)
    assert "CUDA GPU" in readme.missing_hardware("python train.py trainer=gpu")
    assert "CUDA GPU" in readme.missing_hardware("python train.py trainer=ddp")
    assert readme.missing_hardware("python train.py trainer=ddp_cpu") is None
    assert "SLURM" in readme.missing_hardware("python train.py -m hydra/launcher=slurm seed=0,1")
    assert readme.missing_hardware("python train.py") is None


def test_learning_curve_reads_the_bank_nmi_of_each_epoch(tmp_path):
    curve = load("learning_curve")
    (tmp_path / "train.log").write_text(
        "[t][distinct.callbacks][INFO] - epoch 1/30 | cluster_acc 0.12 | min_size 328.0000 | "
        "nmi 0.0055 | loss 7.5 | 421.7s\n"
        "[t][distinct.callbacks][INFO] - epoch 2/30 | cluster_acc 0.39 | min_size 255.0000 | "
        "nmi 0.3257 | loss 3.9 | 412.0s\n")
    assert curve.epoch_nmi(tmp_path) == {1: 0.0055, 2: 0.3257}
    assert curve.epoch_nmi(tmp_path / "none") == {}


def test_d_by_part_means_and_auroc():
    from types import SimpleNamespace

    import numpy as np

    d_by_part = load("d_by_part").d_by_part
    # two shapes of two types, four points each: parts 0/1; the mask marks part 1
    held = SimpleNamespace(class_names=["a", "b"], part_names=["body", "engine"],
                           labels=np.array([0, 1]),
                           part_ids=np.array([[0, 0, 1, 1], [0, 0, 0, 1]]),
                           gt_mask=np.array([[0, 0, 1, 1], [0, 0, 0, 1]], dtype=bool))
    d = np.array([[0.1, 0.3, 0.9, 0.7], [0.8, 0.2, 0.2, 0.1]])
    rows = d_by_part(d, held)
    assert rows["a"] == {"auroc": 1.0, "mean_d": {"body": 0.2, "engine": 0.8}}
    assert rows["b"]["auroc"] == 0.0
    assert rows["b"]["mean_d"] == {"body": 0.4, "engine": 0.1}
