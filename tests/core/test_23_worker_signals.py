"""Signals with worker processes: Ctrl-C to the terminal's process group and SIGTERM to the
caller leave no traceback and no process behind."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX process groups")


def _children(pid):
    """Process ids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry))
    return found


def _workers_of(pid):
    out = []
    for child in _children(pid):
        try:
            with open(f"/proc/{child}/cmdline", "rb") as fh:
                if b"spawn_main" in fh.read():
                    out.append(child)
        except OSError:
            pass
    return out


def _long_render(tmp_path):
    """The CLI on a render of many seconds with 2 worker processes (``--workers 3``: the caller
    is the third), in a process group of its own (as a terminal runs a command), once both
    worker processes are running."""
    with open(os.path.join(ROOT, "blend_samples", "room.json"), encoding="utf-8") as fh:
        spec = json.load(fh)
    spec["camera"]["width"], spec["camera"]["height"] = 1280, 960
    path = tmp_path / "room.json"
    path.write_text(json.dumps(spec))
    cmd = [sys.executable, "-m", "raytree_core", "render", str(path), "-q", "--workers", "3"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(tmp_path / "out.png")],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while len(_workers_of(proc.pid)) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, "the workers never started"
        time.sleep(0.05)
    time.sleep(0.5)  # the workers busy (or still importing): either way they must be quiet
    return proc


def _group_gone(pgid, seconds=10):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_ctrl_c_to_the_process_group_gives_one_line_and_leaves_no_process(tmp_path):
    proc = _long_render(tmp_path)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert err == "raytree: interrupted\n"  # nothing from the workers
    assert _group_gone(proc.pid)


def test_sigterm_to_the_caller_takes_its_workers_quietly(tmp_path):
    proc = _long_render(tmp_path)
    workers = _workers_of(proc.pid)
    proc.send_signal(signal.SIGTERM)  # the caller alone
    # The workers write to the same stderr: it closes when the last of them is gone.
    _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err and "Error" not in err, err
    assert _group_gone(proc.pid)
    assert not any(os.path.exists(f"/proc/{w}") for w in workers)
