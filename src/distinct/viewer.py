"""Interactive 3-D pages of a prediction (plotly, offline) and TensorBoard point clouds.

``<name>.html`` shows one shape to rotate and zoom, coloured by d, the raw score or the
PCA surface variation ("curvature"), with a d threshold that greys out the points below it.
Every page loads the one ``plotly.min.js`` written beside it (no network, no copy per page)
and carries a display copy of the shape: a mesh is decimated to ``max_faces`` triangles by
vertex clustering, a cloud subsampled to ``max_points``; each display vertex is a vertex
(point) of the input, so its values are the exported ones (``index`` into the npz arrays).

URL parameters a page honours: ``field=d|raw|curvature``, ``t=<d threshold>`` and
``eye=x,y,z`` (the camera position, in the page's display frame where z is up).
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import numpy as np
from matplotlib.colors import Normalize

from distinct.geometry import surface_variation
from distinct.projection import project_to_vertices
from distinct.rendering import CMAP, UP_AXIS_TO_Z, values_to_colors

PLOTLY_JS = "plotly.min.js"
FIELDS = ("d", "raw", "curvature")
CURVATURE_K = 16
# the default camera of the PNG's first view (elevation 20, azimuth -60), in z-up display axes
DEFAULT_EYE = np.array([0.9, -1.56, 0.66])


def write_plotlyjs(out_dir: Path) -> Path:
    """``plotly.min.js`` in ``out_dir``, written once (rewritten only when it differs in size
    from the installed plotly's, e.g. after an upgrade)."""
    from plotly.offline import get_plotlyjs

    path = Path(out_dir) / PLOTLY_JS
    script = get_plotlyjs().encode()
    if not path.is_file() or path.stat().st_size != len(script):
        path.write_bytes(script)
    return path


def decimate_mesh(vertices: np.ndarray, faces: np.ndarray, max_faces: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering down to at most ``max_faces`` triangles, for display.

    Vertices are merged per cell of a cubic grid, the finest grid within the budget (found
    by bisection). Each cell keeps the input vertex nearest the cell's mean, so values stay
    the input's exactly rather than averaged. Returns ``index`` (C,) of the kept input
    vertices and (F', 3) faces into them; a mesh within budget comes back unchanged.
    """
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    if len(faces) <= max_faces:
        return np.arange(len(vertices)), faces
    lo, span = vertices.min(axis=0), float(np.ptp(vertices, axis=0).max()) or 1.0

    def cluster(cells: int):
        keys = np.floor((vertices - lo) / span * cells).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        tri = inverse.reshape(-1)[faces]
        tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
        # one triangle per vertex triple, whatever its winding
        _, first = np.unique(np.sort(tri, axis=1), axis=0, return_index=True)
        return inverse.reshape(-1), tri[np.sort(first)]

    low, high = 1, 1024  # cells along the longest side; the face count grows with it
    best = cluster(low)
    while high - low > 1:
        mid = (low + high) // 2
        labels, tri = cluster(mid)
        if len(tri) <= max_faces:
            low, best = mid, (labels, tri)
        else:
            high = mid
    labels, tri = best
    count = np.bincount(labels)
    mean = np.stack([np.bincount(labels, vertices[:, a]) for a in range(3)], axis=1)
    dist = np.linalg.norm(vertices - (mean / count[:, None])[labels], axis=1)
    order = np.lexsort((dist, labels))
    first = order[np.r_[0, np.flatnonzero(np.diff(labels[order])) + 1]]  # nearest per cell
    used = np.unique(tri)
    remap = np.full(len(count), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return first[used], remap[tri]


def display_geometry(pred, max_faces: int = 6000, max_points: int = 6000, seed: int = 0
                     ) -> tuple[np.ndarray, np.ndarray | None, dict[str, np.ndarray]]:
    """``index`` (into the npz's ``vertices`` for a mesh, ``points`` for a cloud), display
    faces (None for a cloud) and the fields d, raw and curvature at the display points."""
    curvature = np.maximum(surface_variation(pred.points, CURVATURE_K), 0.0)  # round-off
    if pred.is_mesh:
        vertices = np.asarray(pred.mesh.vertices, dtype=np.float64)
        index, faces = decimate_mesh(vertices, np.asarray(pred.mesh.faces), max_faces)
        # curvature of the scored surface samples, carried to vertices as d is
        curv = project_to_vertices(pred.points, curvature, vertices[index])
        fields = dict(d=pred.vertex_d[index], raw=pred.vertex_raw[index], curvature=curv)
        return index, faces, fields
    n = len(pred.points)
    index = np.arange(n) if n <= max_points else np.sort(
        np.random.default_rng(seed).choice(n, max_points, replace=False))
    return index, None, dict(d=pred.d[index], raw=pred.raw[index],
                             curvature=curvature[index])


def colorscale(cmap: str = CMAP, stops: int = 11) -> list[list]:
    """``cmap`` as a plotly colorscale (the colours of the PNGs and PLYs)."""
    rgb = values_to_colors(np.linspace(0, 1, stops), cmap)[:, :3]
    return [[round(float(s), 3), f"rgb({r},{g},{b})"]
            for s, (r, g, b) in zip(np.linspace(0, 1, stops), rgb, strict=True)]


def camera(up: str = "z") -> dict:
    """The plotly camera of the PNG's first view, for data whose up axis is ``up``."""
    to_data = UP_AXIS_TO_Z[up].T  # display (z up) -> data axes
    eye, up_vec = to_data @ DEFAULT_EYE, to_data @ np.array([0.0, 0.0, 1.0])
    return dict(eye=dict(zip("xyz", eye.round(4).tolist(), strict=True)),
                up=dict(zip("xyz", up_vec.round(4).tolist(), strict=True)))


def shape_figure(pred, up: str = "z", max_faces: int = 6000, max_points: int = 6000):
    """The plotly figure of one prediction coloured by d, plus the display ``index`` and
    fields (see :func:`display_geometry`)."""
    import plotly.graph_objects as go

    index, faces, fields = display_geometry(pred, max_faces, max_points)
    source = np.asarray(pred.mesh.vertices) if pred.is_mesh else pred.points
    xyz = np.asarray(source, dtype=np.float32)[index]
    d = fields["d"].astype(np.float32)
    # d rides along as customdata (shown on hover); the page colours the vertices itself
    common = dict(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], name=pred.name, customdata=d,
                  hovertemplate="d %{customdata:.3f}<extra></extra>")
    if faces is not None:
        small = np.uint16 if len(index) < 2**16 else np.uint32  # halves the page
        # per-vertex colours only: with an intensity set, plotly multiplies its colorscale
        # into vertexcolor, so it is never set
        trace = go.Mesh3d(**common, i=faces[:, 0].astype(small), j=faces[:, 1].astype(small),
                          k=faces[:, 2].astype(small), color="rgb(200,200,200)",
                          flatshading=False,
                          # mostly ambient, so the colours read as on the colour bar
                          lighting=dict(ambient=0.8, diffuse=0.35, specular=0.05,
                                        fresnel=0.0))
    else:
        trace = go.Scatter3d(**common, mode="markers",
                             marker=dict(size=2.5, color=d, colorscale=colorscale(), cmin=0.0,
                                         cmax=1.0, showscale=False))
    hidden = dict(visible=False, showbackground=False)
    fig = go.Figure(trace)
    fig.update_layout(template="none", margin=dict(l=0, r=0, t=0, b=0),
                      scene=dict(aspectmode="data", xaxis=hidden, yaxis=hidden,
                                 zaxis=hidden, camera=camera(up)))
    return fig, index, fields


def _typed(values: np.ndarray, dtype: str = "f4") -> dict:
    """An array in plotly's typed-array form ``{dtype, bdata}`` (base64, little-endian)."""
    import base64

    data = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<"))
    return {"dtype": dtype, "bdata": base64.b64encode(data.tobytes()).decode("ascii")}


def _script_json(obj) -> str:
    # no "<" inside a <script> element, so no name or value can close it
    return json.dumps(obj, separators=(",", ":")).replace("<", "\\u003c")


def _display_name(name: str) -> str:
    # names from non-UTF-8 file names carry surrogates: show them as U+FFFD
    return os.fsencode(name).decode("utf-8", "replace")


_PAGE_SCRIPT = r"""
(function () {
  const fig = JSON.parse(document.getElementById("distinct-figure").textContent);
  const info = JSON.parse(document.getElementById("distinct-fields").textContent);
  const decode = (s) => {
    const bytes = Uint8Array.from(atob(s.bdata), (c) => c.charCodeAt(0));
    return s.dtype === "i4" ? new Int32Array(bytes.buffer) : new Float32Array(bytes.buffer);
  };
  const fields = {};
  for (const k of Object.keys(info.fields)) fields[k] = decode(info.fields[k]);
  const div = document.getElementById("distinct-plot");
  const isMesh = fig.data[0].type === "mesh3d";
  const stops = info.colorscale.map(([s, c]) => [s, c.match(/\d+/g).map(Number)]);
  // darker than the pale middle of coolwarm, so greyed points never read as d = 0.5
  const GREY = "rgb(140,140,140)";
  const params = new URLSearchParams(window.location.search);
  const fieldBox = document.getElementById("distinct-field");
  const slider = document.getElementById("distinct-threshold");
  const label = document.getElementById("distinct-threshold-value");
  if (info.fields[params.get("field")]) fieldBox.value = params.get("field");
  if (params.get("t") !== null) slider.value = params.get("t");

  function color(u) {  // u in [0, 1] -> "rgb(...)" on the colorscale, linearly between stops
    u = Math.min(1, Math.max(0, u));
    let i = 1;
    while (i < stops.length - 1 && stops[i][0] < u) i++;
    const [s0, c0] = stops[i - 1], [s1, c1] = stops[i];
    const w = s1 > s0 ? (u - s0) / (s1 - s0) : 0;
    return "rgb(" + [0, 1, 2].map((k) => Math.round(c0[k] + w * (c1[k] - c0[k]))).join(",") + ")";
  }

  function update() {
    const name = fieldBox.value, t = parseFloat(slider.value), vals = fields[name];
    const d = fields.d;
    let lo = Infinity, hi = -Infinity;
    for (const v of vals) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (name === "d") { lo = 0; hi = 1; }
    const span = hi > lo ? hi - lo : 1;
    // colours per vertex, not intensity: interpolating intensity across a triangle from a
    // greyed vertex to a kept one would sweep through the whole colorscale
    const colors = Array.from(vals, (v, i) => (t > 0 && d[i] < t ? GREY : color((v - lo) / span)));
    label.textContent = t.toFixed(2);
    document.getElementById("distinct-legend-name").textContent = name;
    document.getElementById("distinct-legend-lo").textContent = lo.toPrecision(3);
    document.getElementById("distinct-legend-hi").textContent = hi.toPrecision(3);
    document.getElementById("distinct-legend-grey").style.display = t > 0 ? "" : "none";
    document.getElementById("distinct-legend-t").textContent = t.toFixed(2);
    if (isMesh) Plotly.restyle(div, {vertexcolor: [colors]});
    else Plotly.restyle(div, {"marker.color": [colors]});
  }
  fieldBox.addEventListener("change", update);
  slider.addEventListener("input", update);
  Plotly.newPlot(div, fig.data, fig.layout, {responsive: true, displaylogo: false})
    .then(() => {
      update();
      const eye = (params.get("eye") || "").split(",").map(Number);
      if (eye.length === 3 && eye.every(Number.isFinite)) {
        // the URL's eye is in z-up display axes, like the PNG views
        const m = info.display_to_data;
        const e = [0, 1, 2].map((r) => m[r][0] * eye[0] + m[r][1] * eye[1] + m[r][2] * eye[2]);
        return Plotly.relayout(div, {"scene.camera.eye": {x: e[0], y: e[1], z: e[2]}});
      }
    })
    .then(() => { document.body.dataset.ready = "1"; });
})();
"""


def shape_page(pred, up: str = "z", max_faces: int = 6000, max_points: int = 6000,
               plotly_js: str = PLOTLY_JS, back: str | None = None) -> str:
    """The HTML of one shape's page (``back``: link to the gallery, e.g. ``index.html``)."""
    fig, index, fields = shape_figure(pred, up, max_faces, max_points)
    info = dict(name=pred.name, up=up, index=_typed(index, "i4"),
                fields={k: _typed(v) for k, v in fields.items()},
                colorscale=colorscale(), display_to_data=UP_AXIS_TO_Z[up].T.tolist(),
                num_display=len(index),
                source_size=len(pred.vertex_d) if pred.is_mesh else len(pred.points))
    name = html.escape(_display_name(pred.name))
    kind = f"{len(index)} of {info['source_size']} " + ("vertices" if pred.is_mesh else "points")
    gradient = ", ".join(f"{c} {100 * u:.0f}%" for u, c in colorscale())
    options = "".join(f'<option value="{f}">{f}</option>' for f in FIELDS)
    nav = f'<a href="{html.escape(back, quote=True)}">gallery</a> · ' if back else ""
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{name}</title>
<script src="{html.escape(plotly_js, quote=True)}"></script>
<style>
html, body {{ height: 100%; margin: 0; font-family: sans-serif; }}
body {{ display: flex; flex-direction: column; }}
#distinct-controls {{ padding: 0.4em 0.8em; font-size: 0.9em; }}
#distinct-plot {{ flex: 1; min-height: 300px; }}
#distinct-legend {{ padding: 0 0.8em; font-size: 0.85em; }}
#distinct-legend-bar {{ display: inline-block; width: 220px; height: 0.9em; margin: 0 0.4em;
                       vertical-align: middle; }}
#distinct-legend-chip {{ display: inline-block; width: 1.6em; height: 0.9em;
                        vertical-align: middle; background: rgb(140,140,140); }}
</style></head><body>
<div id="distinct-controls">{nav}<b>{name}</b> ({kind}, up: {up}) ·
colour <select id="distinct-field">{options}</select> ·
grey out d &lt; <input id="distinct-threshold" type="range" min="0" max="1" step="0.01"
value="0"> <span id="distinct-threshold-value">0.00</span></div>
<div id="distinct-legend"><span id="distinct-legend-name">d</span>
<span id="distinct-legend-lo">0</span><span id="distinct-legend-bar"
style="background: linear-gradient(to right, {gradient})"></span><span
id="distinct-legend-hi">1</span><span id="distinct-legend-grey"> <span
id="distinct-legend-chip"></span> d &lt; <span id="distinct-legend-t"></span></span></div>
<div id="distinct-plot"></div>
<script type="application/json" id="distinct-figure">{_script_json(fig.to_plotly_json())}</script>
<script type="application/json" id="distinct-fields">{_script_json(info)}</script>
<script>{_PAGE_SCRIPT}</script>
</body></html>
"""


def write_shape_page(pred, path: Path, up: str = "z", max_faces: int = 6000,
                     max_points: int = 6000, back: str | None = None) -> Path:
    """Write ``path`` (one shape's interactive page) and ``plotly.min.js`` beside it."""
    path = Path(path)
    write_plotlyjs(path.parent)
    path.write_text(shape_page(pred, up, max_faces, max_points, back=back), encoding="utf-8")
    return path


def read_page_data(page: str) -> tuple[dict, dict]:
    """The figure and the fields a page embeds, typed arrays decoded to numpy (for tests
    and scripts that check a gallery)."""
    import base64
    import re

    def block(name):
        match = re.search(rf'<script type="application/json" id="{name}">(.*?)</script>',
                          page, re.S)
        if match is None:
            raise ValueError(f"no {name} block in the page")
        return json.loads(match.group(1))

    def decode(obj):
        if isinstance(obj, dict) and set(obj) == {"dtype", "bdata"}:
            return np.frombuffer(base64.b64decode(obj["bdata"]),
                                 dtype=np.dtype(obj["dtype"]).newbyteorder("<"))
        if isinstance(obj, dict):
            return {k: decode(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [decode(v) for v in obj]
        return obj

    return decode(block("distinct-figure")), decode(block("distinct-fields"))


def point_cloud_summary(points: np.ndarray, values: np.ndarray, up: str = "z",
                        cmap: str = CMAP):
    """``(vertices, colors)`` tensors for ``SummaryWriter.add_mesh``: (1, N, 3) float32 in
    TensorBoard's y-up frame, and (1, N, 3) uint8 colours of ``values`` on ``cmap``."""
    import torch

    # data -> z up (as the renders) -> y up (three.js, TensorBoard's mesh viewer)
    to_y_up = UP_AXIS_TO_Z["y"].T @ UP_AXIS_TO_Z[up]
    xyz = np.asarray(points, dtype=np.float64) @ to_y_up.T
    colors = values_to_colors(values, cmap)[:, :3]
    return (torch.from_numpy(xyz.astype(np.float32))[None],
            torch.from_numpy(np.ascontiguousarray(colors))[None])


def add_point_clouds(writer, tag: str, points: np.ndarray, values: np.ndarray,
                     names, step: int = 0, up: str = "z", point_size: float = 0.03,
                     normalize: bool = False) -> None:
    """Log each (N, 3) cloud of ``points`` coloured by its ``values`` (in [0, 1], or
    min-max normalised per cloud with ``normalize``) as ``<tag>/<name>`` with TensorBoard's
    mesh plugin (``writer``: a ``SummaryWriter``)."""
    config = {"material": {"cls": "PointsMaterial", "size": point_size}}
    for pts, vals, name in zip(points, values, names, strict=True):
        vals = np.asarray(vals, dtype=np.float64)
        if normalize:  # a colour scale over this cloud's values
            vals = np.asarray(Normalize(vals.min(), vals.max())(vals).filled(0.0), np.float64)
        vertices, colors = point_cloud_summary(pts, vals, up)
        writer.add_mesh(f"{tag}/{name}", vertices=vertices, colors=colors,
                        config_dict=config, global_step=step)
