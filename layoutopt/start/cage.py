"""A layout cage that carries the frame it is in (``docs/architecture.md``, "Frames").

A polygon cage's vertices mean nothing without their coordinates' frame: a published cage comes
in the mesh file's coordinates, an automatic layout in those of the mesh it was made on (often
the unit-area, centred copy). :class:`Cage` keeps the frame with the vertices, as the
:class:`~layoutopt.surface.mesh.Similarity` from the mesh file's coordinates to the cage's, so
that whoever embeds it on a mesh converts when the two frames differ and never applies a
normalization twice (the "arcs cross" of a cage normalized again).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.io import CAGE_FORMAT, read_cage_json, read_json, write_cage_json
from layoutopt.layout.cage import load_cage, save_cage
from layoutopt.surface.mesh import Similarity

#: The frame of a mesh file's own coordinates (what :class:`~layoutopt.surface.mesh.TriMesh`
#: starts in before :meth:`~layoutopt.surface.mesh.TriMesh.normalized`).
FILE_FRAME = Similarity(np.zeros(3), 1.0)


def same_frame(a: Similarity, b: Similarity) -> bool:
    """Whether two frames are the same transform, exactly."""
    return a.scale == b.scale and np.array_equal(a.center, b.center)


@dataclass(frozen=True)
class Cage:
    """A layout as a polygon cage in a known frame.

    Attributes
    ----------
    vertices : (k, 3) array of float
        Cage vertices, in :attr:`frame`.
    polygons : list of list of int
        Cage faces (the patches).
    frame : Similarity
        Maps the mesh file's coordinates to :attr:`vertices`' (``mesh.transform`` of the mesh the
        cage was made on; :data:`FILE_FRAME` for a cage read from a file).
    tjunctions : dict of int to int
        ``{cage vertex: bar patch}`` (paper, Appendix B).
    note : str
        One line on what the layout method made (counts), for the user; may be empty.
    """

    vertices: np.ndarray
    polygons: list[list[int]]
    frame: Similarity
    tjunctions: dict[int, int] = field(default_factory=dict)
    note: str = ""

    def in_frame(self, frame: Similarity) -> np.ndarray:
        """(k, 3) vertices in ``frame`` (e.g. a mesh's ``transform``); unchanged when it is the
        cage's own."""
        if same_frame(frame, self.frame):
            return self.vertices
        return frame.apply(self.frame.invert(self.vertices))

    def save(self, path: str | Path) -> None:
        """Write the cage in the mesh file's coordinates, atomically: a cage JSON (with the
        T-junctions) for a ``.json`` path, else a polygon-cage OBJ (which cannot hold them)."""
        V = self.in_frame(FILE_FRAME)
        if str(path).lower().endswith(".json"):
            write_cage_json(path, V, self.polygons, self.tjunctions)
        elif self.tjunctions:
            raise LayoutError(
                f"{path}: the layout has T-junctions, which only a cage JSON holds; give it a "
                ".json name"
            )
        else:
            save_cage(path, V, self.polygons)


def read_cage(path: str | Path) -> Cage:
    """A user's cage from a polygon-cage OBJ or a cage JSON, in the file's coordinates.

    Raises
    ------
    LayoutError
        The file is missing or malformed, or is a JSON file but not a cage JSON (an embedding
        JSON is not a cage).
    """
    if str(path).lower().endswith(".json"):
        data = read_json(path, "cage", LayoutError)
        if not (isinstance(data, dict) and data.get("format") == CAGE_FORMAT):
            raise LayoutError(f"{path}: not a cage JSON (format {CAGE_FORMAT!r})")
        V, polygons, tjunctions = read_cage_json(path, data)
        return Cage(V, polygons, FILE_FRAME, tjunctions)
    V, polygons = load_cage(path)
    return Cage(V, polygons, FILE_FRAME)
