"""Run README.md's commands at their default size; wall time and peak RSS per command.

The commands are the ones ``tests/test_readme_commands.py`` runs at a tiny size (same
parser: every ```bash line starting with ``python train.py|predict.py|evaluate.py|apps.py``,
a ``distinct-*`` entry point or ``tensorboard``). Here they keep their own settings; only
placeholders are filled in (``$CKPT`` and ``outputs/train/<run>/...`` = ``--checkpoint``,
a classifier run's = ``--classifier``, a ModelNet10 run's = ``--modelnet-checkpoint``) and every run
folder goes under ``--runs-dir`` (``~/.cache/distinct-runs/readme`` by default), not the repo.
Each command runs under ``/usr/bin/time -v`` (peak RSS of the process tree's largest
process; the resource module's children maximum where GNU time is missing).

    python experiments/readme_commands.py --list
    python experiments/readme_commands.py --checkpoint <last.ckpt> --only app=views
    python experiments/readme_commands.py --checkpoint <last.ckpt> --all   # hours
    python experiments/readme_commands.py --all --time-limit 600   # each long training <= 10 min
    python experiments/readme_commands.py ... --label "with embreex" --append

Without ``--all``, commands that train for long (ModelNet10, the paper's setting, GPUs,
DDP, SLURM, sweeps, other backbones: an hour or more on a 2-core CPU) are listed as skipped.
``--time-limit S`` stops each long training after S seconds (SIGINT to its process group, as
Ctrl-C: Lightning shuts down and GNU time still reports the peak RSS); for a training the
row then gives the epochs it finished and the full run's wall time projected from their mean
epoch time (the ``epoch e/N | ... | 12.3s`` lines of its log). ``--predict-limit S`` does the
same for ``predict.py`` runs (projected from the files its progress bar shows done).
Commands that need hardware or services the machine lacks (a CUDA GPU, SLURM's ``sbatch``,
a preload library) are listed with what they need instead of failing.
Without ``--checkpoint`` the README's default ``python train.py`` runs first and its
``last.ckpt`` is used. The table goes to ``docs/readme_commands.md`` (``--append``: a new
section under the existing ones) with the machine: CPU model, ISA flags, cores, memory,
load average and whether trimesh has Embree.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_readme_commands import Command, readme_commands  # noqa: E402

SCRIPT_FILES = {"train": "train.py", "predict": "predict.py", "evaluate": "evaluate.py",
                "apps": "apps.py"}
# settings whose runs take an hour or more (or hardware) on a 2-core CPU, and sweeps (many
# default-size runs): only with --all
LONG = re.compile(r"(^|\s)(-m|--multirun)(\s|$)|data=(modelnet10|meshes|h5)|experiment=|"
                  r"trainer=(gpu|ddp|ddp_cpu)|"
                  r"hydra/launcher|backbone=|loss=|cluster\.num_clusters|cpu_bf16|"
                  r"task=downsample|task=clusters")


def machine() -> dict:
    """CPU model, the ISA flags that matter here, cores, memory, load, Embree."""
    model, flags = platform.processor() or "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and model in ("unknown", "x86_64", ""):
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
    except OSError:
        pass
    mem = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    try:
        import trimesh.ray

        embree = bool(getattr(trimesh.ray, "has_embree", False))
    except ImportError:
        embree = None
    isa = [f for f in ("avx2", "avx512f", "avx512_bf16", "amx_tile", "amx_bf16") if f in flags]
    return {"cpu": model, "isa": isa, "cores": os.cpu_count(), "memory_gb": mem,
            "load_average": [round(x, 2) for x in os.getloadavg()], "embree": embree,
            "python": platform.python_version()}


EPOCH_LINE = re.compile(r"epoch (\d+)/(\d+) \|.*\| ([\d.]+)s\s*$", re.M)
# Lightning's rich progress bar: "Epoch 0/49 ━━━ 2/4 0:00:10 • 0:00:05" (elapsed • left)
PROGRESS_BAR = re.compile(r"Epoch (\d+)/(\d+)\D+?(\d+)/(\d+) (\d+):(\d+):(\d+) • "
                          r"(\d+):(\d+):(\d+)")


# tqdm's bar in predict.py's log: "42/899 [05:01<1:36:02, 7.2s/file]" (done/total [elapsed<)
PREDICT_BAR = re.compile(r"(\d+)/(\d+) \[(?:(\d+):)?(\d+):(\d+)<")


def predict_progress(log: Path) -> dict:
    """Files a predict.py run finished (from its progress bar), its elapsed seconds there."""
    text = log.read_text(errors="replace") if log.exists() else ""
    bars = PREDICT_BAR.findall(text)
    if not bars:
        return {}
    done, total, hours, minutes, seconds = bars[-1]
    elapsed = int(hours or 0) * 3600 + int(minutes) * 60 + int(seconds)
    return {"files_done": int(done), "files_total": int(total), "elapsed_s": elapsed}


def missing_hardware(line: str) -> str | None:
    """The hardware or service the command needs and the host lacks, or None."""
    if "hydra/launcher=slurm" in line and shutil.which("sbatch") is None:
        return "needs a SLURM cluster (no sbatch here)"
    if re.search(r"trainer=(gpu|ddp)(\s|$)", line):
        import torch

        if not torch.cuda.is_available():
            return "needs a CUDA GPU (none here)"
    return None


def training_progress(log: Path) -> dict:
    """Epochs a training finished (from its log), their mean time, the run's epoch count."""
    text = log.read_text(errors="replace").replace("\r", "\n") if log.exists() else ""
    found = EPOCH_LINE.findall(text)
    if not found:  # stopped inside the first epoch: its progress bar's elapsed + left time
        bars = PROGRESS_BAR.findall(text)
        if not bars:
            return {}
        last = [int(x) for x in bars[-1]]
        seconds = (last[4] + last[7]) * 3600 + (last[5] + last[8]) * 60 + last[6] + last[9]
        return {"epochs_done": last[0], "epochs_total": last[1] + 1, "epoch_s": seconds,
                "estimated": f"from the progress bar, {last[2]}/{last[3]} steps"}
    done, total = int(found[-1][0]), int(found[-1][1])
    times = [float(t) for _, _, t in found]
    return {"epochs_done": done, "epochs_total": total,
            "epoch_s": round(sum(times) / len(times), 1)}


def command_key(cmd: Command, argv: list[str]) -> tuple[str, ...]:
    """What a filled command runs: two README lines with the same key are one measurement."""
    return (cmd.script, *argv, *(f"{k}={v}" for k, v in sorted(cmd.env.items())))


def sweep_jobs(argv: list[str]) -> int:
    """Jobs of a Hydra multirun: the product of its comma-separated value lists."""
    jobs = 1
    for a in argv:
        key, _, value = a.partition("=")
        if value and "," in value and not value.startswith(("[", "{", "(")) and \
                not key.startswith("hydra."):
            jobs *= len(value.split(","))
    return jobs


def fill(cmd: Command, args, previous: dict) -> tuple[list[str], str | None]:
    """argv of the command with placeholders filled, or (None-ish, why it cannot run)."""
    # where a run writes is this script's choice (its run folder): predict.py's out= too
    run_folders = ("hydra.run.dir=", "hydra.sweep.dir=") + (("out=",) if cmd.script == "predict"
                                                            else ())
    line = " ".join(shlex.quote(a) for a in cmd.args if not a.startswith(run_folders))
    ckpt = r"(outputs/[^,}\s]*?|<[^>]*>)/checkpoints/last\.ckpt|<[^>]*\.ckpt>"
    line = re.sub(ckpt, lambda m: "$CLS" if "classifier" in m[0] else
                  "$MN" if "modelnet" in m[0] else "$CKPT", line)
    subs = {r"\$CKPT": args.checkpoint,
            r"\$CLS": args.classifier,
            r"\$MN": args.modelnet_checkpoint,
            r"outputs/apps/retrieval/[^,}\s]*?/index\.npz": previous.get("retrieval_index"),
            r"/path/to/my/meshes": str(ROOT.parent / "shared/data/modelnet10/meshes"),
            r"(?<![\w/])my_shape\.off": str(ROOT.parent / "shared/data/modelnet10/meshes/"
                                            "chair/test/chair_0890.off")}
    for pattern, value in subs.items():
        if re.search(pattern, line):
            if value is None:
                return [], f"needs a value for {pattern}"
            line = re.sub(pattern, lambda _m, v=value: v, line)
    if re.search(r"[<>$]", line):
        return [], "unknown placeholder"
    return shlex.split(line), None


def run_one(argv: list[str], env: dict, log: Path, time_limit: float | None = None) -> dict:
    """Run under GNU time; wall seconds, peak RSS (MB), the exit code and whether it was
    stopped at ``time_limit`` seconds."""
    gnu_time = shutil.which("time") if Path("/usr/bin/time").exists() else None
    stats = log.with_suffix(".time")
    full = ["/usr/bin/time", "-v", "-o", str(stats), *argv] if gnu_time else argv
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    stopped = False
    with open(log, "w") as out:
        # SIGINT back to its default: a shell starts background jobs with it ignored, and
        # Python installs its KeyboardInterrupt handler only where it is not
        proc = subprocess.Popen(full, cwd=ROOT, env={**os.environ, **env}, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            proc.wait(timeout=time_limit)
        except subprocess.TimeoutExpired:
            stopped = True  # Ctrl-C: GNU time ignores it and reports after its child exits
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=120)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    wall = time.perf_counter() - t0
    rss = None
    if gnu_time and stats.exists():
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", stats.read_text())
        rss = int(m[1]) / 1024 if m else None
    if rss is None:  # the largest child so far: exact only when this one is the largest
        after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        rss = after / 1024 if after > before else None
    return {"wall_s": round(wall, 1), "peak_rss_mb": None if rss is None else round(rss),
            "rc": proc.returncode, "stopped": stopped}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", help="last.ckpt of a default run ($CKPT)")
    ap.add_argument("--classifier", help="experiment=classifier last.ckpt ($CLS)")
    ap.add_argument("--modelnet-checkpoint", help="a data=modelnet10 run's last.ckpt")
    ap.add_argument("--only", nargs="*", default=[], help="substrings of the commands to run")
    ap.add_argument("--all", action="store_true", help="also the long commands")
    ap.add_argument("--time-limit", type=float, default=None,
                    help="stop each long training after this many seconds (with --all)")
    ap.add_argument("--predict-limit", type=float, default=None,
                    help="stop each predict.py run after this many seconds; its row gives "
                         "the files done and the projected wall time")
    ap.add_argument("--reuse", type=Path, default=None,
                    help="results.json of an earlier run: its finished and stopped rows are kept")
    ap.add_argument("--list", action="store_true", help="print the commands and exit")
    ap.add_argument("--runs-dir", type=Path, default=Path("~/.cache/distinct-runs/readme"))
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "readme_commands.md")
    ap.add_argument("--label", default="", help="section title, e.g. 'without embreex'")
    ap.add_argument("--append", action="store_true", help="add a section to --out")
    args = ap.parse_args()
    commands = readme_commands((ROOT / "README.md").read_text())
    if args.list:
        for c in commands:
            print(c.line)
        return
    runs = args.runs_dir.expanduser()
    stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    runs = runs / stamp
    runs.mkdir(parents=True, exist_ok=True)
    info = machine()
    previous: dict = {}
    rows = []
    reused: dict = {}
    measured: dict = {}  # filled command -> (its number, its row)
    if args.reuse:
        earlier = json.loads(args.reuse.expanduser().read_text())
        reused = {r["command"]: r for r in earlier["rows"]
                  if r.get("rc") == 0 or r.get("stopped")}
        previous.update(earlier.get("previous", {}))
        args.checkpoint = args.checkpoint or earlier.get("checkpoint")
    for n, cmd in enumerate(commands):
        wanted = not args.only or any(o in cmd.line for o in args.only)
        default_train = cmd.script == "train" and not cmd.args
        # without --checkpoint the default run comes first: the later commands use its ckpt
        if not (wanted or (default_train and args.checkpoint is None)):
            continue
        row = {"command": cmd.line}
        if cmd.line in reused:
            earlier_note = re.sub(r"\s*\(from [^()]*\)", "", reused[cmd.line].get("note", ""))
            row = {**reused[cmd.line], "note": f"{earlier_note} (from {args.reuse})".strip()}
            rows.append(row)
            argv, why = fill(cmd, args, previous)
            if not why:
                measured[command_key(cmd, argv)] = (n, row)
            continue
        if cmd.script == "tensorboard":
            row.update(status="not timed (a server); its --logdir is where the runs go")
            rows.append(row)
            continue
        long_command = bool(LONG.search(cmd.line))
        if long_command and not args.all:
            row.update(status="skipped (long; --all)")
            rows.append(row)
            continue
        lacking = missing_hardware(cmd.line)
        if lacking:
            row.update(status=f"not run: {lacking}")
            rows.append(row)
            continue
        if cmd.env.get("LD_PRELOAD") and not Path(cmd.env["LD_PRELOAD"]).exists():
            row.update(status=f"skipped ({cmd.env['LD_PRELOAD']} not installed)")
            rows.append(row)
            continue
        argv, why = fill(cmd, args, previous)
        if why:
            row.update(status=f"skipped ({why})")
            rows.append(row)
            continue
        key = command_key(cmd, argv)
        if key in measured:  # e.g. the same run under another hydra.run.dir
            first, earlier_row = measured[key]
            rows.append({**earlier_row, "command": cmd.line,
                         "note": f"the same command as [{first:02d}] once the run folder is "
                                 "set aside; its row"})
            continue
        run_dir = runs / f"{n:02d}_{cmd.script}"
        multirun = "-m" in argv or "--multirun" in argv
        argv = [*argv, f"hydra.{'sweep' if multirun else 'run'}.dir={run_dir}"]
        script = [sys.executable, str(ROOT / SCRIPT_FILES[cmd.script])]
        print(f"[{n:02d}] {cmd.line}", flush=True)
        log = runs / f"{n:02d}.log"
        limit = (args.time_limit if long_command and cmd.script == "train" else
                 args.predict_limit if cmd.script == "predict" else None)
        result = run_one([*script, *argv], cmd.env, log, limit)
        if result["stopped"]:
            row.update(result, status=f"stopped at {limit:.0f} s")
            progress = training_progress(log) if cmd.script == "train" else {}
            files = predict_progress(log) if cmd.script == "predict" else {}
            if files.get("files_done"):
                projected = files["elapsed_s"] / files["files_done"] * files["files_total"] / 60
                row["note"] = (f"{files['files_done']} of {files['files_total']} files in "
                               f"{files['elapsed_s']} s of scoring; all files projected "
                               f"{projected:.0f} min (without start-up)")
            if progress:
                jobs = sweep_jobs(argv) if multirun else 1
                projected = progress["epoch_s"] * progress["epochs_total"] * jobs / 60
                row["note"] = (f"{progress['epochs_done']} of {progress['epochs_total']} epochs "
                               f"(mean {progress['epoch_s']} s) of the "
                               f"{'last job started' if multirun else 'run'}; full "
                               f"{'sweep (' + str(jobs) + ' jobs)' if multirun else 'run'} "
                               f"projected {projected:.0f} min"
                               + (f" ({progress['estimated']})" if "estimated" in progress
                                  else ""))
        else:
            row.update(result, status="ok" if result["rc"] == 0 else
                       f"failed (rc {result['rc']})")
        rows.append(row)
        print(f"     {row['status']}: {result['wall_s']} s, {result['peak_rss_mb']} MB", flush=True)
        if default_train and result["rc"] == 0 and args.checkpoint is None:
            args.checkpoint = str(run_dir / "checkpoints" / "last.ckpt")
        if cmd.script == "apps" and "app=retrieval" in cmd.args and result["rc"] == 0:
            previous["retrieval_index"] = str(run_dir / "index.npz")
        if cmd.script == "apps" and "app=views" in cmd.args and result["rc"] == 0:
            summary = json.loads((run_dir / "summary.json").read_text())
            row["note"] = (f"ray_engine {summary.get('ray_engine')}, predict "
                           f"{summary.get('predict_time_s')} s, views {summary.get('views_time_s')} s")
        measured[key] = (n, row)
        save_results(runs, info, rows, args, previous)  # a stopped script can --reuse them
    save_results(runs, info, rows, args, previous)
    write_markdown(args, info, rows, stamp)
    print(f"results: {runs / 'results.json'}\ntable:   {args.out}")


def save_results(runs: Path, info: dict, rows: list[dict], args, previous: dict) -> None:
    (runs / "results.json").write_text(json.dumps({"machine": info, "rows": rows,
                                                   "checkpoint": args.checkpoint,
                                                   "previous": previous}, indent=2))


def write_markdown(args, info: dict, rows: list[dict], stamp: str) -> None:
    title = f"## {args.label or 'run'} ({stamp})"
    cpu = (f"{info['cpu']}, {info['cores']} cores, ISA {', '.join(info['isa']) or 'no AVX2'}, "
           f"{info['memory_gb']} GB, load average at start {info['load_average']}, "
           f"trimesh Embree: {info['embree']}, Python {info['python']}")
    lines = [title, "", f"Machine: {cpu}.", f"Checkpoint: `{args.checkpoint}`.", "",
             "| command | wall (s) | peak RSS (MB) | status | note |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['command']}` | {r.get('wall_s', '')} | {r.get('peak_rss_mb', '')} | "
                     f"{r['status']} | {r.get('note', '')} |")
    text = "\n".join(lines) + "\n"
    out = args.out
    if args.append and out.exists():
        text = out.read_text().rstrip("\n") + "\n\n" + text
    else:
        text = ("# README commands at their default size\n\n"
                "Written by `python experiments/readme_commands.py` (see its docstring).\n\n"
                + text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
