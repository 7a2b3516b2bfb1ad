"""The project builds into a wheel from which every stage subpackage imports, and the source
tree imports as the package from the repository root whatever the install."""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBPACKAGES = ("recoilctl", "recoilctl.base", "recoilctl.benchmarks", "recoilctl.campaign",
               "recoilctl.cli", "recoilctl.design", "recoilctl.design.analogy",
               "recoilctl.design.autopilot", "recoilctl.design.codegen",
               "recoilctl.design.export", "recoilctl.design.laws", "recoilctl.design.mpc",
               "recoilctl.job", "recoilctl.linearize", "recoilctl.ocp", "recoilctl.ocp.limit",
               "recoilctl.ocp.plants", "recoilctl.ocp.recoil", "recoilctl.report",
               "recoilctl.study", "recoilctl.sweep", "recoilctl.validate")


def _wheel(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
        ".hypothesis", "tests"))
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(wheels), str(src)], check=True, timeout=300)
    (wheel,) = wheels.glob("recoilctl-*.whl")
    return wheel


def test_wheel_contains_and_imports_every_subpackage(tmp_path):
    wheel = _wheel(tmp_path)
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

    # A non-editable install into a fresh virtual environment (its dependencies taken from
    # this one's site-packages as a plain path, so this environment's editable install of
    # recoilctl does not reach it): from the repository root, the stages import from the
    # source tree beside ./recoilctl, which shadows the installed package there.
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], check=True, capture_output=True, text=True
                          ).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                    "--no-deps", "--quiet", str(wheel)], check=True, timeout=300)
    installed = subprocess.run(
        [str(python), "-c", "import recoilctl.design, recoilctl.report; "
         "print(recoilctl.design.__file__)"], check=True, capture_output=True, text=True,
        cwd=tmp_path).stdout.strip()
    assert installed.startswith(site), installed
    code = ("import recoilctl, recoilctl.design, recoilctl.report, recoilctl.benchmarks; "
            "print(recoilctl.design.__file__); print(recoilctl.load_study().plant.model)")
    from_root = subprocess.run([str(python), "-c", code], check=True, capture_output=True,
                               text=True, cwd=ROOT).stdout.split()
    assert from_root == [str(ROOT / "design" / "__init__.py"), "planar3dof"]
