"""The ``recoilctl`` console script: the command line, watched for Ctrl-C from its first line.

The command line imports the stages only once a verb runs; those imports take seconds
(CasADi, python-control, SciPy, Matplotlib), and some of them lose a SIGINT that arrives
meanwhile. The interrupt watch therefore starts here, before every import, and an interrupt
noted during the imports stops the program as soon as they end
(:func:`recoilctl.cli.command_line.main`).
"""

from __future__ import annotations

import sys

from recoilctl.base.interrupts import stop_if, watching

INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT), as shells report it."""


def main() -> int:
    """Run the command line (:func:`recoilctl.cli.command_line.main`) on ``sys.argv``."""
    with watching() as interrupted:
        try:
            from recoilctl.cli import command_line as cli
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
