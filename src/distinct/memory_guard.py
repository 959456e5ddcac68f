"""Check an allocation that scales with the input before making it.

A dense N x N matrix or a rays x triangles candidate table can exceed the machine's memory
on a large input; the kernel then kills the process without a word. Commands call
:func:`check_allocation` with their estimate first and stop with one line naming the setting
to change instead.
"""

from __future__ import annotations

import os


class MemoryBudgetError(MemoryError):
    """An allocation would not fit; the message names the setting to change."""


def available_bytes() -> int:
    """Memory the process can still take: ``MemAvailable`` (Linux), else physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62  # unknown: do not refuse


def format_bytes(nbytes: float) -> str:
    for unit, size in (("GB", 1 << 30), ("MB", 1 << 20)):
        if nbytes >= size:
            return f"{nbytes / size:.1f} {unit}"
    return f"{nbytes / 1024:.1f} kB"


def check_allocation(nbytes: float, what: str, fix: str, limit_bytes: float | None = None) -> None:
    """Raise :class:`MemoryBudgetError` when ``nbytes`` exceeds ``limit_bytes`` (default:
    the memory available now). ``what`` says what is allocated, ``fix`` which setting to
    change; the message is one line."""
    limit = available_bytes() if limit_bytes is None else float(limit_bytes)
    if nbytes > limit:
        kind = "the limit" if limit_bytes is not None else "the memory available"
        raise MemoryBudgetError(f"{what} needs ~{format_bytes(nbytes)}, more than {kind} "
                                f"({format_bytes(limit)}): {fix}")
