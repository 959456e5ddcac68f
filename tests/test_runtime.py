"""distinct.runtime.keep_freed_memory: freed activations are reused without page faults."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

# Minor page faults of six rounds of allocating, writing and freeing 4-24 MiB tensors (the
# activations of a train step) after four warm-up rounds, in a fresh process (the heap a
# process already grew serves later blocks either way, so only a fresh one shows glibc's
# default behaviour). The kept heap may still grow once in the first rounds, depending on
# where the blocks land; the warm-up absorbs that, so the measured rounds are steady state.
PROBE = """
import resource, sys, torch
from distinct.runtime import keep_freed_memory
applied = keep_freed_memory(sys.argv[1] == "keep")
def rounds(n):
    for _ in range(n):
        blocks = [torch.ones(mib << 18) for mib in (4, 16, 8, 24, 12)]
        del blocks
rounds(4)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
rounds(6)
print(int(applied), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _probe(mode: str) -> tuple[bool, int]:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         env=env, timeout=120, check=True)
    applied, faults = out.stdout.split()
    return applied == "1", int(faults)


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="needs glibc malloc")
def test_keep_freed_memory_avoids_page_faults_of_reallocation():
    pages_per_round = (4 + 16 + 8 + 24 + 12) * (1 << 20) // os.sysconf("SC_PAGE_SIZE")
    applied, default_faults = _probe("default")
    assert applied
    assert default_faults > pages_per_round  # glibc defaults: the blocks page-fault again
    applied, kept_faults = _probe("keep")
    assert applied
    assert kept_faults < default_faults / 4


def test_check_bf16_speed_warns_on_emulated_cpus(monkeypatch, caplog):
    """An emulated-bf16 CPU gets a warning naming the setting and the float32 way out; a
    native one and a GPU device get none. The capability probe answers a bool here."""
    import logging

    from distinct import runtime

    assert isinstance(runtime.native_cpu_bf16(), bool)
    monkeypatch.setattr(runtime, "native_cpu_bf16", lambda: False)
    with caplog.at_level(logging.WARNING, logger="distinct.runtime"):
        assert runtime.check_bf16_speed("cpu", "trainer=cpu_bf16") is False
    assert "trainer=cpu_bf16" in caplog.text and "no native bfloat16" in caplog.text
    assert "float32" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="distinct.runtime"):
        assert runtime.check_bf16_speed("cuda", "precision=bf16") is True
        monkeypatch.setattr(runtime, "native_cpu_bf16", lambda: True)
        assert runtime.check_bf16_speed("cpu", "precision=bf16") is True
    assert caplog.text == ""


def test_detector_warns_for_emulated_bf16(monkeypatch, caplog):
    """Detector(precision="bf16") on an emulated-bf16 CPU says so when it is built."""
    import logging

    from distinct import runtime
    from distinct.detector import Detector
    from distinct.models.attention import CBAMAttention
    from distinct.models.backbones import PointNetBackbone
    from distinct.models.network import DistinctNet

    monkeypatch.setattr(runtime, "native_cpu_bf16", lambda: False)
    backbone = PointNetBackbone(out_channels=8, local_mlp=(8,), global_mlp=(8,), seg_mlp=(8,))
    net = DistinctNet(backbone, CBAMAttention(8))
    with caplog.at_level(logging.WARNING, logger="distinct.runtime"):
        Detector(net, num_points=64, precision="bf16")
    assert "precision=bf16" in caplog.text
