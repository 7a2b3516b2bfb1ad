"""What the tests share across files: one quick run of the main job on the default study
(``run --quick``), its result and its folder, for every test that only reads them; and the
scheduling that puts every file reading it on one test worker, so that the suite runs it once."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from recoilctl.job.pipeline import RunResult

TESTS = Path(__file__).resolve().parent
READERS = ("cli/test_run.py", "design/test_cascade_run.py")
"""The test files that read :func:`quick_run` (paths from this folder)."""


def _is_reader(path: Path) -> bool:
    """Whether ``path`` is one of :data:`READERS`, wherever pytest's root folder is."""
    return path.resolve() in {TESTS / r for r in READERS}


@dataclass(frozen=True)
class QuickRun:
    """One quick run of the default study, as ``recoilctl run --quick`` makes it.

    Attributes
    ----------
    result : RunResult
        What the main job returned.
    folder : Path
        The run folder written from ``result``. Read-only: a test that changes it works on a
        copy (``shutil.copytree``).
    """

    result: RunResult
    folder: Path


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> QuickRun:
    """The main job on the default study with ``quick``, and its written folder."""
    # Imported here: collecting the suite loads this file, and most tests need no pipeline.
    from recoilctl.job import pipeline
    from recoilctl.job.run_folder import write_run
    from recoilctl.study import load_study

    folder = tmp_path_factory.mktemp("quick_run") / "run"
    result = pipeline.run(load_study(), quick=True)
    write_run(result, folder)
    return QuickRun(result=result, folder=folder)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Refuse a reader of :func:`quick_run` that :data:`READERS` does not name: it would run
    the main job again on whichever worker it lands on."""
    unnamed = sorted({str(item.path) for item in items
                      if "quick_run" in item.fixturenames and not _is_reader(item.path)})
    if unnamed:
        raise pytest.UsageError(f"tests/conftest.py: add {', '.join(unnamed)} to READERS "
                                "(they read the shared quick run)")


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log):
    """``--dist loadfile`` (the project's) with :data:`READERS` as one file: the session
    fixture :func:`quick_run` is computed once per worker, so they all go to one. Another
    ``--dist`` keeps xdist's own scheduling, and each worker that reads it runs it once."""
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    root = config.rootpath

    class ReadersTogether(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            scope = super()._split_scope(nodeid)
            return READERS[0] if _is_reader(root / scope) else scope

    return ReadersTogether(config, log)
