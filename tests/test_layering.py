"""Data flows one way: the lower layers never import the tools built on them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "distinct"
LOWER = ["checkpointing.py", "config.py", "distinctiveness.py", "ops.py", "outputs.py", "scoring.py",
         "projection.py", "runtime.py", "data", "models"]
HIGHER = ("distinct.detector", "distinct.train", "distinct.predict", "distinct.evaluation",
          "distinct.apps", "distinct.callbacks", "distinct.export", "distinct.viewer")


def imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def lower_files() -> list[Path]:
    files = []
    for entry in LOWER:
        path = PACKAGE / entry
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return files


@pytest.mark.parametrize("path", lower_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_lower_layers_do_not_import_higher_ones(path):
    bad = sorted(m for m in imported_modules(path) if m.startswith(HIGHER))
    assert not bad, f"{path.relative_to(PACKAGE)} imports {bad}"


def test_the_check_sees_imports():
    assert "distinct.scoring" in imported_modules(PACKAGE / "detector.py")
