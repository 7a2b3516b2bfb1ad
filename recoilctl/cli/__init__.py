"""cli: the command line -- verbs and flags, their commands, their text for people, and the
console script; ``python -m recoilctl.cli`` runs it as the console script does.
"""

from __future__ import annotations

from typing import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """The command line on ``argv`` (default ``sys.argv[1:]``): its exit status
    (:func:`recoilctl.cli.command_line.main`, imported on use so that this package stays light
    for the console script's interrupt watch)."""
    from recoilctl.cli.command_line import main as command_line

    return command_line(argv)


__all__ = ["main"]
