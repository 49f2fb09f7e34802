"""Polygon meshes (quad meshes, layout cages) written in the format the file name's suffix names.

* ``.obj``: faces grouped by patch (``g patch_<id>``; :func:`layoutopt.io.write_obj`);
* ``.ply``: binary PLY, the patch id and any other per-face values as face properties
  (:func:`~layoutopt.io.write_ply_polygons`: neither trimesh, which writes triangles only, nor VTK's PLY
  writer, which writes colours only, writes a polygon face with its own properties);
* ``.vtk`` (legacy) and ``.vtu`` (XML unstructured grid): the patch id and the per-face values
  as cell data, through pyvista's writers (:func:`write_vtk`).

Every write is atomic (a temporary file in the same folder, then a rename), and an unknown
suffix is refused with one line (:func:`polygon_mesh_format`) before any work is done.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from layoutopt.errors import LayoutoptError
from layoutopt.files import atomic_write_bytes
from layoutopt.io import write_obj, write_ply_polygons

#: The suffixes :func:`write_polygon_mesh` writes.
POLYGON_MESH_SUFFIXES = (".obj", ".ply", ".vtk", ".vtu")


def polygon_mesh_format(path: str | Path, what: str = "mesh", also: Sequence[str] = ()) -> str:
    """The suffix of ``path`` (lower case) if :func:`write_polygon_mesh` (or the caller, for
    ``also``) writes it.

    Raises
    ------
    LayoutoptError
        Any other suffix, in one line naming the ones that work.

    Examples
    --------
    >>> polygon_mesh_format("quads.PLY")
    '.ply'
    """
    suffix = Path(path).suffix.lower()
    allowed = (*POLYGON_MESH_SUFFIXES, *also)
    if suffix not in allowed:
        raise LayoutoptError(
            f"{path}: unknown {what} format {suffix or '(no suffix)'!r}; use "
            + ", ".join(allowed[:-1])
            + f" or {allowed[-1]}"
        )
    return suffix


def write_polygon_mesh(
    path: str | Path,
    V: np.ndarray,
    faces: Sequence[Sequence[int]] | np.ndarray,
    patch: np.ndarray | None = None,
    cell_data: Mapping[str, np.ndarray] | None = None,
    comment: str | None = None,
) -> None:
    """Write a polygon mesh in the format of ``path``'s suffix (module docstring), atomically.

    Parameters
    ----------
    path : str or Path
        ``.obj``, ``.ply``, ``.vtk`` or ``.vtu``.
    V : (n, 3) array of float
    faces : (m, k) int array or list of int lists
        0-based polygons.
    patch : (m,) int array, optional
        The patch of each face: OBJ groups, a PLY face property or VTK cell data ``patch``.
    cell_data : {name: (m,) array}, optional
        Per-face values (e.g. quad quality) for PLY and VTK; OBJ has no place for them.
    comment : str, optional
        A leading comment (OBJ, PLY).
    """
    fmt = polygon_mesh_format(path)
    data = {} if patch is None else {"patch": np.asarray(patch, dtype=np.int64)}
    data.update(cell_data or {})
    if fmt == ".obj":
        write_obj(path, V, faces, groups=patch, comment=comment)
    elif fmt == ".ply":
        write_ply_polygons(path, V, faces, data, comment=comment)
    else:
        write_vtk(path, V, faces, data)


def write_vtk(
    path: str | Path,
    V: np.ndarray,
    faces: Sequence[Sequence[int]] | np.ndarray,
    cell_data: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Write polygons with cell data through pyvista: ``.vtk`` as legacy PolyData, ``.vtu`` as
    an XML unstructured grid; atomically."""
    import pyvista as pv

    path = Path(path)
    cells = np.concatenate([[len(f), *f] for f in faces]).astype(np.int64) if len(faces) else []
    mesh = pv.PolyData(np.asarray(V, dtype=np.float64), cells)
    for name, values in (cell_data or {}).items():
        mesh.cell_data[name] = np.asarray(values)
    if path.suffix.lower() == ".vtu":
        mesh = mesh.cast_to_unstructured_grid()
    # pyvista writes only to a named file: write it aside, then move its bytes in atomically
    with tempfile.TemporaryDirectory() as tmp:
        aside = Path(tmp) / f"mesh{path.suffix}"
        mesh.save(aside, binary=True)
        atomic_write_bytes(path, aside.read_bytes())
