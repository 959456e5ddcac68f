"""Every command in README.md's ```bash blocks runs, at a tiny size.

The commands are read from the README itself (every line, backslash continuations joined,
that starts with ``python train.py|predict.py|evaluate.py|apps.py``, a ``distinct-*`` entry
point or ``tensorboard``), so an edited or added command is covered without editing this
file. Each is translated, not rewritten: its own overrides are kept, placeholders
(``$CKPT``, ``<run>``, ``/path/to/my/meshes``) become files made here, the shared ModelNet10
paths become small copies, and size settings are appended so a run takes seconds. Runs are
in-process (Hydra compose + the script's function); a multirun is expanded by Hydra's own
sweeper parser, every job composed, the first and the last run. Commands that need
hardware or services the test host lacks (GPUs, SLURM, tcmalloc) are composed with their overrides (every group and key is checked) and say which
test runs them otherwise. A command this file cannot translate fails its test: extend the
translation. ``experiments/readme_commands.py`` runs the same commands at full size.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import pytest
import torch
from conftest import CONF, MODELNET, ROOT, TINY, TINY_SYNTHETIC
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

README = ROOT / "README.md"
SCRIPTS = {"train.py": "train", "predict.py": "predict", "evaluate.py": "evaluate",
           "apps.py": "apps", "distinct-train": "train", "distinct-predict": "predict",
           "distinct-evaluate": "evaluate", "distinct-apps": "apps"}
SYNTHETIC = {"airplanes", "airplanes_two", "tails", "synthetic_mix"}
TCMALLOC = "libtcmalloc"


@dataclass
class Command:
    line: str                 # as in the README (continuations joined)
    script: str               # train | predict | evaluate | apps | tensorboard
    args: list[str]           # overrides and flags after the script
    env: dict[str, str] = field(default_factory=dict)


def readme_variables(text: str) -> dict[str, str]:
    """``NAME=value`` lines of the ```bash blocks (``CKPT=outputs/train/...``)."""
    out = {}
    for block in re.findall(r"^```bash[ \t]*\n(.*?)^```", text, flags=re.M | re.S):
        for line in block.splitlines():
            m = re.fullmatch(r"\s*([A-Za-z_][A-Za-z0-9_]*)=(\S+)\s*(#.*)?", line)
            if m:
                out[m[1]] = m[2]
    return out


def readme_commands(text: str) -> list[Command]:
    """The README's runnable commands, in order (see the module docstring); ``$NAME`` of a
    variable set in a block is replaced by its value."""
    out = []
    variables = readme_variables(text)
    for block in re.findall(r"^```bash[ \t]*\n(.*?)^```", text, flags=re.M | re.S):
        block = re.sub(r"\$(?:\{(\w+)\}|(\w+))",
                       lambda m: variables.get(m[1] or m[2], m[0]), block)
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():
            try:
                tokens = shlex.split(line, comments=True)
            except ValueError:
                continue
            env = {}
            while tokens and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=\S*", tokens[0]):
                key, value = tokens.pop(0).split("=", 1)
                env[key] = value
            if not tokens:
                continue
            if tokens[0] == "python" and len(tokens) > 1 and tokens[1] in SCRIPTS:
                script, args = SCRIPTS[tokens[1]], tokens[2:]
            elif tokens[0] in SCRIPTS and tokens[0].startswith("distinct-"):
                script, args = SCRIPTS[tokens[0]], tokens[1:]
            elif tokens[0] == "tensorboard":
                script, args = "tensorboard", tokens[1:]
            else:
                continue
            out.append(Command(line.split(" #")[0].strip(), script, args, env))
    return out


COMMANDS = readme_commands(README.read_text())


class Uncovered(Exception):
    """The README command has no tiny translation here."""


def split_override(arg: str) -> tuple[str, str]:
    key, _, value = arg.partition("=")
    return key, value


def merge(overrides: list[str], extra: list[str]) -> list[str]:
    """``overrides`` with ``extra`` appended; a key in both takes ``extra``'s value."""
    keys = {split_override(e)[0].lstrip("+~") for e in extra}
    return [o for o in overrides if split_override(o)[0].lstrip("+~") not in keys] + extra


_REPORT: list[str] = []


def report_overrides() -> list[str]:
    """One view, no smoothing in the final report (most of a tiny run's time otherwise),
    under whichever node holds those settings."""
    if not _REPORT:
        cfg = compose_cfg("train", [])
        node = next((n for n in ("scoring", "evaluate") if "passes" in cfg.get(n, {})), None)
        _REPORT.extend([f"{node}.passes=1", f"{node}.smooth_k=1"] if node else ["seed=0"])
    return list(_REPORT)


PRESET_DATA = {"meshes": "meshes", "modelnet10": "modelnet10", "h5": "h5",
               "shapenet_airplanes": "shapenet_airplanes", "synthetic_mix": "synthetic_mix"}


def tiny_overrides(script: str, overrides: list[str]) -> list[str]:
    """Size settings for a command of ``script`` with these (translated) overrides."""
    opts = dict(split_override(o) for o in overrides if "=" in o)
    if script == "train":
        data = opts.get("data", PRESET_DATA.get(opts.get("preset"), "airplanes"))
        # the plain default run keeps its TensorBoard logger (the tensorboard command reads it)
        extra = list(TINY) + ["logger=csv"] * ("logger" not in opts and bool(overrides))
        if data in SYNTHETIC:
            extra += TINY_SYNTHETIC
        elif data in ("modelnet10", "h5", "shapenet_airplanes"):
            extra += ["data.max_shapes=24"]
        elif data == "meshes":
            extra += ["data.pool_size=256", "data.cache_dir=null"]
        else:
            raise Uncovered(f"no tiny size for data={data}")
        if "ckpt_path" in opts:  # resumed from the 1-epoch run: one more epoch
            extra += ["trainer.max_epochs=2"]
        return extra + report_overrides()
    if script == "predict":
        return ["progress=false"]
    if script == "evaluate":
        tiny = {"downsample": ["task.collection.max_shapes=12", "task.sizes=[256,16]",
                               "task.seeds=[0]"],
                "gt": ["task.collection.num_shapes=6", "task.num_points=128"],
                "fne_fpe": ["task.num_shapes=4", "task.num_points=256"],
                "clusters": ["task.collection.max_shapes=24", "task.eval_collection.max_shapes=8"],
                "quality": ["task.collection.max_shapes=4", "task.num_shapes=4"]}
        if opts.get("task") not in tiny:
            raise Uncovered(f"no tiny size for task={opts.get('task')}")
        return tiny[opts["task"]]
    if script == "apps":
        tiny = {"retrieval": ["retrieval.d2_pairs=1024"],
                "sampling": ["sampling.n=64", "sampling.num_candidates=1024"],
                # the default scene (views.target boxes refer to its layout), fewer samples
                "views": ["views.num_points=6000", "views.points_per_patch=128",
                          "views.num_visibility_points=2000", "views.num_cameras=8"]}
        if opts.get("app") not in tiny:
            raise Uncovered(f"no tiny size for app={opts.get('app')}")
        return tiny[opts["app"]]
    raise Uncovered(f"unknown script {script}")


def compose_cfg(script: str, overrides: list[str], output_dir: Path | None = None,
                hydra_config: bool = False):
    GlobalHydra.instance().clear()
    name = {"train": "train", "predict": "predict", "evaluate": "evaluate", "apps": "apps"}[script]
    extra = [] if output_dir is None else [f"paths.output_dir={output_dir}"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(name, overrides=[*overrides, *extra], return_hydra_config=hydra_config)


def call(script: str, cfg):
    """The function the script's Hydra main calls."""
    if script == "train":
        from distinct.train import train

        return train(cfg)
    if script == "predict":
        from distinct.predict import run_prediction

        return run_prediction(cfg)
    if script == "evaluate":
        from distinct.evaluation.app import evaluate

        return evaluate(cfg)
    from distinct.apps.cli import run_app

    return run_app(cfg)


def checkpoint_kind(path: str) -> str:
    """Which tiny checkpoint stands for a README checkpoint path."""
    if "classifier" in path:
        return "classifier"
    return "modelnet10" if "modelnet" in path else "synthetic"


class Runner:
    """Tiny files and checkpoints the commands refer to, made once, and the runs."""

    def __init__(self, root: Path):
        self.root = root
        self.done: dict[tuple, Path] = {}
        self.count = 0

    # ------------------------------------------------------------------ things to refer to
    def run(self, script: str, overrides: list[str]) -> Path:
        """Run once per distinct override list; the output folder."""
        key = (script, *overrides)
        if key not in self.done:
            self.count += 1
            out = self.root / f"{self.count:02d}_{script}"
            cfg = compose_cfg(script, overrides, out)
            call(script, cfg)
            self.done[key] = out
        return self.done[key]

    def train_checkpoint(self, readme_args: str) -> str:
        """The checkpoint of a tiny run of ``python train.py <readme_args>``."""
        overrides = self.translate("train", readme_args.split())
        run = self.run("train", merge(overrides, tiny_overrides("train", overrides)))
        return str(run / "checkpoints" / "last.ckpt")

    def checkpoint(self, kind: str) -> str:
        return self.train_checkpoint({
            "synthetic": "",
            "modelnet10": "preset=modelnet10",
            "classifier": "experiment=classifier data=modelnet10"}[kind])

    def mesh_folder(self) -> str:
        from distinct.data.synthetic import write_mesh_folder

        path = self.root / "my_meshes"
        if not path.exists():
            write_mesh_folder("synthetic_mix", path, 12, file_type="ply")
        return str(path)

    def mesh_file(self) -> str:
        import trimesh

        path = self.root / "my_shape.off"
        if not path.exists():
            trimesh.load(sorted(Path(self.mesh_folder()).rglob("*.ply"))[0]).export(path)
        return str(path)

    def modelnet_subset(self, rel: str) -> str:
        """A mesh file as it is; a folder: two of its meshes in the same layout."""
        src = ROOT / rel
        if src.is_file():
            return rel
        if not src.is_dir():
            raise Uncovered(f"{rel} does not exist")
        dst = self.root / "modelnet_subsets" / rel.replace("../", "").replace("/", "__")
        if not dst.exists():
            for f in sorted(p for p in src.rglob("*") if p.is_file())[:2]:
                target = dst / f.relative_to(src)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(f, target)
        return str(dst)

    def modelnet_h5(self) -> str:
        """Eight ModelNet10 test clouds, chair_0890 (the README's query) among them."""
        path = self.root / "test_small.h5"
        if not path.exists():
            with h5py.File(MODELNET / "test.h5") as f:
                names = [n.decode() for n in f["name"][:]]
                keep = sorted({*range(0, 899, 128), names.index("chair_0890")})[:8]
                with h5py.File(path, "w") as g:
                    for key in ("data", "label", "name"):
                        g[key] = f[key][keep]
        return str(path)

    def retrieval_index(self) -> str:
        overrides = [f"checkpoint={self.checkpoint('synthetic')}", "app=retrieval",
                     f"retrieval.index={self.modelnet_h5()}", "retrieval.render=false"]
        return str(self.run("apps", merge(overrides, tiny_overrides("apps", overrides)))
                   / "index.npz")

    # ------------------------------------------------------------------------ translation
    def value(self, value: str) -> str:
        """A README value with its placeholders and shared-data paths replaced."""
        subs = [
            (r"\$CKPT", lambda m: self.checkpoint("synthetic")),
            (r"\$CLS", lambda m: self.checkpoint("classifier")),
            # a run's checkpoint: the classifier's, a ModelNet10 run's or a synthetic one's
            (r"(outputs/[^,}\s]*?|<[^>]*>)/checkpoints/last\.ckpt|<[^>]*\.ckpt>",
             lambda m: self.checkpoint(checkpoint_kind(m[0]))),
            (r"outputs/apps/retrieval/[^,}\s]*?/index\.npz", lambda m: self.retrieval_index()),
            (r"/path/to/my/meshes", lambda m: self.mesh_folder()),
            (r"^my_shape\.off$", lambda m: self.mesh_file()),
            (r"\.\./shared/data/modelnet10/test\.h5", lambda m: self.modelnet_h5()),
            (r"\.\./shared/data/modelnet10/meshes[\w/.]*", lambda m: self.modelnet_subset(m[0])),
        ]
        for pattern, repl in subs:
            value = re.sub(pattern, repl, value)
        if re.search(r"[<>$]", value):
            raise Uncovered(f"unknown placeholder in {value!r}")
        return value

    def translate(self, script: str, args: list[str]) -> list[str]:
        out = []
        for arg in args:
            if arg.startswith("-"):
                raise Uncovered(f"flag {arg}")
            key, value = split_override(arg)
            if key == "out":  # a folder under the test's tmp instead of ./outputs
                value = str(self.root / value.replace("/", "__"))
            out.append(f"{key}={self.value(value)}" if "=" in arg else arg)
        return out


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    return Runner(tmp_path_factory.mktemp("readme"))


def test_readme_lists_the_commands_this_file_covers():
    """The parser still finds the README's commands (a format change would skip them all)."""
    scripts = {c.script for c in COMMANDS}
    assert {"train", "predict", "evaluate", "apps", "tensorboard"} <= scripts, scripts
    lines = [c.line for c in COMMANDS]
    assert any(line.split()[:2] == ["python", "train.py"] and len(line.split()) == 2
               for line in lines)  # the embedded default
    assert any(c.script == "apps" and "app=views" in c.args for c in COMMANDS)


def skip_reason(cmd: Command, overrides: list[str]) -> str | None:
    """Why the test host cannot run ``cmd`` (it is composed instead), or None."""
    opts = dict(split_override(o) for o in overrides if "=" in o)
    launcher = opts.get("hydra/launcher")
    if launcher:
        return f"hydra/launcher={launcher} submits jobs (tests/test_slurm_launcher.py)"
    trainer = opts.get("trainer", "")
    if trainer == "ddp" and torch.cuda.device_count() < 2:
        return "trainer=ddp needs GPUs (the same code runs as trainer=ddp_cpu)"
    if trainer == "ddp_cpu":
        return ("trainer=ddp_cpu starts 2 processes (run by "
                "tests/test_ddp.py::test_ddp_cpu_two_ranks_agree_with_one_process)")
    preload = cmd.env.get("LD_PRELOAD", "")
    if preload and (TCMALLOC not in preload or not Path(preload).exists()):
        return f"LD_PRELOAD={preload} is not installed here"
    return None


@pytest.mark.parametrize("cmd", COMMANDS, ids=[c.line[:80] for c in COMMANDS])
def test_readme_command(cmd: Command, runner: Runner):
    if cmd.script == "tensorboard":
        check_tensorboard_command(cmd, runner)
        return
    multirun = any(a in ("-m", "--multirun") for a in cmd.args)
    args = [a for a in cmd.args if a not in ("-m", "--multirun")]
    try:
        overrides = runner.translate(cmd.script, args)
        if cmd.script == "train" and "trainer=gpu" in overrides and not torch.cuda.is_available():
            # the GPU config's other settings, on the CPU
            overrides = [*overrides, "trainer.accelerator=cpu"]
        tiny = tiny_overrides(cmd.script, overrides)
    except Uncovered as err:
        pytest.fail(f"README command not covered by tests/test_readme_commands.py ({err}): "
                    f"{cmd.line}")
    jobs = sweep_jobs(overrides) if multirun else [overrides]
    reason = skip_reason(cmd, overrides)
    if reason is not None:
        for job in jobs:  # every group, key and value of the command still composes
            compose_cfg(cmd.script, job, hydra_config=True)
        return
    if multirun:
        for job in jobs:  # every job composes; the first and the last run
            compose_cfg(cmd.script, merge(job, tiny))
        for job in (jobs[0], jobs[-1]):
            check_output(cmd.script, job, runner.run(cmd.script, merge(job, tiny)))
        return
    check_output(cmd.script, overrides, runner.run(cmd.script, merge(overrides, tiny)))


def sweep_jobs(overrides: list[str]) -> list[list[str]]:
    """The jobs Hydra's basic sweeper makes of a multirun's overrides."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    return [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]


def check_output(script: str, overrides: list[str], out: Path) -> None:
    opts = dict(split_override(o) for o in overrides if "=" in o)
    if script == "train":
        assert (out / "checkpoints" / "last.ckpt").is_file() and (out / "metrics.json").is_file()
    elif script == "predict":
        folder = Path(opts["out"]) if opts.get("out") else out
        assert list(folder.glob("*.npz")) or list(folder.glob("*/*.npz")), folder
    elif script == "evaluate":
        assert (out / "metrics.json").is_file()
    else:
        expected = {"retrieval": "ranking.json" if opts.get("retrieval.query") else "index.npz",
                    "sampling": "samples.npz", "views": "views.json"}
        assert (out / expected[opts["app"]]).is_file()


def check_tensorboard_command(cmd: Command, runner: Runner) -> None:
    """``tensorboard --logdir X``: X is where runs go, and a run there has event files."""
    assert importlib.util.find_spec("tensorboard") is not None, "tensorboard is not installed"
    logdir = cmd.args[cmd.args.index("--logdir") + 1] if "--logdir" in cmd.args else \
        next(a.split("=", 1)[1] for a in cmd.args if a.startswith("--logdir="))
    run_dir = compose_cfg("train", [], hydra_config=True).hydra.run.dir
    assert Path(run_dir).parts[0] == Path(logdir).parts[0], (run_dir, logdir)
    out = Path(runner.checkpoint("synthetic")).parents[1]  # the tiny `python train.py`
    assert list(out.rglob("events.out.tfevents.*")), out
