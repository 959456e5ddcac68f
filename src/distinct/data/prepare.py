"""Write the HDF5 files the data configs read, from the public downloads.

    python -m distinct.data.prepare modelnet10 --source ModelNet10 --out data
    python -m distinct.data.prepare shapenet_airplanes \\
        --source shapenetcore_partanno_segmentation_benchmark_v0_normal --out data

``modelnet10`` reads the unzipped ModelNet10.zip (``<class>/{train,test}/<class>_NNNN.off``)
and writes ``<out>/modelnet10/{train,test}.h5``, ``shape_names.txt`` and a few original
meshes in ``meshes/<class>/{train,test}/``. ``shapenet_airplanes`` reads the ShapeNetPart
benchmark (``02691156/<id>.txt`` and ``train_test_split/*.json``) and writes
``<out>/shapenet_airplanes/{train,test}.h5`` (four- vs two-engine planes) and
``shape_names.txt``. The READMEs beside the data describe the files' contents.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import warnings
import zlib
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

from distinct.data.sources import load_triangle_mesh, sample_mesh_surface
from distinct.data.unit_sphere import normalize_unit_sphere

SPLITS = ("train", "test")
AIRPLANE_SYNSET = "02691156"
AIRPLANE_TYPES = ("four_engine", "two_engine")  # label = index (shape_names.txt)
SHAPENET_SPLITS = {"train": ("train", "val"), "test": ("test",)}  # ours: official lists


class PrepareError(ValueError):
    """The source cannot be turned into the dataset (a broken file under ``--strict``,
    a split left empty...)."""


class SourceNotFoundError(FileNotFoundError):
    """The source folder, or the files it should hold, do not exist."""


def shape_seed(seed: int, key: str) -> int:
    """A per-shape seed from the run's ``seed`` and the shape's ``key`` (stable: one shape's
    sample does not change when another file is added, removed or skipped)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(key.encode())]).generate_state(1)[0])


def _require_dir(path: str | Path) -> Path:
    path = Path(path).expanduser()
    if not path.is_dir():
        raise SourceNotFoundError(f"source folder not found: {path}")
    return path


def _skip(path: Path, reason: str, strict: bool, skipped: list[tuple[str, str]]) -> None:
    if strict:
        raise PrepareError(f"cannot use {path}: {reason} (without --strict it is skipped)")
    warnings.warn(f"skipping {path}: {reason}", stacklevel=3)
    skipped.append((str(path), reason))


def _write_h5(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """All ``arrays`` into ``path`` (gzip; a temporary file renamed: never a half file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        for key, value in arrays.items():
            f.create_dataset(key, data=value, compression="gzip", compression_opts=4)
    tmp.replace(path)


# ------------------------------------------------------------------------------ ModelNet10

def sample_mesh_cloud(mesh, num_points: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``num_points`` points uniformly by area on ``mesh``, centred on their mean and scaled
    into the unit sphere (float32), and the unit normal of the face each lies on (float32)."""
    pts, face_index = sample_mesh_surface(mesh, num_points, seed)
    pts = normalize_unit_sphere(pts).astype(np.float32)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)[face_index]
    if not (np.isfinite(pts).all() and np.isfinite(normals).all()):
        raise PrepareError("sampled points or normals are not finite")
    return pts, normals.astype(np.float32)


def modelnet_files(source: str | Path) -> dict[str, dict[str, list[Path]]]:
    """``{class: {split: sorted .off files}}`` of a ModelNet folder, classes sorted by name.

    Raises :class:`SourceNotFoundError` for a missing folder or one without
    ``<class>/{train,test}/*.off`` files.
    """
    root = _require_dir(source)
    found: dict[str, dict[str, list[Path]]] = {}
    for cls in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        per_split = {s: sorted(f for f in (cls / s).glob("*") if f.is_file()
                               and f.suffix.lower() == ".off" and not f.name.startswith("."))
                     for s in SPLITS}
        if any(per_split.values()):
            found[cls.name] = per_split
    if not found:
        raise SourceNotFoundError(f"no <class>/train/*.off or <class>/test/*.off files "
                                  f"under {root} (expected the unzipped ModelNet10 folder)")
    return found


def prepare_modelnet10(
    source: str | Path,
    out: str | Path,
    num_points: int = 2048,
    seed: int = 0,
    test_meshes: int = 5,
    train_meshes: int = 10,
    max_mesh_mb: float = 1.5,
    strict: bool = False,
) -> dict[str, int]:
    """Sample every ModelNet mesh into ``<out>/modelnet10/{train,test}.h5``.

    Keys: ``data`` float32 (N, P, 3) uniform by area, centred on the mean and scaled into
    the unit sphere; ``normal`` float16 (N, P, 3) the normal of each point's face; ``label``
    uint8 (N, 1) the index of the class in ``shape_names.txt`` (classes sorted by name);
    ``name`` bytes (N,) the file stem. Also copies, per class, the first ``train_meshes`` /
    ``test_meshes`` usable files by name smaller than ``max_mesh_mb`` MB untouched into
    ``meshes/<class>/<split>/``. A file that does not load is skipped with a warning
    (``strict=True`` raises :class:`PrepareError`). ModelNet's broken headers
    (``OFF1234 5678 0``, counts glued to ``OFF``) are read by ``load_triangle_mesh`` as is.
    Returns the number of shapes per split and ``skipped``.
    """
    files = modelnet_files(source)
    classes = list(files)
    dest = Path(out).expanduser() / "modelnet10"
    keep = {"train": train_meshes, "test": test_meshes}
    skipped: list[tuple[str, str]] = []
    counts: dict[str, int] = {}
    for split in SPLITS:
        data, normals, labels, names = [], [], [], []
        for label, cls in enumerate(classes):
            copied = 0
            mesh_dir = dest / "meshes" / cls / split
            if mesh_dir.is_dir():  # a rerun replaces the copies (another seed, other files)
                shutil.rmtree(mesh_dir)
            for path in files[cls][split]:
                try:
                    mesh = load_triangle_mesh(path)
                    pts, nrm = sample_mesh_cloud(mesh, num_points,
                                                 shape_seed(seed, f"{split}/{path.stem}"))
                except Exception as err:  # noqa: BLE001 - any broken file is skipped
                    _skip(path, f"{type(err).__name__}: {err}", strict, skipped)
                    continue
                data.append(pts)
                normals.append(nrm.astype(np.float16))
                labels.append(label)
                names.append(path.stem)
                if copied < keep[split] and path.stat().st_size < max_mesh_mb * 1e6:
                    mesh_dir.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(path, mesh_dir / path.name)
                    copied += 1
        if not data:
            raise PrepareError(f"no usable {split} mesh under {source}")
        _write_h5(dest / f"{split}.h5", {
            "data": np.stack(data), "normal": np.stack(normals),
            "label": np.asarray(labels, dtype=np.uint8).reshape(-1, 1),
            "name": np.asarray([n.encode() for n in names], dtype=bytes)})
        counts[split] = len(data)
        print(f"{split}: {len(data)} shapes -> {dest / f'{split}.h5'}")
    (dest / "shape_names.txt").write_text("\n".join(classes) + "\n")
    if skipped:
        print(f"skipped {len(skipped)} mesh file(s) that could not be loaded")
    counts["skipped"] = len(skipped)
    return counts


# ---------------------------------------------------------------------- ShapeNetPart planes

def engine_groups(points: np.ndarray, radius: float, min_points: int = 1) -> np.ndarray:
    """Group ``points`` (E, 3) by proximity: connected components of the graph linking points
    closer than ``radius``. Returns (E,) group ids; groups with fewer than ``min_points``
    points (stray labels) get -1."""
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    tree = cKDTree(points)
    links = tree.sparse_distance_matrix(tree, radius, output_type="coo_matrix")
    _, groups = connected_components(links, directed=False)
    sizes = np.bincount(groups)
    return np.where(sizes[groups] >= min_points, groups, -1).astype(np.int64)


def classify_airplane(
    points: np.ndarray,
    parts: np.ndarray,
    engine_part: int = 3,
    radius: float = 0.04,
    min_points: int = 10,
    wing_offset: float = 0.12,
) -> tuple[int | None, np.ndarray, np.ndarray]:
    """``(label, outer, inner)`` of one benchmark plane (frame: x along the fuselage, y up,
    z along the wings; the fuselage centre line is z = 0).

    The points of part ``engine_part`` are grouped by :func:`engine_groups`; a group whose
    centre lies farther than ``wing_offset`` times the wingspan (the extent along z) from
    z = 0 is a wing engine (groups nearer the centre line, such as rear engines or landing
    gear, do not count). Two wing engines on each side: label 0 (four-engine), and per side
    the group farther from z = 0 is ``outer``, the other ``inner``; one on each side: label 1
    (two-engine, masks all False); anything else: ``None`` (left out). Masks are (N,) bool.
    """
    outer = np.zeros(len(points), dtype=bool)
    inner = np.zeros(len(points), dtype=bool)
    engine = np.flatnonzero(parts == engine_part)
    groups = engine_groups(points[engine], radius, min_points)
    span = float(np.ptp(points[:, 2])) if len(points) else 0.0
    sides: dict[int, list[tuple[float, np.ndarray]]] = {-1: [], 1: []}
    for g in np.unique(groups[groups >= 0]):
        members = engine[groups == g]
        z = float(points[members, 2].mean())
        if abs(z) > wing_offset * span:
            sides[int(np.sign(z))].append((abs(z), members))
    counts = (len(sides[-1]), len(sides[1]))
    if counts == (1, 1):
        return 1, outer, inner
    if counts != (2, 2):
        return None, outer, inner
    for side in sides.values():
        (_, near), (_, far) = sorted(side, key=lambda item: item[0])
        inner[near] = True
        outer[far] = True
    return 0, outer, inner


def read_part_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) float64 and part ids (N,) int64 of a benchmark file (rows
    ``x y z nx ny nz part``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an empty file: reported just below
        table = np.loadtxt(path, dtype=np.float64, ndmin=2)
    if table.ndim != 2 or table.shape[1] != 7 or len(table) == 0:
        raise PrepareError(f"expected rows of 7 numbers (x y z nx ny nz part), "
                           f"got an array of shape {table.shape}")
    if not np.isfinite(table).all():
        raise PrepareError("contains NaN or inf")
    parts = np.rint(table[:, 6]).astype(np.int64)
    return table[:, :3], parts


def shapenet_split_ids(source: Path, synset: str = AIRPLANE_SYNSET) -> dict[str, list[str]]:
    """The model ids of ``synset`` in the official lists, ``{"train": train + val, "test":
    test}``, in the lists' order. Raises :class:`SourceNotFoundError` for a missing list."""
    ids: dict[str, list[str]] = {}
    for ours, theirs in SHAPENET_SPLITS.items():
        ids[ours] = []
        for name in theirs:
            path = source / "train_test_split" / f"shuffled_{name}_file_list.json"
            if not path.is_file():
                raise SourceNotFoundError(f"split list not found: {path}")
            for entry in json.loads(path.read_text()):
                parts = str(entry).strip("/").split("/")
                if len(parts) >= 2 and parts[-2] == synset:
                    ids[ours].append(parts[-1])
    return ids


def prepare_shapenet_airplanes(
    source: str | Path,
    out: str | Path,
    num_points: int = 2048,
    seed: int = 0,
    engine_part: int = 3,
    radius: float = 0.04,
    min_points: int = 10,
    wing_offset: float = 0.12,
    strict: bool = False,
) -> dict[str, dict[str, int]]:
    """Four- vs two-engine planes of the ShapeNetPart benchmark into
    ``<out>/shapenet_airplanes/{train,test}.h5`` (official train + val, official test).

    Each plane is typed by :func:`classify_airplane` on all its points; the kept ones get a
    uniform random subset of ``num_points`` of the file's points (with replacement when it
    has fewer), unscaled, in the benchmark's frame. Keys: ``data`` float32 (S, P, 3),
    ``label`` int64 (S,) (0 four-engine, 1 two-engine), ``name`` bytes model id, ``pid``
    uint8 (S, P) the part id as in the file, ``outer``/``inner`` uint8 (S, P) engine masks.
    Part ids: in the benchmark the airplane parts are the global ids 0 body, 1 wing, 2 tail,
    3 engine, the ``pid`` of the README (``engine_part`` picks another engine id). A file
    that cannot be read, or listed but missing, is skipped with a warning (``strict=True``
    raises :class:`PrepareError`). Returns the counts per split and type.
    """
    root = _require_dir(source)
    planes = root / AIRPLANE_SYNSET
    if not planes.is_dir() or not any(planes.glob("*.txt")):
        raise SourceNotFoundError(f"no airplane files {planes}/<model id>.txt (expected the "
                                  "unzipped shapenetcore_partanno_segmentation_benchmark_v0_normal)")
    ids = shapenet_split_ids(root)
    dest = Path(out).expanduser() / "shapenet_airplanes"
    skipped: list[tuple[str, str]] = []
    summary: dict[str, dict[str, int]] = {}
    for split, model_ids in ids.items():
        rows: dict[str, list[np.ndarray]] = {k: [] for k in ("data", "pid", "outer", "inner")}
        labels, names = [], []
        left_out = 0
        for model_id in model_ids:
            path = planes / f"{model_id}.txt"
            try:
                if not path.is_file():
                    raise PrepareError("listed in the split files but not found")
                points, parts = read_part_file(path)
            except Exception as err:  # noqa: BLE001 - any broken file is skipped
                _skip(path, str(err), strict, skipped)
                continue
            label, outer, inner = classify_airplane(points, parts, engine_part, radius,
                                                    min_points, wing_offset)
            if label is None:
                left_out += 1
                continue
            rng = np.random.default_rng(shape_seed(seed, model_id))
            pick = rng.choice(len(points), num_points, replace=len(points) < num_points)
            rows["data"].append(points[pick].astype(np.float32))
            rows["pid"].append(parts[pick].astype(np.uint8))
            rows["outer"].append(outer[pick].astype(np.uint8))
            rows["inner"].append(inner[pick].astype(np.uint8))
            labels.append(label)
            names.append(model_id)
        if not labels:
            raise PrepareError(f"no four- or two-engine plane in the {split} split of {root}")
        arrays = {k: np.stack(v) for k, v in rows.items()}
        arrays["label"] = np.asarray(labels, dtype=np.int64)
        arrays["name"] = np.asarray([n.encode() for n in names], dtype=bytes)
        _write_h5(dest / f"{split}.h5", arrays)
        summary[split] = {t: labels.count(i) for i, t in enumerate(AIRPLANE_TYPES)}
        summary[split]["left_out"] = left_out
    (dest / "shape_names.txt").write_text("\n".join(AIRPLANE_TYPES) + "\n")
    for split, c in summary.items():
        print(f"{split}: {c['four_engine'] + c['two_engine']} planes "
              f"({c['four_engine']} four_engine, {c['two_engine']} two_engine; "
              f"{c['left_out']} left out) -> {dest / f'{split}.h5'}")
    if skipped:
        print(f"skipped {len(skipped)} airplane file(s) that could not be read")
    return summary


# ------------------------------------------------------------------------------ command line

def build_parser() -> argparse.ArgumentParser:
    """The ``python -m distinct.data.prepare`` argument parser."""
    parser = argparse.ArgumentParser(prog="python -m distinct.data.prepare",
                                     description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="dataset", required=True)
    for name, help_text in (("modelnet10", "the unzipped ModelNet10 folder"),
                            ("shapenet_airplanes", "the unzipped shapenetcore_partanno_"
                                                   "segmentation_benchmark_v0_normal folder")):
        p = sub.add_parser(name)
        p.add_argument("--source", required=True, help=help_text)
        p.add_argument("--out", required=True, help=f"data dir: writes <out>/{name}/")
        p.add_argument("--num-points", type=int, default=2048)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--strict", action="store_true",
                       help="fail on a file that cannot be read instead of skipping it")
        if name == "modelnet10":
            p.add_argument("--test-meshes", type=int, default=5,
                           help="original test meshes copied per class")
            p.add_argument("--train-meshes", type=int, default=10,
                           help="original train meshes copied per class")
            p.add_argument("--max-mesh-mb", type=float, default=1.5,
                           help="only meshes smaller than this are copied")
        else:
            p.add_argument("--engine-part", type=int, default=3,
                           help="the engine's part id (benchmark: 3)")
            p.add_argument("--radius", type=float, default=0.04,
                           help="engine points closer than this are one group")
            p.add_argument("--min-points", type=int, default=10,
                           help="engine groups with fewer points are ignored")
            p.add_argument("--wing-offset", type=float, default=0.12,
                           help="wing engine: centre farther than this x wingspan from z=0")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (errors: one ``error:`` line, 1)."""
    args = build_parser().parse_args(argv)
    try:
        if args.dataset == "modelnet10":
            prepare_modelnet10(args.source, args.out, args.num_points, args.seed,
                               args.test_meshes, args.train_meshes, args.max_mesh_mb,
                               args.strict)
        else:
            prepare_shapenet_airplanes(args.source, args.out, args.num_points, args.seed,
                                       args.engine_part, args.radius, args.min_points,
                                       args.wing_offset, args.strict)
    except (PrepareError, SourceNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
