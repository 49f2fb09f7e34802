"""The size-estimate guard: refuse a request whose memory estimate exceeds the limit.

Commands that allocate in proportion to what the user asks for (a quad count, an edge length, a
QuadriFlow target, k-means clusters) estimate the memory first, from per-item costs measured on
this project's machines, and refuse in one line naming the estimate and the limit
(:func:`check_memory`), before any work; the limit is ``--max-memory`` or, by default, the memory
the machine has available (:func:`available_memory`). The estimates are of the request's own
arrays, on top of the interpreter and its libraries (about 0.4 GB).
"""

from __future__ import annotations

import os
import re

from layoutopt.errors import ResourceError

#: Peak memory per extracted quad (``layoutopt quads``): 0.81 kB measured at 800k quads on a
#: cube layout of a 1.3k-face sphere (1.08 GB peak, 0.42 GB of it imports), rounded up.
QUAD_BYTES = 1000
#: Peak memory per QuadriFlow output quad (``baseline quadriflow``): QuadriFlow's multigrid
#: hierarchy over the subdivided input; measured 50 kB at 40k quads (2.45 GB peak, 558 s),
#: rounded up.
QUADRIFLOW_QUAD_BYTES = 64_000
#: k-means of ``n`` face normals into ``k`` clusters (``correspond --segments``) holds about
#: three ``(n, k)`` float64 arrays (distances, their argmin and a copy).
KMEANS_BYTES_PER_PAIR = 24

_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def available_memory() -> int:
    """Bytes of memory available to a new allocation: ``MemAvailable`` of ``/proc/meminfo``
    (Linux), else the free physical pages (``os.sysconf``)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def parse_size(text: str) -> int:
    """Bytes of a size such as ``"512M"``, ``"4G"``, ``"1.5GB"`` or ``"1000000"`` (binary units).

    Raises
    ------
    ValueError
        Not a positive size.
    """
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*([kmgt]?)i?b?\s*", text.lower())
    if m is None:
        raise ValueError(f"not a size such as 512M or 4G: {text!r}")
    size = float(m.group(1)) * _UNITS[m.group(2)]
    if not size >= 1:
        raise ValueError(f"must be at least one byte, got {text!r}")
    return int(size)


def format_size(n: float) -> str:
    """``n`` bytes in the largest binary unit that keeps it >= 1 (``"23.3 GB"``); a count
    beyond every unit in scientific notation (``"8.7e+15 TB"``)."""
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TB" if n < 1e4 else f"{n:.1e} TB"


def check_memory(what: str, estimate: float, limit: int | None = None) -> None:
    """Refuse ``what`` when its memory ``estimate`` (bytes) exceeds ``limit``.

    Parameters
    ----------
    what : str
        The request, for the message (``"2000000 quads"``).
    estimate : float
        Estimated bytes (a Python ``int`` of any size, or a float: no overflow).
    limit : int, optional
        Bytes allowed; default :func:`available_memory`.

    Raises
    ------
    ResourceError
        ``"<what> needs about 23.3 GB of memory, over the limit of 19.8 GB (--max-memory;
        default: the memory available)"``.
    """
    given = limit is not None
    limit = available_memory() if limit is None else limit
    if estimate > limit:
        source = "--max-memory" if given else "the memory available; see --max-memory"
        raise ResourceError(
            f"{what} needs about {format_size(float(estimate))} of memory, over the limit of "
            f"{format_size(limit)} ({source})"
        )
