"""``python -m rotorjax.cli``: the command line (same as the ``rotorjax`` script)."""

from ._entry import run

run()
