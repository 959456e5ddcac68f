"""Headless matplotlib renders of point clouds coloured by a per-point value.

One function serves both the TensorBoard images written during training and the PNGs that
prediction writes. Red = most distinctive on a perceptual blue-to-red map (``coolwarm``).
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

DEFAULT_VIEWS: tuple[tuple[float, float], ...] = ((20.0, -60.0), (20.0, 60.0), (90.0, -90.0))
CMAP = "coolwarm"


def render_point_views(
    points: np.ndarray,
    values: np.ndarray,
    views: Sequence[tuple[float, float]] = DEFAULT_VIEWS,
    title: str | None = None,
    point_size: float = 3.0,
    vmin: float = 0.0,
    vmax: float = 1.0,
    cmap: str = CMAP,
) -> Figure:
    """Scatter (N, 3) points coloured by (N,) values from several (elevation, azimuth) views.

    Points are drawn back to front in value order so the high values stay visible.
    """
    points, values = np.asarray(points), np.asarray(values)
    if points.ndim != 2 or points.shape[1] != 3 or values.shape != (len(points),):
        raise ValueError(f"need (N, 3) points and (N,) values, got {points.shape}, {values.shape}")
    order = np.argsort(values, kind="stable")
    p, v = points[order], values[order]
    lim = float(np.abs(points).max()) or 1.0
    fig = plt.figure(figsize=(3.2 * len(views) + 0.8, 3.4))
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=v, cmap=cmap, vmin=vmin, vmax=vmax,
                        s=point_size, linewidths=0, depthshade=False)
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
    fig.colorbar(sc, ax=fig.axes, fraction=0.02, pad=0.02)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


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
