"""Check the interactive gallery in a real browser: a screenshot of one 3-D page after a
rotation, taken with headless Chromium (Debian package ``chromium``). Not run in CI.

    python experiments/gallery_screenshot.py [--gallery DIR] [--page NAME.html]
        [--eye 1.6,0.9,0.7] [--field d] [--threshold 0.3] [--out docs/figures/viewer.png]

Without ``--gallery``, predicts a few ModelNet10 meshes (``../shared/data/modelnet10``) with
the shipped model into a temporary folder first. The page is opened with the camera moved
by its ``eye`` URL parameter (the page calls ``Plotly.relayout`` on ``scene.camera``), so
the picture shows the shape turned away from its default view. WebGL runs on Chromium's
software rasteriser (SwiftShader), so no GPU is needed.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MESHES = ROOT.parent / "shared" / "data" / "modelnet10" / "meshes"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         # WebGL without a GPU: Chromium's software GL, allowed explicitly since it is slow
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars"]


def make_gallery(out: Path, shapes: list[str]) -> None:
    """Predict ``shapes`` (ModelNet10 ``<class>/<split>/<stem>.off``) into ``out``."""
    src = out.parent / f"{out.name}_input"  # beside out=: predict.py writes into an empty folder
    src.mkdir(parents=True)
    for rel in shapes:
        (src / Path(rel).name).symlink_to(MESHES / rel)
    subprocess.run([sys.executable, str(ROOT / "predict.py"), f"input={src}", f"out={out}",
                    "progress=false", "export.outputs=[npz,html]"], check=True)


def screenshot(page: Path, out: Path, query: str, size: str = "1000,760",
               budget_ms: int = 15000) -> None:
    """Open ``page?query`` in headless Chromium and save a PNG of the window to ``out``."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise SystemExit("chromium not found: apt-get install -y chromium")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        # virtual time lets the page load, draw and relayout before the picture is taken
        subprocess.run([browser, *FLAGS, f"--user-data-dir={profile}",
                        f"--window-size={size}", f"--virtual-time-budget={budget_ms}",
                        f"--screenshot={out}", f"{page.resolve().as_uri()}?{query}"],
                       check=True, capture_output=True, timeout=300)
    if not out.is_file():
        raise SystemExit(f"chromium wrote no screenshot to {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gallery", type=Path, help="a predict.py output folder with html pages")
    ap.add_argument("--page", default="chair_0890.html", help="the page to photograph")
    ap.add_argument("--shapes", nargs="+", default=["chair/test/chair_0890.off",
                                                    "toilet/test/toilet_0345.off"])
    ap.add_argument("--eye", default="-1.9,-1.4,1.0", help="camera position, z up")
    ap.add_argument("--field", default="d", choices=["d", "raw", "curvature"])
    ap.add_argument("--threshold", type=float, default=0.0, help="grey out d below it")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "viewer.png")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        gallery = args.gallery
        if gallery is None:
            gallery = Path(tmp) / "gallery"
            make_gallery(gallery, args.shapes)
        page = gallery / args.page
        if not page.is_file():
            raise SystemExit(f"no page {page}; pages there: "
                             f"{sorted(p.name for p in gallery.glob('*.html') if p.name != 'index.html')}")
        screenshot(page, args.out, f"eye={args.eye}&field={args.field}&t={args.threshold}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
