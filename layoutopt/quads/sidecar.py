"""A quad mesh's sidecar JSON, read back and checked against what it is used with.

:meth:`~layoutopt.quads.extract.QuadExtraction.save` writes ``Q.obj`` and ``Q.quads.json``
together; the sidecar carries the OBJ's SHA-256, the mesh's fingerprint and the layout's
signature. A reader (``quads --same-grids-as``, ``evaluate``) checks the ones it can, so that a
sidecar beside another OBJ (an interrupted write, a file copied over), of another mesh or of
another layout with as many patches is refused in one line instead of used silently.
"""

from __future__ import annotations

from pathlib import Path

from layoutopt.errors import LayoutError
from layoutopt.files import verify_result
from layoutopt.io import read_json
from layoutopt.quads.extract import FORMAT, LAYOUT_KEY, layout_signature, sidecar_path
from layoutopt.quads.sizes import ChordSizes, sizes_from_patch_grids, sizes_from_side_counts


def read_sidecar(obj: str | Path, fingerprint: str | None = None, layout=None) -> dict:
    """The sidecar of the quad mesh ``obj``, checked.

    Parameters
    ----------
    obj : str or Path
        The quad-mesh OBJ (its sidecar is :func:`~layoutopt.quads.extract.sidecar_path`).
    fingerprint : str, optional
        :func:`~layoutopt.embedding.embedding.mesh_fingerprint` of the mesh it is used with.
    layout : Layout, optional
        The layout it is used with (its chord integers must be this layout's).

    Returns
    -------
    dict
        The parsed sidecar.

    Raises
    ------
    LayoutError
        A missing or foreign sidecar, one that does not describe ``obj``, or of another mesh or
        layout; one line naming the sidecar.
    """
    side = sidecar_path(obj)
    data = read_json(side, "quad sidecar", LayoutError)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise LayoutError(f"{side}: not a sidecar written by layoutopt quads")
    verify_result(side, data, [Path(obj).name], LayoutError)
    if fingerprint is not None:
        check_fingerprint(side, data, fingerprint)
    if layout is not None and data.get(LAYOUT_KEY) != layout_signature(layout):
        raise LayoutError(
            f"{side}: its chord integers belong to another layout (layout signature "
            f"{data.get(LAYOUT_KEY)}, this layout's {layout_signature(layout)})"
        )
    return data


def check_fingerprint(path: str | Path, data: dict, fingerprint: str) -> None:
    """Refuse a result file (``data`` parsed from ``path``) whose ``mesh_fingerprint`` is not
    ``fingerprint``, the mesh it is used with.

    Raises
    ------
    LayoutError
    """
    theirs = data.get("mesh_fingerprint")
    if theirs != fingerprint:
        raise LayoutError(
            f"{path}: written for another mesh (mesh fingerprint {theirs}, this mesh's "
            f"{fingerprint})"
        )


def sidecar_sizes(obj: str | Path, layout, fingerprint: str | None = None) -> ChordSizes:
    """The chord integers recorded in the checked sidecar of ``obj`` (:func:`read_sidecar`),
    carried to ``layout``: by the patch grids, or with T-junctions by the arcs of every side
    (:func:`~layoutopt.quads.sizes.sizes_from_side_counts`).

    Raises
    ------
    LayoutError
        :func:`read_sidecar`'s, or a sidecar without the grids ``layout`` needs.
    """
    data = read_sidecar(obj, fingerprint, layout)
    key = "side_counts" if layout.tjunctions else "patch_size"
    try:
        counts = data["chords"][key]
    except (KeyError, TypeError):
        raise LayoutError(
            f"{sidecar_path(obj)}: no {key.replace('_', ' ')} (not written by layoutopt quads)"
        ) from None
    source = f"same grids as {obj}"
    if layout.tjunctions:
        return sizes_from_side_counts(layout, counts, source=source)
    return sizes_from_patch_grids(layout, counts, source=source)
