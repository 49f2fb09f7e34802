"""What a run reports while it goes: its stages and the iterations of each optimization.

On a terminal each optimization gets a tqdm bar (energy and step in its postfix) and each stage
(remeshing a level, moving the embedding to the next) a line above it; when stderr is not a
terminal (a pipeline's log, a batch job's output) a bar's carriage returns would pile up, so
every stage and every optimization is one line when it starts and one when it ends.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO


class Progress:
    """Stage lines and iteration bars on ``stream`` (stderr by default); silent when not
    ``enabled``.

    Examples
    --------
    >>> progress = Progress()
    >>> progress.stage("level 0: remeshing to about 6000 faces")
    >>> with progress.iterations("level 0", total=200) as tick:
    ...     opt.run(callback=tick)
    """

    def __init__(self, enabled: bool = True, stream: TextIO | None = None):
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream

    @property
    def terminal(self) -> bool:
        isatty = getattr(self.stream, "isatty", None)
        return bool(isatty and isatty())

    def stage(self, text: str) -> None:
        """One line: ``layoutopt: TEXT``."""
        if self.enabled:
            print(f"layoutopt: {text}", file=self.stream, flush=True)

    @contextmanager
    def iterations(
        self, label: str, total: int, initial: int = 0
    ) -> Iterator[Callable[[dict], None]]:
        """The block runs an optimization of up to ``total`` iterations (``initial`` of them done
        before, for a resumed run); yields the callback to give each iteration's record."""
        if not self.enabled:
            yield _ignore
            return
        if self.terminal:
            from tqdm import tqdm

            bar = tqdm(
                total=total, initial=initial, desc=label, unit="it", leave=False, file=self.stream
            )

            def tick(rec: dict) -> None:
                bar.update(1)
                bar.set_postfix(E=f"{rec['energy']:.5g}", step=f"{rec['step']:.1e}")

            try:
                yield tick
            finally:
                bar.close()
            return
        done = {"n": initial, "energy": None}

        def count(rec: dict) -> None:
            done["n"] += 1
            done["energy"] = rec["energy"]

        start = time.perf_counter()
        self.stage(f"{label}: optimizing, up to {total} iterations (from {initial})")
        yield count
        energy = "" if done["energy"] is None else f", energy {done['energy']:.6g}"
        seconds = time.perf_counter() - start
        self.stage(f"{label}: done at iteration {done['n']}{energy} ({seconds:.1f} s)")


def _ignore(rec: dict) -> None:
    """The callback of a silent :class:`Progress`."""
