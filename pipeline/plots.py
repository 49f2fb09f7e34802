"""Figures of the quad-meshing comparison (paper, Section 7.5, Figure 14): quality histograms,
patch corner angles, energy curves (matplotlib) and panels of quad meshes rendered by pyvista, one
per method with its key figures (:func:`quad_panels`).

Every function writes one small PNG atomically and returns its path. Method names map to fixed
colours (:data:`COLORS`) so that all figures of a report agree.
"""

from __future__ import annotations

import io
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from layoutopt.files import atomic_write_bytes
from layoutopt.quads.quality import QuadQuality

#: Colour of each compared method.
COLORS = {
    "ours": "#1f77b4",
    "quantized": "#17becf",
    "laplacian": "#d62728",
    "unoptimized": "#7f7f7f",
    "quadriflow": "#2ca02c",
}


#: What a method is called in figures and tables, where its key says too little.
LABELS = {"quantized": "ours (quantized)"}


def label(method: str) -> str:
    """The name figures and tables show for ``method``."""
    return LABELS.get(method, method)


#: Width of the figures in pixels: the width a report shows them at, so their
#: labels are read at the size they were drawn.
FIGURE_WIDTH = 900


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig, out: str | Path, dpi: int = 100) -> Path:
    plt = _pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return Path(out)


def _hist(ax, values: Mapping[str, np.ndarray], bins: np.ndarray, xlabel: str, log: bool) -> None:
    for name, v in values.items():
        v = np.clip(np.asarray(v, dtype=np.float64), bins[0], bins[-1])
        ax.hist(v, bins=bins, histtype="step", lw=1.6, color=COLORS.get(name), label=label(name))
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
    # two panels a row, FIGURE_WIDTH pixels wide: labels readable where the report shows it
    rows = -(-panels // 2)
    fig, axes = plt.subplots(rows, 2, figsize=(FIGURE_WIDTH / 100, 3.4 * rows))
    axes = np.ravel(axes)
    for ax in axes[panels:]:
        ax.set_axis_off()
    _hist(
        axes[0],
        {k: q.scaled_jacobian for k, q in qualities.items()},
        np.linspace(-1, 1, 81),
        "scaled Jacobian (Verdict)",
        log=True,
    )
    axes[0].axvline(0.0, color="k", lw=0.6, ls=":")
    axes[0].legend(loc="upper left", fontsize=10)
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


def quad_panels(
    meshes: Mapping[str, tuple[np.ndarray, np.ndarray, QuadQuality]],
    out: str | Path,
    view: str = "front",
    camera=None,
    up: np.ndarray | None = None,
    columns: int = 2,
) -> Path:
    """The quad meshes of the compared methods, one panel each with the method's name and key
    figures above it, quads coloured by scaled Jacobian, one colour bar below all panels.

    Parameters
    ----------
    meshes : {method: (V (n, 3), Q (m, 4), QuadQuality)}
        Each method's quad mesh and its :func:`~layoutopt.quads.quality.quad_quality`.
    out : str or Path
        PNG to write, :data:`FIGURE_WIDTH` pixels wide.
    view : {"front", "side", "worst"}
        The shape's front or side camera (:func:`layoutopt.camera.shape_cameras` of the first
        mesh, shared by all panels), or per method a close-up of its worst quad (lowest scaled
        Jacobian).
    camera : optional
        One camera for every panel instead of ``view`` (:func:`view_camera`).
    up : (3,) array of float, optional
        The up direction; default the detected one of the first mesh.
    columns : int
        Panels per row.

    Returns
    -------
    Path
    """
    from matplotlib import cm, colors
    from PIL import Image

    from layoutopt.camera import closeup_camera, detect_up, fan_triangles, shape_cameras
    from layoutopt.render import render_mesh

    plt = _pyplot()
    names = list(meshes)
    rows = -(-len(names) // columns)
    panel = FIGURE_WIDTH // columns
    V0, Q0, _ = meshes[names[0]]
    up = detect_up(V0, fan_triangles(Q0)) if up is None else up
    shared = camera or (None if view == "worst" else shape_cameras(V0, Q0, up)[view])
    # laid out in pixels: a title band over each panel, the colour bar in a band below all
    band, legend = 52, 78
    width, height = FIGURE_WIDTH, rows * (panel + band) + legend
    fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(names):
            V, Q, quality = meshes[name]
            sj = quality.scaled_jacobian
            cam = shared or _worst_quad_camera(V, Q, sj, up, closeup_camera)
            path = render_mesh(
                V,
                Q,
                out=Path(tmp) / f"{i}.png",
                show_edges=True,
                face_values=np.clip(sj, 0.0, 1.0),
                cmap="RdYlGn",
                clim=(0.0, 1.0),
                window_size=(panel, panel),
                camera=cam,
                line_width=0.6,
            )
            row, col = divmod(i, columns)
            bottom = height - (row + 1) * (panel + band)
            ax = fig.add_axes([col * panel / width, bottom / height, panel / width, panel / height])
            ax.imshow(np.asarray(Image.open(path).convert("RGB")))
            ax.set_axis_off()
            ax.set_title(_panel_title(name, quality), fontsize=11, loc="left", pad=4)
    bar = fig.add_axes([0.2, 46 / height, 0.6, 14 / height])
    mappable = cm.ScalarMappable(colors.Normalize(0.0, 1.0), cmap="RdYlGn")
    cb = fig.colorbar(mappable, cax=bar, orientation="horizontal")
    cb.set_label("scaled Jacobian per quad (red: 0 or below, green: 1 = square)", fontsize=11)
    cb.ax.tick_params(labelsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return Path(out)


def _panel_title(name: str, quality: QuadQuality) -> str:
    """The method's name and its key figures: scaled Jacobian min / 1% / mean, max angle."""
    sj = quality.scaled_jacobian
    return (
        f"{label(name)} ({len(sj):,} quads)\nSJ min {sj.min():.2f} / 1% {np.percentile(sj, 1):.2f} / "
        f"mean {sj.mean():.2f}, max angle {quality.max_angle.max():.0f}\N{DEGREE SIGN}"
    )


def _worst_quad_camera(V, Q, sj, up, closeup_camera):
    """A close-up of the quad of lowest scaled Jacobian and its neighbourhood."""
    Q = np.asarray(Q, dtype=np.int64)
    worst = int(np.argmin(sj))
    centre = V[Q[worst]].mean(axis=0)
    edge = float(np.mean(np.linalg.norm(V[Q[:, 0]] - V[Q[:, 1]], axis=1)))
    return closeup_camera(V, Q, centre, 4 * edge, up)
