"""Ctrl-C: one stops a command within moments, with one line and status 130; a second ends it at once.

The commands catch the ``KeyboardInterrupt`` that Python raises on SIGINT, stop their work
(a batch: its queued jobs cancelled, its workers ended, :mod:`~toppra_contact.batch.runner`),
say what was done, and exit with 130 (128 + SIGINT, as a shell reports it) without a
traceback. While they do, :func:`exit_at_once` makes a second Ctrl-C end the process at
once. Every file is written whole or not at all (:mod:`~toppra_contact.files`), so whatever
moment either comes, no file is left half-written.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

PROG = "toppra-contact"
#: Stopped by Ctrl-C (SIGINT), as a shell reports it: 128 + 2.
EXIT_INTERRUPTED = 130


def exit_at_once() -> None:
    """From now on a Ctrl-C ends the process at once, status 130 (while a first one is being answered)."""
    signal.signal(signal.SIGINT, lambda *_: os._exit(EXIT_INTERRUPTED))


def interrupted(what: str) -> int:
    """After a Ctrl-C: a second one exits at once; one line ``interrupted: WHAT`` on stderr; status 130."""
    exit_at_once()
    print(f"{PROG}: interrupted: {what}", file=sys.stderr)
    return EXIT_INTERRUPTED


@contextmanager
def answered_after() -> Iterator[None]:
    """A Ctrl-C in the block is answered when the block ends (a second one still exits at once).

    For steps that must happen together: a batch writes a result's files and then counts it as
    done, and a Ctrl-C between the two would leave a whole ``NAME.json`` that its
    ``summary.csv`` does not list. Python's own handler is the one replaced; any other (ignored,
    or a caller's) is left alone, as outside the main thread, where no handler can be set.
    """
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    caught: list[int] = []

    def later(signum: int, frame: object) -> None:
        if caught:
            os._exit(EXIT_INTERRUPTED)
        caught.append(signum)

    signal.signal(signal.SIGINT, later)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if caught:
            raise KeyboardInterrupt
