"""Exact resume after a hard kill, and checkpoints that survive a kill while being written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest
import torch
from conftest import ROOT

from distinct.checkpointing import AtomicCheckpointIO

RUN = ["data.num_shapes=12", "data.num_eval_shapes=4", "data.num_points=128",
       "data.pool_size=256", "data.batch_size=4", "trainer.max_epochs=4",
       "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
       "callbacks.render.every_n_epochs=0", "logger=csv", "seed=11", "trainer.deterministic=true"]

# train.py whose third epoch (index 2) blocks in its second step until it is SIGKILLed
BLOCK_IN_EPOCH_3 = """
import sys, time
from distinct.module import DistinctModule

original = DistinctModule.training_step

def training_step(self, batch, batch_idx):
    if self.current_epoch == 2 and batch_idx == 1:
        print("BLOCKED-IN-EPOCH-3", flush=True)
        time.sleep(600)
    return original(self, batch, batch_idx)

DistinctModule.training_step = training_step
from distinct.train import main
main()
"""


def train_cli(args, cwd):
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]


def run_until_line(args, cwd, line, timeout=300):
    """Start a script, wait for ``line`` on its output, then SIGKILL it."""
    proc = subprocess.Popen([sys.executable, *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    seen = []
    try:
        for out in proc.stdout:
            seen.append(out)
            if line in out:
                os.kill(proc.pid, signal.SIGKILL)
                break
    finally:
        proc.wait(timeout=timeout)
    assert proc.returncode == -signal.SIGKILL, "".join(seen)[-3000:]


def load(path):
    return torch.load(path, map_location="cpu", weights_only=True)


def check_training_state(state):
    """Model, optimiser, schedule, memory bank + clusters, RNG states, our config."""
    assert state["state_dict"] and state["optimizer_states"][0]["state"]  # Adam moments
    assert state["lr_schedulers"] and "config" in state["distinct"]
    rc = state["callbacks"]["ReclusterCallback"]
    assert rc["bank"].shape == (12, 128) and rc["assignments"].shape == (12,)
    assert rc["centroids"].shape == (2, 128)
    assert set(state["callbacks"]["RNGStateCallback"]) >= {"torch", "numpy", "python"}


def test_sigkill_mid_epoch_then_resume_matches_uninterrupted(tmp_path):
    train_cli([*RUN, "hydra.run.dir=outputs/full"], tmp_path)
    script = tmp_path / "blocking_train.py"
    script.write_text(BLOCK_IN_EPOCH_3)
    run_until_line([str(script), *RUN, "hydra.run.dir=outputs/killed"], tmp_path,
                   "BLOCKED-IN-EPOCH-3")
    killed = tmp_path / "outputs" / "killed"
    ckpt = killed / "checkpoints" / "last.ckpt"
    state = load(ckpt)  # the checkpoint of epoch 2 survived the kill intact
    assert state["epoch"] == 1 and state["global_step"] == 6
    assert not (killed / "metrics.json").exists()
    train_cli([*RUN, f"ckpt_path={ckpt}", "hydra.run.dir=outputs/resumed"], tmp_path)

    full = load(tmp_path / "outputs" / "full" / "checkpoints" / "last.ckpt")
    check_training_state(full)
    resumed = load(tmp_path / "outputs" / "resumed" / "checkpoints" / "last.ckpt")
    assert resumed["epoch"] == full["epoch"] == 3
    assert resumed["global_step"] == full["global_step"] == 12
    bank_f = full["callbacks"]["ReclusterCallback"]
    bank_r = resumed["callbacks"]["ReclusterCallback"]
    assert torch.allclose(bank_f["bank"], bank_r["bank"], atol=1e-6)
    assert torch.equal(bank_f["assignments"], bank_r["assignments"])
    for key, value in full["state_dict"].items():
        assert torch.allclose(value.float(), resumed["state_dict"][key].float(), atol=1e-6), key
    m_full = json.loads((tmp_path / "outputs" / "full" / "metrics.json").read_text())
    m_res = json.loads((tmp_path / "outputs" / "resumed" / "metrics.json").read_text())
    m_full.pop("wall_time_s"), m_res.pop("wall_time_s")
    assert m_full.keys() == m_res.keys()
    for key, value in m_full.items():
        assert value == pytest.approx(m_res[key], abs=1e-6), key


SLOW_WRITER = """
import io, sys, time, torch
from distinct.checkpointing import AtomicCheckpointIO

real_save = torch.save

def half_then_hang(obj, f):
    buf = io.BytesIO()
    real_save(obj, buf)
    data = buf.getvalue()
    f.write(data[: len(data) // 2])
    f.flush()
    print("HALF-WRITTEN", flush=True)
    time.sleep(600)

torch.save = half_then_hang
AtomicCheckpointIO().save_checkpoint({"new": torch.ones(100_000)}, sys.argv[1])
"""


def test_kill_while_writing_keeps_the_previous_checkpoint(tmp_path):
    last = tmp_path / "checkpoints" / "last.ckpt"
    AtomicCheckpointIO().save_checkpoint({"old": torch.arange(10)}, last)
    script = tmp_path / "slow_writer.py"
    script.write_text(SLOW_WRITER)
    run_until_line([str(script), str(last)], tmp_path, "HALF-WRITTEN")
    assert torch.equal(load(last)["old"], torch.arange(10))  # untouched, loadable
    leftovers = list(last.parent.glob(".last.ckpt.*.tmp"))
    assert len(leftovers) == 1  # the half-written file never had the final name
    AtomicCheckpointIO().save_checkpoint({"new": torch.ones(3)}, last)
    assert torch.equal(load(last)["new"], torch.ones(3))
    assert not list(last.parent.glob(".last.ckpt.*.tmp"))  # the next save cleans up


def test_failed_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    last = tmp_path / "last.ckpt"
    io = AtomicCheckpointIO()
    io.save_checkpoint({"old": torch.zeros(2)}, last)

    def disk_full(obj, f):
        f.write(b"PK\x03\x04partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_full)
    with pytest.raises(OSError, match="No space left"):
        io.save_checkpoint({"new": torch.ones(2)}, last)
    monkeypatch.undo()
    assert torch.equal(load(last)["old"], torch.zeros(2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.ckpt"]


class Payload:
    def __reduce__(self):
        return (print, ("CODE RAN",))


def test_lightning_resume_loader_is_weights_only(tmp_path, capsys):
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "x": Payload()}, path)
    with pytest.raises(Exception, match="Weights only load failed"):
        AtomicCheckpointIO().load_checkpoint(path, weights_only=False)  # even if asked
    assert "CODE RAN" not in capsys.readouterr().out
