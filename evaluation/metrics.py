"""Measurements of embeddings and optimization runs used by the demonstrations and the tests."""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.energy.objective import Evaluation


def patch_areas(overlay) -> np.ndarray:
    """(P,) 3D area of every patch of a valid overlay (sum of its faces' areas)."""
    P = overlay.V[overlay.F]
    area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    n = int(overlay.patch_of_face.max()) + 1
    return np.bincount(overlay.patch_of_face, weights=area, minlength=n)


def patch_area_summary(overlay) -> dict:
    """Smallest, mean and largest patch area, and the smallest over the mean (collapse check)."""
    a = patch_areas(overlay)
    return {
        "min": float(a.min()),
        "mean": float(a.mean()),
        "max": float(a.max()),
        "min_over_mean": float(a.min() / a.mean()),
        "patches": len(a),
    }


def kabsch(U: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Proper rotation ``R`` minimizing ``sum |R u_i - c_i|^2`` over ``(k, 3)`` point pairs."""
    H = U.T @ C
    u, _, vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def cube_deviation(emb: Embedding, cube_dirs: np.ndarray) -> dict:
    """Angles between the corners and the best-rotated cube vertices, from the surface's centre.

    Parameters
    ----------
    emb : Embedding
        On a surface centred at the origin (normalized); its corners, in node order, correspond
        to the rows of ``cube_dirs``.
    cube_dirs : (8, 3) array
        Unit directions of the cube vertices matched to the corners.

    Returns
    -------
    dict
        ``max_deg``, ``mean_deg``, ``per_corner_deg`` (8,) and the fitted ``rotation`` (3, 3).
    """
    P = emb.node_positions()[emb.layout.is_corner]
    C = P / np.linalg.norm(P, axis=1, keepdims=True)
    R = kabsch(cube_dirs, C)
    cos = np.clip(np.einsum("ij,ij->i", C, cube_dirs @ R.T), -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    return {
        "max_deg": float(ang.max()),
        "mean_deg": float(ang.mean()),
        "per_corner_deg": ang.tolist(),
        "rotation": R.tolist(),
    }


def top_patches(ev: Evaluation, k: int = 3) -> list[dict]:
    """The ``k`` patches with the largest energy: share of the distortion, area over the mean."""
    st = ev.stats
    if "energy_per_patch" not in st or ev.overlay is None:
        return []
    e = np.asarray(st["energy_per_patch"])
    a = patch_areas(ev.overlay)
    return [
        {
            "patch": int(p),
            "energy": float(e[p]),
            "share": float(e[p] / e.sum()),
            "area_over_mean": float(a[p] / a.mean()),
        }
        for p in np.argsort(-e)[:k]
    ]
