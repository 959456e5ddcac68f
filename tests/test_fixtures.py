"""The tiny fixtures under tests/data are what tests/data/make_fixtures.py writes."""

from __future__ import annotations

import importlib.util

import h5py
import numpy as np
from conftest import ROOT

DATA = ROOT / "tests" / "data"


def test_committed_fixtures_match_a_fresh_regeneration(tmp_path):
    spec = importlib.util.spec_from_file_location("make_fixtures", DATA / "make_fixtures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.write(tmp_path)
    fresh = sorted(p.relative_to(tmp_path) for p in (tmp_path / "meshes").rglob("*.off"))
    assert fresh == sorted(p.relative_to(DATA) for p in (DATA / "meshes").rglob("*.off"))
    for rel in fresh:
        assert (tmp_path / rel).read_bytes() == (DATA / rel).read_bytes(), rel
    for split in ("train", "test"):
        with h5py.File(tmp_path / "modelnet10" / f"{split}.h5") as a, \
                h5py.File(DATA / "modelnet10" / f"{split}.h5") as b:
            assert set(a) == set(b) == {"data", "label"}
            for key in a:
                np.testing.assert_array_equal(a[key][()], b[key][()])
    assert (tmp_path / "modelnet10" / "shape_names.txt").read_text() == \
        (DATA / "modelnet10" / "shape_names.txt").read_text()
