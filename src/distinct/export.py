"""Write a :class:`~distinct.detector.Prediction` to files other tools open.

``<name>.npz`` (arrays), ``<name>.txt`` (``x y z d``, the authors' layout),
``<name>_colored.ply`` (mesh with per-vertex colours, or coloured points),
``<name>.png`` (three views and a colorbar), ``<name>.html`` (interactive 3-D view, see
:mod:`distinct.viewer`) and, for many shapes, ``index.html``.
Colours: red = most distinctive on ``coolwarm`` (see :mod:`distinct.rendering`).
"""

from __future__ import annotations

import html
import os
import string
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

import numpy as np

from distinct.data.sources import display_name
from distinct.detector import Prediction
from distinct.rendering import CMAP, render_point_views, resolve_up_axis, values_to_colors
from distinct.viewer import write_shape_page

OUTPUT_KINDS = ("npz", "txt", "ply", "png", "html")
# printable ASCII a relative link may hold as is; everything else is percent-encoded
_URL_SAFE = "".join(c for c in string.digits + string.ascii_letters + string.punctuation
                    if c not in "%#?")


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

    title = f"{display_name(pred.name)}  ({pred.reduce}, {pred.samplings}x{pred.num_points} pts)"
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
                     txt_value: str = "d", up: str = "z", max_faces: int = 40000,
                     view_faces: int = 6000, view_points: int = 6000) -> dict[str, Path]:
    """Every requested output of one shape into ``out_dir``; returns kind -> path.

    ``up``: the data's up axis for the PNG and the 3-D view, ``auto`` to detect it (see
    :func:`~distinct.rendering.resolve_up_axis`); ``view_faces`` / ``view_points``: the
    display budget of the 3-D view."""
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
    if "png" in kinds or "html" in kinds:
        up = resolve_up_axis(pred.mesh if pred.is_mesh else pred.points, up, pred.name)
    if "png" in kinds:
        written["png"] = write_png(pred, stem.with_name(f"{pred.name}.png"), up=up,
                                   max_faces=max_faces)
    if "html" in kinds:
        written["html"] = write_shape_page(pred, stem.with_name(f"{pred.name}.html"), up=up,
                                           max_faces=view_faces, max_points=view_points)
    return written


def _href(file_name: str) -> str:
    """A file name in the same folder as a link: the name's exact bytes (``os.fsencode``;
    a name that is not UTF-8 carries surrogates), attribute-escaped for HTML."""
    return html.escape(quote(os.fsencode(file_name), safe=_URL_SAFE), quote=True)


def _text(value: str, quote: bool = False) -> str:
    # bytes that are not UTF-8 shown as \xXX (the page itself is UTF-8)
    return html.escape(display_name(value), quote=quote)


def write_gallery(out_dir: Path, entries: Sequence[tuple], checkpoint: str,
                  title: str = "distinct predictions", notes: Sequence[str] = ()) -> Path:
    """``index.html`` showing every ``(name, png file name[, 3-D page file name])`` with its
    name and the checkpoint used (``notes``: extra lines, e.g. the settings or skipped
    files). With 3-D pages (:mod:`distinct.viewer`), a card opens its shape in the viewer
    frame beside the cards; a None png or page is left out."""
    pages = [e[2] if len(e) > 2 else None for e in entries]
    cards = []
    for (name, png, *_), page in zip(entries, pages, strict=True):
        img = (f'<img src="{_href(png)}" alt="{_text(name, quote=True)}"'
               f' loading="lazy">' if png else f"<span>{_text(name)}</span>")
        link = (f'<a href="{_href(page)}" target="viewer">{img}</a>' if page
                else f'<a href="{_href(png)}">{img}</a>' if png else img)
        more = f' · <a href="{_href(page)}" target="_blank">page</a>' if page else ""
        more += f' · <a href="{_href(png)}">png</a>' if page and png else ""
        cards.append(f"<figure>{link}<figcaption>{_text(name)}{more}</figcaption>"
                     "</figure>")
    cards = "\n".join(cards)
    first = next((p for p in pages if p), None)
    viewer = (f'<iframe name="viewer" src="{_href(first)}" title="3-D view"></iframe>'
              if first else "")
    how = (" Click a shape to turn and zoom it in the 3-D view on the right (colour: d, raw"
           " score or curvature; the slider greys out d below it)." if first else "")
    extra = "".join(f"<p>{_text(n)}</p>" for n in notes)
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{_text(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 1em; }}
figure {{ display: inline-block; margin: 0.4em; text-align: center; }}
img {{ width: 520px; border: 1px solid #ddd; }}
figcaption {{ font-size: 0.9em; }}
body.with-viewer {{ margin-right: 52vw; }}
iframe {{ position: fixed; top: 0; right: 0; width: 50vw; height: 100vh; border: 0;
          border-left: 1px solid #ddd; }}
</style></head><body{' class="with-viewer"' if first else ""}>
<h1>{_text(title)}</h1>
<p>checkpoint: <code>{_text(checkpoint)}</code>; {len(entries)} shapes;
colour: distinctiveness, blue = 0 to red = 1 (most distinctive).{how}</p>
{extra}
{viewer}
{cards}
</body></html>
"""
    path = out_dir / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
