"""Command-line interface ``rotorjax``. It parses, calls the Python API and prints; no physics here.

One module per command (``add_parser(subparsers)`` and ``run(args) -> int``). A user's error
(a :class:`ValueError`, or an :class:`OSError` about a file or folder they named) ends in one
line ``rotorjax: error: ...`` on stderr and exit status 2; any other exception is a bug and
propagates with its traceback.

The command modules import the API where a command runs (in ``run``), not at their import:
``rotorjax --help``, ``rotorjax COMMAND --help``, ``params`` and ``scenarios`` import no JAX.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from . import (_campbell, _modes, _params, _reproduce, _scenarios, _sensitivity, _simulate, _spr, _stability,
               _sweep, _tune)
from . import _compare, _identify, _level1, _margins, _response, _ucs
from .. import __version__
from .._config import checks_without_callbacks, use_compilation_cache
from ._output import check_output_file, error, notice
from ._parsing import _Parser, parse_range, parse_sets

EXIT_USAGE = 2

_COMMANDS = (_params, _simulate, _sweep, _stability, _tune, _sensitivity, _campbell, _spr, _modes, _scenarios,
             _reproduce, _response, _margins, _identify, _compare, _ucs, _level1)

# OSErrors about a path: a file the user named is missing, is a folder, cannot be written, ...
_PATH_ERRORS = (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError)


def build_parser() -> argparse.ArgumentParser:
    """The ``rotorjax`` parser with every command; usage errors raise :class:`ValueError`."""
    p = _Parser(prog="rotorjax", description="Rotors on active magnetic bearings with Adaptive Disturbance Rejection.")
    p.add_argument("--version", action="version", version=f"rotorjax {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    for command in _COMMANDS:
        command.add_parser(sub)
    return p


def _is_user_error(exc: BaseException) -> bool:
    """A bad option or value, or a file or folder problem: reported in one line, not a traceback."""
    return isinstance(exc, (ValueError, *_PATH_ERRORS)) or type(exc) is OSError


def main(argv=None) -> int:
    """Run ``rotorjax ARGV...`` (default ``sys.argv[1:]``); return the exit status.

    0 on success (``--help`` and ``--version`` included: the exit status is returned, not raised); 2 (one line
    ``rotorjax: error: ...`` on stderr) for a usage or input error, or without a command (after
    the help text). Other exceptions propagate.
    """
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        if not getattr(args, "command", None):
            parser.print_help()
            error("no command given (the commands are listed above)")
            return EXIT_USAGE
        if getattr(args, "plot", None) is not None:
            check_output_file(args.plot, "--plot")
        if getattr(args, "save_system", None) is not None:
            check_output_file(args.save_system, "--save-system", ".toml")
        use_compilation_cache()
        checks_without_callbacks()
        started = time.time()
        code = args.func(args)
        plot = getattr(args, "plot", None)
        if code == 0 and plot is not None and os.path.isfile(plot) and os.path.getmtime(plot) >= started - 1:
            notice(args, plot)  # every command's figure, named where it was written
        return code
    except BrokenPipeError:
        # output piped into e.g. `head`, which closed early: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, OSError) as exc:
        if not _is_user_error(exc):
            raise
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        error(msg)
        return EXIT_USAGE


__all__ = ["EXIT_USAGE", "build_parser", "main", "parse_range", "parse_sets"]
