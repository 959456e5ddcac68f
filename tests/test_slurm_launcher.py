"""``hydra/launcher=slurm`` composes and drives submitit up to the sbatch script."""

from __future__ import annotations

import pytest
from conftest import compose_config
from hydra.utils import instantiate

pytest.importorskip("hydra_plugins.hydra_submitit_launcher",
                    reason="pip install -e '.[slurm]' (hydra-submitit-launcher)")


def test_slurm_launcher_builds_the_sbatch_script(tmp_path, monkeypatch):
    import submitit

    cfg = compose_config(
        ["hydra/launcher=slurm", "trainer=ddp", "trainer.devices=4", "trainer.num_nodes=2",
         "hydra.launcher.nodes=2", "hydra.launcher.tasks_per_node=4",
         "hydra.launcher.gpus_per_node=4", "hydra.launcher.partition=gpu",
         f"hydra.sweep.dir={tmp_path}/sweep", "hydra.job.name=train"],
        tmp_path / "run", return_hydra_config=True)
    launcher_cfg = cfg.hydra.launcher
    assert launcher_cfg._target_.endswith("submitit_launcher.SlurmLauncher")
    assert cfg.trainer.strategy == "ddp" and cfg.trainer.num_nodes == launcher_cfg.nodes

    # run the plugin's real launch() with a stand-in srun, stopping at the submission
    fake_bin = tmp_path / "bin"
    fake_bin.mkdir()
    (fake_bin / "srun").write_text("#!/bin/sh\nexit 0\n")
    (fake_bin / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake_bin}:{__import__('os').environ['PATH']}")
    captured = {}

    def map_array(self, fn, *args):
        captured["executor"], captured["args"] = self, args
        return []

    monkeypatch.setattr(submitit.AutoExecutor, "map_array", map_array)
    launcher = instantiate(launcher_cfg)
    launcher.config = cfg
    assert launcher.launch([["seed=0"], ["seed=1"]], initial_job_idx=0) == []
    assert captured["args"][0] == (["seed=0"], ["seed=1"])  # one SLURM job per sweep point
    script = captured["executor"]._executor._make_submission_file_text("python train.py", "0")
    for line in ("#SBATCH --nodes=2", "#SBATCH --ntasks-per-node=4",
                 "#SBATCH --gpus-per-node=4", "#SBATCH --partition=gpu",
                 "#SBATCH --time=240", "#SBATCH --cpus-per-task=8", "#SBATCH --mem=32GB"):
        assert line in script, (line, script)
