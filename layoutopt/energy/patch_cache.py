"""Reuse of the last :class:`~layoutopt.energy.patch_system.PatchSystem` while an overlay's
combinatorics stay put."""

from __future__ import annotations

import numpy as np

from layoutopt.energy.patch_system import PatchSystem


class PatchSystemCache:
    """The last :class:`PatchSystem` built, reused while the overlay's combinatorics stay put.

    Everything a :class:`PatchSystem` holds is a function of its inputs ``Fo``, ``patch_of_face``,
    ``corner_mask``, ``num_vertices``, ``num_patches`` and ``tjunction_patch`` alone (never of positions), so an
    evaluation whose inputs are equal to the last build's, entry for entry, gets that system back;
    any difference builds a new one, after dropping the last. A build that fails (an invalid
    patch) raises and leaves the cache empty.

    In an optimization run the combinatorics of the overlay change at almost every iteration
    (most patches gain or lose an overlay vertex from one iteration to the next:
    ``docs/measurements.md``), so the cache pays off where one embedding's combinatorics are evaluated again:
    finite-difference checks, repeated evaluations, line searches with tiny steps.

    Attributes
    ----------
    hits, builds : int
        Lookups answered from the cache and systems built.

    Examples
    --------
    >>> cache = PatchSystemCache()
    >>> system = cache.get(ov.F, ov.patch_of_face, ov.corner_mask, len(ov.V), layout.num_patches)
    >>> cache.get(ov.F, ov.patch_of_face, ov.corner_mask, len(ov.V), layout.num_patches) is system
    True
    """

    def __init__(self):
        self._key: tuple | None = None
        self._system: PatchSystem | None = None
        self.hits = 0
        self.builds = 0

    def get(
        self,
        Fo: np.ndarray,
        patch_of_face: np.ndarray,
        corner_mask: np.ndarray | None,
        num_vertices: int,
        num_patches: int,
        tjunction_patch: np.ndarray | None = None,
    ) -> PatchSystem:
        """The :class:`PatchSystem` of these inputs (see :class:`PatchSystem` for them)."""
        key = (
            np.array(Fo, dtype=np.int64),
            np.array(patch_of_face, dtype=np.int64).ravel(),
            None if corner_mask is None else np.array(corner_mask, dtype=bool).ravel(),
            int(num_vertices),
            int(num_patches),
            None if tjunction_patch is None else np.array(tjunction_patch, dtype=np.int64).ravel(),
        )
        if self._key is not None and _same_key(self._key, key):
            self.hits += 1
            return self._system
        # The last system goes before the next is built: at 300,000 faces one holds 150 MB,
        # and the two together made the peak of an iteration (issue 25).
        self._key = self._system = None
        system = PatchSystem(*key)
        self._key, self._system = key, system
        self.builds += 1
        return system


def _same_key(a: tuple, b: tuple) -> bool:
    """Entry-for-entry equality of two cache keys (arrays, ``None`` or ints)."""
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (
                isinstance(x, np.ndarray)
                and isinstance(y, np.ndarray)
                and x.shape == y.shape
                and np.array_equal(x, y)
            ):
                return False
        elif x != y:
            return False
    return True
