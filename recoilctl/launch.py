"""The ``recoilctl`` console script: the command line, watched for Ctrl-C from its first line.

Importing the command line takes seconds (CasADi, python-control, SciPy, Matplotlib), and some
of those imports lose a SIGINT that arrives meanwhile. The interrupt watch therefore starts
before them, and an interrupt noted during the imports stops the program as soon as they end.
"""

from __future__ import annotations

import sys

from recoilctl.interrupts import stop_if, watching

INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT), as shells report it."""


def main() -> int:
    """Run the command line (:func:`recoilctl.cli.main`) on ``sys.argv``."""
    with watching() as interrupted:
        try:
            from recoilctl import cli  # the seconds-long import, watched (module docstring)
            stop_if(interrupted)
        except BaseException:
            # An extension module interrupted while it initialises fails to import instead.
            if not interrupted():
                raise
            print("recoilctl: interrupted; nothing was written", file=sys.stderr)
            return INTERRUPTED
        return cli.main()


if __name__ == "__main__":
    sys.exit(main())
