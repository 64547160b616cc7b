"""``python -m rotorjax``: the command line (same as the ``rotorjax`` script)."""

import sys

from .cli import main

sys.exit(main())
