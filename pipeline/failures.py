"""The shapes a run could not finish, each with a one-line reason from its jobs' logs.

With ``--keep-going`` one shape's failing job does not stop the others; at the end, the
Snakefile's ``onerror`` handler names every shape that has no quad evaluation and why, taken
from the last line of its newest log that reports an error (every command ends a failure with one
``...: error: ...`` line on stderr, which the rules write to the job's log).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

#: What a finished shape has: the evaluation of its own quads.
FINISHED = Path("evaluate") / "ours.json"


def failure_reason(logs: Path) -> str:
    """The error line of the newest log in ``logs`` that has one, with the rule's name."""
    found = []
    for log in logs.glob("*.log") if logs.is_dir() else []:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        errors = [ln for ln in lines if "error" in ln.lower()]
        if errors:
            found.append((log.stat().st_mtime, log.stem, errors[-1]))
    if not found:
        return "no job reported an error (interrupted, or not run)"
    _, rule, line = max(found)
    return f"{rule}: {line}"


def unfinished_shapes(results: str | Path, shapes: Iterable[str]) -> dict[str, str]:
    """Shape -> one-line reason, for each of ``shapes`` without ``<results>/<shape>/`` +
    :data:`FINISHED`."""
    results = Path(results)
    return {
        name: failure_reason(results / name / "logs")
        for name in shapes
        if not (results / name / FINISHED).is_file()
    }
