"""Regenerate the tiny fixtures of this folder (no real data: procedural shapes only).

    python tests/data/make_fixtures.py

- ``meshes/<class>/<name>.off``: 8 procedural meshes of ``synthetic_mix`` (chair, lamp, mug,
  table; 2 each), the layout ``preset=meshes`` reads (class = first folder).
- ``modelnet10/{train,test}.h5`` + ``shape_names.txt``: the PointNet HDF5 layout of
  ``data=modelnet10`` / ``data=h5`` (``data`` (S, 256, 3) float32, ``label`` (S, 1) uint8),
  16 + 8 ``synthetic_mix`` shapes in the unit sphere.

``tests/test_fixtures.py`` checks the committed files against a fresh regeneration.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from distinct.data.synthetic import make_synthetic_set, write_mesh_folder

HERE = Path(__file__).resolve().parent
FAMILY = "synthetic_mix"


def h5_arrays(num_shapes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    s = make_synthetic_set(FAMILY, num_shapes, num_points=256, seed=seed, frame="unit_sphere")
    return s.points.astype(np.float32), s.labels.astype(np.uint8)[:, None]


def write(root: Path = HERE) -> None:
    write_mesh_folder(FAMILY, root / "meshes", 8, seed=0, file_type="off")
    h5 = root / "modelnet10"  # the layout paths.data_dir=tests/data gives data=modelnet10
    h5.mkdir(parents=True, exist_ok=True)
    for split, n, seed in (("train", 16, 0), ("test", 8, 1)):
        points, labels = h5_arrays(n, seed)
        with h5py.File(h5 / f"{split}.h5", "w") as f:
            f.create_dataset("data", data=points)
            f.create_dataset("label", data=labels)
    names = make_synthetic_set(FAMILY, 1, num_points=1).class_names
    (h5 / "shape_names.txt").write_text("".join(f"{n}\n" for n in names))


if __name__ == "__main__":
    write()
