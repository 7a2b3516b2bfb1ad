"""recoilctl: control design for multirotors that carry a projectile-launching device.

The pipeline lives in the stage subpackages ``recoilctl.ocp`` -> ``recoilctl.linearize`` ->
``recoilctl.design`` -> ``recoilctl.validate`` -> ``recoilctl.report``; this package holds the
study loader, the main job, the benchmarks' entry and the CLI, and re-exports the chain a
notebook needs (loaded on first use, so that ``import recoilctl`` stays light):

``load_study`` -> ``build_plant`` -> ``operating_point`` -> ``analyse`` (linear model,
transfer functions, fits) -> ``build_controller`` (any registered kind) -> ``build_scenario``
-> ``evaluate`` -> ``run``; ``fly`` runs a study's Monte Carlo campaign on an ``executor``.
The stages' own names are one import away
(``from recoilctl.linearize import linearize``).
"""

from importlib import import_module
from pathlib import Path as _Path
from typing import Any

from recoilctl.base.version import __version__

# The stages sit beside this folder at the repository root and are installed as
# ``recoilctl.<stage>`` through ``package-dir``. Run from a source checkout (a notebook in the
# repository root, whatever the install), ``import recoilctl`` finds this folder first; the
# stages are then found beside it, so that the source tree imports as the installed package.
_ROOT = _Path(__file__).resolve().parent.parent
if (_ROOT / "pyproject.toml").is_file() and (_ROOT / "ocp" / "__init__.py").is_file():
    __path__.append(str(_ROOT))  # noqa: F821 -- the package's own search path

_API = {
    "load_study": "recoilctl.study.loading", "Study": "recoilctl.study.schema",
    "StudyError": "recoilctl.study.schema",
    "build_plant": "recoilctl.study.build", "build_controller": "recoilctl.study.build",
    "build_scenario": "recoilctl.study.build", "build_judging": "recoilctl.study.build",
    "design_spec": "recoilctl.study.build",
    "operating_point": "recoilctl.ocp.plants.trim",
    "analyse": "recoilctl.linearize.analysis", "transfer_matrix": "recoilctl.linearize.transfer",
    "evaluate": "recoilctl.validate.evaluate", "simulate": "recoilctl.validate.simulate",
    "run": "recoilctl.job.pipeline", "write_run": "recoilctl.job.run_folder",
    "fly": "recoilctl.campaign.campaign_folder", "executor": "recoilctl.base.executors",
    "registry": "recoilctl.design",
}
"""Public name -> the module that defines it."""

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module 'recoilctl' has no attribute {name!r}")
    value = getattr(import_module(_API[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
