"""The command line as a process: ``python -m rotorjax``, ``python -m rotorjax.cli`` and the
``rotorjax`` script run :func:`run`.

A process that imported JAX spends a good part of a second after its last line ending Python
(freeing every module, then the XLA client with its compiled programs and thread pools, and the
MLIR contexts): about as long as a short command's own work from the stored program. Nothing
of it is seen by the user, so :func:`exit_process` ends the process once everything it wrote
is out: the ``atexit`` handlers run (JAX's, ``logging``'s, a caller's), stdout and stderr are
flushed, and the process exits with the command's status without that teardown. Where that
cannot be known to be safe (a stream that cannot be flushed, a thread still running, a profiler
or tracer that writes its record after the command) the process exits as usual.
"""

from __future__ import annotations

import atexit
import os
import sys
import threading


def _can_end_now() -> bool:
    """Nothing left to do after the ``atexit`` handlers: no other thread that Python would wait
    for, no profiler or tracer (``python -m cProfile -m rotorjax ...`` writes its profile after
    the command returns)."""
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return False
    main = threading.main_thread()
    return all(t is main or t.daemon or not t.is_alive() for t in threading.enumerate())


def exit_process(code: int):
    """End the process with exit status ``code`` (an int, 0 ... 255), as ``sys.exit(code)`` would:
    the ``atexit`` handlers run and stdout and stderr are flushed, then the process ends without
    Python's teardown of its modules (see the module docstring); where that is not safe, through
    ``sys.exit(code)``. Does not return."""
    if not (isinstance(code, int) and 0 <= code <= 255) or not _can_end_now():
        sys.exit(code)
    atexit._run_exitfuncs()  # noqa: SLF001 - as the interpreter's exit would; each runs once
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # e.g. a pipe closed early: the interpreter reports it as usual
            sys.exit(code)
    if not _can_end_now():  # an atexit handler started a thread
        sys.exit(code)
    os._exit(code)


def run():
    """The ``rotorjax`` script: :func:`rotorjax.cli.main` on ``sys.argv[1:]``, its status the
    process' exit status (:func:`exit_process`)."""
    from . import main

    exit_process(main())
