"""Shared test helpers: compose the real configs with tiny, fast settings."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
MODELNET = ROOT.parent / "shared" / "data" / "modelnet10"

# small enough for a CPU step in about a second, big enough for every backbone level
TINY = [
    "data.num_points=128",
    "data.batch_size=4",
    "trainer.max_epochs=1",
    "trainer.limit_train_batches=1",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "render.every_n_epochs=0",
]
TINY_SYNTHETIC = ["data.num_shapes=8", "data.num_eval_shapes=4", "data.pool_size=256"]


def compose_config(overrides: list[str], output_dir: Path, return_hydra_config: bool = False):
    """Compose conf/train.yaml with overrides; the run folder is ``output_dir``."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"paths.output_dir={output_dir}"],
                      return_hydra_config=return_hydra_config)
    return cfg


@pytest.fixture(autouse=True)
def _chdir_root(monkeypatch):
    # configs use paths relative to the project root (../shared/data/...), as a user does
    monkeypatch.chdir(ROOT)
