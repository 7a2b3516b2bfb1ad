"""Writing files so that a failure never leaves part of one: the project's one file writer.

Every record the project writes (gain tables, run records, reports, generated code) goes
through :func:`write_atomic`: the complete content is written to a temporary file in the
target folder, flushed to disk and moved over the target with :func:`os.replace`, so a reader
sees the old file or the new one, never a mixture.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_atomic(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through a temporary file in the same folder.

    The folder is created if needed. The temporary file is flushed to disk and then moved over
    ``path`` with :func:`os.replace`; on any failure (an interrupt included) it is removed and
    ``path`` is left as it was. A file being replaced keeps its permission bits.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    raw = data.encode("utf-8") if isinstance(data, str) else data
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of ``path`` exactly as stored (line endings untranslated)."""
    with open(path, encoding="utf-8", newline="") as handle:
        return handle.read()
