"""SIGINT and SIGTERM while a command runs: raised in the main thread, and raised again
where Python dropped them.

A signal handler's exception raised while the interpreter is inside a ctypes callback
(numba compiling a kernel calls back into Python through llvmlite) is printed as "Exception
ignored" and dropped: the run would go on as if never signalled. So each handler also
records its signal, and the score loop calls `check` after every record.
"""

from __future__ import annotations

import contextlib
import signal

#: Signals whose handler ran during the current command (cleared when it starts and ends).
_RECEIVED: list = []


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that the run unwinds as on Ctrl-C: a whole-file
    output's temporary file is removed, the workers are stopped."""


def _raise(signum, frame):
    _RECEIVED.append(signum)
    check()


def check() -> None:
    """Raise the interrupt of the signals received during the command (``Terminated`` if
    SIGTERM is among them): in a handler, and where Python dropped a handler's exception
    (see the module docstring); nothing when none was received."""
    if _RECEIVED:
        raise Terminated() if signal.SIGTERM in _RECEIVED else KeyboardInterrupt()


@contextlib.contextmanager
def raised_as_interrupts():
    """Raise ``Terminated`` on SIGTERM and ``KeyboardInterrupt`` on SIGINT while the block
    runs (main thread only; elsewhere signals stay as they are)."""
    old = {}
    try:
        for number in (signal.SIGINT, signal.SIGTERM):
            old[number] = signal.signal(number, _raise)
    except ValueError:  # not the main thread
        yield
        return
    _RECEIVED.clear()
    try:
        yield
    finally:
        _RECEIVED.clear()
        for number, handler in old.items():
            signal.signal(number, handler)
