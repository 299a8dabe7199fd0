"""What the command line's options take: one converter per kind of value, for every command.

``plan``, ``verify`` and ``check`` (:mod:`~toppra_contact.cli`), ``batch`` and ``sweep``
(:mod:`~toppra_contact.batch.command`) and ``run`` (:mod:`~toppra_contact.drivers.command`) all take
their numbers through these, so that one kind of value is refused in one wording:
``argument --gridpoints: must be a whole number of gridpoints, 10 to 50000, got abc`` where argparse
would say ``invalid int value: 'abc'``. A NaN or an infinity is refused wherever the option is a
physical quantity (none of these options gives either a meaning). Ranges that the task file and the
Python API share (the gridpoints' 10 to 50000, an export rate's 100 000 Hz) stay their checks', with
their own errors: here only what makes a value a value of its kind.

No NumPy here: ``--help`` imports this.
"""

from __future__ import annotations

import argparse
import math

#: task.MIN_GRIDPOINTS, task.MAX_GRIDPOINTS, for the message (tests/test_cli_startup.py checks that they agree).
GRIDPOINTS = (10, 50_000)


def number(text: str, expected: str) -> float:
    """``text`` as a float, or the usage error saying what was ``expected`` (argparse would name the function)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text}") from None


def whole(text: str, expected: str) -> int:
    """``text`` as an int (digits, no point or exponent), or the usage error saying what was ``expected``."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text}") from None


def positive_int(text: str) -> int:
    """An integer >= 1 (``--substeps``, verify's ``--jobs``)."""
    value = whole(text, "a positive integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def gridpoints(text: str) -> int:
    """A whole number (``--gridpoints``); its range is the task's ``[solver] gridpoints``' (a TaskError)."""
    return whole(text, f"a whole number of gridpoints, {GRIDPOINTS[0]} to {GRIDPOINTS[1]}")


def jobs(text: str) -> int:
    """A whole number (``batch``'s and ``sweep``'s ``--jobs``, where 0 means this process; below 0 is a BatchError)."""
    return whole(text, "a whole number of worker processes (0: plan in this process)")


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    value = number(text, "a finite number >= 0")
    if not 0.0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = number(text, "a finite number > 0")
    if not 0.0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def rate(text: str) -> float:
    """A finite number of Hz (``--rate``); the range (0, 100 000] and whether it resolves the plan are the export's
    (an ExportError, as ``plan.export``'s from Python)."""
    expected = "a rate in Hz, a finite number"
    value = number(text, expected)
    if not abs(value) < math.inf:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text}")
    return value


def finite(text: str) -> float:
    """A finite number of either sign."""
    value = number(text, "a finite number")
    if not abs(value) < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def gains(text: str) -> tuple[float, ...]:
    """One or two finite numbers >= 0, comma-separated (``--stiffness KT[,KR]``, ``--damping DT[,DR]``)."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()  # not numbers: refused below, with the whole text
    if not 1 <= len(values) <= 2 or not all(0.0 <= v < math.inf for v in values):
        raise argparse.ArgumentTypeError(f"must be one or two finite numbers >= 0, comma-separated, got {text}")
    return values
