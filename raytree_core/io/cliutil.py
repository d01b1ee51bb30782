"""What every command line of the project shares (``python -m raytree_core`` and scripts/):
argparse with one-line errors, ``prog: error: what`` on stderr with exit status 2, the check
that an output can be written, and a progress printer. The standard library only (and the
core's errors.py, whose quoting every message that echoes a path or a value goes through)."""

from __future__ import annotations

import argparse
import os
import stat
import sys
import time

from ..errors import LINE_LIMIT, one_line, shown, shown_path


class OneLineParser(argparse.ArgumentParser):
    """argparse with bad arguments reported in one line (what and why) and exit status 2,
    rather than a usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


class UsageError(Exception):
    """Bad input a command line reports in one line (``error``) rather than as a traceback."""


def error(prog: str, what, status: int = 2) -> int:
    """Prints ``prog: error: what`` on stderr, one printable line of at most LINE_LIMIT
    characters; returns the exit status to return from main."""
    print(one_line(f"{prog}: error: {what}", LINE_LIMIT), file=sys.stderr)
    return status


def os_error(prog: str, exc: OSError) -> int:
    """An OSError as ``prog: error: FILE: why`` (exit status 2)."""
    return error(prog, f"{shown_path(exc.filename or '')}: {exc.strerror or exc}")


def check_writable(path: str, what: str, extensions=None) -> str | None:
    """Why ``path`` (given as option ``what``) cannot be written, or None: a wrong extension,
    a folder or a device of that name (it would be replaced, or the write would fail after the
    work), a missing folder or one without write permission. Asked before the work."""
    folder = os.path.dirname(os.path.abspath(path))
    name = shown_path(path)
    if extensions and os.path.splitext(path)[1].lower() not in extensions:
        ext = shown(os.path.splitext(path)[1] or "(none)")
        return f"{name}: {what}: unknown extension {ext} (use {' or '.join(extensions)})"
    try:
        mode = os.stat(path).st_mode
    except OSError:
        mode = None  # a new file (or a dangling symlink): the folder decides
    if mode is not None and stat.S_ISDIR(mode):
        return f"{name}: {what}: is a folder"
    if mode is not None and not stat.S_ISREG(mode):
        return f"{name}: {what}: exists and is not a regular file (a device, a FIFO)"
    if not os.path.isdir(folder):
        return f"{name}: {what}: the folder {shown_path(folder, 60)} does not exist"
    if not os.access(folder, os.W_OK):
        return f"{name}: {what}: the folder {shown_path(folder, 60)} is not writable"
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
