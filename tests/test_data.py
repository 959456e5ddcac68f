import numpy as np
import pytest
import torch
from conftest import MODELNET

from distinct.data.augment import Augmentation, NoAugmentation, euler_rotation
from distinct.data.datamodule import ShapeDataModule
from distinct.data.sources import ShapeCollection, load_h5, normalize_unit_sphere
from distinct.data.triplets import FixedSampleDataset, NegativeSampler, TripletDataset


def toy_collection(num_shapes=12, pool=64, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(num_shapes, pool, 3)).astype(np.float32)
    # every point stores its shape index in x so tests can tell shapes apart
    pts[:, :, 0] = np.arange(num_shapes)[:, None] * 10 + np.arange(pool)[None] * 1e-3
    return ShapeCollection(points=pts, names=[f"s{i}" for i in range(num_shapes)],
                           labels=np.arange(num_shapes) % 3)


def test_euler_rotation_is_orthonormal():
    r = euler_rotation(np.array([0.3, -1.2, 2.0]))
    assert np.allclose(r @ r.T, np.eye(3)) and np.isclose(np.linalg.det(r), 1)


def test_augmentation_bounds():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(256, 3)).astype(np.float32)
    none = Augmentation(rotation="none", scale=(1, 1), shift=0, perturb_sigma=0,
                        jitter_sigma=0.005, jitter_clip=0.015)
    out = none(pts, rng)
    assert np.abs(out - pts).max() <= 0.015 + 1e-6
    z = Augmentation(rotation="z", scale=(1, 1), shift=0, jitter_sigma=0, perturb_sigma=0)(pts, rng)
    assert np.allclose(z[:, 2], pts[:, 2], atol=1e-5)  # z-rotation keeps heights
    assert np.allclose(np.linalg.norm(z, axis=1), np.linalg.norm(pts, axis=1), atol=1e-5)
    assert np.array_equal(NoAugmentation()(pts, rng), pts)
    with pytest.raises(ValueError, match="rotation"):
        Augmentation(rotation="xyz")


def test_negative_sampler_never_returns_same_cluster():
    a = np.array([0, 0, 1, 2, 2, 2, 1, 0])
    s = NegativeSampler(a)
    rng = np.random.default_rng(0)
    for i in range(len(a)):
        draws = {s.sample(i, rng) for _ in range(200)}
        assert all(a[j] != a[i] for j in draws)
        assert draws == set(np.flatnonzero(a != a[i]))  # and covers all of them
    single = NegativeSampler(np.zeros(4, dtype=int))
    assert all(single.sample(1, rng) != 1 for _ in range(50))


def test_triplet_semantics():
    col = toy_collection()
    ds = TripletDataset(col, num_points=32, augmentation=NoAugmentation(), seed=0)
    ds.set_assignments(np.arange(12) % 2)
    for i in range(12):
        item = ds[i]
        shape_of = (item["anchor"][:, 0] // 10).long()
        assert (shape_of == i).all()  # anchor from the shape itself
        assert ((item["positive"][:, 0] // 10).long() == i).all()  # positive: same shape
        assert not torch.equal(item["anchor"], item["positive"])  # ... other points
        assert len(set(item["anchor"][:, 0].tolist())) == 32  # subset without replacement
        j = int(item["neg_index"])
        assert j % 2 != i % 2 and ((item["negative"][:, 0] // 10).long() == j).all()
    # deterministic per (seed, epoch, index), different across epochs
    assert torch.equal(ds[3]["anchor"], ds[3]["anchor"])
    before = ds[3]["anchor"].clone()
    ds.set_epoch(1)
    assert not torch.equal(before, ds[3]["anchor"])


def test_fixed_sample_dataset_is_fixed_and_masks_follow_points():
    col = toy_collection()
    col.gt_mask = col.points[:, :, 1] > 0
    ds = FixedSampleDataset(col, 16, seed=0)
    assert torch.equal(ds[2]["points"], ds[2]["points"])
    pts, masks = ds.all_points(), ds.all_masks()
    assert pts.shape == (12, 16, 3)
    assert np.array_equal(masks, pts[:, :, 1] > 0)


def test_datamodule_batches():
    dm = ShapeDataModule(toy_collection(), num_points=32, batch_size=4,
                         augmentation=NoAugmentation())
    batch = next(iter(dm.train_dataloader()))
    assert batch["anchor"].shape == (4, 32, 3) and batch["negative"].shape == (4, 32, 3)


def test_normalize_unit_sphere():
    p = normalize_unit_sphere(np.random.default_rng(0).normal(size=(100, 3)) * 7 + 3)
    assert np.allclose(p.mean(0), 0, atol=1e-9)
    assert np.isclose(np.linalg.norm(p, axis=1).max(), 1)


@pytest.mark.usefixtures("modelnet10")
def test_load_modelnet_h5():
    col = load_h5(f"{MODELNET}/test.h5", max_shapes=5)
    assert col.points.shape == (5, 2048, 3) and col.points.dtype == np.float32
    assert col.labels.shape == (5,) and col.class_names[0] == "bathtub"
    assert col.names[0] and col.has_labels


@pytest.mark.usefixtures("modelnet10")
def test_h5_max_shapes_spans_the_file_not_its_first_class():
    col = load_h5(f"{MODELNET}/train.h5", max_shapes=50)  # the file is sorted by class
    assert len(col) == 50 and len(np.unique(col.labels)) == 10


def test_load_h5_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.h5"):
        load_h5(tmp_path / "nope.h5")
    import h5py

    bad = tmp_path / "bad.h5"
    with h5py.File(bad, "w") as f:
        f["points"] = np.zeros((2, 4, 3))
    from distinct.data.sources import ShapeLoadError

    with pytest.raises(ShapeLoadError, match="no 'data'"):
        load_h5(bad)


