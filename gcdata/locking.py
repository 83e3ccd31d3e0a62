"""One writer per output folder: ``render``, ``simulate`` and ``gceval run`` hold ``OUT/.gcdata.lock`` while they
write, and a second command into the same folder is refused with one line naming the first (pid, host, command,
start time).

The lock is ``fcntl.flock`` on that file (the well-known advisory-lock pattern; no library wraps it better for one
non-blocking exclusive lock): the kernel drops it when its holder exits in any way, ``kill -9`` included, so a
lock left by a dead process never blocks anyone. The file also records who holds it; a new holder that finds the
record of one that is gone (its pid no longer running on this host) takes over with a warning saying so. The file
is removed on release; since another process may have opened it in between, a holder checks after locking that the
file it locked is still the one at the path (else it locks again) -- the usual guard of delete-on-release locks.
On a file system without ``flock`` the command goes on without the lock, with a warning.
"""
from __future__ import annotations

import errno
import json
import os
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from .errors import LockedError, OutputError
from .imageio import ensure_dir

LOCK_FILE = ".gcdata.lock"

__all__ = ["LOCK_FILE", "output_lock", "LockedError"]


def _describe(rec: dict) -> str:
    started = rec.get("started")
    when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(started)) if isinstance(started, (int, float)) else "?"
    cmd = str(rec.get("command", "?"))
    cmd = cmd if len(cmd) <= 120 else cmd[:120] + "..."
    return f"pid {rec.get('pid', '?')} on {rec.get('host', '?')}, `{cmd}`, started {when}"


def _read_record(fd: int) -> dict:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        rec = json.loads(os.read(fd, 65536).decode("utf-8") or "{}")
        return rec if isinstance(rec, dict) else {}
    except (OSError, ValueError):
        return {}


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, ValueError, TypeError, OverflowError):
        return True  # someone else's process, or a record we cannot judge: assume it runs
    return True


@contextmanager
def output_lock(root: str | os.PathLike, command: str | None = None):
    """Hold the lock of output folder ``root`` for the ``with`` block (the folder is made if needed: OutputError
    naming it where it cannot be); :class:`LockedError` naming the holder when another process holds it.
    Re-entrant within one process for the same folder (a library call inside another)."""
    import fcntl

    root = Path(root)
    key = os.path.realpath(root)
    if key in _HELD:  # the same command locking the same folder again (a library call inside another)
        yield
        return
    ensure_dir(root)
    path = root / LOCK_FILE
    command = command or " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
    fd: int | None  # None: the folder could not be locked (warned), and is written unlocked
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise OutputError(f"{path}: cannot create the output lock ({e.strerror or e})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            holder = _read_record(fd)
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise LockedError(f"{root}: another command is writing here ({_describe(holder)}); wait for it or "
                                  f"use another output folder") from None
            print(f"warning: {path}: cannot lock the output folder ({e.strerror or e}); a second command writing "
                  f"here at the same time would not be detected", file=sys.stderr)
            fd = None
            break
        try:
            mine, now = os.fstat(fd), os.stat(path)
            same = (mine.st_dev, mine.st_ino) == (now.st_dev, now.st_ino)
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder before us removed the file after we opened it: lock the new one
    if fd is not None:
        previous = _read_record(fd)
        host = socket.gethostname()
        if previous.get("pid") is not None:
            gone = previous.get("host") == host and not _alive(previous.get("pid"))
            print(f"warning: {root}: taking over the output lock of {_describe(previous)}, which "
                  f"{'is no longer running' if gone else 'did not release it'}", file=sys.stderr)
        rec = {"pid": os.getpid(), "host": host, "command": command, "started": time.time()}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps(rec, sort_keys=True).encode())
        _HELD.add(key)
    try:
        yield
    finally:
        if fd is not None:
            _HELD.discard(key)
            try:
                path.unlink()  # while still locked: a waiting opener sees a new inode and locks again
            except OSError:
                pass
            os.close(fd)


_HELD: set[str] = set()
