"""Cameras chosen from the shape: the up axis a person expects and views that fill the picture.

Meshes come in two conventions, y up (scans: the Stanford bunny, spot, bob) and z up (CAD parts).
:func:`detect_up` picks among ``+y, -y, +z, -z`` the direction the object would rest on: a flat
base facing down near the bottom (area of faces within 25 degrees of straight down in the lowest
5% of the height) and its mass low (the area centroid below the bounding box's middle), scored
``2 * base + mass_low``. A declared up axis (``"y"``, ``"-z"``, ...) overrides it
(:func:`up_vector`). The views look along the principal axes of the shape in the plane
perpendicular to up, from slightly above: *front* along the narrowest horizontal axis (the
largest silhouette), *side* along the widest; each from the side whose visible normals vary most
(the featured side of a part with one flat face). :func:`framed_camera` moves the camera back
just far enough that every point is in the picture, so models fill their panels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Candidate up directions: the y-up and z-up conventions, either sign.
UP_CANDIDATES = {"+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}
#: Camera height above the horizon (degrees) for the front and side views.
ELEVATION = 20.0
#: Vertical field of view of every camera (degrees; VTK's default).
VIEW_ANGLE = 30.0


@dataclass(frozen=True)
class Camera:
    """A perspective camera: ``position``, ``focal_point`` and ``view_up`` (each ``(3,)``)."""

    position: np.ndarray
    focal_point: np.ndarray
    view_up: np.ndarray
    view_angle: float = VIEW_ANGLE

    def pyvista(self) -> list[tuple[float, float, float]]:
        """pyvista's camera position ``[position, focal point, view up]``."""
        return [tuple(map(float, v)) for v in (self.position, self.focal_point, self.view_up)]

    def project(self, P: np.ndarray, aspect: float = 1.0) -> np.ndarray:
        """Picture coordinates ``(k, 2)`` of points ``(k, 3)``: x right, y up, the picture's
        half-height is 1 (so ``|x| <= aspect`` and ``|y| <= 1`` are inside)."""
        right, up, back = self.frame()
        rel = np.asarray(P, dtype=np.float64) - self.position
        depth = -(rel @ back)
        scale = np.tan(np.radians(self.view_angle) / 2) * depth
        return np.stack([rel @ right / scale, rel @ up / scale], axis=1)

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's right, up and backward unit vectors (``back`` points at the camera)."""
        back = _unit(self.position - self.focal_point)
        right = _unit(np.cross(self.view_up, back))
        return right, np.cross(back, right), back


def up_vector(spec: str) -> np.ndarray:
    """The unit vector of a declared up axis: ``"x"``, ``"y"``, ``"z"``, optionally signed.

    Examples
    --------
    >>> up_vector("-z")
    array([ 0.,  0., -1.])
    """
    s = spec.strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    axis = s.lstrip("+-")
    if axis not in ("x", "y", "z"):
        raise ValueError(f"up axis {spec!r}: use x, y or z with an optional sign (e.g. -z)")
    v = np.zeros(3)
    v["xyz".index(axis)] = sign
    return v


def detect_up(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The up direction of a triangle mesh in the y-up or z-up convention (module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int

    Returns
    -------
    (3,) array of float
        One of :data:`UP_CANDIDATES`.
    """
    V = np.asarray(V, dtype=np.float64)
    T = V[np.asarray(F, dtype=np.int64)]
    cross = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    total = max(float(area.sum()), 1e-300)
    normal = cross / np.maximum(2 * area, 1e-300)[:, None]
    centre = T.mean(axis=1)
    best, best_score = None, -np.inf
    for u in UP_CANDIDATES.values():
        u = np.asarray(u, dtype=np.float64)
        h = centre @ u
        bottom, top = (V @ u).min(), (V @ u).max()
        span = max(top - bottom, 1e-300)
        base = (h <= bottom + 0.05 * span) & (normal @ u < -0.9)
        mass_low = (0.5 * (bottom + top) - (area @ h) / total) / span
        score = 2 * area[base].sum() / total + mass_low
        if score > best_score:
            best, best_score = u, score
    return best


def horizontal_axes(V: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The principal axes of ``V`` ``(n, 3)`` in the plane perpendicular to ``up``: the widest
    and the narrowest direction, each ``(3,)``."""
    up = _unit(up)
    P = np.asarray(V, dtype=np.float64) - np.mean(V, axis=0)
    P = P - np.outer(P @ up, up)
    _, vecs = np.linalg.eigh(P.T @ P)
    # the eigenvector along up has eigenvalue ~0; of the two others the last is the widest
    wide = next(v for v in vecs.T[::-1] if abs(v @ up) < 0.5)
    return _unit(wide), _unit(np.cross(up, wide))


def shape_cameras(
    V: np.ndarray, F: np.ndarray, up: np.ndarray | None = None, aspect: float = 1.0
) -> dict[str, Camera]:
    """The *front* and *side* cameras of a mesh (module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int
    up : (3,) array of float, optional
        The up direction; default :func:`detect_up`.
    aspect : float
        Width over height of the picture each camera fills.

    Returns
    -------
    dict
        ``{"front": Camera, "side": Camera}``.
    """
    V = np.asarray(V, dtype=np.float64)
    up = detect_up(V, F) if up is None else _unit(up)
    wide, narrow = horizontal_axes(V, up)
    el = np.radians(ELEVATION)
    cams = {}
    for name, axis in (("front", narrow), ("side", wide)):
        axis = axis * _featured_side(V, F, axis)
        cams[name] = framed_camera(V, np.cos(el) * axis + np.sin(el) * up, up, aspect)
    return cams


def framed_camera(
    P: np.ndarray,
    direction: np.ndarray,
    up: np.ndarray,
    aspect: float = 1.0,
    focal_point: np.ndarray | None = None,
    margin: float = 0.04,
) -> Camera:
    """A camera looking at ``P`` ``(k, 3)`` from ``direction`` (towards the camera), just far
    enough back that every point is inside the picture with a ``margin`` (share of the
    half-height); the focal point is the centre of ``P``'s projected extent unless given."""
    P = np.asarray(P, dtype=np.float64)
    if len(P) > 20000:  # a spread subset frames the same
        P = P[:: len(P) // 20000 + 1]
    back = _unit(direction)
    right = _unit(np.cross(up, back))
    vup = np.cross(back, right)
    centre = 0.5 * (P.min(axis=0) + P.max(axis=0)) if focal_point is None else focal_point
    rel = P - centre
    x, y, z = rel @ right, rel @ vup, rel @ back
    if focal_point is None:  # centre the projected extent
        centre = centre + right * 0.5 * (x.max() + x.min()) + vup * 0.5 * (y.max() + y.min())
        x, y = x - 0.5 * (x.max() + x.min()), y - 0.5 * (y.max() + y.min())
    t = np.tan(np.radians(VIEW_ANGLE) / 2) * (1 - margin)
    dist = float(np.max(np.maximum(z + np.abs(x) / (t * aspect), z + np.abs(y) / t)))
    return Camera(centre + dist * back, centre, vup)


def closeup_camera(
    V: np.ndarray,
    F: np.ndarray,
    centre: np.ndarray,
    radius: float,
    up: np.ndarray,
    aspect: float = 1.0,
) -> Camera:
    """A camera on the region within ``radius`` of ``centre`` ``(3,)``, looking along the
    region's mean normal (area-weighted, ``F`` triangles or polygons fanned) from outside."""
    V = np.asarray(V, dtype=np.float64)
    tris = fan_triangles(F)
    T = V[tris]
    near = np.linalg.norm(T.mean(axis=1) - centre, axis=1) <= radius
    n = np.cross(T[near, 1] - T[near, 0], T[near, 2] - T[near, 0]).sum(axis=0)
    if np.linalg.norm(n) < 1e-12:
        n = centre - V.mean(axis=0)
    n = _unit(n)
    up = _unit(up - (up @ n) * n) if abs(_unit(up) @ n) < 0.95 else horizontal_axes(V, n)[0]
    box = centre + radius * np.array(
        [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64
    )
    return framed_camera(box, n, up, aspect, focal_point=np.asarray(centre, dtype=np.float64))


def _featured_side(V: np.ndarray, F, axis: np.ndarray) -> float:
    """+1 or -1: the side of ``axis`` from which the visible faces' normals vary most (a flat
    face seen head-on varies least)."""
    T = V[fan_triangles(F)]
    cross = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    spread = []
    for s in (1.0, -1.0):
        seen = cross @ (s * axis) > 0
        a = np.linalg.norm(cross[seen], axis=1).sum()
        spread.append(1 - np.linalg.norm(cross[seen].sum(axis=0)) / max(a, 1e-300))
    return 1.0 if spread[0] >= spread[1] else -1.0


def fan_triangles(F) -> np.ndarray:
    """Triangles ``(t, 3)`` of a face array or polygon list (fans from each first vertex)."""
    if isinstance(F, np.ndarray) and F.ndim == 2 and F.shape[1] == 3:
        return F.astype(np.int64)
    return np.array([[p[0], p[i], p[i + 1]] for p in F for i in range(1, len(p) - 1)], np.int64)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / max(float(np.linalg.norm(v)), 1e-300)
