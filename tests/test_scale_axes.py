"""data.scale_axes: every shape scaled per axis to its extent; the datamodule trains on the
scaled shapes and a checkpoint scales every input so (distinct.data.unit_sphere, datamodule,
Detector)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import TINY, TINY_SYNTHETIC, compose_config

from distinct.data.datamodule import ShapeDataModule
from distinct.data.sources import ShapeCollection
from distinct.data.unit_sphere import scale_axes_to_extent
from distinct.detector import Detector
from distinct.train import checkpoint_config


def test_scale_axes_hand_computed():
    cloud = np.array([[[0.0, -0.5, 0.1], [0.4, 0.5, 0.1], [0.2, 0.0, 0.1]]], np.float32)
    # x spans [0, 0.4] (centre 0.2, half 0.2), y [-0.5, 0.5], z is flat and left unscaled
    expected = [[[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]]
    scaled = scale_axes_to_extent(cloud)
    np.testing.assert_allclose(scaled, expected, atol=1e-6)
    assert scaled.dtype == np.float32


def test_scaled_axes_factor_out_proportions():
    """Two boxes of other proportions are the same shape once their axes are scaled."""
    rng = np.random.default_rng(0)
    unit = rng.uniform(-1, 1, (500, 3))
    long, wide = unit * [1.0, 0.3, 0.2], unit * [0.6, 0.6, 0.1]
    np.testing.assert_allclose(scale_axes_to_extent(long), scale_axes_to_extent(wide),
                               atol=1e-9)


def test_datamodule_trains_and_evaluates_on_scaled_shapes():
    rng = np.random.default_rng(1)
    points = (rng.uniform(-1, 1, (4, 64, 3)) * [1.0, 0.5, 0.25]).astype(np.float32)
    collection = ShapeCollection(points=points, names=[f"s{i}" for i in range(4)])
    dm = ShapeDataModule(collection, num_points=32, eval=collection, scale_axes=True)
    for framed in (dm.train_collection.points, dm.eval_collection.points):
        np.testing.assert_allclose(np.abs(framed).max(axis=1), 1.0, atol=1e-6)
    assert collection.points is points  # the loaded collection is left as it was
    assert ShapeDataModule(collection, num_points=32).train_collection is collection
    with pytest.raises(ValueError, match="data.scale_axes must be true or false, got 'yes'"):
        ShapeDataModule(collection, num_points=32, scale_axes="yes")


def test_configs_carry_scale_axes_to_the_checkpoint(tmp_path):
    meshes = compose_config(["preset=meshes", "data.root=/x", "data.scale_axes=true"], tmp_path)
    assert meshes.data.scale_axes is True and checkpoint_config(meshes)["scale_axes"] is True
    for overrides in (["data=modelnet10"], [*TINY, *TINY_SYNTHETIC]):
        assert checkpoint_config(compose_config(overrides, tmp_path))["scale_axes"] is False


def test_a_scaling_model_scores_an_input_as_another_scores_it_scaled(tiny_checkpoint):
    sphere = Detector.from_checkpoint(tiny_checkpoint, device="cpu")
    box = Detector(sphere.net, num_points=sphere.num_points, clustering=sphere.clustering,
                   settings=sphere.settings, config={**sphere.config, "scale_axes": True})
    assert (sphere.scale_axes, box.scale_axes) == (False, True)
    clouds = (np.random.default_rng(2).normal(size=(3, 256, 3)) * [1, 0.4, 0.2]).astype(
        np.float32)
    a = sphere.predict_batch(scale_axes_to_extent(clouds), seed=1)
    b = box.predict_batch(clouds, seed=1)
    np.testing.assert_allclose(b["raw"], a["raw"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(b["g"], a["g"], rtol=1e-4, atol=1e-5)
    shape = box.predict(clouds[0], seed=3)  # an input shape: the unit sphere, then scaled
    np.testing.assert_allclose(shape.points, clouds[0])  # returned in the input's frame
    stretched = clouds[0] * np.float32([3.0, 0.5, 2.0]) + np.float32([1.0, -2.0, 0.5])
    np.testing.assert_allclose(box.predict(stretched, seed=3).raw, shape.raw, rtol=1e-4,
                               atol=1e-5)  # proportions do not count
    assert not np.allclose(sphere.predict(stretched, seed=3).raw,
                           sphere.predict(clouds[0], seed=3).raw, atol=1e-3)
    with pytest.raises(ValueError, match="checkpoint scale_axes"):
        Detector(sphere.net, config={"scale_axes": "yes"})
