"""The package installs as a wheel (non-editable) with its models and scenarios.

Builds a wheel from a copy of the source tree, installs it (no dependencies: they are the
test environment's) into a temporary folder, and runs ``fttestbed info`` and a plan from a
directory outside the checkout, so nothing can come from the source tree.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns(".venv", ".git", "__pycache__", "*.egg-info", "build", "renders", ".pytest_cache")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A folder with fttestbed installed from its wheel (on PYTHONPATH for the subprocesses)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(REPO, src, ignore=IGNORE)
    dist = tmp / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(dist), str(src)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
    wheels = list(dist.glob("fttestbed-*.whl"))
    assert len(wheels) == 1, wheels
    names = zipfile.ZipFile(wheels[0]).namelist()
    for member in ("fttestbed/models/pa10.xml", "fttestbed/models/planar3r.xml",
                   "fttestbed/scenarios/paper_a.toml", "fttestbed/scenarios/default.toml"):
        assert member in names, f"{member} not in the wheel"
    site = tmp / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheels[0])], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
    return site


def _run(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site), MUJOCO_GL="egl")
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_wheel_info_outside_checkout(installed, tmp_path):
    r = _run(installed, tmp_path, "-c", "import fttestbed, fttestbed.resources as r; "
             "print(fttestbed.__file__); print(r.MODELS_DIR); print(r.SCENARIOS_DIR)")
    assert r.returncode == 0, r.stderr
    file_, models, scenarios = r.stdout.split()
    for p in (file_, models, scenarios):
        assert Path(p).resolve().is_relative_to(installed.resolve()), (p, installed)
    r = _run(installed, tmp_path, "-m", "fttestbed", "info", "--robot", "pa10")
    assert r.returncode == 0, r.stderr
    assert "pa10" in r.stdout and "joint7" in r.stdout


def test_wheel_plans_bundled_scenario(installed, tmp_path):
    code = ("import fttestbed as ft, fttestbed.resources as r; "
            "p = ft.plan(ft.load_scenario(r.SCENARIOS_DIR / 'paper_a.toml')); "
            "print(len(p.tolerant_joints))")
    r = _run(installed, tmp_path, "-c", code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == "6"


def _subpackages() -> list[str]:
    """Every package of the source tree (a folder of fttestbed/ with an __init__.py)."""
    root = REPO / "fttestbed"
    return sorted(".".join(("fttestbed", *p.parent.relative_to(root).parts)) for p in root.rglob("__init__.py"))


def test_wheel_has_every_subpackage_and_the_env_loads(installed, tmp_path):
    """Each package of the source tree imports from the installed wheel (the wheel once lacked
    fttestbed/env: packages were listed by hand), and ``fttestbed.env.load`` runs an episode
    step of a bundled scenario from outside the checkout."""
    packages = _subpackages()
    assert {"fttestbed.env", "fttestbed.experiments", "fttestbed.cli", "fttestbed.viz"} <= set(packages)
    code = ("import importlib, os, sys; import fttestbed.resources as r\n"
            f"for name in {packages!r}:\n"
            "    m = importlib.import_module(name)\n"
            "    assert os.path.realpath(m.__file__).startswith(sys.argv[1]), (name, m.__file__)\n"
            "import fttestbed.env as fe, numpy as np\n"
            "env = fe.load(r.SCENARIOS_DIR / 'planar3r_a.toml', seed=0)\n"
            "ts = env.reset()\n"
            "ts = env.step(np.zeros(env.action_spec().shape))\n"
            "print(len(sys.argv[1:]), sorted(ts.observation))")
    r = _run(installed, tmp_path, "-c", code, str(installed.resolve()))
    assert r.returncode == 0, r.stderr
    count, *keys = r.stdout.split(maxsplit=1)
    assert count == "1" and "qpos" in keys[0], r.stdout
