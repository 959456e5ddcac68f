"""A non-editable install (``pip install .``) ships its configs: the console scripts work from
any folder, without the source tree."""

from __future__ import annotations

import os
import site
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, TINY, TINY_SYNTHETIC


def _site_packages() -> list[str]:
    """The running environment's package folders (a venv's own, not its base Python's)."""
    folders = [*site.getsitepackages(), site.getusersitepackages()]
    return [f for f in dict.fromkeys(folders) if Path(f).is_dir()]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with ``distinct`` installed from a wheel built from this checkout, and the
    test environment's packages visible (so nothing downloads): its site-packages are added
    by a ``.pth`` file, which makes their folders importable without running their own
    ``.pth`` files, so the editable install of this checkout stays out of the venv. (A venv
    made with ``system_site_packages`` would see the base interpreter's packages, not those
    of a venv the tests run in.)"""
    env = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(system_site_packages=False, with_pip=False).create(env)
    purelib = subprocess.run([str(env / "bin" / "python"), "-c",
                              "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    Path(purelib, "test_environment.pth").write_text("\n".join(_site_packages()) + "\n")
    proc = subprocess.run([sys.executable, "-m", "pip", "--python", str(env / "bin" / "python"),
                           "install", "--quiet", "--no-deps", "--no-build-isolation",
                           "--no-index", str(ROOT)], capture_output=True, text=True,
                          timeout=600)
    if proc.returncode and "no such option: --python" in proc.stderr:
        pytest.skip("pip too old for --python")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return env / "bin"


def test_console_scripts_work_without_the_source_tree(installed, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # no source tree
    where = subprocess.run([str(installed / "python"), "-c",
                            "import distinct, pathlib; print(pathlib.Path(distinct.__file__))"],
                           capture_output=True, text=True, cwd=tmp_path, check=True, env=env)
    package = Path(where.stdout.strip()).parent
    assert not package.is_relative_to(ROOT), package  # the installed copy, not src/
    assert (package / "conf" / "train.yaml").is_file() and (package / "py.typed").is_file()

    run = subprocess.run([str(installed / "distinct-train"), *TINY, *TINY_SYNTHETIC,
                          "hydra.run.dir=run"], capture_output=True, text=True, cwd=tmp_path,
                         timeout=900, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    assert ckpt.is_file() and (tmp_path / "run" / "metrics.json").is_file()

    np.save(tmp_path / "cloud.npy", np.random.default_rng(0).normal(size=(300, 3)))
    pred = subprocess.run([str(installed / "distinct-predict"), f"ckpt={ckpt}",
                           "input=cloud.npy", "out=pred", "progress=false",
                           "export.outputs=[npz]"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=600, env=env)
    assert pred.returncode == 0, pred.stderr[-3000:]
    assert (tmp_path / "pred" / "cloud.npz").is_file()
