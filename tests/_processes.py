"""The process table, inotify and pidfd (Linux) for tests of launched processes: events to
synchronise on, never sleeps. The timeouts are safety nets against a hang, not speed limits."""

import ctypes
import os
import select
import struct
import subprocess
import time
from pathlib import Path

SAFETY_S = 300
# a compilation cache shared by every run of the suite that sets it (the stress loop of the
# signal and checkpoint tests: its later runs skip the compiles); unset, each test keeps its own
SHARED_CACHE = "JFLEX_TEST_XLA_CACHE"


def xla_cache(own) -> str:
    """The compilation cache for a test's ``jflex`` processes: ``off`` stays off; else the shared
    one if set, else ``own``."""
    return "off" if str(own) == "off" else os.environ.get(SHARED_CACHE) or str(own)


def start_time(pid: int) -> int | None:
    """The process's start time (clock ticks since boot; None when it is gone or a zombie):
    a pid reused by another process has another."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return None if fields[0] in "ZX" else int(fields[19])


def workers_of(launcher: int) -> list[tuple[int, int]]:
    """The launcher's children, each with its start time."""
    kids = [int(c) for c in Path(f"/proc/{launcher}/task/{launcher}/children").read_text().split()]
    return [(k, start_time(k)) for k in kids]


def running_with(marker: str) -> list[str]:
    """Every live process whose command line holds ``marker`` (a zombie's is empty)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
        if marker in cmd:
            found.append(f"{d.name}: {cmd}")
    return found


def carrying(name: str, value: str) -> list[str]:
    """Every live process (not a zombie) whose environment holds ``name=value``: the processes a
    run started, however far they went (its children inherit the variable, and keep it when
    orphaned)."""
    want = f"{name}={value}".encode()
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            env = (d / "environ").read_bytes().split(b"\0")
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
        if want in env and start_time(int(d.name)) is not None:
            found.append(f"{d.name}: {cmd}")
    return found


def ended(pid: int, start: int | None) -> bool:
    t = start_time(pid)
    return t is None or t != start


def wait_ended(pid: int, timeout: float = SAFETY_S) -> None:
    """Block until process ``pid`` (not a child of this one) has ended: its pidfd is readable."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return
    try:
        ready, _, _ = select.select([fd], [], [], timeout)
        assert ready, f"process {pid} still runs after {timeout} s"
    finally:
        os.close(fd)


class Saves:
    """The files renamed into ``folder`` (inotify ``IN_MOVED_TO``): an atomic save's last step."""

    IN_MOVED_TO = 0x80

    def __init__(self, folder: Path):
        libc = ctypes.CDLL(None, use_errno=True)
        self.fd = libc.inotify_init1(os.O_CLOEXEC)
        if self.fd < 0:
            raise OSError(ctypes.get_errno(), "inotify_init1")
        if libc.inotify_add_watch(self.fd, os.fsencode(folder), self.IN_MOVED_TO) < 0:
            os.close(self.fd)
            raise OSError(ctypes.get_errno(), "inotify_add_watch", str(folder))

    def wait_for(self, name: str, proc: subprocess.Popen, timeout: float = SAFETY_S) -> None:
        """Block until ``name`` is saved; fail if ``proc`` ends first (its pidfd) or after ``timeout``."""
        pidfd = os.pidfd_open(proc.pid)
        try:
            deadline = time.monotonic() + timeout
            while True:
                ready, _, _ = select.select([self.fd, pidfd], [], [], max(0.0, deadline - time.monotonic()))
                if self.fd in ready:
                    if name in self._names(os.read(self.fd, 65536)):
                        return
                    continue
                out, err = proc.communicate(timeout=SAFETY_S) if pidfd in ready else ("", "(still running)")
                proc.kill()
                raise AssertionError(f"{name} was not saved (status {proc.poll()}): {err[-2000:]}")
        finally:
            os.close(pidfd)

    @staticmethod
    def _names(buf: bytes) -> list[str]:
        """The file names of the inotify events in ``buf``."""
        names, i = [], 0
        while i < len(buf):
            _wd, _mask, _cookie, size = struct.unpack_from("iIII", buf, i)
            names.append(buf[i + 16:i + 16 + size].rstrip(b"\0").decode())
            i += 16 + size
        return names

    def close(self):
        os.close(self.fd)
