"""What every command line of the project shares (``python -m raytree_core`` and scripts/):
argparse with one-line errors, ``prog: error: what`` on stderr with exit status 2, the check
that an output can be written, and a progress printer. The standard library only."""

from __future__ import annotations

import argparse
import os
import sys
import time


class OneLineParser(argparse.ArgumentParser):
    """argparse with bad arguments reported in one line (what and why) and exit status 2,
    rather than a usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


class UsageError(Exception):
    """Bad input a command line reports in one line (``error``) rather than as a traceback."""


def error(prog: str, what, status: int = 2) -> int:
    """Prints ``prog: error: what`` on stderr; returns the exit status to return from main."""
    print(f"{prog}: error: {what}", file=sys.stderr)
    return status


def os_error(prog: str, exc: OSError) -> int:
    """An OSError as ``prog: error: FILE: why`` (exit status 2)."""
    return error(prog, f"{exc.filename}: {exc.strerror}")


def check_writable(path: str, what: str, extensions=None) -> str | None:
    """Why ``path`` (given as option ``what``) cannot be written, or None: a wrong extension,
    a missing folder or one without write permission. Asked before the work, not after it."""
    folder = os.path.dirname(os.path.abspath(path))
    if extensions and os.path.splitext(path)[1].lower() not in extensions:
        ext = os.path.splitext(path)[1] or "(none)"
        return f"{path}: {what}: unknown extension {ext} (use {' or '.join(extensions)})"
    if not os.path.isdir(folder):
        return f"{path}: {what}: the folder {folder} does not exist"
    if not os.access(folder, os.W_OK):
        return f"{path}: {what}: the folder {folder} is not writable"
    return None


def progress_printer(stream, prog: str = "raytree", delay: float = 2.0, every: float = 1.0):
    """A ``progress(fraction, phase)`` callback writing to ``stream``, only for work longer
    than ``delay`` seconds and at most once every ``every`` seconds."""
    start = time.perf_counter()
    last = [start]

    def show(fraction: float, phase: str) -> None:
        now = time.perf_counter()
        if now - start >= delay and now - last[0] >= every:
            last[0] = now
            stream.write(f"{prog}: {fraction * 100:5.1f}% {phase} ({now - start:.1f} s)\n")
            stream.flush()

    return show


def logger(prog: str):
    """A ``log(message)`` callback: ``prog: message`` on stderr, flushed at once."""

    def log(message) -> None:
        print(f"{prog}: {message}", file=sys.stderr, flush=True)

    return log
