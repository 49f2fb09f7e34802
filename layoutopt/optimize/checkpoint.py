"""The checkpoint format: one JSON file with the whole state of a run and its SHA-256.

:meth:`~layoutopt.optimize.optimizer.Optimizer.save_checkpoint` writes it and
:meth:`~layoutopt.optimize.optimizer.Optimizer.resume` reads it back through
:func:`read_checkpoint`, which checks its completeness and integrity; :func:`first_difference`
names what differs between a checkpoint's configuration and a new run's.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from layoutopt.errors import CheckpointError
from layoutopt.files import json_text
from layoutopt.io import read_json

#: The checkpoint file :meth:`~layoutopt.optimize.optimizer.Optimizer.save_checkpoint` writes in a run's folder.
CHECKPOINT = "checkpoint.json"
CHECKPOINT_FORMAT = "layoutopt-checkpoint"
CHECKPOINT_VERSION = 2
CHECKPOINT_KEYS = ("iteration", "run", "config", "embedding", "adam", "schedule", "history", "best")
#: Configuration fields a resumed run may change: they cap or pace the run, not its iterates
#: (``refine_iterations`` is the cap of a coarse-to-fine run's last level).
RESUMABLE = ("iterations", "checkpoint_every", "refine_iterations")
#: The resumable fields that may only grow: a smaller cap would leave the checkpoint past it.
GROWING = ("refine_iterations", "iterations")


def restart_hint(path: str | Path) -> str:
    """How to get past a checkpoint that cannot be used (ends every :class:`CheckpointError`)."""
    return f"delete {path} or run without --resume to start over"


def read_checkpoint(folder: Path) -> dict:
    """The state stored in ``folder/checkpoint.json``, checked for completeness and integrity.

    Returns
    -------
    dict
        ``iteration``, ``run``, ``config``, ``embedding``, ``adam``, ``schedule``, ``history``,
        ``best`` (see :meth:`~layoutopt.optimize.optimizer.Optimizer.save_checkpoint`).

    Raises
    ------
    CheckpointError
        A missing, empty, truncated, binary or altered file, or one without a required key; the
        one-line message says how to start over.
    """
    path = Path(folder) / CHECKPOINT
    hint = restart_hint(path)
    try:
        data = read_json(path, "checkpoint", CheckpointError)
    except CheckpointError as exc:
        raise CheckpointError(f"{exc}; {hint}") from None
    state = data.get("state") if isinstance(data, dict) else None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a {CHECKPOINT_FORMAT} file; {hint}")
    if state.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: unsupported checkpoint version {state.get('version')!r}; {hint}"
        )
    missing = [k for k in CHECKPOINT_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"{path}: checkpoint has no {missing[0]!r} entry; {hint}")
    if not isinstance(state["run"], dict) or not isinstance(state["config"], dict):
        raise CheckpointError(f"{path}: malformed checkpoint (run or config is not a map); {hint}")
    digest = hashlib.sha256(json_text(state, allow_nan=True).encode()).hexdigest()
    if data.get("checksum") != digest:
        raise CheckpointError(
            f"{path}: checkpoint checksum mismatch (the file was altered); {hint}"
        )
    return state


def json_data(x):
    """``x`` as it reads back from JSON (tuples become lists, numpy values Python numbers)."""
    return json.loads(json_text(x, allow_nan=True))


def first_difference(stored: dict, current: dict, skip: tuple = (), prefix: str = "") -> str | None:
    """The first entry in which two (nested) JSON maps differ, as a one-line phrase, or ``None``.

    Examples
    --------
    >>> first_difference({"a": 1, "w": {"b": 2}}, {"a": 1, "w": {"b": 3}})
    'the checkpoint has w.b=2, this run w.b=3'
    """
    for key in sorted(set(stored) | set(current)):
        if key in skip:
            continue
        name = f"{prefix}{key}"
        a, b = stored.get(key, _MISSING), current.get(key, _MISSING)
        if isinstance(a, dict) and isinstance(b, dict):
            diff = first_difference(a, b, (), f"{name}.")
            if diff is not None:
                return diff
        elif a != b:
            return f"the checkpoint has {name}={a!r}, this run {name}={b!r}"
    return None


class _Missing:
    def __repr__(self) -> str:
        return "(none)"


_MISSING = _Missing()


def shrunk_cap(stored: dict, current: dict) -> str | None:
    """The first iteration cap of :data:`GROWING` that ``current`` lowers below the checkpoint's
    configuration ``stored``, as a one-line phrase, or ``None``.

    Examples
    --------
    >>> shrunk_cap({"iterations": 20}, {"iterations": 10})
    'the checkpoint has iterations=20, this run iterations=10 (an iteration cap may only grow)'
    """
    for key in GROWING:
        a, b = stored.get(key), current.get(key)
        if isinstance(a, int) and isinstance(b, int) and b < a:
            return (
                f"the checkpoint has {key}={a}, this run {key}={b} (an iteration cap may only grow)"
            )
    return None
