"""Fuzz the prediction readers: random and mutated bytes give a shape or an InputError, never
another exception (a damaged file must not crash a folder run with a traceback)."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from distinct.data.readers import InputError, read_shapes

CLOUD = np.random.default_rng(0).normal(size=(12, 3))


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _npz(arr) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, points=arr)
    return buf.getvalue()


VALID = {
    ".xyz": "\n".join(" ".join(f"{v:.4f}" for v in p) for p in CLOUD).encode(),
    ".txt": ("x,y,z,d\n" + "\n".join(",".join(f"{v:.3f}" for v in (*p, 0.5)) for p in CLOUD))
    .encode(),
    ".npy": _npy(CLOUD),
    ".npz": _npz(CLOUD),
    ".ply": trimesh.PointCloud(CLOUD).export(file_type="ply"),
    ".ply ascii": trimesh.PointCloud(CLOUD).export(file_type="ply", encoding="ascii"),
}


@st.composite
def damaged(draw):
    """A valid file of some format with bytes flipped, cut, inserted or duplicated; or noise."""
    kind = draw(st.sampled_from(sorted(VALID)))
    ext = kind.split()[0]
    data = bytearray(VALID[kind])
    if draw(st.booleans()):
        return ext, draw(st.binary(max_size=400))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "truncate", "digit"]))
        i = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[i : i + draw(st.integers(1, 40))]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=20))
        elif op == "truncate":
            del data[i:]
        elif op == "digit" and data:  # header counts and shapes are digits: inflate them
            data[i:i] = b"9" * draw(st.integers(1, 12))
    return ext, bytes(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged())
def test_damaged_files_raise_only_input_error(case):
    ext, data = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"shape{ext}"
        path.write_bytes(data)
        try:
            shapes = read_shapes(path)
        except InputError as err:
            assert "shape" in str(err)  # the message names the file
            return
        for shape in shapes:
            if shape.is_mesh:
                assert len(shape.mesh.faces) > 0
            else:
                assert shape.points.ndim == 2 and shape.points.shape[1] == 3
                assert len(shape.points) > 0 and np.isfinite(shape.points).all()


def test_valid_seeds_read_back():
    with tempfile.TemporaryDirectory() as tmp:
        for kind, data in VALID.items():
            path = Path(tmp) / f"shape{kind.split()[0]}"
            path.write_bytes(data)
            np.testing.assert_allclose(read_shapes(path)[0].points, CLOUD, atol=1e-3,
                                       err_msg=kind)
