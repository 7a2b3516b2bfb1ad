"""export: gain tables as JSON, CSV, TOML and C header files, read back and rebuilt.

One module per format; :mod:`~recoilctl.design.export.gain_files` writes and reads them on disk.
"""

from recoilctl.design.export.c_header import c_identifier, to_header
from recoilctl.design.export.csv_format import CSV_COLUMNS, from_csv, to_csv
from recoilctl.design.export.gain_document import FORMAT, FORMAT_VERSION, ExportedTable
from recoilctl.design.export.gain_files import (SUFFIXES, export_all, read_csv, read_json,
                                                read_toml, write_csv, write_header, write_json,
                                                write_toml)
from recoilctl.design.export.json_format import from_json, to_json
from recoilctl.design.export.toml_format import from_toml, to_toml
from recoilctl.design.gains import ExportError, GainMatrix, gain_matrices
from recoilctl.design.rebuild import rebuild

__all__ = ["CSV_COLUMNS", "FORMAT", "FORMAT_VERSION", "SUFFIXES", "ExportError", "ExportedTable",
           "GainMatrix", "c_identifier", "export_all", "from_csv", "from_json", "from_toml",
           "gain_matrices", "read_csv", "read_json", "read_toml", "rebuild", "to_csv",
           "to_header", "to_json", "to_toml", "write_csv", "write_header", "write_json",
           "write_toml"]
