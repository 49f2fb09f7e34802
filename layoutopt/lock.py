"""One writer per results folder: an advisory lock file with the owner's pid and host.

A run that writes a folder (``optimize --out DIR``, ``correspond --out DIR``) holds
``DIR/.layoutopt.lock`` while it works. A second run into the same folder refuses in one line
naming the owner, so two runs can never mix their files (and ``--resume`` never sees a mix). A
lock left by a process that died without removing it (``kill -9``, a crash) is recognised when
the owner ran on this host and its pid is gone, and taken over with a one-line notice; a lock of
another host cannot be checked from here, and is refused like a live one.

The lock file is created with ``O_CREAT | O_EXCL``, atomic on local filesystems and on NFS v3 and
later, so of two runs that start together exactly one gets it.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from pathlib import Path

from layoutopt.errors import LayoutoptError

#: The lock file's name inside the folder it guards.
LOCK = ".layoutopt.lock"


class FolderBusy(LayoutoptError):
    """Another live run holds the folder's lock."""


class FolderLock:
    """The lock of ``folder`` for the duration of a ``with`` block (or :meth:`acquire` /
    :meth:`release`).

    Parameters
    ----------
    folder : Path
        An existing folder.
    command : str
        What holds the lock, recorded in the file (``"optimize"``, ``"correspond"``).

    Raises
    ------
    FolderBusy
        On entering, when a live process (or one of another host) holds the lock.

    Examples
    --------
    >>> with FolderLock(Path("out"), "optimize"):
    ...     write_results(...)
    """

    def __init__(self, folder: Path, command: str):
        self.path = Path(folder) / LOCK
        self.command = command
        self.held = False

    def acquire(self) -> None:
        """Take the lock, taking over a stale one; :class:`FolderBusy` if it is held."""
        me = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command}
        text = json.dumps(me) + "\n"
        for _ in range(3):  # a stale lock taken over by another run between two looks
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                owner = read_owner(self.path)
                if owner is not None and not is_stale(owner):
                    raise FolderBusy(
                        f"{self.path.parent}: in use by {describe(owner)} (lock {self.path}; "
                        "remove it if that run is gone)"
                    ) from None
                if not _claim_stale(self.path, owner):
                    continue  # another run was faster: look at its lock
                what = "an unreadable lock" if owner is None else f"the lock of {describe(owner)}"
                print(
                    f"layoutopt: taking over {what}, which is no longer running ({self.path})",
                    file=sys.stderr,
                )
                continue
            try:
                with os.fdopen(fd, "w") as fh:
                    fh.write(text)
            except BaseException:
                # A signal (or a full disk) between creating and filling it: no half lock stays.
                self.path.unlink(missing_ok=True)
                raise
            self.held = True
            return
        raise FolderBusy(f"{self.path.parent}: another run keeps taking the lock {self.path}")

    def release(self) -> None:
        """Remove the lock file if this object holds it."""
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def read_owner(path: Path) -> dict | None:
    """The owner recorded in a lock file (``pid``, ``host``, ``command``), ``None`` when the file
    is unreadable or half-written (its writer died between creating and filling it)."""
    try:
        owner = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    ok = isinstance(owner, dict) and isinstance(owner.get("pid"), int) and "host" in owner
    return owner if ok else None


def is_stale(owner: dict) -> bool:
    """Whether the lock's owner is known to be gone: it ran on this host and its pid is free."""
    if owner["host"] != socket.gethostname():
        return False
    try:
        os.kill(owner["pid"], 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # a live process of another user
        return False
    return False


def describe(owner: dict) -> str:
    """``layoutopt optimize (pid 123 on host)``."""
    command = owner.get("command", "a run")
    return f"layoutopt {command} (pid {owner['pid']} on {owner['host']})"


def _claim_stale(path: Path, owner: dict | None) -> bool:
    """Remove the stale lock file of ``owner``; ``False`` when another run took it over first.

    The file is renamed away before it is checked, so that a lock another run created meanwhile
    is put back rather than removed; an unreadable lock (a writer between creating and filling
    it, or one that died there) is looked at again after a moment first.
    """
    if owner is None:
        time.sleep(0.2)
        if read_owner(path) is not None:
            return False
    aside = path.with_name(f"{path.name}.{os.getpid()}.stale")
    try:
        os.rename(path, aside)
    except FileNotFoundError:
        return False
    if read_owner(aside) != owner:
        try:
            os.link(aside, path)  # not ours to remove: put it back unless a new one is there
        except FileExistsError:
            pass
        aside.unlink(missing_ok=True)
        return False
    aside.unlink(missing_ok=True)
    return True
