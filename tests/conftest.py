"""Shared test helpers: compose the real configs with tiny, fast settings."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest -n N: each worker and the CLIs it starts take their share of the cores, as
    # threads waiting on each other across workers cost more than the parallel tests gain
    _share = max(1, (os.cpu_count() or 1) // int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", 1)))
    os.environ.setdefault("OMP_NUM_THREADS", str(_share))
    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
# the datasets, as paths.data_dir in the configs: $DISTINCT_DATA_DIR, else ../shared/data
DATA_DIR = Path(os.environ.get("DISTINCT_DATA_DIR", ROOT.parent / "shared" / "data"))
MODELNET = DATA_DIR / "modelnet10"
MODELNET_ABSENT = (
    f"{MODELNET} not present: this test reads the real ModelNet10 data (train.h5, test.h5 "
    "and meshes/); set DISTINCT_DATA_DIR to the folder that holds modelnet10/")

# small enough for a CPU step in about a second, big enough for every backbone level
TINY = [
    "data.num_points=128",
    "data.batch_size=4",
    "trainer.max_epochs=1",
    "trainer.limit_train_batches=1",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "callbacks.render.every_n_epochs=0",
]
TINY_SYNTHETIC = ["data.num_shapes=8", "data.num_eval_shapes=4", "data.pool_size=256"]


def load_script(name: str):
    """An ``experiments/`` script imported as a module (its functions under test)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the file executes
    spec.loader.exec_module(module)
    return module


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


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """``last.ckpt`` of one tiny synthetic run with the default settings (shared by the tests
    that only need some trained model)."""
    from distinct.train import train

    out = tmp_path_factory.mktemp("tiny_run")
    train(compose_config([*TINY, *TINY_SYNTHETIC], out))
    return out / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="session")
def modelnet10() -> Path:
    """The real ModelNet10 copy (``../shared/data/modelnet10``); skips the test when absent.

    Request it as an argument or with ``@pytest.mark.usefixtures("modelnet10")`` in every test
    (or fixture) that reads the real data, so a checkout without ``../shared`` skips those
    tests with a clear reason instead of erroring.
    """
    needed = [MODELNET / "train.h5", MODELNET / "test.h5", MODELNET / "meshes"]
    if not all(p.exists() for p in needed):
        pytest.skip(MODELNET_ABSENT)
    return MODELNET
