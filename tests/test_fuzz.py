"""Fuzzing the file loaders: random and mutated bytes give a usable shape or ShapeLoadError.

Every mesh format goes through :func:`load_mesh_folder` (OFF / OBJ / PLY ascii + binary /
STL ascii + binary), HDF5 through :func:`load_h5`. Besides "no other exception type", a file
that *does* load must give finite points in the unit sphere. Examples are derandomised and
bounded for CI; ``DISTINCT_FUZZ_SCALE=10`` runs ten times as many.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from distinct.data.sources import ShapeLoadError, load_h5, load_mesh_folder

SCALE = int(os.environ.get("DISTINCT_FUZZ_SCALE", "1"))
POOL = 32


def fuzz_settings(n: int):
    return settings(max_examples=n * SCALE, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _mesh_bytes(file_type: str, **kwargs) -> bytes:
    data = trimesh.creation.icosphere(subdivisions=1).export(file_type=file_type, **kwargs)
    return data.encode() if isinstance(data, str) else data


def _h5_bytes() -> bytes:
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        f["data"] = np.random.default_rng(0).normal(size=(3, 16, 3)).astype(np.float32)
        f["label"] = np.array([0, 1, 0])
    return buf.getvalue()


VALID = {  # (extension, valid bytes): the seeds that mutations start from
    "off": ("off", _mesh_bytes("off")),
    "obj": ("obj", _mesh_bytes("obj")),
    "ply_ascii": ("ply", _mesh_bytes("ply", encoding="ascii")),
    "ply_binary": ("ply", _mesh_bytes("ply", encoding="binary")),
    "stl_ascii": ("stl", _mesh_bytes("stl_ascii")),
    "stl_binary": ("stl", _mesh_bytes("stl")),
    "h5": ("h5", _h5_bytes()),
}
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
NASTY_NUMBERS = [b"nan", b"inf", b"-inf", b"-1", b"0", b"1e400", b"99999999999", b"", b"x",
                 b"3.4e38", b"-0", b"18446744073709551617"]


def load_bytes(data: bytes, ext: str):
    """Write ``data`` as ``shape.<ext>`` and load it with the loader of that format."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"shape.{ext}"
        path.write_bytes(data)
        if ext == "h5":
            return load_h5(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return load_mesh_folder(tmp, pool_size=POOL, cache_dir=None, strict=True)


def check(data: bytes, ext: str) -> str:
    """Load; only ShapeLoadError may come out, and what loads must be usable points."""
    try:
        col = load_bytes(data, ext)
    except ShapeLoadError as err:
        return f"ShapeLoadError: {str(err).split(': ', 1)[-1][:90]}"
    assert col.points.ndim == 3 and col.points.shape[-1] == 3 and len(col) >= 1
    assert np.isfinite(col.points).all()
    if ext != "h5":  # meshes are normalised into the unit sphere
        assert col.points.shape == (1, POOL, 3)
        assert np.linalg.norm(col.points, axis=-1).max() <= 1 + 1e-5
    return f"loaded {col.points.shape}"


@st.composite
def mutated(draw, seed: bytes) -> bytes:
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "number", "dup"]))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete":
            del data[pos: pos + draw(st.integers(1, 64))]
        elif op == "truncate":
            del data[pos:]
        elif op == "dup":
            data[pos:pos] = data[pos: pos + draw(st.integers(1, 256))]
        elif op == "number":
            numbers = list(NUMBER.finditer(bytes(data)))
            if numbers:
                m = numbers[draw(st.integers(0, len(numbers) - 1))]
                data[m.start(): m.end()] = draw(st.sampled_from(NASTY_NUMBERS))
    return bytes(data)


@pytest.mark.parametrize("fmt", sorted(VALID))
def test_valid_seed_files_load(fmt):
    ext, data = VALID[fmt]
    assert check(data, ext).startswith("loaded")


RANDOM_EXAMPLES, MUTATED_EXAMPLES = 100, 150


@pytest.mark.parametrize("ext", ["off", "obj", "ply", "stl", "h5"])
@fuzz_settings(RANDOM_EXAMPLES)
@given(data=st.binary(max_size=2048))
def test_random_bytes(ext, data):
    check(data, ext)


@pytest.mark.parametrize("fmt", sorted(VALID))
@fuzz_settings(MUTATED_EXAMPLES)
@given(draw=st.data())
def test_mutated_valid_files(fmt, draw):
    ext, seed = VALID[fmt]
    check(draw.draw(mutated(seed), label="mutated file"), ext)


def _off(vertices: str, faces: str, header: str = "") -> bytes:
    return f"OFF\n{header}\n{vertices}\n{faces}\n".encode()


TRIANGLE = "0 0 0\n1 0 0\n0 1 0"
# hand-written malformed inputs: (name, extension, bytes); the report lists their outcome
MALFORMED = [
    ("empty file", "off", b""),
    ("header only", "off", b"OFF\n"),
    ("counts but no data", "off", b"OFF\n3 1 0\n"),
    ("truncated vertex", "off", b"OFF\n3 1 0\n0 0 0\n1 0\n"),
    ("face index out of range", "off", _off(TRIANGLE, "3 0 1 9", "3 1 0")),
    ("negative face index", "off", _off(TRIANGLE, "3 0 -1 2", "3 1 0")),
    ("NaN vertex", "off", _off("0 0 0\n1 nan 0\n0 1 0", "3 0 1 2", "3 1 0")),
    ("inf vertex", "off", _off("0 0 0\n1 inf 0\n0 1 0", "3 0 1 2", "3 1 0")),
    ("1e400 vertex (overflows)", "off", _off("0 0 0\n1e400 0 0\n0 1 0", "3 0 1 2", "3 1 0")),
    ("1e200 coordinates (area overflows)", "off",
     _off("0 0 0\n1e200 0 0\n0 1e200 0", "3 0 1 2", "3 1 0")),
    ("huge vertex count in header", "off", _off(TRIANGLE, "3 0 1 2", "999999999 1 0")),
    ("no faces (point cloud)", "off", _off(TRIANGLE, "", "3 0 0")),
    ("zero-area (collinear) face", "off", _off("0 0 0\n1 0 0\n2 0 0", "3 0 1 2", "3 1 0")),
    ("all faces degenerate (repeated index)", "off", _off(TRIANGLE, "3 0 0 0", "3 1 0")),
    ("text garbage", "off", b"hello world\n"),
    ("obj: face before vertices", "obj", b"f 1 2 3\nv 0 0 0\n"),
    ("obj: NaN vertex", "obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj: only vertices", "obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("obj: face index 0", "obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
    ("ply: header only", "ply", b"ply\nformat ascii 1.0\nend_header\n"),
    ("ply: binary declared, text body", "ply",
     b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
     b"property float y\nproperty float z\nelement face 1\n"
     b"property list uchar int vertex_indices\nend_header\n0 0 0\n"),
    ("ply: truncated binary", "ply", VALID["ply_binary"][1][:300]),
    ("stl: 1e9 triangles declared, 0 given", "stl", b"\0" * 80 + (10**9).to_bytes(4, "little")),
    ("stl: truncated binary", "stl", VALID["stl_binary"][1][:200]),
    ("stl: ascii without facets", "stl", b"solid x\nendsolid x\n"),
    ("PNG bytes named .ply", "ply", b"\x89PNG\r\n\x1a\n" + bytes(200)),
    ("random bytes .stl", "stl", bytes(np.random.default_rng(1).integers(0, 256, 500,
                                                                          dtype=np.uint8))),
    ("h5: random bytes", "h5", bytes(np.random.default_rng(2).integers(0, 256, 500,
                                                                         dtype=np.uint8))),
    ("h5: truncated", "h5", VALID["h5"][1][:1000]),
    ("h5: empty file", "h5", b""),
]


@pytest.mark.parametrize("name,ext,data", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_inputs(name, ext, data):
    outcome = check(data, ext)
    assert outcome.startswith("ShapeLoadError"), outcome


def malformed_table() -> str:
    """Markdown table of every hand-written malformed input and what it produced."""
    rows = ["| input | ext | outcome |", "|---|---|---|"]
    rows += [f"| {name} | {ext} | {check(data, ext)} |" for name, ext, data in MALFORMED]
    return "\n".join(rows)


if __name__ == "__main__":  # python tests/test_fuzz.py prints the table
    print(malformed_table())
