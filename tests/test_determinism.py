"""``seed=... trainer.deterministic=true`` gives identical results in two fresh processes."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT

RUN = ["data.num_shapes=8", "data.num_eval_shapes=4", "data.num_points=128",
       "data.pool_size=256", "data.batch_size=4", "trainer.max_epochs=2",
       "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
       "callbacks.render.every_n_epochs=0", "logger=csv", "trainer.deterministic=true"]


def metrics_of(tmp_path, name, *extra):
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *RUN, *extra,
                           f"hydra.run.dir=outputs/{name}"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((tmp_path / "outputs" / name / "metrics.json").read_text())
    metrics.pop("wall_time_s")
    return metrics


def test_same_seed_same_metrics_other_seed_other_metrics(tmp_path):
    first = metrics_of(tmp_path, "a", "seed=5")
    second = metrics_of(tmp_path, "b", "seed=5")
    assert first == second  # bit-identical, every key
    other = metrics_of(tmp_path, "c", "seed=6")
    assert other["loss"] != first["loss"]  # the seed does reach the run
    # everything a run writes stays under its run folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outputs"]
    assert sorted(p.name for p in (tmp_path / "outputs").iterdir()) == ["a", "b", "c"]
