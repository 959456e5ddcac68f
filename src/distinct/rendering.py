"""Headless matplotlib renders of point clouds coloured by a per-point value.

One function serves both the TensorBoard images written during training and the PNGs that
prediction writes. Red = most distinctive on a perceptual blue-to-red map (``coolwarm``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from distinct.data.up_axis import UP_AXIS_TO_Z  # noqa: E402

DEFAULT_VIEWS: tuple[tuple[float, float], ...] = ((20.0, -60.0), (20.0, 60.0), (90.0, -90.0))
CMAP = "coolwarm"
# display axes for data whose up axis is not z (matplotlib's up): data.up_axis's rotation
UP_AXES = (*UP_AXIS_TO_Z, "auto")
# y_up_evidence above this: the shape looks y-up. On the 150 z-up ModelNet10 meshes of
# ../shared/data/modelnet10/meshes, 3 of 150 score above it and 84 of the same 150 turned
# y-up do; of 300 test.h5 clouds, 0 and 58% (boxes such as dressers give no cue either way).
Y_UP_EVIDENCE = 0.25

log = logging.getLogger(__name__)


def y_up_evidence(geometry, num_samples: int = 4096, seed: int = 0) -> float:
    """How much more a shape looks y-up than z-up (> 0: y-up), from two cues of objects
    that stand on the floor: (1) horizontal surfaces (seats, table tops, the base) face up
    or down, so more surface faces along the up axis; (2) the shape rests on a flat
    footprint, so its convex hull has a large facet facing straight down at the bottom.

    Each cue is compared between y and z (x is never taken for up): the difference of the
    fraction of surface area facing along each, plus the difference of the downward hull
    facet's area as a fraction of the bounding rectangle it could fill.

    Args:
        geometry: a ``trimesh.Trimesh`` or an (N, 3) point cloud (normals then estimated
            from the 16 nearest neighbours).
    """
    from scipy.spatial import ConvexHull, QhullError, cKDTree

    rng = np.random.default_rng(seed)
    if hasattr(geometry, "faces"):
        import trimesh

        if len(geometry.faces) == 0 or not geometry.area > 0:
            return 0.0
        samples, face = trimesh.sample.sample_surface(geometry, num_samples, seed=seed)
        normals = np.asarray(geometry.face_normals)[face]
        hull_points = np.asarray(geometry.vertices, dtype=np.float64)
    else:
        samples = np.asarray(geometry, dtype=np.float64)
        if len(samples) > num_samples:
            samples = samples[rng.choice(len(samples), num_samples, replace=False)]
        if len(samples) < 16:
            return 0.0
        _, idx = cKDTree(samples).query(samples, k=16)
        nbrs = samples[idx] - samples[idx].mean(axis=1, keepdims=True)
        normals = np.linalg.eigh(np.einsum("pki,pkj->pij", nbrs, nbrs))[1][:, :, 0]
        hull_points = samples
    if len(hull_points) > 50000:
        hull_points = hull_points[rng.choice(len(hull_points), 50000, replace=False)]
    facing = np.abs(normals).mean(axis=0)
    extent = np.ptp(hull_points, axis=0)
    try:
        hull = ConvexHull(hull_points)
    except (QhullError, ValueError):  # flat or degenerate: no footprint cue
        return float(facing[1] - facing[2])
    tri = hull_points[hull.simplices]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2
    footprint = []
    for axis, (a, b) in ((1, (0, 2)), (2, (0, 1))):
        down = hull.equations[:, axis] < -0.99  # outward unit normals facing -axis
        footprint.append(area[down].sum() / max(extent[a] * extent[b], 1e-12))
    return float(facing[1] - facing[2] + footprint[0] - footprint[1])


def resolve_up_axis(geometry, up: str = "z", name: str = "") -> str:
    """The up axis to draw ``geometry`` with: ``up`` as configured, or for ``up="auto"`` y
    when the shape looks y-up (:func:`y_up_evidence`), else z. With ``up="z"``, a shape
    that looks y-up is drawn as asked but logged as a warning."""
    if up not in UP_AXES:
        raise ValueError(f"up must be one of {list(UP_AXES)}, got {up!r}")
    if up not in ("z", "auto"):
        return up
    evidence = y_up_evidence(geometry)
    if up == "auto":
        return "y" if evidence > Y_UP_EVIDENCE else "z"
    if evidence > Y_UP_EVIDENCE:
        log.warning("%s looks y-up (y-up evidence %.2f > %.2f: more surface and a flat base "
                    "facing along y than z) but is drawn z-up, so its views show it on its "
                    "side; set export.up=y (or export.up=auto) if y is its up axis, and score "
                    "it with a model trained with data.up_axis=y (a z-up model takes y for a "
                    "side axis)", name or "input", evidence, Y_UP_EVIDENCE)
    return up


def values_to_colors(values: np.ndarray, cmap: str = CMAP, vmin: float = 0.0,
                     vmax: float = 1.0) -> np.ndarray:
    """(N,) values -> (N, 4) uint8 RGBA on ``cmap`` (the colours of the renders and PLYs)."""
    norm = Normalize(vmin=vmin, vmax=vmax, clip=True)
    return (plt.get_cmap(cmap)(norm(np.asarray(values, dtype=np.float64))) * 255).round() \
        .astype(np.uint8)


def refine_for_display(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray,
                       max_faces: int = 40000, max_edge: float = 0.08
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split long triangles so per-face colours show the per-vertex field smoothly.

    CAD meshes have triangles spanning a whole side; drawn flat, one colour would cover
    them. Faces with an edge longer than ``max_edge`` times the shape's radius are split at
    edge midpoints (values interpolated linearly) while the total stays under
    ``max_faces``. For display only: the exported mesh keeps its own vertices.
    """
    import trimesh

    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    values = np.asarray(values, dtype=np.float64)
    limit = max_edge * (float(np.ptp(vertices, axis=0).max()) / 2 or 1.0)
    while len(faces) < max_faces:
        tri = vertices[faces]
        longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        long_faces = np.flatnonzero(longest > limit)
        # splitting a face makes 4 of it: keep within budget, longest first
        budget = (max_faces - len(faces)) // 3
        if len(long_faces) == 0 or budget == 0:
            break
        long_faces = long_faces[np.argsort(-longest[long_faces])[:budget]]
        vertices, faces, attrs = trimesh.remesh.subdivide(
            vertices, faces, face_index=long_faces, vertex_attributes={"v": values})
        values = attrs["v"]
    return vertices, faces, values


def _view_direction(elev: float, azim: float) -> np.ndarray:
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def render_point_views(
    points: np.ndarray,
    values: np.ndarray,
    views: Sequence[tuple[float, float]] = DEFAULT_VIEWS,
    title: str | None = None,
    point_size: float = 3.0,
    vmin: float = 0.0,
    vmax: float = 1.0,
    cmap: str = CMAP,
    faces: np.ndarray | None = None,
    up: str = "z",
    max_faces: int = 40000,
) -> Figure:
    """Draw (N, 3) points coloured by (N,) values from several (elevation, azimuth) views,
    with a colorbar (red = high on ``coolwarm``).

    Without ``faces``, a scatter drawn back to front in value order so the high values stay
    visible. With (F, 3) ``faces``, ``points`` are mesh vertices and the triangles are drawn
    coloured by the mean of their vertex values, lightly shaded toward each view (long
    triangles split for display, see :func:`refine_for_display`). ``up`` names the data's
    up axis (``z``, ``y`` or ``x``). Any coordinates: the view frames the bounding box.
    """
    points, values = np.asarray(points, dtype=np.float64), np.asarray(values)
    if points.ndim != 2 or points.shape[1] != 3 or values.shape != (len(points),):
        raise ValueError(f"need (N, 3) points and (N,) values, got {points.shape}, {values.shape}")
    if up not in UP_AXIS_TO_Z:
        raise ValueError(f"up must be one of {list(UP_AXIS_TO_Z)}, got {up!r}")
    points = points @ UP_AXIS_TO_Z[up].T
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, lim = (lo + hi) / 2, float((hi - lo).max()) / 2 or 1.0
    points = points - centre
    if faces is not None:
        points, faces, values = refine_for_display(points, faces, values, max_faces=max_faces)
        tri = points[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        base = values_to_colors(values[faces].mean(axis=1), cmap, vmin, vmax) / 255.0
    else:
        order = np.argsort(values, kind="stable")
        p, v = points[order], values[order]
    mappable = plt.cm.ScalarMappable(norm=Normalize(vmin=vmin, vmax=vmax), cmap=cmap)
    fig = plt.figure(figsize=(3.2 * len(views) + 0.8, 3.4))
    fig.subplots_adjust(left=0.0, right=0.93, bottom=0.05, top=0.9, wspace=0.0)
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        if faces is None:
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=v, cmap=cmap, vmin=vmin, vmax=vmax,
                       s=point_size, linewidths=0, depthshade=False)
        else:
            light = 0.6 + 0.4 * np.abs(normals @ _view_direction(elev, azim))
            colors = base.copy()
            colors[:, :3] *= light[:, None]
            ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, linewidths=0))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1), zoom=1.2)  # the default leaves wide empty margins
        ax.set_axis_off()
    fig.colorbar(mappable, ax=fig.axes, fraction=0.02, pad=0.02)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def crop_white(img: np.ndarray, pad: int = 4) -> np.ndarray:
    """Cut the white margin around an (H, W, 3) uint8 image, keeping ``pad`` pixels."""
    cols = np.flatnonzero((img < 250).any(axis=2).any(axis=0))
    rows = np.flatnonzero((img < 250).any(axis=2).any(axis=1))
    if not len(cols):
        return img
    return img[max(rows[0] - pad, 0):rows[-1] + pad, max(cols[0] - pad, 0):cols[-1] + pad]


def figure_to_array(fig: Figure) -> np.ndarray:
    """Rasterise a figure to an (H, W, 3) uint8 array and close it."""
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def render_embedding(
    bank: np.ndarray, clusters: np.ndarray, labels: np.ndarray | None = None
) -> Figure:
    """2-D PCA of the memory bank coloured by cluster (marker = class label when known)."""
    from sklearn.decomposition import PCA

    xy = PCA(n_components=2).fit_transform(bank) if len(bank) > 2 else np.zeros((len(bank), 2))
    fig, ax = plt.subplots(figsize=(4, 4))
    markers = "o^sDvP*Xh<>"
    groups = np.zeros(len(bank), dtype=int) if labels is None else np.asarray(labels)
    for lab in np.unique(groups):
        sel = groups == lab
        ax.scatter(xy[sel, 0], xy[sel, 1], c=clusters[sel], cmap="tab10", s=12,
                   vmin=0, vmax=max(9, int(clusters.max())), marker=markers[int(lab) % 11])
    ax.set_title("memory bank (PCA), colour = cluster, marker = label")
    ax.set_xticks([])
    ax.set_yticks([])
    return fig
