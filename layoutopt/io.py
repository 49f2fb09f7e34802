"""Every file format of the package.

* Triangle meshes in (OBJ by :func:`read_obj_polygons`, OFF, PLY, ... through trimesh; a face
  with more than three vertices is refused, never split) and out (OBJ).
* Polygon OBJ files: cages (faces = patches), quad meshes and overlays (``g`` groups for patch
  labels, ``l`` lines for arcs) are all written by :func:`write_obj` and read by
  :func:`read_obj_polygons`, which names the file and line of anything malformed.
* PLY: every PLY file is written by :func:`write_ply_polygons` (binary, per-face properties).
* JSON with full float precision (``repr`` round-trips exactly), numpy values converted; among
  them the cage JSON (:func:`write_cage_json`), a polygon cage with the T-junction list that an
  OBJ cannot hold.

Every write is atomic and every input path is checked first (:mod:`layoutopt.files`).
"""

from __future__ import annotations

import json
import tokenize
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from layoutopt.errors import LayoutError, LayoutoptError, MeshError
from layoutopt.files import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_input_file,
)

#: What ``numpy.load`` raises on a damaged ``.npy`` or ``.npz`` file: a damaged member header
#: fails numpy's header parser in any of these ways (the fuzz tests' corrupted files met each).
NUMPY_READ_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    SyntaxError,
    tokenize.TokenError,
    MemoryError,
)


def read_json(path: str | Path, what: str, error: type[LayoutoptError] = LayoutoptError) -> Any:
    """Parse a JSON file; a missing, unreadable or malformed file raises ``error`` in one line.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the message (``"embedding"``, ``"checkpoint"``, ...).
    error : type
        The :class:`~layoutopt.errors.LayoutoptError` subclass to raise.
    """
    path = check_input_file(path, what, error)
    try:
        return json.loads(path.read_bytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(
            f"{path}: {what} file is not valid JSON ({type(exc).__name__}: {exc})"
        ) from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} file ({exc.strerror})") from None


# ---------------------------------------------------------------------------- cage JSON
CAGE_FORMAT = "layoutopt-cage"
CAGE_VERSION = 1


def write_cage_json(
    path: str | Path,
    Vc: np.ndarray,
    polygons: Sequence[Sequence[int]],
    tjunctions: dict[int, int] | None = None,
) -> None:
    """Write a polygon cage and its T-junctions as JSON, atomically.

    The file is ``{"format": "layoutopt-cage", "version": 1, "vertices": [[x, y, z], ...],
    "polygons": [[i, j, ...], ...], "tjunctions": [[node, patch], ...]}``: 0-based vertex ids,
    the polygons (patches) as in an OBJ cage, and for every T-junction the patch for which it is
    a side sample (:class:`~layoutopt.layout.layout.Layout`).
    """
    atomic_write_json(
        path,
        {
            "format": CAGE_FORMAT,
            "version": CAGE_VERSION,
            "vertices": np.asarray(Vc, dtype=np.float64),
            "polygons": [[int(v) for v in p] for p in polygons],
            "tjunctions": [[int(v), int(p)] for v, p in sorted((tjunctions or {}).items())],
        },
    )


def read_cage_json(
    path: str | Path, data: Any = None
) -> tuple[np.ndarray, list[list[int]], dict[int, int]]:
    """Read a cage JSON (:func:`write_cage_json`); ``data`` is its parsed content when the caller
    has read it already.

    Returns
    -------
    Vc : (k, 3) float64 array
    polygons : list of list of int
    tjunctions : dict of int to int

    Raises
    ------
    LayoutError
        A missing or malformed file, one line naming it.
    """
    data = read_json(path, "cage", LayoutError) if data is None else data
    if not isinstance(data, dict) or data.get("format") != CAGE_FORMAT:
        raise LayoutError(f"{path}: not a {CAGE_FORMAT} file")
    if data.get("version") != CAGE_VERSION:
        raise LayoutError(f"{path}: unsupported cage version {data.get('version')!r}")
    try:
        Vc = np.array(data["vertices"], dtype=np.float64)
        polys = [[int(v) for v in p] for p in data["polygons"]]
        pairs = [(int(v), int(p)) for v, p in data.get("tjunctions", [])]
    except (KeyError, TypeError, ValueError) as exc:
        raise LayoutError(f"{path}: malformed cage ({type(exc).__name__}: {exc})") from None
    if Vc.ndim != 2 or Vc.shape[1] != 3 or not np.isfinite(Vc).all() or not polys:
        raise LayoutError(f"{path}: a cage needs finite (k, 3) vertices and polygons")
    if any(min(p, default=-1) < 0 or max(p, default=len(Vc)) >= len(Vc) for p in polys):
        raise LayoutError(f"{path}: a polygon references a vertex outside 0..{len(Vc) - 1}")
    tj = dict(pairs)
    if len(tj) != len(pairs):
        raise LayoutError(f"{path}: a T-junction node is listed twice")
    return Vc, polys, tj


# ---------------------------------------------------------------------------- OBJ
#: Largest vertex coordinate a file may have: squared distances of larger ones overflow
#: float64 (angles over 20,000 degrees, infinite distances), so they are refused on reading.
MAX_COORDINATE = 1e100


def _too_large(xyz) -> str:
    return (
        f"a vertex coordinate of {max(map(abs, xyz)):.3g} (at most {MAX_COORDINATE:g}: "
        "larger ones overflow when squared)"
    )


def write_obj(
    path: str | Path,
    V: np.ndarray,
    faces: Sequence[Sequence[int]] | np.ndarray,
    groups: np.ndarray | None = None,
    lines: np.ndarray | None = None,
    comment: str | None = None,
) -> None:
    """Write vertices and polygons (triangles, quads, cage patches) as OBJ, atomically.

    Parameters
    ----------
    path : str or Path
    V : (n, 3) array of float
        Written with 17 significant digits, so that they read back exactly.
    faces : (m, k) int array or list of int lists
        0-based polygons.
    groups : (m,) int array, optional
        A label per face; faces are written grouped as ``g patch_<label>`` (``g unlabeled`` for
        negative labels), in label order.
    lines : (l, 2) int array, optional
        0-based polylines of two vertices, written as ``l`` elements in a ``g arcs`` group.
    comment : str, optional
        A leading ``#`` line.

    Examples
    --------
    >>> write_obj("quads.obj", V, Q)
    """
    out = [] if comment is None else [f"# {comment}"]
    out += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(V, dtype=np.float64)]
    faces = [list(map(int, f)) for f in faces]
    if groups is None:
        out += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    else:
        groups = np.asarray(groups, dtype=np.int64)
        order = np.argsort(groups, kind="stable")
        labels = groups[order]
        starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]]) if len(order) else []
        for lo, hi in zip(starts, np.r_[starts[1:], len(order)]):
            p = int(labels[lo])
            out.append(f"g patch_{p}" if p >= 0 else "g unlabeled")
            out += ["f " + " ".join(str(i + 1) for i in faces[j]) for j in order[lo:hi]]
    if lines is not None:
        out.append("g arcs")
        out += [f"l {a + 1} {b + 1}" for a, b in np.asarray(lines, dtype=np.int64)]
    atomic_write_text(path, "\n".join(out) + "\n")


def write_mesh(path: str | Path, V: np.ndarray, F: np.ndarray) -> None:
    """Write a triangle or quad mesh as OBJ, atomically (:func:`write_obj`)."""
    write_obj(path, V, F)


def write_ply(
    path: str | Path, V: np.ndarray, F: np.ndarray, face_colors: np.ndarray | None = None
) -> None:
    """Write a triangle mesh as binary PLY, atomically, optionally with an RGB colour per face
    (:func:`write_ply_polygons` with ``red``, ``green``, ``blue`` face properties).

    Parameters
    ----------
    path : str or Path
    V : (n, 3) float array
    F : (m, 3) int array
    face_colors : (m, 3) uint8 array, optional

    Examples
    --------
    >>> write_ply("parts.ply", V, F, face_colors=rgb)
    """
    F = np.asarray(F, dtype="<i4").reshape(-1, 3)
    props = None
    if face_colors is not None:
        rgb = np.asarray(face_colors, dtype=np.uint8)
        props = {"red": rgb[:, 0], "green": rgb[:, 1], "blue": rgb[:, 2]}
    write_ply_polygons(path, V, F, props)


def _ply_kind(dtype: np.dtype) -> tuple[str, str]:
    """PLY property type and numpy dtype of a face property of ``dtype``."""
    if dtype == np.uint8:
        return "uchar", "u1"
    return ("int", "<i4") if dtype.kind in "iub" else ("double", "<f8")


def write_ply_polygons(
    path: str | Path,
    V: np.ndarray,
    faces: Sequence[Sequence[int]] | np.ndarray,
    face_properties: Mapping[str, np.ndarray] | None = None,
    comment: str | None = None,
) -> None:
    """Write polygons as binary little-endian PLY with per-face properties, atomically.

    Parameters
    ----------
    path : str or Path
    V : (n, 3) array of float
        Written as doubles.
    faces : (m, k) int array or list of int lists
        Polygons of up to 255 vertices.
    face_properties : {name: (m,) array}, optional
        ``uint8`` arrays become ``uchar`` properties (colours), other integer arrays ``int``,
        the rest ``double``.
    comment : str, optional
        A ``comment`` header line.
    """
    V = np.asarray(V, dtype="<f8")
    polys = [np.asarray(f, dtype="<i4") for f in faces]
    props = {k: np.asarray(v) for k, v in (face_properties or {}).items()}
    kinds = {k: _ply_kind(v.dtype) for k, v in props.items()}
    head = ["ply", "format binary_little_endian 1.0"]
    head += [] if comment is None else [f"comment {comment}"]
    head += [f"element vertex {len(V)}", *(f"property double {c}" for c in "xyz")]
    head += [f"element face {len(polys)}", "property list uchar int vertex_indices"]
    head += [f"property {kinds[k][0]} {k}" for k in props]
    # faces of one size pack into one structured array; mixed sizes are written face by face
    sizes = {len(p) for p in polys}
    if len(sizes) <= 1:
        k = sizes.pop() if sizes else 0
        rec = np.empty(
            len(polys), dtype=[("n", "u1"), ("f", "<i4", (k,))] + [(n, kinds[n][1]) for n in props]
        )
        rec["n"] = k
        rec["f"] = np.asarray(polys, dtype="<i4").reshape(len(polys), k)
        for n, v in props.items():
            rec[n] = v
        body = rec.tobytes()
    else:
        parts = []
        for i, p in enumerate(polys):
            parts += [np.uint8(len(p)).tobytes(), p.tobytes()]
            parts += [np.asarray(v[i], dtype=kinds[n][1]).tobytes() for n, v in props.items()]
        body = b"".join(parts)
    text = "\n".join([*head, "end_header"]) + "\n"
    atomic_write_bytes(path, text.encode() + V.tobytes() + body)


def read_obj_polygons(
    path: str | Path,
    error: type[LayoutoptError] = LayoutoptError,
    what: str = "OBJ",
    max_sides: int | None = None,
) -> tuple[np.ndarray, list[list[int]]]:
    """Read the ``v`` and ``f`` elements of an OBJ file (``i/j/k`` and negative indices accepted).

    Every malformed line raises ``error`` with ``file:line: reason``: a vertex without three finite
    coordinates, a face with fewer than three vertices (or more than ``max_sides``) or an index
    that is 0, not a number or out of range. Other elements (``vn``, ``vt``, ``g``, ``l``, ...) are
    ignored.

    Parameters
    ----------
    path : str or Path
    error : type
        The :class:`~layoutopt.errors.LayoutoptError` subclass to raise.
    what : str
        What the file is, for the messages (``"layout"``, ``"quad mesh"``).
    max_sides : int, optional
        Most vertices a face may have (3: a triangle mesh).

    Returns
    -------
    V : (n, 3) float64 array
    polygons : list of list of int
        0-based.
    """
    path = check_input_file(path, what, error)
    try:
        text = path.read_bytes().decode()
    except UnicodeDecodeError:
        raise error(f"{path}: not a text OBJ file (binary content)") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} file ({exc.strerror})") from None
    verts: list[list[float]] = []
    polys: list[list[int]] = []
    face_lines: list[int] = []
    for ln, line in enumerate(text.splitlines(), 1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        if parts[0] == "v":
            try:
                xyz = [float(x) for x in parts[1:4]]
            except ValueError:
                raise error(f"{path}:{ln}: vertex coordinates are not numbers") from None
            if len(xyz) != 3 or not np.isfinite(xyz).all():
                raise error(f"{path}:{ln}: a vertex needs three finite coordinates")
            if max(map(abs, xyz)) > MAX_COORDINATE:
                raise error(f"{path}:{ln}: {_too_large(xyz)}")
            verts.append(xyz)
        elif parts[0] == "f":
            try:
                idx = [int(p.split("/")[0]) for p in parts[1:]]
            except ValueError:
                raise error(f"{path}:{ln}: face indices are not integers") from None
            if len(idx) < 3:
                raise error(f"{path}:{ln}: a face needs at least 3 vertices, got {len(idx)}")
            if max_sides is not None and len(idx) > max_sides:
                raise error(
                    f"{path}:{ln}: a face with {len(idx)} vertices; a {what} has at most "
                    f"{max_sides} (triangulate it first)"
                )
            if 0 in idx:
                raise error(f"{path}:{ln}: face index 0 (OBJ indices start at 1)")
            face = [i - 1 if i > 0 else len(verts) + i for i in idx]
            polys.append(face)
            face_lines.append(ln)
    if not verts or not polys:
        raise error(f"{path}: a {what} needs vertices and faces")
    n = len(verts)
    for face, ln in zip(polys, face_lines):
        if min(face) < 0 or max(face) >= n:
            raise error(f"{path}:{ln}: face index out of range (the file has {n} vertices)")
    return np.asarray(verts, dtype=np.float64), polys


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh, vertex order kept: OBJ with :func:`read_obj_polygons`, other
    formats (OFF, PLY, STL, ...) through trimesh.

    A face with more than three vertices is refused, not triangulated: splitting a quad picks a
    diagonal the file does not have, so the surface would no longer be the file's.

    Raises
    ------
    MeshError
        Missing or unreadable file, a malformed OBJ line (``file:line: reason``), a face that is
        not a triangle, or a file without faces.

    Examples
    --------
    >>> V, F = read_mesh("bunny.obj")
    """
    path = Path(path)
    if path.suffix.lower() == ".obj":
        V, polys = read_obj_polygons(path, MeshError, "triangle mesh", max_sides=3)
        return V, np.asarray(polys, dtype=np.int64).reshape(-1, 3)
    import trimesh

    check_input_file(path, "mesh", MeshError)
    try:
        tm = trimesh.load(path, force="mesh", process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many kinds; report one line
        raise MeshError(f"{path}: cannot read mesh ({type(exc).__name__}: {exc})") from None
    if not hasattr(tm, "faces") or len(tm.faces) == 0:
        raise MeshError(f"{path}: file holds no triangle faces")
    declared = _declared_face_count(path)
    if declared is not None and declared != len(tm.faces):
        raise MeshError(
            f"{path}: faces with more than 3 vertices ({declared} faces make {len(tm.faces)} "
            "triangles); a triangle mesh is needed (triangulate it first)"
        )
    V = np.asarray(tm.vertices, dtype=np.float64)
    if not np.isfinite(V).all():
        raise MeshError(f"{path}: a vertex coordinate is not a finite number")
    if len(V) and np.abs(V).max() > MAX_COORDINATE:
        raise MeshError(f"{path}: {_too_large(np.abs(V).max(axis=0))}")
    return V, np.asarray(tm.faces, dtype=np.int64)


def _declared_face_count(path: Path) -> int | None:
    """The face count an OFF or PLY header declares (``None`` for other formats or an
    unrecognised header); trimesh splits polygons, so more triangles than this means polygons."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    lines = [ln.split(b"#", 1)[0].split() for ln in head.splitlines()]
    suffix = path.suffix.lower()
    try:
        if suffix == ".off":
            tokens = [t for ln in lines for t in ln]
            return int(tokens[2]) if tokens[0].endswith(b"OFF") else None
        if suffix == ".ply":
            for ln in lines:
                if ln[:2] == [b"element", b"face"]:
                    return int(ln[2])
    except (IndexError, ValueError):
        return None
    return None
