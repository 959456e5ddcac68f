"""Tests of distinct.ops against slow brute-force references."""

from __future__ import annotations

import pytest
import torch

from distinct import ops


def _cloud(b=3, n=200, seed=0, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(b, n, 3, generator=g, dtype=dtype) * 2 - 1).contiguous()


# --------------------------------------------------------------------------- FPS


def _naive_fps(pts: torch.Tensor, s: int, first: int) -> list[int]:
    """Plain-Python FPS on one (N, 3) cloud (float64)."""
    p = pts.double().tolist()
    n = len(p)
    out = [first]
    mind = [float("inf")] * n
    cur = first
    for _ in range(s - 1):
        cx, cy, cz = p[cur]
        for i, (x, y, z) in enumerate(p):
            d = (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2
            if d < mind[i]:
                mind[i] = d
        best = max(range(n), key=lambda i: (mind[i], -i))
        out.append(best)
        cur = best
    return out


@pytest.mark.parametrize("start", ["first", "farthest_from_centroid", "random"])
def test_fps_matches_naive(start):
    xyz = _cloud(b=3, n=150, seed=1)
    s = 40
    torch.manual_seed(0)
    idx = ops.farthest_point_sample(xyz, s, start=start)
    assert idx.shape == (3, s) and idx.dtype == torch.long
    for b in range(3):
        if start == "first":
            first = 0
        elif start == "farthest_from_centroid":
            c = xyz[b].double().mean(0)
            first = int(((xyz[b].double() - c) ** 2).sum(-1).argmax())
        else:
            first = int(idx[b, 0])
        assert int(idx[b, 0]) == first
        assert idx[b].tolist() == _naive_fps(xyz[b], s, first)
        assert len(set(idx[b].tolist())) == s


def test_fps_random_start_uses_torch_rng():
    xyz = _cloud(b=4, n=300, seed=2)
    torch.manual_seed(123)
    a = ops.farthest_point_sample(xyz, 10, start="random")
    torch.manual_seed(123)
    b = ops.farthest_point_sample(xyz, 10, start="random")
    assert torch.equal(a, b)
    firsts = {
        tuple(ops.farthest_point_sample(xyz, 1, start="random")[:, 0].tolist()) for _ in range(5)
    }
    assert len(firsts) > 1


def test_fps_default_is_deterministic_and_permutation_invariant():
    xyz = _cloud(b=2, n=256, seed=3)
    idx = ops.farthest_point_sample(xyz, 64)
    assert torch.equal(idx, ops.farthest_point_sample(xyz, 64))
    for seed in range(3):
        perm = torch.randperm(256, generator=torch.Generator().manual_seed(seed))
        idx_p = ops.farthest_point_sample(xyz[:, perm], 64)
        # same sequence of selected points
        assert torch.equal(perm[idx_p], idx)


def test_fps_errors_and_edge_cases():
    xyz = _cloud(b=1, n=8)
    with pytest.raises(ValueError):
        ops.farthest_point_sample(xyz, 9)
    with pytest.raises(ValueError):
        ops.farthest_point_sample(xyz, 0)
    with pytest.raises(ValueError):
        ops.farthest_point_sample(xyz, 4, start="nope")
    assert sorted(ops.farthest_point_sample(xyz, 8)[0].tolist()) == list(range(8))
    assert ops.farthest_point_sample(xyz.requires_grad_(), 3).requires_grad is False


def test_fps_duplicates_do_not_crash():
    base = _cloud(b=2, n=10, seed=4)
    xyz = base.repeat(1, 5, 1)  # 50 points, 10 distinct positions
    idx = ops.farthest_point_sample(xyz, 20)
    assert idx.shape == (2, 20)
    assert int(idx.min()) >= 0 and int(idx.max()) < 50
    for b in range(2):
        first10 = {tuple(xyz[b, i].tolist()) for i in idx[b, :10].tolist()}
        assert len(first10) == 10  # all distinct positions are found first
    same = torch.zeros(1, 16, 3)
    assert ops.farthest_point_sample(same, 16).shape == (1, 16)


# --------------------------------------------------------------------------- knn


def test_knn_matches_cdist_sort():
    q, r = _cloud(b=2, n=70, seed=5), _cloud(b=2, n=130, seed=6)
    k = 9
    d2, idx = ops.knn(q, r, k)
    ref_d = torch.cdist(q.double(), r.double()) ** 2
    ref_sorted, ref_idx = ref_d.sort(dim=-1)
    assert d2.shape == idx.shape == (2, 70, k)
    torch.testing.assert_close(d2.double(), ref_sorted[..., :k], atol=1e-6, rtol=1e-5)
    assert torch.equal(idx, ref_idx[..., :k])
    assert (d2[..., 1:] >= d2[..., :-1]).all()
    # consistency of returned distances with indices
    re = ((q[:, :, None] - ops.gather_points(r, idx)) ** 2).sum(-1)
    torch.testing.assert_close(d2, re)


def test_knn_chunking_and_k1(monkeypatch):
    q, r = _cloud(b=2, n=50, seed=7), _cloud(b=2, n=64, seed=8)
    full = ops.knn(q, r, 5)
    monkeypatch.setattr(ops, "_MAX_BLOCK_ELEMENTS", 2 * 64 * 3)  # chunks of 3 queries
    chunked = ops.knn(q, r, 5)
    assert torch.equal(full[1], chunked[1]) and torch.equal(full[0], chunked[0])
    d1, i1 = ops.knn(q, r, 1)
    assert torch.equal(i1[..., 0], full[1][..., 0])
    with pytest.raises(ValueError):
        ops.knn(q, r, 65)


# --------------------------------------------------------------------------- ball query


def _brute_ball(xyz, centers, radius):
    """Per (b, s): (list of inside indices sorted by distance, nearest index overall)."""
    out = []
    for b in range(xyz.shape[0]):
        rows = []
        for s in range(centers.shape[1]):
            d = ((xyz[b].double() - centers[b, s].double()) ** 2).sum(-1)
            order = sorted(range(xyz.shape[1]), key=lambda i: float(d[i]))
            inside = [i for i in order if float(d[i]) <= radius**2]
            rows.append((inside, order[0], d))
        out.append(rows)
    return out


@pytest.mark.parametrize("k", [1, 4, 16])
def test_ball_query_matches_brute_force(k):
    xyz = _cloud(b=2, n=200, seed=9)
    centers = torch.cat([_cloud(b=2, n=25, seed=10), torch.full((2, 3, 3), 4.0)], dim=1)
    radius = 0.45
    idx = ops.ball_query(xyz, centers, radius, k)
    assert idx.shape == (2, 28, k) and idx.dtype == torch.long
    ref = _brute_ball(xyz, centers, radius)
    seen = {"empty": 0, "partial": 0, "full": 0}
    for b in range(2):
        for s in range(28):
            inside, nearest, d = ref[b][s]
            got = idx[b, s].tolist()
            assert got[0] == nearest
            m = min(k, len(inside))
            if m == 0:
                seen["empty"] += 1
                assert got == [nearest] * k
                continue
            seen["partial" if len(inside) < k else "full"] += 1
            assert set(got[:m]) == set(inside[:m])
            assert got[m:] == [got[0]] * (k - m)  # padding repeats the nearest one
            dd = [float(d[i]) for i in got[:m]]
            assert dd == sorted(dd)
    assert seen["empty"] >= 2 * 3
    if k > 1:
        assert seen["partial"] > 0 and seen["full"] > 0


def test_ball_query_k_larger_than_n_and_shared_knn():
    xyz = _cloud(b=1, n=6, seed=11)
    idx = ops.ball_query(xyz, xyz, 10.0, 9)
    assert idx.shape == (1, 6, 9)
    for s in range(6):
        assert set(idx[0, s, :6].tolist()) == set(range(6))
        assert idx[0, s, 0].item() == s
        assert idx[0, s, 6:].tolist() == [s] * 3
    # several radii from one knn search equal separate ball queries
    xyz = _cloud(b=2, n=200, seed=12)
    centers = xyz[:, :30]
    d2, nn = ops.knn(centers, xyz, 32)
    for r, k in [(0.1, 8), (0.25, 16), (0.5, 32)]:
        assert torch.equal(
            ops.ball_query_from_knn(d2, nn, r, k), ops.ball_query(xyz, centers, r, k)
        )


def test_ball_query_duplicates():
    xyz = torch.zeros(1, 10, 3)
    idx = ops.ball_query(xyz, torch.zeros(1, 2, 3), 0.1, 4)
    assert idx.shape == (1, 2, 4) and len(set(idx[0, 0].tolist())) == 4


# --------------------------------------------------------------------------- gather


def test_gather_points():
    x = torch.randn(3, 17, 5)
    idx = torch.randint(0, 17, (3, 4, 6))
    out = ops.gather_points(x, idx)
    assert out.shape == (3, 4, 6, 5)
    for b in range(3):
        for i in range(4):
            for j in range(6):
                assert torch.equal(out[b, i, j], x[b, idx[b, i, j]])
    assert ops.gather_points(x, idx[:, 0]).shape == (3, 6, 5)
    xr = x.clone().requires_grad_()
    ops.gather_points(xr, idx).sum().backward()
    counts = torch.stack([torch.bincount(idx[b].flatten(), minlength=17) for b in range(3)])
    torch.testing.assert_close(xr.grad, counts[..., None].float().expand(-1, -1, 5))


# --------------------------------------------------------------------------- interpolation


def _naive_interp(cx, cf, fx):
    b_, s, c = cf.shape
    n = fx.shape[1]
    out = torch.zeros(b_, n, c, dtype=torch.float64)
    for b in range(b_):
        for i in range(n):
            d = [float(((fx[b, i].double() - cx[b, j].double()) ** 2).sum()) for j in range(s)]
            nn = sorted(range(s), key=lambda j: d[j])[: min(3, s)]
            w = [1.0 / (d[j] + 1e-8) for j in nn]
            tot = sum(w)
            for wj, j in zip(w, nn, strict=True):
                out[b, i] += wj / tot * cf[b, j].double()
    return out


@pytest.mark.parametrize("s", [1, 2, 3, 20])
def test_three_nn_interpolate_matches_loop(s):
    cx, fx = _cloud(b=2, n=s, seed=13), _cloud(b=2, n=30, seed=14)
    cf = torch.randn(2, s, 4)
    out = ops.three_nn_interpolate(cx, cf, fx)
    assert out.shape == (2, 30, 4)
    torch.testing.assert_close(out.double(), _naive_interp(cx, cf, fx), atol=1e-5, rtol=1e-5)


def test_three_nn_interpolate_exact_at_coarse_points_and_duplicates():
    cx = _cloud(b=1, n=10, seed=15)
    cf = torch.randn(1, 10, 3)
    torch.testing.assert_close(ops.three_nn_interpolate(cx, cf, cx), cf, atol=1e-5, rtol=1e-5)
    dup = torch.zeros(1, 4, 3)
    out = ops.three_nn_interpolate(dup, cf[:, :4], torch.zeros(1, 5, 3))
    assert torch.isfinite(out).all()


def test_three_nn_interpolate_gradcheck():
    cx, fx = (
        _cloud(b=2, n=7, seed=16, dtype=torch.float64),
        _cloud(b=2, n=9, seed=17, dtype=torch.float64),
    )
    cf = torch.randn(2, 7, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda f: ops.three_nn_interpolate(cx, f, fx), (cf,))
