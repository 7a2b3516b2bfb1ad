"""The project builds into a wheel from which every stage subpackage imports."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBPACKAGES = ("recoilctl", "recoilctl.ocp", "recoilctl.linearize", "recoilctl.design",
               "recoilctl.validate")


def test_wheel_contains_and_imports_every_subpackage(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
        ".hypothesis", "tests"))
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(wheels), str(src)], check=True, timeout=300)
    (wheel,) = wheels.glob("recoilctl-*.whl")
    target = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        zf.extractall(target)
    for package in SUBPACKAGES:
        assert f"{package.replace('.', '/')}/__init__.py" in names
    assert "recoilctl/ocp/ERRATA.md" in names
    code = ("import importlib, sys; sys.path.insert(0, sys.argv[1]); "
            f"mods = [importlib.import_module(m) for m in {SUBPACKAGES!r}]; "
            "assert all(m.__file__.startswith(sys.argv[1]) for m in mods), "
            "[m.__file__ for m in mods]")
    subprocess.run([sys.executable, "-c", code, str(target)], check=True, timeout=120,
                   cwd=tmp_path)
