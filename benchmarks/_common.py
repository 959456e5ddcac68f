"""Shared helpers of the benchmark scripts: JSON-line output, timing, machine description.

Every benchmark prints one JSON object per line (``json.loads`` each line); the first line
of every script describes the machine.  Run them under ``flock /tmp/distinct-cpu.lock``
on a shared machine: timings taken while something else computes are meaningless.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT / "src"))


def emit(**fields: object) -> None:
    """Print one measurement as a JSON line (floats rounded to 4 significant digits)."""
    out = {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in fields.items()}
    print(json.dumps(out), flush=True)


def machine(bench: str) -> None:
    """The first line of every benchmark: what ran it."""
    import torch

    from distinct.runtime import cpu_name, native_cpu_bf16

    cpu = cpu_name()

    preload = os.environ.get("LD_PRELOAD", "")
    emit(bench=bench, kind="machine", date=time.strftime("%Y-%m-%d"), cpu=cpu,
         cores=os.cpu_count(), torch=torch.__version__, threads=torch.get_num_threads(),
         cuda=torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
         tcmalloc="tcmalloc" in preload, isa=torch.backends.cpu.get_cpu_capability(),
         native_bf16=native_cpu_bf16())


def median_time(fn: Callable[[], object], repeats: int, warmup: int = 1,
                sync: Callable[[], None] | None = None) -> float:
    """Median wall time in seconds of ``fn()`` over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        if sync:
            sync()
        t0 = time.perf_counter()
        fn()
        if sync:
            sync()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def unit_clouds(batch: int, points: int, seed: int = 0):
    """(batch, points, 3) float32 clouds inside the unit sphere (Gaussian, rescaled)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    x = torch.randn(batch, points, 3, generator=g)
    return x / x.norm(dim=-1, keepdim=True).amax(dim=1, keepdim=True)
