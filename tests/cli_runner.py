"""``toppra-contact ARGS`` run in this process, answered as ``subprocess.run(..., capture_output=True, text=True)``.

A fresh ``python -m toppra_contact.cli`` spends about 3 s importing toppra, SciPy and
Matplotlib before it plans anything; most tests of the command line look only at its exit
status, what it prints and the files it writes, and for those :func:`run_cli` calls
:func:`toppra_contact.cli.main` here instead. What the process would have:

- stdout and stderr: file descriptors 1 and 2 are pointed at files of their own for the call
  (so that what C++ code writes there, urdfdom's parse errors, is captured too, in order), and
  ``sys.stdout``/``sys.stderr`` write through to them, as UTF-8; read back as ``text=True``
  reads a pipe (the locale's encoding, universal newlines);
- the exit status: what ``main`` returns, or its ``SystemExit`` (argparse, ``--help``) as the
  interpreter turns it into one; an exception that escapes is printed as a traceback, status 1;
- warnings: Python's default filters (not pytest's), shown on stderr as the interpreter shows them;
- logging: no handler of pytest's on the root logger, so that a record reaches stderr as
  logging's last resort would write it in a bare process; the ``toppra`` logger's level restored;
- the working directory (``cwd``), the environment, the SIGINT handler and the robustness grid's
  plans (a module cache) as they were before the call.

One thing is shared on purpose: a process that has loaded the compiled TOPP-RA passes keeps them
(:func:`toppra_contact.planning.passes.compiled_pays`), and both passes give the same results to
the last bit (tests/test_passes.py); only the printed solve time, which no test compares, differs.

``CLI_RUNNER_COMPARE=1 pytest tests/test_cli.py`` runs every call both ways and asserts that they
answer the same (:func:`same_as_a_process`; the solve's timings masked): how a conversion is checked. (The
process runs after the in-process call: a command whose answer depends on what an earlier run of it
wrote, ``batch --resume`` or a second batch into one folder, answers differently the second time, and
is checked by its test alone.)

:func:`run_script` runs ``python scripts/NAME.py ARGS`` here the same way (the script as ``__main__``).

Where the process itself is what a test is about (signals, Ctrl-C, the console script, its start-up,
a closed stdout, the environment), the test keeps a real process.
"""

from __future__ import annotations

import io
import locale
import logging
import os
import re
import signal
import subprocess
import sys
import tempfile
import traceback
import warnings
from collections.abc import Sequence


def _default_warning_filters() -> None:
    """The filters of a plain ``python`` (no -W, no PYTHONWARNINGS): what a subprocess would apply."""
    warnings.resetwarnings()
    for category in (ResourceWarning, ImportWarning, PendingDeprecationWarning, DeprecationWarning):
        warnings.filterwarnings("ignore", category=category)
    warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _exit_status(code) -> int:
    """The status the interpreter gives ``sys.exit(code)`` (printing a message that is not a number)."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


def _read(handle) -> str:
    handle.seek(0)
    return io.TextIOWrapper(io.BytesIO(handle.read()), encoding=locale.getpreferredencoding(False)).read()


def run_cli(*args, cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """``toppra-contact ARGS`` (each argument ``str()``-ed) in this process, as ``subprocess.run`` answers it."""
    from toppra_contact.cli import main

    argv = [str(a) for a in args]
    answer = _answer(["toppra-contact", *argv], lambda: main(argv), cwd)
    if os.environ.get("CLI_RUNNER_COMPARE"):
        same_as_a_process(argv, cwd, answer)
    return answer


def run_script(script: str | os.PathLike, *args, cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """``python SCRIPT ARGS`` in this process: the script run as ``__main__`` (``runpy.run_path``) with
    ``sys.argv = [SCRIPT, *ARGS]``, answered as :func:`run_cli` answers (its ``sys.exit`` is the status).
    The scripts in scripts/ import the package and call one ``main``; their own start-up is theirs alone."""
    import runpy

    argv = [str(script), *map(str, args)]

    def call():
        saved = sys.argv
        sys.argv = list(argv)
        try:
            runpy.run_path(argv[0], run_name="__main__")
        finally:
            sys.argv = saved

    return _answer(["python", *argv], call, cwd)


def _answer(command: list[str], call, cwd: str | os.PathLike | None) -> subprocess.CompletedProcess:
    """Run ``call()`` here as a process would run it (the module docstring): its status and output."""
    from toppra_contact.batch import robustness

    toppra_logger = logging.getLogger("toppra")
    root = logging.getLogger()
    saved = dict(
        cwd=os.getcwd(), environ=dict(os.environ), sigint=signal.getsignal(signal.SIGINT),
        level=toppra_logger.level, handlers=list(root.handlers), streams=(sys.stdout, sys.stderr),
    )
    robustness._PLANS.clear()
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        fds = os.dup(1), os.dup(2)
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        sys.stdout = io.TextIOWrapper(open(1, "wb", buffering=0, closefd=False), encoding="utf-8", write_through=True)
        sys.stderr = io.TextIOWrapper(open(2, "wb", buffering=0, closefd=False), encoding="utf-8", errors="backslashreplace",
                                      write_through=True)
        root.handlers = []
        try:
            with warnings.catch_warnings():
                _default_warning_filters()
                warnings.showwarning = _show_warning
                if cwd is not None:
                    os.chdir(cwd)
                try:
                    status = _exit_status(call())
                except SystemExit as exc:
                    status = _exit_status(exc.code)
                except KeyboardInterrupt:
                    raise
                except BaseException:  # as the interpreter reports an uncaught exception
                    traceback.print_exc()
                    status = 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            sys.stdout, sys.stderr = saved["streams"]
            os.dup2(fds[0], 1)
            os.dup2(fds[1], 2)
            os.close(fds[0])
            os.close(fds[1])
            os.chdir(saved["cwd"])
            os.environ.clear()
            os.environ.update(saved["environ"])
            signal.signal(signal.SIGINT, saved["sigint"])
            toppra_logger.setLevel(saved["level"])
            root.handlers = saved["handlers"]
            robustness._PLANS.clear()
        return subprocess.CompletedProcess(command, status, _read(out), _read(err))


#: Timings, which differ from run to run: ``"solve_seconds": 0.0053``, ``"timings": {...}``, ``TOPP-RA in 0.063 s``.
TIMINGS = [
    (re.compile(r'("[a-z_]*seconds": )[-+0-9.e]+'), r"\1<t>"),
    (re.compile(r'"timings": \{[^{}]*\}'), '"timings": <t>'),
    (re.compile(r"\bin [0-9.]+(e-?\d+)? s\b"), "in <t> s"),
]


def masked(text: str) -> str:
    for pattern, replacement in TIMINGS:
        text = pattern.sub(replacement, text)
    return text


def same_as_a_process(args: Sequence, cwd: str | os.PathLike | None = None,
                      here: subprocess.CompletedProcess | None = None) -> None:
    """Assert that ``run_cli(*args)`` (or its answer ``here``) is what ``python -m toppra_contact.cli ARGS``
    answers: the same status, and the same stdout and stderr but for the timings (:data:`TIMINGS`)."""
    real = subprocess.run([sys.executable, "-m", "toppra_contact.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)
    here = run_cli(*args, cwd=cwd) if here is None else here
    assert (here.returncode, masked(here.stdout), masked(here.stderr)) == (
        real.returncode, masked(real.stdout), masked(real.stderr)), (args, here, real)
