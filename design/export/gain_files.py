"""Gain files on disk: write each format atomically, all four at once, and read them back.

Every write renders the complete text first and then goes through
:func:`recoilctl.base.io.write_atomic`, so a failure leaves the old file (or none), never part of
one.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping

from recoilctl.design.controller import Controller
from recoilctl.design.export.c_header import to_header
from recoilctl.design.export.csv_format import from_csv, to_csv
from recoilctl.design.export.gain_document import ExportedTable, table_of
from recoilctl.design.export.json_format import from_json, to_json
from recoilctl.design.export.toml_format import from_toml, to_toml
from recoilctl.design.gains import ExportError, GainTable
from recoilctl.base.io import read_text, write_atomic

SUFFIXES = {"json": ".json", "csv": ".csv", "toml": ".toml", "h": ".h"}


def write_json(design: Controller | GainTable, path: str | Path, *,
               study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_json` atomically to ``path``."""
    return write_atomic(path, to_json(design, study_params=study_params))


def write_csv(design: Controller | GainTable, path: str | Path, *,
              study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_csv` atomically to ``path``."""
    return write_atomic(path, to_csv(design, study_params=study_params))


def write_toml(design: Controller | GainTable, path: str | Path, *,
               study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_toml` atomically to ``path``."""
    return write_atomic(path, to_toml(design, study_params=study_params))


def write_header(design: Controller | GainTable, path: str | Path, *,
                 study_params: Mapping[str, Any], prefix: str = "", ctype: str = "float"
                 ) -> Path:
    """Write :func:`to_header` atomically to ``path`` (include guard from its file name)."""
    path = Path(path)
    return write_atomic(path, to_header(design, study_params=study_params, name=path.stem,
                                        prefix=prefix, ctype=ctype))


def export_all(controller: Controller | GainTable, directory: str | Path, *, name: str,
               study_params: Mapping[str, Any], prefix: str = "", ctype: str = "float"
               ) -> dict[str, Path]:
    """Write ``name.json``, ``name.csv``, ``name.toml`` and ``name.h`` into ``directory``.

    All four texts are rendered before any file is written, so a design that cannot be
    exported writes nothing; each file is then written atomically (:func:`write_atomic`).

    Parameters
    ----------
    controller : Controller or GainTable
        The design (its :meth:`~recoilctl.design.controller.Controller.gain_table`).
    directory : str or pathlib.Path
        Output folder, created if missing.
    name : str
        File stem (letters, digits, ``_ . + -``).
    study_params : Mapping
        The study's parameters as plain data (plant model name, parameter values, launcher).
    prefix, ctype : str
        C identifier prefix and element type of the header (:func:`to_header`).

    Returns
    -------
    dict
        Path of each file by format: ``"json"``, ``"csv"``, ``"toml"``, ``"h"``.
    """
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*", name):
        raise ExportError(f"name must be a plain file stem (got {name!r})")
    table = table_of(controller)
    texts = {"json": to_json(table, study_params=study_params),
             "csv": to_csv(table, study_params=study_params),
             "toml": to_toml(table, study_params=study_params),
             "h": to_header(table, study_params=study_params, name=name, prefix=prefix,
                            ctype=ctype)}
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return {fmt: write_atomic(directory / f"{name}{SUFFIXES[fmt]}", text)
            for fmt, text in texts.items()}


def read_json(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_json`."""
    return from_json(read_text(path), source=str(path))


def read_csv(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_csv`."""
    return from_csv(read_text(path), source=str(path))


def read_toml(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_toml`."""
    return from_toml(read_text(path), source=str(path))
