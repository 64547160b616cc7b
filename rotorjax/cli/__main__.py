"""``python -m rotorjax.cli``: the command line (same as the ``rotorjax`` script)."""

import sys

from . import main

sys.exit(main())
