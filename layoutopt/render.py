"""Offscreen pictures (pyvista, EGL): surfaces with layouts drawn on them, and polygon meshes.

Arcs are drawn as tubes lifted slightly along the surface normal so the surface does not hide
them; corners as large spheres and arc samples as small ones; patches optionally tinted per face.
Sizes are relative to the surface's bounding-box diagonal, so pictures look alike at any scale.
Pictures show the shape's own views side by side (front and side, upright: :mod:`layoutopt.camera`)
and draw a surface of more faces than the picture can show decimated (:func:`screen_surface`),
with everything on it at its exact place, so a 300k-face scan renders in seconds. Images are written atomically (temporary file, then rename), as pipeline outputs should be, in
the format the file name's suffix names (PNG, JPEG, TIFF, BMP or WebP; :func:`image_format`).
"""

from __future__ import annotations

import colorsys
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from layoutopt.camera import Camera, fan_triangles, shape_cameras
from layoutopt.errors import LayoutoptError
from layoutopt.files import atomic_write_bytes
from layoutopt.layout.cage import cage_arcs
from layoutopt.surface.creases import creases_of

# VTK picks its window class when the first render window is made; EGL renders without a display.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

SURFACE_COLOR = (0.86, 0.86, 0.84)
ARC_COLOR = (0.80, 0.10, 0.10)
CORNER_COLOR = (0.10, 0.10, 0.10)
SAMPLE_COLOR = (0.15, 0.30, 0.85)
BOUNDARY_COLOR = (0.10, 0.65, 0.25)
#: Sharp-feature curves the embedding keeps to (drawn beneath the arcs, like the boundary).
CREASE_COLOR = (0.95, 0.60, 0.05)
EDGE_COLOR = (0.10, 0.10, 0.10)
BACKGROUND = (1.0, 1.0, 1.0)
#: Picture formats written (PIL's names); the file name's suffix picks one.
PICTURE_FORMATS = ("PNG", "JPEG", "TIFF", "BMP", "WEBP")


def patch_colors(labels: np.ndarray) -> np.ndarray:
    """Categorical colours for integer labels, ``(k,)`` -> ``(k, 3)`` float RGB in ``[0, 1]``.

    Hues step by the golden ratio, so labels with nearby numbers (often neighbouring patches)
    get well separated colours; saturation alternates for a second cue.
    """
    labels = np.asarray(labels, dtype=np.int64)
    uniq, inv = np.unique(labels, return_inverse=True)
    rgb = np.array(
        [
            colorsys.hsv_to_rgb((0.13 + 0.618034 * i) % 1.0, 0.35 + 0.2 * (i % 2), 0.95)
            for i in range(len(uniq))
        ]
    ).reshape(-1, 3)
    return rgb[inv.ravel()]


def render_layout(
    V: np.ndarray,
    F: np.ndarray,
    polylines: Sequence[np.ndarray] = (),
    corners: np.ndarray | None = None,
    samples: np.ndarray | None = None,
    face_labels: np.ndarray | None = None,
    out: str | Path = "layout.png",
    window_size: tuple[int, int] = (1600, 800),
    camera: str | Sequence | Camera | None = None,
    tube_radius: float = 0.003,
    lift: float = 0.002,
    arc_color: Sequence[float] = ARC_COLOR,
    views: Sequence[str] = ("front", "side"),
    up: np.ndarray | None = None,
    max_faces: int | None = None,
    creases: Sequence[np.ndarray] = (),
) -> Path:
    """Render a surface with arcs and nodes on it to a picture (PNG, JPEG, ...).

    Parameters
    ----------
    V : (n, 3) array of float
        Surface vertices.
    F : (m, 3) array of int
        Surface triangles.
    polylines : sequence of (k_i, 3) arrays
        Arc curves (e.g. an embedding's segment paths, arc by arc).
    corners : (c, 3) array of float, optional
        Corner positions, drawn as large dark spheres.
    samples : (s, 3) array of float, optional
        Arc-sample positions, drawn as small blue spheres.
    face_labels : (m,) array of int, optional
        Patch label per surface face; faces are tinted with :func:`patch_colors`.
    out : str or Path
        Picture to write; its suffix names the format (:func:`image_format`).
    window_size : (int, int)
        Image width and height in pixels; the views share the width.
    camera : str, sequence or Camera, optional
        One view from this camera (a :class:`~layoutopt.camera.Camera` or a pyvista camera
        position: ``"xy"``, ``"iso"``, ``[position, focal point, view up]``) instead of ``views``.
    tube_radius : float
        Arc tube radius relative to the bounding-box diagonal (corner spheres are 3.5 times it,
        sample spheres 1.8 times).
    lift : float
        Offset of arcs and nodes along the surface normal, relative to the diagonal.
    arc_color : (3,) floats
        RGB of the arcs.
    views : sequence of {"front", "side"}
        The shape's cameras (:func:`layoutopt.camera.shape_cameras`), left to right.
    up : (3,) array of float, optional
        The picture's up direction; default the detected one (:func:`layoutopt.camera.detect_up`).
    max_faces : int, optional
        Surfaces with more faces are drawn decimated to this count (:func:`screen_surface`);
        default :func:`screen_face_count` of the picture.
    creases : sequence of (k_i, 3) arrays
        Sharp-feature curves, drawn as tubes beneath the arcs (feature arcs run on them).

    Returns
    -------
    Path
        The written image.
    """
    pv = _pyvista()
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    diag = float(np.linalg.norm(V.max(0) - V.min(0)))
    cameras = _cameras(V, F, camera, views, up, window_size)
    shown = screen_surface(V, F, face_labels, max_faces or screen_face_count(window_size))
    surf = _polydata(pv, shown.V, shown.F)
    face_labels = shown.labels
    plotter = _plotter(pv, _panel_size(window_size, len(cameras)))
    # A surface with boundary: its inside, seen through the holes, is culled, and its boundary
    # drawn as a thicker tube beneath the arcs (boundary arcs run on it).
    rim = _boundary_polylines(F)
    culling = {"culling": "back"} if rim else {}
    if face_labels is not None:
        surf.cell_data["rgb"] = (patch_colors(face_labels) * 255).astype(np.uint8)
        plotter.add_mesh(surf, scalars="rgb", rgb=True, smooth_shading=False, **culling)
    else:
        # normals split at sharp edges: a CAD part's faces stay flat instead of shading across
        # its creases (a smooth surface has none above pyvista's 30 degrees)
        plotter.add_mesh(
            surf, color=SURFACE_COLOR, smooth_shading=True, split_sharp_edges=True, **culling
        )
    for curves, color in (([V[r] for r in rim], BOUNDARY_COLOR), (creases, CREASE_COLOR)):
        if len(curves):
            plotter.add_mesh(
                _lines(pv, curves).tube(radius=1.6 * tube_radius * diag, n_sides=10), color=color
            )
    # lifted off the exact surface, and past the drawn one where decimation moved it outwards;
    # points closer than half a pixel along an arc are not drawn (a 300k-face arc has thousands)
    lift_by = lift * diag + shown.deviation
    step = diag / (2 * max(window_size))
    groups = [screen_polyline(p, step) for p in polylines]
    groups += [
        np.asarray(p, np.float64).reshape(-1, 3) for p in (samples, corners) if p is not None
    ]
    lifted = _lift_all(V, F, groups, lift_by)
    lines = [p for p in lifted[: len(polylines)] if len(p) >= 2]
    if lines:
        plotter.add_mesh(
            _lines(pv, lines).tube(radius=tube_radius * diag, n_sides=10), color=arc_color
        )
    nodes = iter(lifted[len(polylines) :])
    for pts, scale, color in ((samples, 1.8, SAMPLE_COLOR), (corners, 3.5, CORNER_COLOR)):
        P = next(nodes) if pts is not None else None
        if P is not None and len(P):
            ball = pv.Sphere(
                radius=scale * tube_radius * diag, theta_resolution=16, phi_resolution=12
            )
            plotter.add_mesh(
                pv.PolyData(P).glyph(geom=ball, scale=False, orient=False), color=color
            )
    return _save(plotter, cameras, out, window_size)


def render_embedding(emb, out: str | Path, overlay=None, **kwargs) -> Path:
    """Render a layout embedding: its arcs' paths and nodes on its surface.

    Parameters
    ----------
    emb : Embedding
        Uses ``emb.mesh`` (a :class:`~layoutopt.surface.mesh.TriMesh`), ``emb.node_positions()``
        ``(N, 3)``, ``emb.layout.is_corner`` ``(N,)`` and ``emb.arc_polylines()`` (one ``(k, 3)``
        array per arc).
    out : str or Path
        Picture to write; its suffix names the format (:func:`image_format`).
    overlay : optional
        An overlay mesh with ``V``, ``F`` and ``patch_of_face`` ``(m,)``: drawn instead of the
        surface, its faces tinted by patch.
    **kwargs
        Passed to :func:`render_layout` (``window_size``, ``camera``, ...).

    Returns
    -------
    Path
        The written image.
    """
    P = np.asarray(emb.node_positions(), dtype=np.float64)
    corner = np.asarray(emb.layout.is_corner, dtype=bool)
    # the crease constraints' curves (optimize on a surface with creases), in the mesh's vertices
    cg = creases_of(emb.mesh)
    creases = [] if cg is None else [emb.mesh.V[c] for c in cg.curves.chains]
    if overlay is not None:
        V, F, labels = overlay.V, overlay.F, overlay.patch_of_face
    else:
        V, F, labels = emb.mesh.V, emb.mesh.F, None
    return render_layout(
        V,
        F,
        emb.arc_polylines(),
        corners=P[corner],
        samples=P[~corner],
        face_labels=labels,
        out=out,
        creases=creases,
        **kwargs,
    )


def render_cage(
    V: np.ndarray,
    F: np.ndarray,
    Vc: np.ndarray,
    polygons: list[list[int]],
    out: str | Path = "cage.png",
    **kwargs,
) -> Path:
    """Render a polygon cage (straight edges between its vertices) over a surface.

    Corners and arc samples are told apart by valence (:func:`layoutopt.layout.cage.cage_arcs`); the
    remaining keyword arguments go to :func:`render_layout`.

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int
    Vc : (c, 3) array of float
        Cage vertices (near the surface).
    polygons : list of list of int
        Cage patches.
    out : str or Path
        Picture to write; its suffix names the format (:func:`image_format`).

    Returns
    -------
    Path
        The written image.
    """
    Vc = np.asarray(Vc, dtype=np.float64)
    arcs = cage_arcs(polygons, len(Vc))
    is_corner = np.zeros(len(Vc), bool)
    for a in arcs:
        is_corner[[a[0], a[-1]]] = True
    return render_layout(
        V,
        F,
        polylines=[Vc[a] for a in arcs],
        corners=Vc[is_corner],
        samples=Vc[~is_corner],
        out=out,
        **kwargs,
    )


def render_mesh(
    V: np.ndarray,
    F: np.ndarray | Sequence[Sequence[int]],
    out: str | Path = "mesh.png",
    quads: tuple[np.ndarray, Sequence[Sequence[int]]] | None = None,
    show_edges: bool = False,
    face_values: np.ndarray | None = None,
    cmap: str = "viridis",
    clim: tuple[float, float] | None = None,
    window_size: tuple[int, int] = (1024, 768),
    camera: str | Sequence | Camera | None = None,
    line_width: float = 1.5,
    views: Sequence[str] = ("front",),
    up: np.ndarray | None = None,
) -> Path:
    """Render a triangle or polygon mesh to a picture, optionally with a polygon mesh's edges over it.

    No colour bar is drawn over the model: a caller showing ``face_values`` puts its legend
    beside the picture (:func:`pipeline.plots.quad_panels`).

    Parameters
    ----------
    V : (n, 3) array of float
        Vertices.
    F : (m, k) array of int or list of polygons
        Faces: triangles, quads or mixed polygons.
    out : str or Path
        Picture to write; its suffix names the format (:func:`image_format`).
    quads : (Vq (q, 3), polygons), optional
        A polygon mesh (e.g. an extracted quad mesh) whose edges are drawn as lines, lifted
        slightly off the surface.
    show_edges : bool
        Draw the edges of ``F`` itself.
    face_values : (m,) array of float, optional
        Per-face scalar (e.g. a quality measure) shown with ``cmap``.
    cmap : str
        Matplotlib colormap name for ``face_values``.
    clim : (float, float), optional
        Colour range of ``face_values``; default their range.
    window_size : (int, int)
        Image width and height in pixels; the views share the width.
    camera : str, sequence or Camera, optional
        One view from this camera instead of ``views`` (see :func:`render_layout`).
    line_width : float
        Width in pixels of drawn edges.
    views : sequence of {"front", "side"}
        The shape's cameras (:func:`layoutopt.camera.shape_cameras`), left to right.
    up : (3,) array of float, optional
        The picture's up direction; default the detected one.

    Returns
    -------
    Path
        The written image.
    """
    pv = _pyvista()
    V = np.asarray(V, dtype=np.float64)
    tris = fan_triangles(F)
    cameras = _cameras(V, tris, camera, views, up, window_size)
    mesh = _polydata(pv, V, F)
    plotter = _plotter(pv, _panel_size(window_size, len(cameras)))
    style = dict(show_edges=show_edges, edge_color=EDGE_COLOR, line_width=line_width)
    if face_values is not None:
        mesh.cell_data["value"] = np.asarray(face_values, dtype=np.float64)
        plotter.add_mesh(
            mesh, scalars="value", cmap=cmap, clim=clim, show_scalar_bar=False, **style
        )
    else:
        plotter.add_mesh(mesh, color=SURFACE_COLOR, **style)
    if quads is not None:
        Vq, polys = quads
        Vq = np.asarray(Vq, dtype=np.float64)
        diag = float(np.linalg.norm(V.max(0) - V.min(0)))
        wire = _polydata(pv, _lift(V, tris, Vq, 0.002 * diag), polys).extract_all_edges()
        plotter.add_mesh(wire, color=EDGE_COLOR, line_width=line_width)
    return _save(plotter, cameras, out, window_size)


def render_side_by_side(
    meshes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    out: str | Path,
    window_size: tuple[int, int] = (1600, 800),
    camera: str | Sequence | None = "xy",
    zoom: float = 1.0,
) -> Path:
    """Render triangle meshes in a row, left to right, each with an RGB colour per face.

    Parameters
    ----------
    meshes : sequence of (V (n, 3), F (m, 3), colors (m, 3) float in [0, 1])
        Shown in one scene, each moved along x to sit right of the previous one.
    out : str or Path
        Picture to write (:func:`image_format`).
    window_size : (int, int)
    camera : str or sequence, optional
        pyvista camera position; default the view along z.
    zoom : float
        Camera zoom after fitting the scene (the fit is to its bounding sphere, loose for a wide
        row).

    Examples
    --------
    >>> render_side_by_side([(Va, Fa, rgb_a), (Vb, Fb, rgb_b)], "pair.png")
    """
    pv = _pyvista()
    plotter = _plotter(pv, window_size)
    x = 0.0
    for V, F, rgb in meshes:
        V = np.asarray(V, dtype=np.float64)
        lo, hi = V.min(0), V.max(0)
        gap = 0.15 * float(hi[0] - lo[0]) if x else 0.0
        mesh = _polydata(pv, V + [x + gap - lo[0], 0.0, 0.0], np.asarray(F))
        mesh.cell_data["rgb"] = np.round(255 * np.asarray(rgb)).astype(np.uint8)
        plotter.add_mesh(mesh, scalars="rgb", rgb=True, smooth_shading=False)
        x += gap + float(hi[0] - lo[0])
    plotter.camera_position = camera
    plotter.reset_camera()
    plotter.camera.zoom(zoom)
    return _save(plotter, [plotter.camera_position], out, window_size)


# ---------------------------------------------------------------------- helpers
def _pyvista():
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv


def _plotter(pv, window_size: tuple[int, int]):
    plotter = pv.Plotter(off_screen=True, window_size=[int(window_size[0]), int(window_size[1])])
    plotter.set_background(BACKGROUND)
    return plotter


def _polydata(pv, V: np.ndarray, F) -> object:
    """pyvista PolyData from vertices and faces given as an ``(m, k)`` array or a polygon list."""
    if isinstance(F, np.ndarray) and F.ndim == 2:
        cells = np.hstack([np.full((len(F), 1), F.shape[1]), F]).ravel()
    else:
        cells = np.concatenate([[len(p), *p] for p in F]) if len(F) else np.zeros(0)
    return pv.PolyData(V, np.asarray(cells, dtype=np.int64))


def _boundary_polylines(F: np.ndarray) -> list[np.ndarray]:
    """Vertex chains of the boundary loops of a triangle mesh (each closed: first == last)."""
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    key = he[:, 0] * (int(F.max()) + 1) + he[:, 1]
    twin = he[:, 1] * (int(F.max()) + 1) + he[:, 0]
    rim = he[~np.isin(key, twin)]
    nxt = dict(zip(rim[:, 0].tolist(), rim[:, 1].tolist()))
    loops, seen = [], set()
    for v0 in rim[:, 0].tolist():
        if v0 in seen:
            continue
        chain = [v0]
        while nxt[chain[-1]] != v0:
            chain.append(nxt[chain[-1]])
        seen.update(chain)
        loops.append(np.array([*chain, v0], np.int64))
    return loops


def _lines(pv, polylines: list[np.ndarray]) -> object:
    """One PolyData holding several polylines."""
    pts = np.concatenate(polylines)
    cells, start = [], 0
    for p in polylines:
        cells.append(np.concatenate([[len(p)], start + np.arange(len(p))]))
        start += len(p)
    return pv.PolyData(pts, lines=np.concatenate(cells).astype(np.int64))


def _lift_all(
    V: np.ndarray, F: np.ndarray, groups: list[np.ndarray], amount: float
) -> list[np.ndarray]:
    """:func:`_lift` of several point arrays ``(k_i, 3)`` in one closest-point query: each query
    builds a tree over the whole surface, which on a 300k-face surface costs more than the
    hundreds of arcs' points together."""
    if not groups:
        return []
    lifted = _lift(V, F, np.concatenate(groups), amount)
    return np.split(lifted, np.cumsum([len(g) for g in groups])[:-1])


def _lift(V: np.ndarray, F: np.ndarray, P: np.ndarray, amount: float) -> np.ndarray:
    """Move points ``(k, 3)`` by ``amount`` along the normal of their closest surface face."""
    import igl

    if len(P) == 0 or amount == 0:
        return P
    _, face, _ = igl.point_mesh_squared_distance(P, V, np.asarray(F, dtype=np.int64))
    N = np.cross(V[F[face, 1]] - V[F[face, 0]], V[F[face, 2]] - V[F[face, 0]])
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    return P + amount * N


def image_format(path: str | Path) -> str:
    """The picture format a file name asks for (``"PNG"``, ``"JPEG"``, ...), from its suffix.

    Raises
    ------
    LayoutoptError
        A suffix that names no format PIL can write (or none at all).

    Examples
    --------
    >>> image_format("after.jpg")
    'JPEG'
    """
    from PIL import Image

    suffix = Path(path).suffix.lower()
    fmt = Image.registered_extensions().get(suffix)
    if fmt not in PICTURE_FORMATS or fmt not in Image.SAVE:
        raise LayoutoptError(
            f"{path}: unknown picture format {suffix or '(no suffix)'!r}; "
            "use .png, .jpg, .tif, .bmp or .webp"
        )
    return fmt


def screen_face_count(window_size: tuple[int, int]) -> int:
    """The faces worth drawing in a picture of ``window_size`` pixels: one per 8 pixels (a
    triangle smaller than that shades no differently from its neighbours)."""
    return max(int(window_size[0]) * int(window_size[1]) // 8, 2000)


@dataclass(frozen=True)
class ScreenSurface:
    """The surface a picture draws: ``V (n, 3)``, ``F (m, 3)``, per-face ``labels (m,)`` (or
    None) and ``deviation``, the largest distance of its vertices from the exact surface."""

    V: np.ndarray
    F: np.ndarray
    labels: np.ndarray | None
    deviation: float


def screen_surface(
    V: np.ndarray, F: np.ndarray, labels: np.ndarray | None, max_faces: int
) -> ScreenSurface:
    """The surface as a picture needs it: itself up to ``max_faces`` faces, else a quadric
    decimation (pymeshlab, topology kept) to that count, each decimated face labelled like the
    exact face closest to its centroid.

    A 300k-face scan renders in seconds this way while what lies on it (arcs, nodes, quad
    edges) is still drawn at its exact positions, lifted past ``deviation``.

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int
    labels : (m,) array of int, optional
        Per-face labels (patches) to carry over.
    max_faces : int

    Returns
    -------
    ScreenSurface
    """
    if len(F) <= max_faces:
        return ScreenSurface(V, F, labels, 0.0)
    import igl
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(max_faces), preservetopology=True, preserveboundary=True, qualitythr=0.3
    )
    Vd = ms.current_mesh().vertex_matrix().astype(np.float64)
    Fd = ms.current_mesh().face_matrix().astype(np.int64)
    d2, _, _ = igl.point_mesh_squared_distance(Vd, V, F)
    if labels is not None:
        _, closest, _ = igl.point_mesh_squared_distance(Vd[Fd].mean(axis=1), V, F)
        labels = np.asarray(labels)[closest]
    return ScreenSurface(Vd, Fd, labels, float(np.sqrt(d2.max(initial=0.0))))


def screen_polyline(P: np.ndarray, step: float) -> np.ndarray:
    """The points of a polyline ``(k, 3)`` a picture needs: the ends and the first point past
    each multiple of ``step`` of arc length (every point stays within ``step`` of the drawn
    line, less than a pixel when ``step`` is half of one)."""
    P = np.asarray(P, dtype=np.float64)
    if len(P) <= 2:
        return P
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    keep = np.r_[True, np.floor(s[1:] / step) > np.floor(s[:-1] / step)]
    keep[-1] = True
    return P[keep]


def _panel_size(window_size: tuple[int, int], panels: int) -> tuple[int, int]:
    return max(int(window_size[0]) // max(panels, 1), 1), int(window_size[1])


def _cameras(V, F, camera, views, up, window_size) -> list:
    """The cameras of a picture: ``camera`` alone, or the shape's ``views`` (front, side)."""
    if camera is not None:
        return [camera]
    if not views:
        raise ValueError("a picture needs a camera or at least one view")
    w, h = _panel_size(window_size, len(views))
    cams = shape_cameras(V, F, up, aspect=w / h)
    unknown = [v for v in views if v not in cams]
    if unknown:
        raise ValueError(f"unknown view {unknown[0]!r}; use {', '.join(cams)}")
    return [cams[v] for v in views]


def _set_camera(plotter, camera) -> None:
    if isinstance(camera, Camera):
        plotter.camera_position = camera.pyvista()
        plotter.camera.view_angle = camera.view_angle
        plotter.reset_camera_clipping_range()
    elif isinstance(camera, str):  # "xy", "iso", ...: pyvista fits the scene
        plotter.camera_position = camera
        plotter.reset_camera()
    else:
        plotter.camera_position = camera


def _save(plotter, cameras: list, out: str | Path, window_size: tuple[int, int]) -> Path:
    """Render the plotter's scene from each camera, side by side, and write the picture
    (``window_size``, white where the panels leave pixels over) atomically in the format
    ``out``'s suffix names, with the permissions the umask gives
    (:func:`layoutopt.files.atomic_write_bytes`)."""
    from PIL import Image

    out = Path(out)
    fmt = image_format(out)
    panels = []
    try:
        for camera in cameras:
            _set_camera(plotter, camera)
            plotter.render()  # screenshot() alone returns the first view's image again
            panels.append(np.ascontiguousarray(plotter.screenshot(None, return_img=True)[..., :3]))
    finally:
        plotter.close()
    sheet = np.full((int(window_size[1]), int(window_size[0]), 3), 255, np.uint8)
    x = 0
    for p in panels:
        sheet[: p.shape[0], x : x + p.shape[1]] = p
        x += p.shape[1]
    buf = io.BytesIO()
    Image.fromarray(sheet).save(buf, format=fmt)
    atomic_write_bytes(out, buf.getvalue())
    return out
