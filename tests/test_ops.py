"""Tests of distinct.ops against slow brute-force references."""

from __future__ import annotations

import pytest
import torch

from distinct import ops


@pytest.fixture(autouse=True, params=["numpy", "torch"])
def backend(request):
    """Every test runs on both implementations: the CPU one and the torch (GPU) one."""
    with ops.use_backend(request.param):
        yield request.param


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
    monkeypatch.setattr(ops.neighbours, "_MAX_BLOCK_ELEMENTS", 2 * 64 * 3)  # chunks of 3 queries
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


# --------------------------------------------------------------------------- both paths


def _covering_radius(xyz: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """(B,) max over points of the distance to the nearest selected point."""
    sel = ops.gather_points(xyz, idx)
    return torch.cdist(xyz.double(), sel.double()).amin(-1).amax(-1)


@pytest.mark.parametrize("start", ["first", "farthest_from_centroid", "random"])
def test_fps_paths_agree_and_cover_like_exact_fps(start):
    xyz = _cloud(b=3, n=1024, seed=30)
    torch.manual_seed(5)
    a = ops.farthest_point_sample(xyz, 256, start=start, backend="numpy")
    torch.manual_seed(5)
    b = ops.farthest_point_sample(xyz, 256, start=start, backend="torch")
    assert a.shape == b.shape == (3, 256) and a.dtype == b.dtype == torch.long
    if start != "random":
        assert torch.equal(a, b)
    # the CPU path is exact FPS: same covering radius as the reference path
    ratio = _covering_radius(xyz, a) / _covering_radius(xyz, b)
    assert torch.allclose(ratio, torch.ones_like(ratio), atol=0.05 if start == "random" else 0)
    # and far better than a random subset of the same size
    rnd = torch.stack([torch.randperm(1024)[:256] for _ in range(3)])
    assert (_covering_radius(xyz, a) < 0.8 * _covering_radius(xyz, rnd)).all()


def test_fps_small_clouds_and_one_sample():
    for n in (1, 2, 3, 7):
        xyz = _cloud(b=2, n=n, seed=31)
        for s in range(1, n + 1):
            idx = ops.farthest_point_sample(xyz, s, start="first")
            assert idx.shape == (2, s) and idx[:, 0].tolist() == [0, 0]
            assert all(len(set(row)) == s for row in idx.tolist())


def test_knn_duplicates_and_ties():
    base = _cloud(b=2, n=20, seed=32)
    ref = torch.cat([base, base, base], dim=1)  # every position three times
    d2, idx = ops.knn(base, ref, 3)
    assert torch.equal(d2, torch.zeros_like(d2))  # exactly zero for coincident points
    for b in range(2):
        for s in range(20):
            assert sorted(idx[b, s].tolist()) == [s, s + 20, s + 40]
    d2, idx = ops.knn(base, ref, 5)
    assert (d2[..., 3:] > 0).all() and (d2[..., 1:] >= d2[..., :-1]).all()
    same = torch.zeros(1, 8, 3)
    d2, idx = ops.knn(same, same, 8)
    assert torch.equal(d2, torch.zeros(1, 8, 8))
    assert all(sorted(row) == list(range(8)) for row in idx[0].tolist())


def test_knn_in_radius_truncates_knn():
    xyz = _cloud(b=2, n=300, seed=33)
    centers = torch.cat([_cloud(b=2, n=40, seed=34), torch.full((2, 2, 3), 3.0)], dim=1)
    full_d2, full_idx = ops.knn(centers, xyz, 24)
    d2, idx = ops.knn_in_radius(centers, xyz, 24, 0.3)
    inside = full_d2 <= 0.09
    inside[..., 0] = True
    assert torch.equal(torch.isfinite(d2), inside)
    assert torch.equal(d2[inside], full_d2[inside])
    assert torch.equal(idx[..., 0], full_idx[..., 0])
    assert torch.equal(idx[~inside], idx[..., :1].expand_as(idx)[~inside])
    assert not torch.isfinite(d2[:, -2:, 1:]).any() and torch.isfinite(d2[:, -2:, 0]).all()
    # exact for every smaller radius / size
    for r, k in [(0.1, 8), (0.2, 16), (0.3, 24)]:
        assert torch.equal(
            ops.ball_query_from_knn(d2, idx, r, k), ops.ball_query_from_knn(full_d2, full_idx, r, k)
        )
    with pytest.raises(ValueError, match="radius"):
        ops.knn_in_radius(centers, xyz, 4, 0.0)


def test_ball_query_paths_agree_on_random_clouds():
    xyz = _cloud(b=4, n=1024, seed=35)
    centers = ops.gather_points(xyz, ops.farthest_point_sample(xyz, 256))
    for r, k in [(0.1, 16), (0.2, 32), (0.4, 64)]:
        a = ops.ball_query(xyz, centers, r, k, backend="numpy")
        b = ops.ball_query(xyz, centers, r, k, backend="torch")
        assert a.shape == b.shape == (4, 256, k)
        # identical up to the order of equidistant points: compare sorted sets of positions
        assert torch.equal(a.sort(-1)[0], b.sort(-1)[0])


def test_ball_query_fewer_points_than_k_in_ball_with_duplicates():
    # 3 distinct positions inside the ball (one duplicated), the rest far away
    inside = torch.tensor([[0.0, 0, 0], [0.05, 0, 0], [0.05, 0, 0], [0, 0.08, 0]])
    far = torch.rand(20, 3, generator=torch.Generator().manual_seed(36)) + 2.0
    xyz = torch.cat([far[:10], inside, far[10:]])[None]
    idx = ops.ball_query(xyz, torch.zeros(1, 1, 3), 0.1, 8)
    got = idx[0, 0].tolist()
    assert got[0] == 10  # the coincident point is the nearest
    assert set(got[1:3]) == {11, 12} and got[3] == 13  # duplicates are two points
    assert got[4:] == [10] * 4  # padding repeats the nearest one


def test_backend_selection_and_errors():
    xyz = _cloud(b=1, n=16, seed=37)
    with pytest.raises(ValueError, match="backend"):
        ops.knn(xyz, xyz, 2, backend="cuda")
    with pytest.raises(ValueError, match="backend"), ops.use_backend("nope"):
        pass
    assert ops.backend._numpy_path(xyz, "auto") is True  # CPU tensors take the numpy path
    with ops.use_backend("torch"):
        assert ops.backend._numpy_path(xyz, None) is False
        assert ops.backend._numpy_path(xyz, "numpy") is True


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_tensors_take_the_torch_path_and_match_cpu():
    xyz = _cloud(b=2, n=512, seed=38)
    with ops.use_backend("auto"):
        cpu = ops.ball_query(xyz, xyz[:, :64], 0.3, 16)
        gpu = ops.ball_query(xyz.cuda(), xyz[:, :64].cuda(), 0.3, 16)
        assert gpu.is_cuda and torch.equal(cpu.sort(-1)[0], gpu.cpu().sort(-1)[0])
        fps = ops.farthest_point_sample(xyz.cuda(), 64)
        assert fps.is_cuda and torch.equal(fps.cpu(), ops.farthest_point_sample(xyz, 64))


def test_weighted_fps_matches_brute_force_and_plain_fps():
    from distinct.ops import weighted_farthest_point_sample

    g = torch.Generator().manual_seed(3)
    xyz = torch.rand(3, 200, 3, generator=g, dtype=torch.float64)
    w = 0.5 + torch.rand(3, 200, generator=g, dtype=torch.float64)
    got = weighted_farthest_point_sample(xyz, w, 40)
    for b in range(3):  # brute force: python loop over the weighted distance rule
        sel = [0]
        for _ in range(39):
            dist = torch.cdist(xyz[b], xyz[b, sel]).min(1).values * w[b]
            dist[sel] = -1
            sel.append(int(dist.argmax()))
        assert got[b].tolist() == sel
    # constant weights: exact FPS from the same first point
    plain = ops.farthest_point_sample(xyz, 40, start="first", backend="torch")
    assert torch.equal(weighted_farthest_point_sample(xyz, torch.ones(3, 200, dtype=xyz.dtype),
                                                      40), plain)
    # a heavily weighted half of the cloud gets most of the samples, the cover stays
    heavy = torch.where(xyz[..., 0] > 0.5, 4.0, 1.0).to(xyz.dtype)
    idx = weighted_farthest_point_sample(xyz, heavy, 40)
    share = (torch.gather(xyz[..., 0], 1, idx) > 0.5).double().mean()
    assert share > 0.75
    with pytest.raises(ValueError, match="weights must be positive"):
        weighted_farthest_point_sample(xyz, torch.zeros(3, 200), 4)
