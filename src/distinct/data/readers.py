"""Read the shapes a user wants scored: meshes, point-cloud files, HDF5 sets, folders of them.

    shapes = read_shapes("chair.off")          # [InputShape(name="chair", mesh=...)]
    files = find_inputs("my_folder")           # every supported file below, sorted

Every failure to read a file raises :class:`InputError` with the file's path in the message;
nothing else escapes (any parser error of a damaged file is converted).
Coordinates stay the input's own: the network-side normalisation happens at prediction.
"""

from __future__ import annotations

import io
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from distinct.data.sources import (
    MESH_EXTENSIONS,
    display_name,
    load_h5,
    load_triangle_mesh,
    load_with_trimesh,
)

TEXT_EXTENSIONS = (".xyz", ".txt", ".pts")
ARRAY_EXTENSIONS = (".npy", ".npz")
H5_EXTENSIONS = (".h5", ".hdf5")
SUPPORTED_EXTENSIONS = (*MESH_EXTENSIONS, *TEXT_EXTENSIONS, *ARRAY_EXTENSIONS, *H5_EXTENSIONS)
# arrays an .npz may hold points under, in order of preference (``points``: our own output)
NPZ_POINT_KEYS = ("points", "data", "xyz", "pos", "pc")


class InputError(ValueError):
    """A prediction input that is missing, of an unsupported type, or not a usable shape."""


@dataclass
class InputShape:
    """One shape to score, in its file's coordinates.

    Attributes:
        name: a file-system-safe name for the outputs.
        points: (N, 3) float64 point cloud, or ``None`` for a mesh.
        mesh: a ``trimesh.Trimesh`` with faces, or ``None`` for a point cloud.
        source: the file it came from ("" when given as an array).
    """

    name: str
    points: np.ndarray | None = None
    mesh: object | None = None
    source: str = ""

    @property
    def is_mesh(self) -> bool:
        return self.mesh is not None


# fewer distinct points than this span no volume: no regions to tell apart
MIN_DISTINCT_POINTS = 4


def check_points(points: object, where: str) -> np.ndarray:
    """A finite, non-empty (N, >=3) array -> (N, 3) float64 (extra columns, e.g. the authors'
    ``d``, are dropped); anything else raises :class:`InputError` naming ``where``.

    A ``(3, N)`` array with ``N > 3`` is coordinates stored as rows (channels first, as
    PyTorch keeps clouds): it is transposed, with a warning, rather than read as 3 points.
    Fewer than :data:`MIN_DISTINCT_POINTS` distinct points (2 points, 500 copies of one)
    warn: they have no regions to tell apart, so their d carries no information.
    """
    try:
        arr = np.array(points, dtype=np.float64)  # a copy: never a view of a mapped file
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: points are not numeric ({err})") from err
    if arr.ndim == 2 and arr.shape[0] == 3 and arr.shape[1] > 3:
        warnings.warn(f"{display_name(where)}: a (3, {arr.shape[1]}) array is read as "
                      f"{arr.shape[1]} points stored as columns (x, y, z rows); save clouds "
                      "as (N, 3)", stacklevel=2)
        arr = np.ascontiguousarray(arr.T)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise InputError(f"{where}: need an (N, 3) point array (x y z [more columns]), "
                         f"got shape {arr.shape}")
    if len(arr) == 0:
        raise InputError(f"{where}: no points")
    arr = arr[:, :3]
    if not np.isfinite(arr).all():
        raise InputError(f"{where}: points contain NaN or inf")
    distinct = count_distinct(arr, MIN_DISTINCT_POINTS)
    if distinct < MIN_DISTINCT_POINTS:
        warnings.warn(f"{display_name(where)}: only {distinct} distinct point(s) of "
                      f"{len(arr)}: too few for a shape, its d (0 or 1 per point) means nothing",
                      stacklevel=2)
    return np.ascontiguousarray(arr)


def count_distinct(points: np.ndarray, limit: int) -> int:
    """The number of distinct rows of ``points``, counted up to ``limit`` (O(N * limit),
    where sorting all rows would cost O(N log N) on a million-point scan)."""
    remaining = points
    found = 0
    while len(remaining) and found < limit:
        remaining = remaining[(remaining != remaining[0]).any(axis=1)]
        found += 1
    return found


def find_inputs(folder: str | Path) -> list[Path]:
    """Every file with a supported extension under ``folder`` (any depth), sorted."""
    folder = Path(folder)
    return sorted(p for p in folder.rglob("*")
                  if p.is_file() and p.suffix.lower() in SUPPORTED_EXTENSIONS)


def read_shapes(path: str | Path, name: str | None = None) -> list[InputShape]:
    """The shapes in one file (several for an HDF5 set or a stacked array, else one).

    ``name`` replaces the file stem as the shape name (an HDF5 set's shapes get
    ``<name>__<shape>``).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"input not found: {path}")
    if path.is_dir():
        raise InputError(f"{path} is a folder: use find_inputs() or pass the folder to "
                         "predict.py, which reads every file in it")
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise InputError(f"{path}: unsupported file type {ext or '(no extension)'!r}; "
                         f"supported: {' '.join(SUPPORTED_EXTENSIONS)}")
    name = name or path.stem
    try:
        if ext in H5_EXTENSIONS:
            return _read_h5(path, name)
        if ext in TEXT_EXTENSIONS:
            clouds = [_read_text(path)]
        elif ext == ".npy":
            # memory-mapped: a header claiming more data than the file holds fails at once
            clouds = _split_stack(np.load(path, allow_pickle=False, mmap_mode="r"), path)
        elif ext == ".npz":
            clouds = _read_npz(path)
        else:
            return [_read_mesh_or_ply_cloud(path, name)]
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - any parser failure of a damaged file is "unreadable"
        raise InputError(f"{path}: cannot read ({type(err).__name__}: {err})") from err
    if len(clouds) == 1:
        return [InputShape(name=name, points=check_points(clouds[0], str(path)),
                           source=str(path))]
    return [InputShape(name=f"{name}__{i:04d}", points=check_points(c, f"{path}[{i}]"),
                       source=str(path)) for i, c in enumerate(clouds)]


def _read_text(path: Path) -> np.ndarray:
    """Whitespace or comma separated rows ``x y z [d ...]``; ``#`` comments and one header
    row are allowed (the authors' files are ``x y z d``)."""
    text = path.read_bytes().decode("utf-8").replace(",", " ")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if lines and not _is_numeric_row(lines[0]):
        lines = lines[1:]  # a header such as "x y z d"
    if not lines:
        raise InputError(f"{path}: no points (empty text file)")
    widths = {len(ln.split()) for ln in lines}
    if len(widths) != 1:
        raise InputError(f"{path}: rows have different numbers of columns ({sorted(widths)})")
    try:
        return np.loadtxt(io.StringIO("\n".join(lines)), dtype=np.float64, ndmin=2)
    except ValueError as err:
        raise InputError(f"{path}: not a table of numbers ({err})") from err


def _is_numeric_row(line: str) -> bool:
    try:
        [float(tok) for tok in line.split()]
    except ValueError:
        return False
    return True


def _split_stack(arr: object, path: Path) -> list[np.ndarray]:
    """(N, >=3) -> one cloud; (S, N, 3) -> S clouds."""
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "iuf":
        raise InputError(f"{path}: expected a numeric array, got {type(arr).__name__} "
                         f"{getattr(arr, 'dtype', '')}")
    if arr.ndim == 3:
        if len(arr) == 0:
            raise InputError(f"{path}: no shapes in the (S, N, 3) array")
        return list(arr)
    return [arr]


def _read_npz(path: Path) -> list[np.ndarray]:
    try:
        archive = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, EOFError) as err:
        raise InputError(f"{path}: not a readable .npz archive ({err})") from err
    if not isinstance(archive, np.lib.npyio.NpzFile):
        # np.load sniffs the content: a .npy saved under a .npz name is a plain array
        return _split_stack(np.asarray(archive), path)
    with archive:
        keys = list(archive.files)
        key = next((k for k in NPZ_POINT_KEYS if k in keys), keys[0] if len(keys) == 1 else None)
        if key is None:
            raise InputError(f"{path}: no point array; expected one of {list(NPZ_POINT_KEYS)} "
                             f"(keys: {keys})")
        return _split_stack(archive[key], path)


def _read_h5(path: Path, name: str) -> list[InputShape]:
    try:
        collection = load_h5(path, unit_sphere=False)  # inputs as they are: predict normalises
    except Exception as err:  # noqa: BLE001 - h5py raises many types for a damaged file
        raise InputError(f"{path}: cannot read as a PointNet-style HDF5 set "
                         f"({type(err).__name__}: {err})") from err
    return [InputShape(name=f"{name}__{shape}", points=check_points(pts, f"{path}[{shape}]"),
                       source=str(path))
            for shape, pts in zip(collection.names, collection.points, strict=True)]


def _read_mesh_or_ply_cloud(path: Path, name: str) -> InputShape:
    """A mesh file; a PLY without faces is read as a point cloud."""
    if path.suffix.lower() == ".ply":
        import trimesh

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = load_with_trimesh(path, process=False)
        if isinstance(loaded, trimesh.PointCloud):
            return InputShape(name=name, points=check_points(loaded.vertices, str(path)),
                              source=str(path))
    try:
        mesh = load_triangle_mesh(path)
    except ValueError as err:
        raise InputError(f"{path}: empty or unusable mesh ({err})") from err
    return InputShape(name=name, mesh=mesh, source=str(path))
