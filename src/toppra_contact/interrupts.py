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
