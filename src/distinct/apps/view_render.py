"""The image a scored camera sees: its visible samples projected and coloured by d."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from distinct.apps.cameras import project
from distinct.apps.view_scores import ViewScore
from distinct.rendering import CMAP


def render_view(points: np.ndarray, d: np.ndarray, view: ViewScore, title: str, path: Path
                ) -> Path:
    """What the camera sees: its visible samples projected, coloured by d, far to near."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vis = view.visible
    xy, depth = project(view.camera, points[vis])
    order = np.argsort(-depth)
    size = 6.0 * (depth.min() / depth[order]) ** 2 if len(depth) else 1.0
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    sc = ax.scatter(xy[order, 0], xy[order, 1], c=d[vis][order], cmap=CMAP, vmin=0, vmax=1,
                    s=size, linewidths=0)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    elev, azim = view.camera.elevation_azimuth
    ax.set_title(f"{title}\nelevation {elev:.0f}°, azimuth {azim:.0f}°, "
                 f"{view.num_visible} visible points", fontsize=9)
    fig.colorbar(sc, ax=ax, fraction=0.04, pad=0.02, label="d")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
