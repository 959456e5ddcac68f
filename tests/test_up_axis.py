"""data.up_axis: files of another up axis are trained in the z-up frame, and a model scores
inputs in the frame it was trained on (distinct.data.up_axis, loaders, Detector, predict)."""

from __future__ import annotations

import logging

import h5py
import numpy as np
import pytest
import torch
from conftest import TINY, TINY_SYNTHETIC, compose_config

from distinct.data.readers import InputShape
from distinct.data.sources import load_h5
from distinct.data.up_axis import UP_AXIS_TO_Z, check_up_axis, to_z_up
from distinct.detector import Detector
from distinct.predict import warn_other_frame
from distinct.train import checkpoint_config


def test_each_rotation_takes_its_axis_to_z_and_is_no_mirror():
    for axis, index in (("x", 0), ("y", 1), ("z", 2)):
        rotation = UP_AXIS_TO_Z[axis]
        up = np.eye(3)[index]
        np.testing.assert_allclose(to_z_up(up[None], axis)[0], [0.0, 0.0, 1.0])
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3))
        assert np.linalg.det(rotation) == pytest.approx(1.0)
    # ShapeNet: x along the fuselage, y up, z along the wings -> z up, wings along -y
    np.testing.assert_allclose(to_z_up(np.array([[1.0, 2.0, 3.0]]), "y"), [[1.0, -3.0, 2.0]])
    with pytest.raises(ValueError, match="data.up_axis='w'"):
        check_up_axis("w")


def test_h5_files_of_another_up_axis_are_loaded_z_up(tmp_path):
    points = np.random.default_rng(0).normal(size=(3, 16, 3)).astype(np.float32)
    with h5py.File(tmp_path / "y.h5", "w") as f:
        f["data"] = points
    z = load_h5(tmp_path / "y.h5").points
    y = load_h5(tmp_path / "y.h5", up_axis="y").points
    # each cloud in the unit sphere (centred on its mean, farthest point at 1), then rotated
    centred = points - points.mean(axis=1, keepdims=True)
    unit = centred / np.linalg.norm(centred, axis=2).max(axis=1)[:, None, None]
    np.testing.assert_allclose(z, unit, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(y, unit @ UP_AXIS_TO_Z["y"].T.astype(np.float32), rtol=1e-5,
                               atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(y, axis=2).max(axis=1), 1.0, rtol=1e-6)
    with pytest.raises(ValueError, match="data.up_axis"):
        load_h5(tmp_path / "y.h5", up_axis="up")


def test_data_configs_carry_the_up_axis_to_their_loaders(tmp_path):
    cfg = compose_config(["data=h5", "data.path=/x.h5", "data.up_axis=y"], tmp_path)
    assert cfg.data.train.up_axis == "y" and cfg.data.eval.up_axis == "y"
    meshes = compose_config(["preset=meshes", "data.root=/x", "data.up_axis=x"], tmp_path)
    assert meshes.data.train.up_axis == "x" and meshes.data.eval.up_axis == "x"
    assert checkpoint_config(meshes)["up_axis"] == "x"
    assert checkpoint_config(compose_config([*TINY, *TINY_SYNTHETIC], tmp_path))["up_axis"] == "z"


def test_a_y_up_model_scores_a_y_up_input_as_the_z_up_model_scores_it_turned_z_up(
        tiny_checkpoint):
    z_det = Detector.from_checkpoint(tiny_checkpoint, device="cpu")
    y_det = Detector(z_det.net, num_points=z_det.num_points, clustering=z_det.clustering,
                     settings=z_det.settings, config={**z_det.config, "up_axis": "y"})
    assert (z_det.up_axis, y_det.up_axis) == ("z", "y")
    z_up = np.random.default_rng(1).normal(size=(300, 3)).astype(np.float32)
    y_up = z_up @ UP_AXIS_TO_Z["y"]  # the inverse rotation: the same shape, y up
    torch.manual_seed(0)
    a = z_det.predict(z_up, seed=3)
    b = y_det.predict(y_up, seed=3)
    np.testing.assert_allclose(b.raw, a.raw, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(b.points, y_up)  # returned in the input's frame
    with pytest.raises(ValueError, match="checkpoint up_axis"):
        Detector(z_det.net, config={"up_axis": "down"})


def test_a_y_up_model_warns_about_an_input_that_looks_z_up(caplog):
    rng = np.random.default_rng(0)
    table = np.c_[rng.uniform(-1, 1, (2000, 2)), np.zeros(2000)]  # a flat top facing z
    table = np.r_[table, np.c_[rng.uniform(-0.05, 0.05, (200, 2)), rng.uniform(-1, 0, 200)]]
    with caplog.at_level(logging.WARNING, logger="distinct.predict"):
        assert warn_other_frame(InputShape(name="table", points=table), "y")
        assert not warn_other_frame(InputShape(name="table", points=table), "z")
        assert not warn_other_frame(InputShape(name="table", points=table @
                                                UP_AXIS_TO_Z["y"]), "y")
    assert "table looks z-up" in caplog.text and "data.up_axis=y" in caplog.text
