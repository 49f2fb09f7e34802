"""Every file format of the package, and atomic writes.

* Triangle meshes in (OBJ by :func:`read_obj_polygons`, OFF, PLY, ... through trimesh; a face
  with more than three vertices is refused, never split) and out (OBJ).
* Polygon OBJ files: cages (faces = patches), quad meshes and overlays (``g`` groups for patch
  labels, ``l`` lines for arcs) are all written by :func:`write_obj` and read by
  :func:`read_obj_polygons`, which names the file and line of anything malformed.
* JSON with full float precision (``repr`` round-trips exactly), numpy values converted; among
  them the cage JSON (:func:`write_cage_json`), a polygon cage with the T-junction list that an
  OBJ cannot hold.

Writes go to a temporary file in the target's folder, are flushed to disk and renamed over the
target, so a crash never leaves a half-written result or checkpoint; the file gets the permissions
the user's umask gives (a cluster's collaborators can read results).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from layoutopt.errors import LayoutError, LayoutoptError, MeshError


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
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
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
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {what} file not found")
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
    polys: Sequence[Sequence[int]],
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
            "polygons": [[int(v) for v in p] for p in polys],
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
    """Write a triangle mesh as binary PLY, atomically, optionally with an RGB colour per face.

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
    V = np.asarray(V, dtype="<f8")
    F = np.asarray(F, dtype="<i4")
    props = "property list uchar int vertex_indices\n"
    fields = [("n", "u1"), ("f", "<i4", (3,))]
    if face_colors is not None:
        props += "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        fields += [("rgb", "u1", (3,))]
    faces = np.empty(len(F), dtype=fields)
    faces["n"], faces["f"] = 3, F
    if face_colors is not None:
        faces["rgb"] = np.asarray(face_colors, dtype=np.uint8)
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(V)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(F)}\n{props}end_header\n"
    )
    atomic_write_bytes(path, head.encode() + V.tobytes() + faces.tobytes())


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
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {what} file not found")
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

    if not path.is_file():
        raise MeshError(f"{path}: mesh file not found")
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
    return np.asarray(tm.vertices, dtype=np.float64), np.asarray(tm.faces, dtype=np.int64)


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
