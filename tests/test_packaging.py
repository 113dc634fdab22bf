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
