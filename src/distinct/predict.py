"""Hydra entry point: ``python predict.py ckpt=<last.ckpt> input=<file or folder> [out=<dir>]``
(also ``distinct-predict``).

Writes per shape ``<name>.npz``, ``<name>.txt``, ``<name>_colored.ply``, ``<name>.png``
(see :mod:`distinct.export`), plus ``summary.json`` (settings, per-shape timings, skipped
files) and, for a folder or a multi-shape file, an ``index.html`` gallery. An ``out`` folder
that already holds files is refused unless ``overwrite=true``.

File names that are not UTF-8 keep their bytes: ``<name>`` is the input's own name (so
outputs sit beside the right input), ``summary.json`` stores it with JSON ``\\udcXX``
escapes (``os.fsencode(json.load(...)["shapes"][i]["source"])`` is the file's exact bytes),
and the gallery and PNG titles show it with ``\\xXX`` escapes.
"""

from __future__ import annotations

import json
import logging
import sys
import time
import warnings
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from distinct.config import CONFIG_DIR, PROJECT_DIR, command_line
from distinct.config_schema import PREDICT_SCHEMA, validate_config
from distinct.data.readers import InputError, InputShape, find_inputs, read_shapes
from distinct.data.sources import display_name
from distinct.detector import PRECISIONS, Detector
from distinct.distinctiveness import D_RULES, RULES
from distinct.export import OUTPUT_KINDS, write_gallery, write_prediction
from distinct.rendering import Y_UP_EVIDENCE, y_up_evidence

log = logging.getLogger(__name__)


def _input_files(root: Path) -> tuple[list[Path], list[str], bool]:
    """The files to read, their output names, and whether ``root`` is a folder."""
    if not root.exists():
        raise InputError(f"input not found: {root}")
    if not root.is_dir():
        return [root], [root.stem], False
    files = find_inputs(root)
    if not files:
        raise InputError(f"input folder {root} holds no supported file (meshes, .xyz/.txt, "
                         ".npy/.npz, .ply, .h5) at any depth")
    names = [str(f.relative_to(root).with_suffix("")).replace("/", "__") for f in files]
    return files, names, True


def _unique(name: str, taken: set[str]) -> str:
    candidate, i = name, 1
    while candidate in taken:
        candidate, i = f"{name}_{i}", i + 1
    taken.add(candidate)
    return candidate


class OutputExistsError(ValueError):
    """``out=`` already holds files: another run's results would be overwritten."""


def check_out_dir(out_dir: Path, overwrite: bool = False) -> None:
    """Refuse an ``out`` folder that holds anything but Hydra's own files (``.hydra/``, the
    job's ``.log``), i.e. an earlier run's results, unless ``overwrite``."""
    if overwrite or not out_dir.is_dir():
        return
    held = sorted(p.name for p in out_dir.iterdir()
                  if p.name != ".hydra" and not (p.is_file() and p.suffix == ".log"))
    if held:
        shown = ", ".join(display_name(n) for n in held[:3]) + (", ..." if len(held) > 3 else "")
        raise OutputExistsError(f"out={display_name(out_dir)} already holds {len(held)} "
                                f"files of another run ({shown}): choose another out, or pass "
                                "overwrite=true to write over them")


def _check_settings(cfg: DictConfig) -> None:
    validate_config(cfg, PREDICT_SCHEMA)
    if cfg.reduce is not None and cfg.reduce not in RULES:
        raise ValueError(f"reduce={cfg.reduce!r}: choose one of {', '.join(RULES)}")
    if cfg.get("rule") not in (None, *D_RULES):
        raise ValueError(f"rule={cfg.rule!r}: choose one of {', '.join(D_RULES)}")
    if cfg.get("precision") not in (None, *PRECISIONS):
        raise ValueError(f"precision={cfg.precision!r}: choose one of {', '.join(PRECISIONS)}")
    unknown = set(cfg.export.outputs) - set(OUTPUT_KINDS)
    if unknown:
        raise ValueError(f"export.outputs: unknown {sorted(unknown)}; choose from "
                         f"{list(OUTPUT_KINDS)}")


def warn_other_frame(item: InputShape, up_axis: str) -> bool:
    """Warn when an input of a y-up model looks z-up (:func:`~distinct.rendering.y_up_evidence`;
    a z-up model's y-up-looking inputs are warned about when they are drawn); returns whether
    it warned."""
    if up_axis != "y":
        return False
    evidence = y_up_evidence(item.mesh if item.mesh is not None else item.points)
    if evidence >= -Y_UP_EVIDENCE:
        return False
    log.warning("%s looks z-up (y-up evidence %.2f < -%.2f) but the model was trained on y-up "
                "files (data.up_axis=y), so it takes z for a side axis: rotate the input to "
                "y up or use a model trained with data.up_axis=z", item.name, evidence,
                Y_UP_EVIDENCE)
    return True


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint path as given; a relative one missing from the working directory is
    looked up in the project folder too (so the shipped ``pretrained/`` model is found when
    ``predict.py`` is launched from elsewhere)."""
    path = Path(str(path)).expanduser()
    if not path.is_absolute() and not path.exists():
        in_project = PROJECT_DIR / path
        if in_project.exists():
            return in_project
    return path


def run_prediction(cfg: DictConfig) -> dict:
    """Score every shape of ``cfg.input`` and write the outputs; returns the summary."""
    from tqdm import tqdm

    _check_settings(cfg)
    t_start = time.perf_counter()
    out_dir = Path(cfg.out if cfg.out else cfg.paths.output_dir).expanduser()
    check_out_dir(out_dir, bool(cfg.get("overwrite", False)))
    files, names, is_folder = _input_files(Path(str(cfg.input)).expanduser())
    detector = Detector.from_checkpoint(resolve_checkpoint(cfg.ckpt), device=cfg.device,
                                        precision=str(cfg.get("precision") or "fp32"))
    out_dir.mkdir(parents=True, exist_ok=True)
    # view settings that override the checkpoint's, checked before any file is read
    views = {k: cfg.predict[k] for k in ("passes", "smooth_k") if cfg.predict.get(k) is not None}
    detector.scorer.resolve(**views)
    settings = dict(reduce=cfg.reduce or detector.default_reduce,
                    rule=cfg.get("rule") or detector.default_rule,
                    samplings=int(cfg.predict.samplings),
                    num_points=int(cfg.predict.num_points or detector.num_points),
                    seed=int(cfg.predict.seed), batch_size=int(cfg.predict.batch_size),
                    neighbors=int(cfg.projection.neighbors), radius=cfg.projection.radius,
                    **views)
    log.info("checkpoint %s (%s); %d input file(s); %s", cfg.ckpt,
             detector.config.get("data_name", "?"), len(files), settings)
    shapes, skipped, taken = [], [], set()
    bar = tqdm(total=len(files), unit="file", disable=not cfg.progress, file=sys.stderr)
    for path, name in zip(files, names, strict=True):
        t_file = time.perf_counter()
        try:
            items = read_shapes(path, name=name)
        except InputError as err:
            if not is_folder:
                raise
            warnings.warn(f"skipping {err}", stacklevel=1)
            skipped.append({"source": str(path), "reason": str(err)})
            bar.update()
            continue
        bar.total += len(items) - 1
        t_read = (time.perf_counter() - t_file) / len(items)
        for item in items:
            item.name = _unique(item.name, taken)
            t0 = time.perf_counter()
            warn_other_frame(item, detector.up_axis)
            pred = detector.predict(item, **settings)
            t1 = time.perf_counter()
            written = write_prediction(pred, out_dir, kinds=list(cfg.export.outputs),
                                       txt_value=cfg.export.txt_value,
                                       up=cfg.export.up or detector.up_axis,
                                       max_faces=int(cfg.export.max_faces),
                                       view_faces=int(cfg.export.view_faces),
                                       view_points=int(cfg.export.view_points))
            t2 = time.perf_counter()
            shapes.append({"name": pred.name, "source": str(path),
                           "kind": "mesh" if pred.is_mesh else "points",
                           "num_scored_points": len(pred.points),
                           "num_vertices": None if pred.vertex_d is None else len(pred.vertex_d),
                           "read_s": round(t_read, 4), "predict_s": round(t1 - t0, 4),
                           "write_s": round(t2 - t1, 4),
                           "files": sorted(p.name for p in written.values())})
            bar.update()
    bar.close()
    if not shapes:
        raise InputError(f"none of the {len(files)} input files under {cfg.input} is usable "
                         f"(first problem: {skipped[0]['reason']})")
    summary = {"checkpoint": str(cfg.ckpt), "input": str(cfg.input), "settings": settings,
               "num_shapes": len(shapes), "skipped": skipped,
               "total_s": round(time.perf_counter() - t_start, 2), "shapes": shapes}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    kinds = set(cfg.export.outputs)
    if (is_folder or len(shapes) > 1) and kinds & {"png", "html"}:
        notes = [f"settings: {OmegaConf.to_yaml(OmegaConf.create(settings)).strip()}"]
        notes += [f"skipped {display_name(s['source'])}: {display_name(s['reason'])}"
                  for s in skipped]
        write_gallery(out_dir, [(s["name"], f"{s['name']}.png" if "png" in kinds else None,
                                 f"{s['name']}.html" if "html" in kinds else None)
                                for s in shapes],
                      checkpoint=str(cfg.ckpt), notes=notes)
    log.info("%d shapes scored in %.1f s (%d skipped) -> %s", len(shapes),
             summary["total_s"], len(skipped), out_dir)
    return summary


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="predict")
def hydra_main(cfg: DictConfig) -> None:
    """Hydra app; a bad input, checkpoint or setting ends with one ``error:`` line."""
    try:
        run_prediction(cfg)
    except ValueError as err:  # InputError, CheckpointError and setting errors
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(1) from None


main = command_line(hydra_main, "predict")


if __name__ == "__main__":
    main()
