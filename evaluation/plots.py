"""Figures of the quad-meshing comparison (paper, Section 7.5, Figure 14): quality histograms,
patch corner angles, energy curves (matplotlib) and side-by-side renders of quad meshes (pyvista).

Every function writes one small PNG atomically and returns its path. Method names map to fixed
colours (:data:`COLORS`) so that all figures of a report agree.
"""

from __future__ import annotations

import io
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from layoutopt.io import atomic_write_bytes
from layoutopt.quads.quality import QuadQuality

#: Colour of each compared method.
COLORS = {
    "ours": "#1f77b4",
    "laplacian": "#d62728",
    "unoptimized": "#7f7f7f",
    "quadriflow": "#2ca02c",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig, out: str | Path, dpi: int = 90) -> Path:
    plt = _pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return Path(out)


def _hist(ax, values: Mapping[str, np.ndarray], bins: np.ndarray, xlabel: str, log: bool) -> None:
    for name, v in values.items():
        v = np.clip(np.asarray(v, dtype=np.float64), bins[0], bins[-1])
        ax.hist(v, bins=bins, histtype="step", lw=1.6, color=COLORS.get(name), label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("quads")
    if log:
        ax.set_yscale("log")


def quality_figure(
    qualities: Mapping[str, QuadQuality],
    out: str | Path,
    corner_angles: Mapping[str, np.ndarray] | None = None,
    energy: Sequence[float] | None = None,
    title: str = "",
) -> Path:
    """Overlaid histograms of the scaled Jacobian and the maximum angle of several quad meshes,
    optionally with the layouts' patch corner angles and an energy curve.

    Parameters
    ----------
    qualities : {method: QuadQuality}
        Per method the :func:`~layoutopt.quads.quality.quad_quality` of its quad mesh.
    out : str or Path
        PNG to write.
    corner_angles : {method: (P, 4) array}, optional
        :func:`~layoutopt.quads.quality.patch_corner_angles` of the embeddings (degrees).
    energy : sequence of float, optional
        Objective per iteration (``history.json``'s records).
    title : str
        Figure title (the model).

    Returns
    -------
    Path
    """
    plt = _pyplot()
    panels = 2 + (corner_angles is not None) + (energy is not None)
    fig, axes = plt.subplots(1, panels, figsize=(4.2 * panels, 3.3))
    axes = np.atleast_1d(axes)
    _hist(
        axes[0],
        {k: q.scaled_jacobian for k, q in qualities.items()},
        np.linspace(-1, 1, 81),
        "scaled Jacobian (Verdict)",
        log=True,
    )
    axes[0].axvline(0.0, color="k", lw=0.6, ls=":")
    axes[0].legend(loc="upper left", fontsize=8)
    _hist(
        axes[1],
        {k: q.max_angle for k, q in qualities.items()},
        np.linspace(90, 270, 73),
        "max interior angle (degrees)",
        log=True,
    )
    for t in (135, 150, 180):
        axes[1].axvline(t, color="k", lw=0.6, ls=":")
    i = 2
    if corner_angles is not None:
        ax = axes[i]
        bins = np.linspace(0, 270, 55)
        for name, A in corner_angles.items():
            a = np.asarray(A, dtype=np.float64)
            ax.hist(a[np.isfinite(a)], bins=bins, histtype="step", lw=1.6, color=COLORS.get(name))
        ax.set_xlabel("patch corner angle (degrees)")
        ax.set_ylabel("patch corners")
        ax.set_yscale("log")
        for t in (90, 180):
            ax.axvline(t, color="k", lw=0.6, ls=":")
        i += 1
    if energy is not None:
        ax = axes[i]
        ax.plot(np.arange(len(energy)), energy, color=COLORS["ours"], lw=1.4)
        ax.set_xlabel("iteration")
        ax.set_ylabel("energy")
        e = np.asarray(energy, dtype=np.float64)
        if e.min() > 0 and e.max() > 20 * e.min():
            ax.set_yscale("log")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save_figure(fig, out)


def view_camera(V: np.ndarray, direction: Sequence[float], up: Sequence[float] = (0, 1, 0)):
    """A pyvista camera position looking at the centre of ``V``'s bounding box from
    ``direction``, far enough to see the whole box: ``[position, focal point, view up]``."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    centre = 0.5 * (lo + hi)
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    dist = 1.9 * float(np.linalg.norm(hi - lo))
    return [tuple(centre + dist * d), tuple(centre), tuple(up)]


def render_side_by_side(
    meshes: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    out: str | Path,
    camera,
    panel: int = 420,
) -> Path:
    """Quad meshes rendered from one camera, side by side, quads coloured by scaled Jacobian.

    Parameters
    ----------
    meshes : {method: (V (n, 3), Q (m, 4), scaled Jacobian (m,))}
    out : str or Path
        PNG to write.
    camera :
        pyvista camera position shared by all panels (:func:`view_camera`).
    panel : int
        Width and height of each panel in pixels.

    Returns
    -------
    Path
    """
    from PIL import Image, ImageDraw

    from layoutopt.render import render_mesh

    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, (V, Q, sj) in meshes.items():
            path = Path(tmp) / f"{name}.png"
            render_mesh(
                V,
                Q,
                out=path,
                show_edges=True,
                face_values=np.clip(sj, 0.0, 1.0),
                cmap="RdYlGn",
                clim=(0.0, 1.0),
                scalar_name="scaled Jacobian",
                window_size=(panel, panel),
                camera=camera,
                line_width=0.6,
            )
            img = Image.open(path).convert("RGB")
            ImageDraw.Draw(img).text((8, 6), name, fill=(0, 0, 0))
            tiles.append(img)
    sheet = Image.new("RGB", (panel * len(tiles), panel), (255, 255, 255))
    for i, img in enumerate(tiles):
        sheet.paste(img, (i * panel, 0))
    buf = io.BytesIO()
    # A 256-colour palette keeps the sheet small enough to commit.
    sheet.quantize(colors=256).save(buf, format="PNG", optimize=True)
    atomic_write_bytes(out, buf.getvalue())
    return Path(out)
