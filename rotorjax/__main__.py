"""``python -m rotorjax``: the command line (same as the ``rotorjax`` script)."""

from .cli._entry import run

run()
