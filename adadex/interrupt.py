"""Ctrl-C that always ends a run. Python raises KeyboardInterrupt wherever the main thread is when the signal
lands; inside a finalizer or a callback from C++ it is printed as "Exception ignored" and the run goes on. The
handler installed by run.py also records the request, and the training loops `check()` it once per batch."""

from __future__ import annotations

import signal
import threading

_REQUESTED = threading.Event()


def _handler(signum, frame) -> None:  # noqa: ARG001 - the signal module's signature
    _REQUESTED.set()
    raise KeyboardInterrupt


def install() -> None:
    """In the main thread of the process that runs the jobs (run.py)."""
    signal.signal(signal.SIGINT, _handler)


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came and its first KeyboardInterrupt was swallowed."""
    if _REQUESTED.is_set():
        raise KeyboardInterrupt
