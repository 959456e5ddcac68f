"""Process-level CPU speed settings (allocator behaviour), applied by ``train.py``.

glibc's malloc serves every block above its mmap threshold (128 KiB, adapting up to
32 MiB) with a fresh ``mmap`` and returns it with ``munmap`` when freed.  A PointNet++
train step allocates and frees tens of activations of 8-70 MB, so every step page-faults
(and the kernel zero-fills) each of them again: measured 1.3-1.5x of a pointnet2 step on a
2-core CPU (benchmarks/README.md).  :func:`keep_freed_memory` makes malloc serve large
blocks from its heap and keep freed memory for reuse, the behaviour tcmalloc gives via
``LD_PRELOAD`` but without preloading anything.  The cost: the process keeps its peak heap
(memory is not returned to the OS until exit).  No-op (returns ``False``) outside glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["keep_freed_memory"]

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
