"""``python -m warpdem ...``: the command line (warpdem.apps.cli), as the ``warpdem`` script."""

import sys

from warpdem.apps.cli import main

sys.exit(main())
