"""distinct.ops.local_covariance against a brute-force numpy reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from distinct import ops


def _numpy_covariance(xyz: np.ndarray, idx: np.ndarray) -> np.ndarray:
    b, s, k = idx.shape
    out = np.zeros((b, s, 9))
    for i in range(b):
        for j in range(s):
            q = xyz[i, idx[i, j]]  # (K, 3)
            if k > 1:
                out[i, j] = np.cov(q, rowvar=False, ddof=1).reshape(9)
    return out


@pytest.mark.parametrize("k", [1, 2, 16])
def test_local_covariance_matches_numpy(k):
    g = torch.Generator().manual_seed(0)
    xyz = torch.rand(2, 80, 3, generator=g, dtype=torch.float64) * 2 - 1
    idx = ops.ball_query(xyz, xyz[:, :20], 0.5, k)
    cov = ops.local_covariance(xyz, idx)
    assert cov.shape == (2, 20, 9)
    np.testing.assert_allclose(cov.numpy(), _numpy_covariance(xyz.numpy(), idx.numpy()),
                               atol=1e-12)
    if k > 1:  # symmetric, non-negative diagonal
        c = cov.view(2, 20, 3, 3)
        torch.testing.assert_close(c, c.transpose(-1, -2))
        assert (c.diagonal(dim1=-2, dim2=-1) >= 0).all()


def test_local_covariance_hand_case_and_degenerate():
    xyz = torch.tensor([[[0.0, 0, 0], [2, 0, 0], [0, 0, 0], [0, 0, 0]]])
    idx = torch.tensor([[[0, 1], [2, 3]]])
    cov = ops.local_covariance(xyz, idx).view(1, 2, 3, 3)
    # points 0 and 1 on the x axis: var_x = ((-1)^2 + 1^2) / (2 - 1) = 2
    expected = torch.zeros(3, 3)
    expected[0, 0] = 2.0
    torch.testing.assert_close(cov[0, 0], expected)
    torch.testing.assert_close(cov[0, 1], torch.zeros(3, 3))  # coincident points
    xyz.requires_grad_(True)
    ops.local_covariance(xyz, idx).sum().backward()
    assert torch.isfinite(xyz.grad).all()
    with pytest.raises(ValueError, match="idx must be"):
        ops.local_covariance(xyz, idx[0])
