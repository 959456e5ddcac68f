"""Shape collections: pre-sampled point pools per shape from HDF5, mesh folders or synthetics.

Every loader returns a :class:`ShapeCollection`; the training pipeline only ever sees that.
Points are pre-sampled once per shape (a pool larger than a training cloud) so anchor and
positive can be independent random subsets of the same shape, as in the authors' code.
"""

from __future__ import annotations

import hashlib
import logging
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from distinct.data.synthetic import make_synthetic_set
from distinct.data.unit_sphere import (  # noqa: F401 - unit_sphere_transform: re-exported
    normalize_unit_sphere,
    unit_sphere_transform,
)
from distinct.data.up_axis import check_up_axis, to_z_up

log = logging.getLogger(__name__)

MESH_EXTENSIONS = (".off", ".obj", ".ply", ".stl", ".glb", ".gltf")


class ShapeLoadError(ValueError):
    """An input file exists but cannot be used as a shape (corrupt, empty, not a mesh, NaN...).

    The only error type the loaders raise for bad file *contents*; a missing path or an empty
    folder is a :class:`FileNotFoundError`.
    """


@dataclass
class ShapeCollection:
    """Pre-sampled points of a set of shapes.

    Attributes:
        points: (S, P, 3) float32, each shape normalised into the unit sphere.
        names: S unique shape names.
        labels: (S,) int64 class index, -1 where unknown; ``None`` when the source has none.
        class_names: names for the label indices.
        gt_mask: (S, P) bool ground-truth distinctive points (synthetic data only).
        sources: the file each shape came from, when it came from a file.
        skipped: ``(path, reason)`` for every input that could not be used.
    """

    points: np.ndarray
    names: list[str]
    labels: np.ndarray | None = None
    class_names: list[str] = field(default_factory=list)
    gt_mask: np.ndarray | None = None
    sources: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.points.ndim != 3 or self.points.shape[-1] != 3:
            raise ValueError(f"points must be (S, P, 3), got {self.points.shape}")
        if len(self.names) != len(self.points):
            raise ValueError("one name per shape is required")

    def __len__(self) -> int:
        return len(self.points)

    @property
    def pool_size(self) -> int:
        return int(self.points.shape[1])

    @property
    def has_labels(self) -> bool:
        return self.labels is not None and bool((self.labels >= 0).all())


def display_name(text: str | Path) -> str:
    """``text`` (a path or a name made of one) as printable UTF-8: the bytes of a file name
    that are not UTF-8 appear as ``\\xff`` escapes (Python keeps them as surrogates, which
    UTF-8 files, HTML, matplotlib and TensorBoard reject). For display only: the file itself
    is ``os.fsencode(path)``, so keep the path for opening it."""
    text = str(text)
    try:
        return os.fsencode(text).decode("utf-8", "backslashreplace")
    except UnicodeError:  # a surrogate that no file name byte maps to
        return text.encode("utf-8", "backslashreplace").decode("utf-8")


def load_with_trimesh(path: str | Path, **kwargs):
    """``trimesh.load`` of a file whose name may hold bytes that are not UTF-8: trimesh
    encodes a path string as UTF-8 and fails there, so such a file is opened here and passed
    as a stream (with a resolver for its folder: an OBJ's material, a glTF's buffers)."""
    import trimesh

    path = Path(path)
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        with open(path, "rb") as f:
            return trimesh.load(f, file_type=path.suffix.lower().lstrip("."),
                                resolver=trimesh.resolvers.FilePathResolver(path.parent),
                                **kwargs)
    return trimesh.load(path, **kwargs)


def resolve_path(path: str | Path) -> Path:
    """A user path, relative to where the command was launched (also inside Hydra)."""
    try:  # inside a Hydra app relative paths are relative to where the user launched it
        from hydra.utils import to_absolute_path

        return Path(to_absolute_path(str(path)))
    except (ImportError, ValueError):
        return Path(path).expanduser().resolve()


def load_h5(
    path: str | Path,
    max_shapes: int | None = None,
    class_names_file: str | Path | None = None,
    up_axis: str = "z",
    unit_sphere: bool = True,
) -> ShapeCollection:
    """Load a PointNet-style HDF5 file: ``data`` (S, P, 3), optional ``label``, ``name``.

    ``class_names_file`` (one name per line) defaults to ``shape_names.txt`` beside the file.
    ``max_shapes`` keeps an evenly spaced subset (files are often sorted by class, so the
    first N shapes would be one or two classes only). ``up_axis``: the files' up axis; the
    points are rotated into the z-up frame (:func:`~distinct.data.up_axis.to_z_up`). With
    ``unit_sphere`` (training sets) every cloud is put into the unit sphere (:func:`~distinct.data.unit_sphere.normalize_unit_sphere`:
    ModelNet's files already are), as mesh folders are and as ``predict.py`` puts its inputs,
    so a model scores a file of any scale as it was trained.
    """
    check_up_axis(up_axis)
    path = resolve_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"data.path: HDF5 file not found: {path}")
    try:
        points, labels, names = _read_h5(path, max_shapes)
    except ShapeLoadError:
        raise
    except Exception as err:  # noqa: BLE001 - h5py raises OSError/KeyError/TypeError/... on junk
        raise ShapeLoadError(f"{path}: not a readable point-cloud HDF5 file "
                             f"({type(err).__name__}: {err})") from err
    names_file = resolve_path(class_names_file) if class_names_file else path.parent / "shape_names.txt"
    class_names = names_file.read_text().split() if names_file.is_file() else []
    points = to_z_up(points, up_axis)
    return ShapeCollection(points=normalize_unit_sphere(points) if unit_sphere else points,
                           names=names, labels=labels,
                           class_names=class_names, sources=[str(path)] * len(points))


def _read_h5(path: Path, max_shapes: int | None
              ) -> tuple[np.ndarray, np.ndarray | None, list[str]]:
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise ShapeLoadError(f"{path} has no 'data' dataset (keys: {sorted(f.keys())})")
        total = len(f["data"])
        # an evenly spaced subset: files are often sorted by class
        sl = slice(None) if max_shapes is None or int(max_shapes) >= total else \
            np.unique(np.linspace(0, total - 1, int(max_shapes)).round().astype(np.int64))
        points = np.asarray(f["data"][sl], dtype=np.float32)
        if points.ndim != 3 or points.shape[-1] != 3 or len(points) == 0:
            raise ShapeLoadError(f"{path}: 'data' must be a non-empty (S, P, 3) array, "
                                 f"got {points.shape}")
        labels = None
        if "label" in f:
            labels = np.asarray(f["label"][sl]).reshape(-1).astype(np.int64)
            if len(labels) != len(points):
                raise ShapeLoadError(f"{path}: {len(labels)} labels for {len(points)} shapes")
        if "name" in f:
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["name"][sl]]
            if len(names) != len(points):
                raise ShapeLoadError(f"{path}: {len(names)} names for {len(points)} shapes")
        else:
            names = [f"{path.stem}_{i:05d}" for i in range(len(points))]
    if not np.isfinite(points).all():
        raise ShapeLoadError(f"{path}: 'data' contains NaN or inf")
    return points, labels, names


def load_triangle_mesh(path: str | Path):
    """Read a mesh file as one ``trimesh.Trimesh`` (scenes are merged), unprocessed.

    Raises :class:`ShapeLoadError` for a file without faces, with face indices out of range,
    NaN/inf vertices, or zero/non-finite area.
    """
    import trimesh

    trimesh_log = logging.getLogger("trimesh")
    level = trimesh_log.level
    trimesh_log.setLevel(logging.CRITICAL)  # a broken file gets our one skip warning instead
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = load_with_trimesh(path, force="mesh", process=False)
    finally:
        trimesh_log.setLevel(level)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ShapeLoadError("not a triangle mesh (no faces)")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(mesh.vertices):
        raise ShapeLoadError("face indices out of range of the vertices")
    if not np.isfinite(mesh.vertices).all():
        raise ShapeLoadError("vertices contain NaN or inf")
    with np.errstate(all="ignore"):  # huge coordinates overflow to inf: caught just below
        area = float(mesh.area)
    if not (np.isfinite(area) and area > 0):
        raise ShapeLoadError(f"surface area is {area} (must be finite and > 0)")
    return mesh


def sample_mesh_surface(mesh, num_points: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``num_points`` points uniformly by area on ``mesh`` (its own coordinates, float64)
    and the index of the face each lies on."""
    import trimesh

    pts, face_index = trimesh.sample.sample_surface(mesh, num_points, seed=seed)
    return np.asarray(pts, dtype=np.float64), np.asarray(face_index)


def _sample_mesh_file(path: Path, pool_size: int, seed: int) -> np.ndarray:
    pts, _ = sample_mesh_surface(load_triangle_mesh(path), pool_size, seed)
    pts = normalize_unit_sphere(pts).astype(np.float32)
    if not np.isfinite(pts).all():
        raise ShapeLoadError("sampled points are not finite (coordinates too large)")
    return pts


def _read_cached(path: Path, pool_size: int) -> np.ndarray | None:
    """A cached sample, or ``None`` when it is missing or damaged (then we resample).

    ``allow_pickle=False``: a cache file can never execute code when loaded.
    """
    if not path.is_file():
        return None
    try:
        pts = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if pts.shape != (pool_size, 3) or pts.dtype != np.float32 or not np.isfinite(pts).all():
        return None
    return pts


def load_mesh_folder(
    root: str | Path,
    pool_size: int = 2048,
    split: str | None = None,
    cache_dir: str | Path | None = "~/.cache/distinct/meshes",
    strict: bool = False,
    max_shapes: int | None = None,
    seed: int = 0,
    up_axis: str = "z",
) -> ShapeCollection:
    """Sample every mesh under ``root`` (any depth) uniformly by area.

    The class of a file is the first folder below ``root`` (``root/<class>/.../x.off``), so
    both ``root/chair/x.off`` and ModelNet's ``root/chair/train/x.off`` work; files directly in
    ``root`` have no class. ``split`` keeps only files with a folder of that name on their
    path (e.g. ``train``). Samples are cached in ``cache_dir`` keyed by the file's content,
    pool size and seed, so a second run does not resample. Unreadable, empty, zero-area or
    NaN meshes are skipped with a warning and listed in ``collection.skipped``
    (``strict=True`` raises instead). File names need not be UTF-8: ``sources`` and
    ``skipped`` hold the exact paths, ``names`` and ``class_names`` printable forms
    (:func:`display_name`). ``up_axis``: the files' up axis; the samples are rotated into
    the z-up frame (:func:`~distinct.data.up_axis.to_z_up`; the cache holds them unrotated).
    """
    check_up_axis(up_axis)
    root = resolve_path(root)
    if not root.exists():
        raise FileNotFoundError(f"data.root: folder not found: {root}")
    files = sorted(
        p for p in root.rglob("*")
        if p.is_file() and p.suffix.lower() in MESH_EXTENSIONS
        and (split is None or split in p.relative_to(root).parts[:-1])
    )
    if max_shapes is not None:
        files = files[: int(max_shapes)]
    if not files:
        raise FileNotFoundError(
            f"data.root: no mesh files ({', '.join(MESH_EXTENSIONS)}) found under {root}"
            + (f" in a '{split}' folder" if split else "")
        )
    cache = Path(cache_dir).expanduser() if cache_dir else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    clouds, names, classes, sources, skipped = [], [], [], [], []
    for path in files:
        try:
            data = path.read_bytes()
            if not data.strip():
                raise ShapeLoadError("empty file")
            key = hashlib.sha1(data + f"|{pool_size}|{seed}".encode()).hexdigest()
            cached = cache / f"{key}.npy" if cache is not None else None
            pts = _read_cached(cached, pool_size) if cached is not None else None
            if pts is None:
                pts = _sample_mesh_file(path, pool_size, seed)
                if cached is not None:  # temp file + rename: a killed run leaves no half file
                    tmp = cached.with_name(f"{key}.{os.getpid()}.tmp.npy")
                    np.save(tmp, pts)
                    tmp.replace(cached)
        except Exception as err:  # noqa: BLE001 - any broken file is skipped, not fatal
            reason = str(err) if isinstance(err, ShapeLoadError) else f"{type(err).__name__}: {err}"
            if strict:
                raise ShapeLoadError(f"cannot use mesh {display_name(path)}: {reason} "
                                     "(data.strict=false skips such files)") from err
            warnings.warn(f"skipping mesh {display_name(path)}: {display_name(reason)}",
                          stacklevel=2)
            skipped.append((str(path), reason))
            continue
        # names and classes are labels (TensorBoard, renders, .npz): printable; sources keep
        # the exact file name (os.fsencode(source) is the file's bytes)
        rel = [display_name(part) for part in path.relative_to(root).parts]
        clouds.append(pts)
        names.append(str(Path(*rel).with_suffix("")).replace("/", "__"))
        classes.append(rel[0] if len(rel) > 1 else None)
        sources.append(str(path))
    if not clouds:
        raise ShapeLoadError(f"data.root: none of the {len(files)} mesh files under "
                             f"{display_name(root)} is usable (first problem: "
                             f"{display_name(skipped[0][0])}: {display_name(skipped[0][1])})")
    if skipped:
        log.warning("skipped %d of %d mesh files under %s", len(skipped), len(files),
                    display_name(root))
    class_names = sorted({c for c in classes if c is not None})
    labels = None
    if class_names:
        labels = np.array([class_names.index(c) if c else -1 for c in classes], dtype=np.int64)
    return ShapeCollection(points=to_z_up(np.stack(clouds), up_axis), names=names,
                           labels=labels, class_names=class_names, sources=sources,
                           skipped=skipped)


def load_synthetic(
    family: str = "airplanes",
    num_shapes: int = 64,
    pool_size: int = 2048,
    seed: int = 0,
    proportions: list[float] | None = None,
    frame: str | None = None,
) -> ShapeCollection:
    """Embedded procedural part-labelled shapes (see :mod:`distinct.data.synthetic`).

    ``frame`` picks the normalisation (``shared`` | ``unit_sphere``; ``None``: the family's).
    """
    s = make_synthetic_set(family, num_shapes, num_points=pool_size, seed=seed,
                           proportions=proportions, frame=frame)
    return ShapeCollection(points=s.points.astype(np.float32), names=list(s.names),
                           labels=np.asarray(s.labels, dtype=np.int64),
                           class_names=list(s.class_names), gt_mask=np.asarray(s.gt_mask))


def maybe_load_h5(path: str | Path | None, max_shapes: int | None = None,
                  up_axis: str = "z") -> ShapeCollection | None:
    """:func:`load_h5`, or ``None`` when no path is given (an optional held-out set)."""
    return None if path in (None, "") else load_h5(path, max_shapes=max_shapes,
                                                    up_axis=up_axis)


def maybe_load_mesh_folder(root: str | Path | None, **kwargs) -> ShapeCollection | None:
    """:func:`load_mesh_folder`, or ``None`` when no root is given (an optional held-out set)."""
    return None if root in (None, "") else load_mesh_folder(root, **kwargs)
