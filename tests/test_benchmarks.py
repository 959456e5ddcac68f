"""Smoke test: every benchmark script runs with --quick and prints JSON lines."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import MODELNET, ROOT

DATA = MODELNET / "train.h5"

EXPECTED = {
    "bench_ops.py": {"fps", "ball_query", "knn", "three_nn_interpolate"},
    "bench_train.py": {"gemm_peak", "train_step", "triplet_step", "inference"},
    "bench_clustering.py": {"clustering"},
    "bench_epoch.py": {"epoch"},
    "bench_precision.py": {"precision"},
}


def run_quick(script: str) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--quick"],
                         capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    return [json.loads(ln) for ln in lines]


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_benchmark_quick_prints_json_rows(script):
    if script == "bench_epoch.py" and not DATA.exists():
        pytest.skip(f"ModelNet10 not found at {DATA}")
    rows = run_quick(script)
    assert rows[0]["kind"] == "machine" and rows[0]["cores"] >= 1
    benches = {r["bench"] for r in rows[1:]}
    assert benches == EXPECTED[script]
    for r in rows[1:]:
        timed = [v for k, v in r.items() if k in ("ms", "ms_per_cloud", "seconds", "epoch_s")]
        assert timed and all(v > 0 for v in timed), r
    if script in ("bench_ops.py", "bench_train.py"):
        # the naive references ran in the same process and gave a ratio
        assert any("speedup" in r for r in rows[1:])
    if script == "bench_train.py":
        steps_all = [r for r in rows if r["bench"] == "train_step"]
        steps = [r for r in steps_all if r["variant"] == "default"]
        assert all(r["gflop_per_cloud"] > 0 and r["gflops"] > 0 for r in steps)
        # the naive port does not split its first Linear per point: more FLOPs per cloud
        assert all(r["naive_gflop_per_cloud"] > r["gflop_per_cloud"]
                   for r in steps if "naive_gflop_per_cloud" in r)
        # the naive port also ran with glibc's malloc defaults; both ratios on every variant
        ssg = [r for r in steps_all if r["backbone"] == "pointnet2_local"]
        assert ssg
        for r in ssg:
            assert r["speedup"] > 0 and r["speedup_glibc"] > 0, r
            if r["variant"] == "default":
                assert r["naive_glibc_ms_per_cloud"] / r["ms_per_cloud"] == \
                    pytest.approx(r["speedup_glibc"], rel=1e-2)  # rounded JSON
        triplets = {(r["backbone"], r["variant"]) for r in rows if r["bench"] == "triplet_step"}
        assert {v for _, v in triplets} == {"default", "separate"}
    if script == "bench_ops.py":
        fps = [r for r in rows if r["bench"] == "fps" and r.get("start") == "first"]
        assert all(r["covering_ratio"] == pytest.approx(1.0) for r in fps)  # exact FPS
    if script == "bench_precision.py":  # bf16 inference ran (d differs) and agrees with fp32
        assert rows[1]["d_mean_abs_diff"] > 0
        assert rows[1]["d_pearson"] > 0.99 and rows[1]["g_cosine_min"] > 0.99
    if script == "bench_clustering.py":
        methods = {r["method"] for r in rows[1:]}
        assert methods == {"dense_rbf", "spectral_knn", "spectral_knn_exact", "kmeans"}
        assert all(r["ari"] >= 0.95 and r["peak_mb"] >= 0 for r in rows[1:])
