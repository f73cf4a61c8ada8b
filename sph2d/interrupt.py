"""Ctrl-C and SIGTERM as a request to stop at the next safe point.

Python runs a signal handler between bytecodes. A handler that raises
``KeyboardInterrupt`` while a numba function is running makes the dispatcher return
"a result with an exception set" (``SystemError``), and one that raises in the middle
of writing a file leaves half a file. So while :func:`deferred` is active, SIGINT and
SIGTERM only record that a stop was asked for; the program looks at :func:`requested`
where stopping is safe (between set-up phases, after each step, after an output) and
stops there. A second signal means "now": it raises ``KeyboardInterrupt`` at once.
"""
from __future__ import annotations

import contextlib
import signal
import threading

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"signum": None, "depth": 0}


def _handler(signum, frame):
    if _state["signum"] is not None:
        raise KeyboardInterrupt   # the second signal: stop now
    _state["signum"] = signum


def requested() -> int | None:
    """The signal number that asked for a stop (None: no stop asked for)."""
    return _state["signum"]


def name() -> str:
    """'SIGINT' or 'SIGTERM' for the signal that asked for the stop ('' if none)."""
    s = _state["signum"]
    return signal.Signals(s).name if s is not None else ""


@contextlib.contextmanager
def deferred():
    """Within this block SIGINT/SIGTERM set the stop request instead of raising.

    Nested blocks share one request; the outermost one restores the handlers it found.
    Off the main thread (signals cannot be caught there) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _state["depth"] == 0
    old = {}
    if outer:
        _state["signum"] = None
        old = {s: signal.signal(s, _handler) for s in _SIGNALS}
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if outer:
            for s, h in old.items():
                signal.signal(s, h)
            _state["signum"] = None
