"""Training runs launched by the experiment scripts: one ``python train.py`` per run, in a
fresh process, resumable (a finished run is only scored again)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path


def train_run(train_script: Path, overrides: Sequence[str], run_dir: Path,
              log_path: Path) -> dict:
    """Train ``train_script`` with ``overrides`` into ``run_dir`` (no progress bar), its
    output in ``log_path``, from the script's folder (the configs' relative data paths).

    Returns ``{"rc", "wall_s"}``, or ``{}`` when ``run_dir/metrics.json`` exists: the run was
    finished before and is not trained again.
    """
    if (run_dir / "metrics.json").exists():
        return {}
    cmd = [sys.executable, str(train_script), *overrides, f"hydra.run.dir={run_dir}",
           "trainer.enable_progress_bar=false"]
    log_path.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(log_path, "w") as log:
        proc = subprocess.run(cmd, cwd=train_script.parent, stdout=log,
                              stderr=subprocess.STDOUT, check=False)
    return {"rc": proc.returncode, "wall_s": round(time.perf_counter() - t0, 1)}
