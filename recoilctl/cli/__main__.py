"""``python -m recoilctl.cli``: the console script (:func:`recoilctl.cli.launch.main`)."""

import sys

from recoilctl.cli.launch import main

sys.exit(main())
