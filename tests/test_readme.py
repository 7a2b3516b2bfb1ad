"""The README's "Use from Python" script runs and prints what it says it prints."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_python_section_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Use from Python", 1)[1]
    (script,) = re.findall(r"```python\n(.*?)```", section, re.S)
    assert 8 <= len(script.strip().splitlines()) <= 14
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    gain, states, peak = proc.stdout.strip().splitlines()
    assert float(gain) < 0  # pitch up, more rear-rotor thrust F1: a restoring torque
    assert states == "['x', 'y', 'theta'] 8"
    # LQR (Bryson weights) on the default single shot: 5.57 deg in the recorded runs.
    assert float(peak) == pytest.approx(5.567, abs=0.01)


def test_every_name_the_package_root_offers_resolves_to_its_definition():
    import importlib

    import recoilctl
    for name in recoilctl.__all__:
        value = getattr(recoilctl, name)
        if name != "__version__":
            module = importlib.import_module(recoilctl._API[name])
            assert value is getattr(module, name), name
