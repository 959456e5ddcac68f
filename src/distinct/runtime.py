"""Process-level CPU speed settings (allocator behaviour, bfloat16 support), used by
``train.py``, ``predict.py`` and :class:`~distinct.detector.Detector`.

glibc's malloc serves every block above its mmap threshold (128 KiB, adapting up to
32 MiB) with a fresh ``mmap`` and returns it with ``munmap`` when freed.  A PointNet++
train step allocates and frees tens of activations of 8-70 MB, so every step page-faults
(and the kernel zero-fills) each of them again (the cost: benchmarks/README.md).  :func:`keep_freed_memory` makes malloc serve large
blocks from its heap and keep freed memory for reuse, the behaviour tcmalloc gives via
``LD_PRELOAD`` but without preloading anything.  The cost: the process keeps its peak heap
(memory is not returned to the OS until exit).  No-op (returns ``False``) outside glibc.

bfloat16 autocast on the CPU is only fast where the CPU computes in bf16 (AVX512-BF16 or
AMX: recent Intel Xeons, AMD Zen 4+).  Elsewhere oneDNN emulates every bf16 GEMM, which is
much *slower* than float32 (benchmarks/README.md); :func:`check_bf16_speed` says so before a
run starts.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import logging
import platform
from pathlib import Path

import torch

__all__ = ["check_bf16_speed", "cpu_name", "keep_freed_memory", "native_cpu_bf16"]

log = logging.getLogger(__name__)

# mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_MMAP_MAX = -4
# glibc's initial defaults, restored by keep_freed_memory(False)
_DEFAULT_TRIM_THRESHOLD = 128 * 1024
_DEFAULT_MMAP_THRESHOLD = 128 * 1024
_DEFAULT_MMAP_MAX = 65536
_KEEP_TRIM_THRESHOLD = 2**31 - 1  # (int max) never give the heap top back


@functools.cache
def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        libc.mallopt.restype = ctypes.c_int
        if hasattr(libc, "gnu_get_libc_version"):
            return libc
    except (OSError, AttributeError):
        pass
    return None


def keep_freed_memory(enable: bool = True) -> bool:
    """Serve large allocations from malloc's heap and keep freed memory (``enable=True``),
    or go back to glibc's initial defaults (mmap from 128 KiB, trim at 128 KiB).

    Returns whether the setting was applied (``False`` without glibc, e.g. macOS, musl).
    """
    libc = _libc()
    if libc is None:
        return False
    if enable:
        settings = ((_M_MMAP_MAX, 0), (_M_TRIM_THRESHOLD, _KEEP_TRIM_THRESHOLD))
    else:
        settings = ((_M_MMAP_MAX, _DEFAULT_MMAP_MAX),
                    (_M_MMAP_THRESHOLD, _DEFAULT_MMAP_THRESHOLD),
                    (_M_TRIM_THRESHOLD, _DEFAULT_TRIM_THRESHOLD))
    ok = all(libc.mallopt(param, value) == 1 for param, value in settings)
    if not enable and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)
    return ok


def cpu_name() -> str:
    """The CPU model (``/proc/cpuinfo``'s model name, else what :mod:`platform` knows): the
    machine every benchmark and experiment row names."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def native_cpu_bf16() -> bool:
    """Whether this CPU computes bfloat16 GEMMs natively (AVX512-BF16 / AMX), as oneDNN
    reports it; ``False`` when torch cannot tell."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def check_bf16_speed(device: str | torch.device, what: str) -> bool:
    """Warn when bfloat16 autocast is asked for on a CPU that only emulates it.

    ``what`` names the setting in the message (``"trainer=cpu_bf16"``, ``"precision=bf16"``).
    Returns whether bf16 is fast on ``device`` (always ``True`` off the CPU: GPUs decide for
    themselves). The run goes on in bf16 either way: the results are valid, only slow.
    """
    if torch.device(device).type != "cpu" or native_cpu_bf16():
        return True
    log.warning("%s: this CPU has no native bfloat16 (no AVX512-BF16 / AMX; torch's CPU "
                "capability: %s), so every bf16 GEMM is emulated and the run is about 10x "
                "slower than in float32; drop %s to run in float32.", what,
                torch.backends.cpu.get_cpu_capability(), what)
    return False
