"""Loading a study: its file (or the built-in default) read, overridden and validated."""

from __future__ import annotations

import tomllib
from pathlib import Path

from recoilctl.study.default_study import DEFAULT_STUDY
from recoilctl.study.overrides import apply_override, switch_kind
from recoilctl.study.parsing import parse_study
from recoilctl.study.schema import Study, StudyError


def load_study(path: str | Path | None = None, overrides: tuple[str, ...] = ()) -> Study:
    """Read, override and validate a study; ``None`` means the built-in default study.

    ``overrides`` are ``dotted.key=value`` assignments (:func:`apply_override`). One that
    switches ``controller.kind`` leaves out the file's controller settings the new kind does
    not take (the old kind's gains, preset and options); settings given as overrides are
    always validated.

    Raises
    ------
    StudyError
        For an unreadable file, invalid TOML, or any invalid key or value.
    """
    if path is None:
        text, base, source = DEFAULT_STUDY, Path("."), "built-in default study"
    else:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise StudyError(f"{path}: cannot read study file ({err.strerror or err})") \
                from None
        base, source = path.parent, str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{source}: invalid TOML ({err})") from None
    controller = data.get("controller")
    file_kind = controller.get("kind") if isinstance(controller, dict) else None
    given = {apply_override(data, assignment) for assignment in overrides}
    if ("controller", "kind") in given:
        switch_kind(data, file_kind=file_kind, given=given)
    return parse_study(data, base=base, source=source)
