"""T-junctions of a polygon cage: which valence-3 vertices are T-junctions, and of which patch
(paper, Appendix B; the model: :class:`~layoutopt.layout.layout.Layout`).

A T-junction is a valence-3 node where one patch's boundary goes straight on (the *bar*, the
patch for which the node is a side sample) and the third arc ends (the *stem*). An OBJ cage
cannot say which valence-3 vertices are T-junctions, so the caller does:

* **explicitly**, as ``{node: bar patch}``: the cage JSON (:func:`layoutopt.io.write_cage_json`)
  and the embedding JSON carry this list, and
  :func:`~layoutopt.layout.init.motorcycle.layout_from_motorcycle` makes it;
* **by the geometric rule** of :func:`tjunction_angles` for an OBJ cage (the command-line
  ``--tjunctions auto`` or ``--tjunctions N,M,...``): at a valence-3 cage vertex, the angle of
  each of its three patches is the 3D angle between the patch polygon's two cage edges there.
  The vertex is a T-junction when exactly one of the three is at least :data:`STRAIGHT_ANGLE`
  (the bar goes straight on; a corner of a quad layout is near 90 degrees); that patch is the
  bar. ``auto`` marks every vertex that passes; a list marks the vertices named and refuses one
  that does not pass.

Node ids are the cage's vertex ids, 0-based, after :func:`~layoutopt.layout.cage.compact_cage`
drops unused vertices (as :func:`~layoutopt.layout.cage.load_cage` does).
"""

from __future__ import annotations

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.layout import Layout

#: Smallest 3D angle (degrees) between a patch's two cage edges at a vertex for the patch's
#: boundary to count as going straight on there.
STRAIGHT_ANGLE = 150.0


def tjunction_angles(Vc: np.ndarray, polygons: list[list[int]], node: int) -> dict[int, float]:
    """Angle in degrees of every patch at a cage vertex: ``{patch: angle}``.

    Parameters
    ----------
    Vc : (k, 3) array of float
        Cage vertices.
    polygons : list of list of int
        Cage patches.
    node : int
        The vertex.
    """
    out = {}
    for p, poly in enumerate(polygons):
        if node in poly:
            i = poly.index(node)
            u = Vc[poly[i - 1]] - Vc[node]
            w = Vc[poly[(i + 1) % len(poly)]] - Vc[node]
            c = float(u @ w / (np.linalg.norm(u) * np.linalg.norm(w)))
            out[p] = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return out


def mark_tjunctions(
    Vc: np.ndarray,
    polygons: list[list[int]],
    nodes: list[int] | str = "auto",
    min_angle: float = STRAIGHT_ANGLE,
) -> dict[int, int]:
    """T-junctions of a cage by the geometric rule of the module docstring.

    Parameters
    ----------
    Vc : (k, 3) array of float
        Cage vertices.
    polygons : list of list of int
        Cage patches.
    nodes : list of int or "auto"
        The vertices to mark, or ``"auto"``: every valence-3 vertex that passes the rule.
    min_angle : float
        :data:`STRAIGHT_ANGLE` by default.

    Returns
    -------
    dict of int to int
        ``{node: bar patch}``, by ascending node.

    Raises
    ------
    LayoutError
        The cage is no valid layout, or a listed node is outside the cage, has a valence other
        than 3, or has no patch (or two) going straight on.

    Examples
    --------
    >>> tj = mark_tjunctions(Vc, polygons, "auto")
    >>> Layout(len(Vc), polygons, tjunctions=tj).num_tjunctions
    """
    Vc = np.asarray(Vc, dtype=np.float64)
    layout = Layout(len(Vc), polygons)
    auto = isinstance(nodes, str)
    if auto and nodes != "auto":
        raise LayoutError(f"T-junctions: expected 'auto' or a list of node ids, got {nodes!r}")
    todo = np.flatnonzero(layout.valence == 3).tolist() if auto else [int(v) for v in nodes]
    out: dict[int, int] = {}
    for v in sorted(set(todo)):
        if not 0 <= v < len(Vc):
            raise LayoutError(f"T-junction node {v} is outside 0..{len(Vc) - 1}")
        if layout.valence[v] != 3:
            raise LayoutError(
                f"T-junction node {v} has valence {layout.valence[v]}; a T-junction is a node "
                "of valence 3"
            )
        angles = tjunction_angles(Vc, polygons, v)
        straight = [p for p, a in angles.items() if a >= min_angle]
        if len(straight) == 1:
            out[v] = straight[0]
        elif not auto:
            shown = ", ".join(f"{a:.1f}" for a in angles.values())
            raise LayoutError(
                f"node {v} is no T-junction: its patches' angles are {shown} degrees; exactly one "
                f"must be at least {min_angle:g} (the bar going straight on)"
            )
    return out


def parse_tjunctions(text: str | None) -> list[int] | str | None:
    """The value of a ``--tjunctions`` option: ``None``, ``"auto"`` or a list of node ids.

    Raises
    ------
    LayoutError
        Neither ``auto`` nor comma-separated non-negative integers.
    """
    if text is None:
        return None
    text = text.strip()
    if text == "auto":
        return "auto"
    try:
        nodes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        nodes = []
    if not nodes or min(nodes) < 0:
        raise LayoutError(
            f"--tjunctions: expected 'auto' or comma-separated node ids, got {text!r}"
        )
    return nodes


def compact_tjunctions(polygons: list[list[int]], tjunctions: dict[int, int]) -> dict[int, int]:
    """The T-junctions with the node ids of the compacted cage
    (:func:`~layoutopt.layout.cage.compact_cage`: used cage vertices in their order)."""
    remap = {v: i for i, v in enumerate(sorted({v for p in polygons for v in p}))}
    missing = [v for v in tjunctions if v not in remap]
    if missing:
        raise LayoutError(f"T-junction node {missing[0]} belongs to no patch")
    return {remap[v]: p for v, p in tjunctions.items()}
