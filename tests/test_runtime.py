"""distinct.runtime.keep_freed_memory: freed activations are reused without page faults."""

from __future__ import annotations

import platform
import resource

import pytest
import torch

from distinct.runtime import keep_freed_memory


def _faults_of_step_like_allocations() -> int:
    """Minor page faults of three rounds of allocating, writing and freeing 4-24 MiB tensors
    (the activations of a train step), after one warm-up round."""
    def rounds(n: int) -> None:
        for _ in range(n):
            blocks = [torch.ones(mib << 18) for mib in (4, 16, 8, 24, 12)]  # float32: MiB
            del blocks

    rounds(2)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    rounds(3)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="needs glibc malloc")
def test_keep_freed_memory_avoids_page_faults_of_reallocation():
    pages_per_round = (4 + 16 + 8 + 24 + 12) * (1 << 20) // resource.getpagesize()
    try:
        assert keep_freed_memory(False)  # glibc defaults: mmap / munmap and heap trimming
        default_faults = _faults_of_step_like_allocations()
        assert default_faults > pages_per_round  # every round page-faults most blocks again
        assert keep_freed_memory(True)
        assert _faults_of_step_like_allocations() < default_faults / 4
    finally:
        keep_freed_memory(True)  # what train.py applies by default (keep_freed_memory: true)
