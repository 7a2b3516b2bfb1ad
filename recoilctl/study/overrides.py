"""Command-line overrides of a study: ``--set dotted.key=value`` applied to its TOML data.

:func:`apply_override` sets one key (the value read as TOML, else as a string);
:func:`switch_kind` leaves out the file's settings of the old kind when an override switches
``controller.kind``.
"""

from __future__ import annotations

import tomllib
from typing import Any

from recoilctl.design import registry
from recoilctl.study.schema import StudyError


def _key_path(key: str, assignment: str) -> list[str]:
    """A dotted TOML key as its parts (quoted parts may hold dots: ``campaign."plant.m"``)."""
    try:
        node: Any = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        raise StudyError(f"--set {assignment}: {key!r} is not a dotted key") from None
    parts = []
    while isinstance(node, dict):
        (part, node), = node.items()
        parts.append(part)
    return parts


def apply_override(data: dict[str, Any], assignment: str) -> tuple[str, ...]:
    """Apply one ``--set dotted.key=value`` to parsed TOML data (value parsed as TOML).

    Values that are not valid TOML are taken as strings, so ``--set plant.model=quad3d``
    works without quotes. Returns the key path that was set.
    """
    key, sep, text = assignment.partition("=")
    if not sep or not key.strip():
        raise StudyError(f"--set {assignment}: expected dotted.key=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    parts = _key_path(key.strip(), assignment)
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise StudyError(f"--set {assignment}: {'.'.join(parts[:i + 1])} is not a table")
        node = child
    node[parts[-1]] = value
    return tuple(parts)


def switch_kind(data: dict[str, Any], *, file_kind: Any, given: set[tuple[str, ...]]
                ) -> None:
    """After ``--set controller.kind=...``, leave out the file's settings of the old kind.

    The file's gains, preset and settings that the new kind does not take are dropped; those
    given on the command line stay, so that a gain the user set for the new kind that it
    does not take is still reported.

    Parameters
    ----------
    data : dict
        Parsed TOML with the overrides applied, changed in place.
    file_kind : object
        ``controller.kind`` as the file gave it, before the overrides.
    given : set of tuple of str
        The key paths the overrides set (:func:`apply_override`).
    """
    table = data.get("controller")
    if not isinstance(table, dict):
        return
    try:
        new = registry.kind(table.get("kind"))
    except registry.UnknownKindError:
        return  # reported when the table is validated
    if new.name == file_kind:
        return

    def from_file(*path: str) -> bool:  # not set, nor inside a table set, on the command line
        return not any(path[:len(g)] == g for g in given)

    own = {o.name for o in new.options}
    for key in list(table):
        if key in ("kind", "rate_hz", "saturate", "anti_windup"):
            continue
        if key == "gains" and isinstance(table[key], dict):
            for name in list(table[key]):
                if name not in new.gains and from_file("controller", "gains", name):
                    del table[key][name]
        elif key == "preset" and not new.presets and from_file("controller", key):
            del table[key]
        elif key not in own and key not in ("gains", "preset") and from_file("controller", key):
            del table[key]
