"""Allocations that grow with the input are checked first: one line naming the setting."""

from __future__ import annotations

import numpy as np
import pytest

from distinct import clustering
from distinct.memory_guard import MemoryBudgetError, available_bytes, check_allocation


def test_check_allocation_message_is_one_line_with_the_fix():
    with pytest.raises(MemoryBudgetError) as err:
        check_allocation(3 << 30, "the thing", "lower thing.size", limit_bytes=1 << 30)
    msg = str(err.value)
    assert "\n" not in msg and "3.0 GB" in msg and "1.0 GB" in msg and msg.endswith("lower thing.size")
    check_allocation(1 << 20, "the thing", "lower thing.size", limit_bytes=1 << 30)
    assert available_bytes() > 0


BANK = np.random.default_rng(0).normal(size=(600, 8))


@pytest.mark.parametrize("method, kwargs, fix", [
    (clustering.spectral_rbf, {}, "cluster=spectral "),
    (clustering.agglomerative, {}, "cluster=spectral or cluster=kmeans"),
    (clustering.spectral_knn, {"eigen_solver": "dense"}, "cluster.eigen_solver=arpack"),
])
def test_dense_clustering_checks_its_n_by_n_matrix(method, kwargs, fix):
    # 600 x 600 float64 copies need ~8 MB: refused under a 1 MB limit, run under 1 GB
    with pytest.raises(MemoryBudgetError, match="600 x 600") as err:
        method(BANK, 3, memory_limit_gb=1 / 1024, **kwargs)
    assert fix in str(err.value)
    labels = method(BANK, 3, memory_limit_gb=1.0, **kwargs)
    assert labels.shape == (600,) and set(labels) <= {0, 1, 2}


def test_sparse_spectral_is_not_limited_by_the_dense_guard():
    # above DENSE_MAX_SHAPES nothing quadratic is allocated, so a tiny limit does not refuse
    bank = np.random.default_rng(1).normal(size=(2100, 4))
    labels = clustering.spectral_knn(bank, 3, memory_limit_gb=1e-6)
    assert labels.shape == (2100,)
