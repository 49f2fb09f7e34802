"""Thin Snakemake-facing scripts, one per rule; each reads and writes only files.

Every script's ``main`` runs through :func:`run_script`: bad input ends in one stderr line naming
the problem and exit status 2, like the ``layoutopt`` command line.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from layoutopt.errors import LayoutoptError

EXIT_BAD_INPUT = 2


def run_script(name: str, body: Callable[[], None]) -> int:
    """Run ``body``; a project error or an ``OSError`` becomes ``name: error: ...`` and exit 2."""
    try:
        body()
    except (LayoutoptError, OSError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0
