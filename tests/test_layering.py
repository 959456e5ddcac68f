"""Data flows one way: every module of the package has a layer, and imports only from below.

``RANKS`` gives every module of ``src/distinct`` a layer number. A module imports only modules
of a lower rank, or of its own rank within its own (sub)package (the top-level ``distinct``
package does not count as one: its modules always import strictly downwards). Imports are
counted wherever they stand in a file, and project imports belong at the top of the file:
one inside a function is allowed only where the imported module pulls an optional
third-party dependency, and the import line says so with a comment
``# optional dependency: <which and why>``.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "distinct"
ROOT = "distinct"
OPTIONAL_MARK = re.compile(r"#\s*optional dependency:", re.IGNORECASE)

# data -> model -> losses/d -> scoring -> checkpoints/inference -> training -> tools -> CLIs
RANKS: dict[str, int] = {
    # 0: foundations with no project imports, used across the layers
    "distinct": 0,
    "distinct.checkpoint_keys": 0,
    "distinct.config": 0,
    "distinct.config_schema": 0,
    "distinct.geometry": 0,
    "distinct.memory_guard": 0,
    "distinct.ops": 0,
    "distinct.ops.backend": 0,
    "distinct.ops.gather": 0,
    "distinct.ops.interpolation": 0,
    "distinct.ops.neighbours": 0,
    "distinct.ops.sampling": 0,
    "distinct.optim": 0,
    "distinct.outputs": 0,
    "distinct.projection": 0,
    "distinct.rendering": 14,  # draws in the z-up frame of data.up_axis
    "distinct.runtime": 0,
    # 10-13: data
    "distinct.data": 10,
    "distinct.data.augment": 10,
    "distinct.data.unit_sphere": 10,
    "distinct.data.up_axis": 10,
    "distinct.data.synthetic": 11,
    "distinct.data.synthetic.airplanes": 11,
    "distinct.data.synthetic.benchmark": 11,
    "distinct.data.synthetic.blocks": 11,
    "distinct.data.synthetic.draws": 11,
    "distinct.data.synthetic.frames": 11,
    "distinct.data.synthetic.furniture": 11,
    "distinct.data.synthetic.primitives": 11,
    "distinct.data.synthetic.sets": 11,
    "distinct.data.sources": 12,
    "distinct.data.datamodule": 13,
    "distinct.data.labelled": 13,
    "distinct.data.prepare": 13,  # the download -> HDF5 command: sources' mesh helpers
    "distinct.data.readers": 13,
    "distinct.data.triplets": 13,
    # 20-21: the network and its blocks
    "distinct.models": 20,
    "distinct.models.attention": 20,
    "distinct.models.classifier": 20,
    "distinct.models.fused": 20,
    "distinct.models.layers": 20,
    "distinct.models.network": 20,
    "distinct.models.pooling": 20,
    "distinct.models.backbones": 21,
    "distinct.models.backbones.dgcnn": 21,
    "distinct.models.backbones.pointcnn": 21,
    "distinct.models.backbones.pointnet": 21,
    "distinct.models.backbones.pointnet2": 21,
    # 30-33: losses, distinctiveness, clustering and the measures built on them
    "distinct.cluster_evidence": 31,
    "distinct.cluster_quality": 32,
    "distinct.clustering": 30,
    "distinct.descriptors": 30,
    "distinct.distinctiveness": 30,
    "distinct.evaluation": 30,
    "distinct.evaluation.metrics": 30,
    "distinct.evaluation.tables": 30,
    "distinct.evaluation.task_inputs": 30,
    "distinct.first_clusters": 33,
    "distinct.losses": 30,
    "distinct.evaluation.baselines": 31,
    "distinct.evaluation.quality": 32,  # d of a score map: scoring.normalize_d
    "distinct.scoring": 31,
    # 40-41: checkpoint files, 3-D pages; inference from a checkpoint
    "distinct.checkpointing": 40,
    "distinct.viewer": 40,
    "distinct.classifier": 41,
    "distinct.detector": 41,
    # 50-53: training (the LightningModule, its callbacks, the final report): the callbacks'
    # DDP helpers, the memory bank pass, its callback, then the other callbacks
    "distinct.bank": 51,
    "distinct.bank_tensorboard": 50,
    "distinct.callbacks": 53,
    "distinct.ddp": 50,
    "distinct.evaluation.report": 50,
    "distinct.module": 50,
    "distinct.recluster": 52,
    # 60: tools built on a trained network: export, evaluation tasks, applications
    "distinct.apps": 60,
    "distinct.apps.cameras": 60,
    "distinct.apps.io": 60,
    "distinct.apps.patches": 60,
    "distinct.apps.raycast": 60,
    "distinct.apps.retrieval": 60,
    "distinct.apps.sampling": 60,
    "distinct.apps.scenes": 60,
    "distinct.apps.view_render": 60,
    "distinct.apps.view_scores": 60,
    "distinct.apps.views": 60,
    "distinct.evaluation.downsample": 60,
    "distinct.evaluation.importance": 60,
    "distinct.evaluation.keypoints": 60,
    "distinct.evaluation.tasks": 60,
    "distinct.export": 60,
    # 70: command lines, and the experiments' launcher of them
    "distinct.apps.cli": 70,
    "distinct.experiment_runs": 70,
    "distinct.evaluation.app": 70,
    "distinct.predict": 70,
    "distinct.train": 70,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_files() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


MODULES = package_files()


def home_package(module: str) -> str:
    """The package a module's file lies in (a package's ``__init__`` lies in itself)."""
    path = MODULES.get(module)
    return module if path is not None and path.name == "__init__.py" \
        else module.rpartition(".")[0]


def _project(name: str) -> bool:
    return name == ROOT or name.startswith(ROOT + ".")


def _known(name: str) -> str:
    """``name`` or the closest enclosing module of the package (``distinct.x.Thing`` ->
    ``distinct.x``)."""
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name


def project_imports(module: str, source: str) -> list[tuple[str, int, bool]]:
    """``(imported module, line, inside a function)`` for every project import of ``module``
    (whose text is ``source``), wherever it stands; relative imports resolved."""
    found: list[tuple[str, int, bool]] = []
    package = home_package(module)

    def visit(node: ast.AST, in_function: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _project(alias.name):
                    found.append((_known(alias.name), node.lineno, in_function))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if _project(target):
                for alias in node.names:  # ``from pkg import submodule`` imports the submodule
                    sub = f"{target}.{alias.name}"
                    found.append((sub if sub in MODULES else _known(target), node.lineno,
                                  in_function))
        inside = in_function or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef
                                           | ast.Lambda)
        for child in ast.iter_child_nodes(node):
            visit(child, inside)

    visit(ast.parse(source), False)
    return found


def comment_lines(source: str) -> dict[int, str]:
    return {tok.start[0]: tok.string
            for tok in tokenize.generate_tokens(io.StringIO(source).readline)
            if tok.type == tokenize.COMMENT}


def function_imports(source: str) -> list[tuple[int, bool]]:
    """``(line, marked optional)`` of every project import inside a function."""
    comments = comment_lines(source)
    out = []
    tree = ast.parse(source)
    for func in ast.walk(tree):
        if not isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(func):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = ["." * node.level + (node.module or "")]
            else:
                continue
            if not any(n.startswith(".") or _project(n) for n in names):
                continue
            lines = range(node.lineno, (node.end_lineno or node.lineno) + 1)
            out.append((node.lineno, any(OPTIONAL_MARK.search(comments.get(i, ""))
                                         for i in lines)))
    return sorted(set(out))


GRAPH = {m: sorted({target for target, _, _ in project_imports(m, p.read_text())} - {m})
         for m, p in MODULES.items()}


def test_every_module_has_a_rank():
    unranked = sorted(set(MODULES) - set(RANKS))
    assert not unranked, (
        "modules without a layer in tests/test_layering.py RANKS: "
        + ", ".join(f"{m} ({MODULES[m].relative_to(PACKAGE.parent)})" for m in unranked))
    stale = sorted(set(RANKS) - set(MODULES))
    assert not stale, f"RANKS names modules that do not exist: {', '.join(stale)}"


def test_modules_import_only_lower_layers():
    bad = []
    for module, targets in GRAPH.items():
        if module not in RANKS:
            continue  # reported by test_every_module_has_a_rank
        for target in targets:
            rank, target_rank = RANKS[module], RANKS.get(target)
            if target_rank is None:
                continue
            same_package = home_package(module) == home_package(target) != ROOT
            if target_rank > rank or (target_rank == rank and not same_package):
                bad.append(f"{module} (layer {rank}) imports {target} (layer {target_rank})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def find_cycle(graph: dict[str, list[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in graph.get(node, []):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return None


def test_no_import_cycle():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_project_imports_stand_at_the_top():
    bad = [f"{path.relative_to(PACKAGE.parent)}:{line}"
           for path in MODULES.values()
           for line, optional in function_imports(path.read_text()) if not optional]
    assert not bad, ("project imports inside functions (move them to the top of the file, or "
                     "mark an import that must stay lazy with '# optional dependency: ...'): "
                     + ", ".join(bad))


def test_the_check_sees_imports():
    assert "distinct.scoring" in GRAPH["distinct.detector"]
    # relative imports, and ``from package import submodule``
    assert "distinct.data.synthetic.sets" in GRAPH["distinct.data.synthetic"]
    assert "distinct.models.backbones" in GRAPH["distinct.checkpointing"]
    source = ("import numpy\nfrom distinct.ops import knn\n\n"
              "def f():\n    from distinct.scoring import Scorer\n"
              "    import distinct.viewer  # optional dependency: plotly\n"
              "    from . import helpers\n    import json\n")
    assert [(t, inside) for t, _, inside in project_imports("distinct.x", source)] == [
        ("distinct.ops", False), ("distinct.scoring", True), ("distinct.viewer", True),
        ("distinct", True)]
    assert function_imports(source) == [(5, False), (6, True), (7, False)]
    assert find_cycle({"a": ["b"], "b": ["c"], "c": ["a"]}) == ["a", "b", "c", "a"]
