"""Writing files safely: atomic writes, results of several files committed together, and path
checks before any work.

Writes go to a temporary file in the target's folder, are flushed to disk and renamed over the
target, so a crash never leaves a half-written result or checkpoint; the file gets the permissions
the user's umask gives (a cluster's collaborators can read results). A result of several files
(a quad mesh and its sidecar, a ``correspond`` folder) is written by :class:`StagedResult`: all
its files into a staging folder, then moved into place together, a manifest (with every file's
SHA-256) last, which readers check with :func:`verify_result`.

Input and output paths are checked before any work (:func:`check_input_file`,
:func:`check_output_file`, :func:`check_output_folder`), so that a folder given as a file, a
device or an unwritable output is one line naming it, not an ``[Errno ...]`` after the work.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from layoutopt.errors import LayoutoptError
from layoutopt.interrupt import deferred


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Raises
    ------
    OSError
        With the target's name (not the temporary file's) in the message.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # A Ctrl-C or SIGTERM (layoutopt.interrupt) between creating the temporary file and
        # naming it would leave it behind: hold them back until the cleanup below knows it.
        with deferred():
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode())


def _numpy_to_python(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def json_text(data: Any, allow_nan: bool = False) -> str:
    """``data`` as indented JSON text; floats keep full precision, numpy values become numbers
    and lists."""
    return json.dumps(data, indent=1, allow_nan=allow_nan, default=_numpy_to_python) + "\n"


def atomic_write_json(path: str | Path, data: Any, allow_nan: bool = False) -> None:
    """Write ``data`` as JSON atomically (see :func:`json_text`)."""
    atomic_write_text(path, json_text(data, allow_nan))


# ---------------------------------------------------------------------------- paths checked first
def _kind(st: os.stat_result) -> str:
    """What a file-system entry that is not a regular file is, for messages."""
    if stat.S_ISDIR(st.st_mode):
        return "a folder"
    if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode):
        return "a device"
    if stat.S_ISFIFO(st.st_mode):
        return "a pipe"
    if stat.S_ISSOCK(st.st_mode):
        return "a socket"
    return "not a regular file"


def check_input_file(
    path: str | Path, what: str, error: type[LayoutoptError] = LayoutoptError
) -> Path:
    """``path`` as a ``Path`` if it is a readable regular file; else ``error`` in one line that
    says what it is instead (missing, a folder, a device such as ``/dev/null``, unreadable).

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the message (``"mesh"``, ``"quad sidecar"``).
    error : type
        The :class:`~layoutopt.errors.LayoutoptError` subclass to raise.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(f"{path}: {what} file not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} file ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: is {_kind(st)}, not a {what} file")
    if not os.access(path, os.R_OK):
        raise error(f"{path}: cannot read {what} file (permission denied)")
    return path


def _writable_folder(folder: Path, target: Path) -> None:
    """Raise ``LayoutoptError`` unless ``folder`` (or its nearest existing ancestor, in which it
    would be created) is a writable folder."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        if probe.is_symlink():  # a dangling link: mkdir would fail with "File exists"
            raise LayoutoptError(f"{target}: cannot write: {probe} is a broken link")
        probe = probe.parent
    if not probe.is_dir():
        raise LayoutoptError(f"{target}: cannot write: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise LayoutoptError(f"{target}: cannot write into {probe} (permission denied)")


def check_output_file(path: str | Path) -> Path:
    """``path`` as a ``Path`` if a result file can be written there (an existing regular file
    is replaced; missing folders are created); else ``LayoutoptError`` in one line. Called
    before the work, so that a bad output never costs the run."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        if path.is_dir():
            raise LayoutoptError(f"{path}: is a folder; give an output file name")
        if not path.is_file():
            raise LayoutoptError(f"{path}: is {_kind(path.stat())}, not a file to write")
    _writable_folder(path.parent, path)
    return path


def check_output_folder(path: str | Path) -> Path:
    """``path`` as a ``Path`` if a results folder can be made or reused there; else
    ``LayoutoptError`` in one line (an existing file of that name, an unwritable parent)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise LayoutoptError(f"{path}: is a file, not a folder (give --out a folder name)")
    _writable_folder(path, path)
    return path


# ---------------------------------------------------------------------------- results of several files
#: Key of a manifest's ``{file name: SHA-256}`` table (:class:`StagedResult`).
MANIFEST_FILES = "files"


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class StagedResult:
    """The files of one result, written into a staging folder and moved into place together.

    Every file goes to :meth:`path` (a staging folder inside ``folder``) while the work runs;
    :meth:`commit` writes the manifest (the caller's JSON plus :data:`MANIFEST_FILES`, the
    SHA-256 of every file) and moves the files into ``folder``: first the old manifest goes (the
    old result is then marked incomplete), then the earlier result's files that this one does
    not have (``owned``: a picture a ``--no-picture`` rerun does not make), then the new files,
    the manifest last. An exception (Ctrl-C, or the SIGTERM the command line turns into one)
    before the commit leaves the previous result untouched and removes the staging folder; one
    during the commit's renames lets them finish first (microseconds), so either the previous
    complete result or the new one is in place, never a mix. After a ``kill -9`` in the commit,
    :func:`verify_result` finds the mix by the manifest's hashes.

    Parameters
    ----------
    folder : str or Path
        Where the result goes (created if missing).
    manifest : str
        File name of the manifest in ``folder`` (a quad mesh's sidecar, ``summary.json``).
    owned : sequence of str
        Every file name a result of this kind may have, to remove the stale ones.

    Examples
    --------
    >>> with StagedResult("out", "summary.json", owned=("a.json", "b.png")) as result:
    ...     atomic_write_json(result.path("a.json"), {"x": 1})
    ...     result.commit({"what": "example"})
    """

    def __init__(self, folder: str | Path, manifest: str, owned: Sequence[str] = ()):
        self.folder = Path(folder)
        self.manifest = manifest
        self.owned = tuple(owned)
        self.staging: Path | None = None

    def __enter__(self) -> StagedResult:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.staging = Path(tempfile.mkdtemp(dir=self.folder, prefix=f".{self.manifest}."))
        except OSError as exc:
            raise OSError(exc.errno, f"cannot write {self.folder}: {exc.strerror}") from None
        return self

    def __exit__(self, *exc) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def path(self, name: str) -> Path:
        """Where to write the result's file ``name`` (in the staging folder)."""
        if self.staging is None:
            raise RuntimeError("StagedResult.path outside its with block")
        return self.staging / name

    def commit(self, data: dict, allow_nan: bool = False) -> Path:
        """Write the manifest ``data`` (plus the files' hashes) and move every file into place.

        Returns
        -------
        Path
            The manifest in ``folder``.
        """
        staged = sorted(p.name for p in self.staging.iterdir() if p.name != self.manifest)
        hashes = {name: file_sha256(self.staging / name) for name in staged}
        atomic_write_json(self.staging / self.manifest, {**data, MANIFEST_FILES: hashes}, allow_nan)
        stale = [n for n in self.owned if n not in hashes and n != self.manifest]
        steps = [lambda: (self.folder / self.manifest).unlink(missing_ok=True)]
        steps += [lambda n=n: (self.folder / n).unlink(missing_ok=True) for n in stale]
        steps += [lambda n=n: _move(self.staging / n, self.folder / n) for n in staged]
        steps.append(lambda: _move(self.staging / self.manifest, self.folder / self.manifest))
        done = 0
        try:
            for step in steps:
                step()
                done += 1
        except OSError as exc:
            raise OSError(exc.errno, f"cannot write {self.folder}: {exc.strerror}") from None
        except BaseException:
            # An interruption between two renames: finish them, so the folder holds one result.
            for step in steps[done:]:
                step()
            raise
        return self.folder / self.manifest


def _move(src: Path, dst: Path) -> None:
    """Rename ``src`` over ``dst``; nothing when ``src`` is gone (moved already, by a step that an
    interruption cut short after its rename)."""
    if src.exists():
        os.replace(src, dst)


def verify_result(
    manifest: str | Path, data: Any, names: Sequence[str], error: type[LayoutoptError]
) -> None:
    """Check that the files ``names`` beside ``manifest`` are those it lists (by SHA-256).

    A result written by :class:`StagedResult` and then interrupted by ``kill -9`` during its
    commit, or whose files were replaced by another run, is refused in one line.

    Parameters
    ----------
    manifest : str or Path
        The manifest file (its ``data`` already parsed).
    data : dict
    names : sequence of str
        The files to check, in the manifest's folder. A manifest that lists one file stands
        for a renamed pair (``Q.obj`` and ``Q.quads.json`` both renamed) too.
    error : type
    """
    manifest = Path(manifest)
    table = data.get(MANIFEST_FILES) if isinstance(data, dict) else None
    if not isinstance(table, dict):
        raise error(f"{manifest}: lists no file hashes (written before this version: rerun it)")
    for name in names:
        expected = table.get(name)
        if expected is None and len(table) == 1:
            (expected,) = table.values()
        path = check_input_file(manifest.parent / name, "result", error)
        if expected != file_sha256(path):
            raise error(
                f"{path}: is not the file {manifest.name} describes (an interrupted or another "
                "run's write); rerun the command that made it"
            )
