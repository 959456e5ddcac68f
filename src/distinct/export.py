"""Write a :class:`~distinct.detector.Prediction` to files other tools open.

``<name>.npz`` (arrays), ``<name>.txt`` (``x y z d``, the authors' layout),
``<name>_colored.ply`` (mesh with per-vertex colours, or coloured points),
``<name>.png`` (three views and a colorbar) and, for many shapes, ``index.html``.
Colours: red = most distinctive on ``coolwarm`` (see :mod:`distinct.rendering`).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from distinct.detector import Prediction
from distinct.rendering import CMAP, render_point_views, values_to_colors

OUTPUT_KINDS = ("npz", "txt", "ply", "png")


def write_npz(pred: Prediction, path: Path) -> Path:
    """points (P, 3), d, raw (P,), g (M,), vertex_d (V,; empty for a point cloud), and for a
    mesh vertex_raw, vertices and faces."""
    empty = np.zeros(0, np.float32)
    arrays = dict(points=pred.points.astype(np.float32), d=pred.d, raw=pred.raw, g=pred.g,
                  vertex_d=empty if pred.vertex_d is None else pred.vertex_d)
    if pred.is_mesh:
        arrays.update(vertex_raw=pred.vertex_raw,
                      vertices=np.asarray(pred.mesh.vertices, dtype=np.float32),
                      faces=np.asarray(pred.mesh.faces, dtype=np.int64))
    np.savez_compressed(path, **arrays)
    return path


def write_txt(pred: Prediction, path: Path, value: str = "d") -> Path:
    """One line per scored point, ``x y z d`` (``value="raw"``: the unnormalised score, as
    the authors' files)."""
    if value not in ("d", "raw"):
        raise ValueError(f"txt value must be 'd' or 'raw', got {value!r}")
    table = np.column_stack([pred.points, getattr(pred, value)])
    np.savetxt(path, table, fmt="%.6f")
    return path


def write_colored_ply(pred: Prediction, path: Path, cmap: str = CMAP) -> Path:
    """The mesh with one colour per vertex (from ``vertex_d``), or the scored points coloured
    by ``d``; binary PLY, vertex order kept."""
    import trimesh

    if pred.is_mesh:
        geometry = trimesh.Trimesh(vertices=np.asarray(pred.mesh.vertices),
                                   faces=np.asarray(pred.mesh.faces), process=False,
                                   vertex_colors=values_to_colors(pred.vertex_d, cmap))
    else:
        geometry = trimesh.PointCloud(pred.points, colors=values_to_colors(pred.d, cmap))
    path.write_bytes(geometry.export(file_type="ply"))
    return path


def write_png(pred: Prediction, path: Path, up: str = "z", dpi: int = 100,
              max_faces: int = 40000, point_size: float = 3.0) -> Path:
    """Three views side by side with a colorbar: a mesh as triangles coloured by
    ``vertex_d``, a point cloud as points coloured by ``d``."""
    import matplotlib.pyplot as plt

    title = f"{pred.name}  ({pred.reduce}, {pred.samplings}x{pred.num_points} pts)"
    if pred.is_mesh:
        fig = render_point_views(np.asarray(pred.mesh.vertices), pred.vertex_d, title=title,
                                 faces=np.asarray(pred.mesh.faces), up=up, max_faces=max_faces)
    else:
        fig = render_point_views(pred.points, pred.d, title=title, up=up,
                                 point_size=point_size)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def write_prediction(pred: Prediction, out_dir: Path, kinds: Sequence[str] = OUTPUT_KINDS,
                     txt_value: str = "d", up: str = "z", max_faces: int = 40000
                     ) -> dict[str, Path]:
    """Every requested output of one shape into ``out_dir``; returns kind -> path."""
    unknown = set(kinds) - set(OUTPUT_KINDS)
    if unknown:
        raise ValueError(f"unknown output kinds {sorted(unknown)}; choose from {OUTPUT_KINDS}")
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / pred.name
    written = {}
    if "npz" in kinds:
        written["npz"] = write_npz(pred, stem.with_name(f"{pred.name}.npz"))
    if "txt" in kinds:
        written["txt"] = write_txt(pred, stem.with_name(f"{pred.name}.txt"), txt_value)
    if "ply" in kinds:
        written["ply"] = write_colored_ply(pred, stem.with_name(f"{pred.name}_colored.ply"))
    if "png" in kinds:
        written["png"] = write_png(pred, stem.with_name(f"{pred.name}.png"), up=up,
                                   max_faces=max_faces)
    return written


def write_gallery(out_dir: Path, entries: Sequence[tuple[str, str]], checkpoint: str,
                  title: str = "distinct predictions", notes: Sequence[str] = ()) -> Path:
    """``index.html`` showing every ``(name, png file name)`` with its name and the
    checkpoint used (``notes``: extra lines, e.g. the settings or skipped files)."""
    cards = "\n".join(
        f'<figure><a href="{html.escape(png, quote=True)}"><img src="{html.escape(png, quote=True)}"'
        f' alt="{html.escape(name, quote=True)}" loading="lazy"></a>'
        f"<figcaption>{html.escape(name)}</figcaption></figure>"
        for name, png in entries)
    extra = "".join(f"<p>{html.escape(n)}</p>" for n in notes)
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 1em; }}
figure {{ display: inline-block; margin: 0.4em; text-align: center; }}
img {{ width: 520px; border: 1px solid #ddd; }}
figcaption {{ font-size: 0.9em; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>checkpoint: <code>{html.escape(checkpoint)}</code>; {len(entries)} shapes;
colour: distinctiveness, blue = 0 to red = 1 (most distinctive).</p>
{extra}
{cards}
</body></html>
"""
    path = out_dir / "index.html"
    path.write_text(page)
    return path
