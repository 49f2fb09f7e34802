"""Shared setup of the benchmark scripts: the remeshed bunny with a QuadriFlow layout, timers, JSON.

The benchmark case follows the paper's setup (Section 7): pymeshlab's bundled bunny, isotropically
remeshed, normalized to unit area with its area centroid at the origin, and a coarse QuadriFlow
quad mesh as the initial layout (as in the paper's Table 1, bunny: 6,000 faces, 148 patches).
Resampling it once at the optimizer's spacing puts samples on the arcs, so the overlay and the
energy have the size they have during the optimization.

Import it from a script in this folder (``python benchmarks/bench_*.py`` puts the folder on
``sys.path``).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaluation.cases import bunny_mesh
from layoutopt import TriMesh
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.files import atomic_write_json

#: Folder of the default JSON outputs (git-ignored).
RESULTS = Path(__file__).resolve().parent / "results"

#: The reference implementation's runtimes (paper, Table 1; C++, LibTorch, 12 cores).
#: Per model: faces, patches, seconds per iteration, and the shares (%) of embedding,
#: evaluation and backpropagation in the total runtime.
REFERENCE = {
    "bunny": {
        "faces": 6000,
        "patches": 148,
        "s_per_iter": 16.0,
        "embed_pct": 20.8,
        "eval_pct": 4.2,
        "backprop_pct": 68.2,
    },
    "spot": {
        "faces": 17018,
        "patches": 206,
        "s_per_iter": 58.8,
        "embed_pct": 44.8,
        "eval_pct": 2.8,
        "backprop_pct": 47.2,
    },
}


@dataclass
class BunnyCase:
    """A remeshed, normalized bunny with an embedded QuadriFlow layout.

    Attributes
    ----------
    mesh : TriMesh
        Unit area, area centroid at the origin.
    initial : Embedding
        The QuadriFlow cage embedded by closest points and projected sleeves (arcs without
        samples).
    embedding : Embedding
        ``initial`` resampled at ``spacing`` (what the optimizer works on after iteration 5).
    spacing : float
        Sample spacing used for ``embedding``.
    setup_seconds : dict
        Wall time of ``remesh``, ``quadriflow``, ``embed`` and ``resample``.
    """

    mesh: TriMesh
    initial: Embedding
    embedding: Embedding
    spacing: float
    setup_seconds: dict


def bunny_case(
    faces: int = 6000, patches: int = 150, spacing: float | None = None, seed: int = 0
) -> BunnyCase:
    """Build the benchmark case (see the module docstring).

    Parameters
    ----------
    faces : int
        Target face count of the remeshed bunny.
    patches : int
        Target patch count of the QuadriFlow layout.
    spacing : float or None
        Arc sample spacing of the resampled embedding (unit-area units); ``None`` uses the
        optimizer's default, :func:`~layoutopt.embedding.resample.layout_spacing` of the layout.
    seed : int
        QuadriFlow seed.

    Returns
    -------
    BunnyCase
    """
    from layoutopt.embedding.resample import layout_spacing, resample
    from layoutopt.layout.init import quadriflow_cage

    sec = {}
    t0 = time.perf_counter()
    mesh = bunny_mesh(faces)
    t1 = time.perf_counter()
    Vc, polys = quadriflow_cage(mesh.V, mesh.F, patches, seed=seed, name="bunny")
    t2 = time.perf_counter()
    _, initial = embed_cage(mesh, Vc, polys, transform=False)
    initial.paths  # noqa: B018  (shorten the projected sleeves now, inside the timed setup)
    t3 = time.perf_counter()
    if spacing is None:
        spacing = layout_spacing(initial)
    emb = resample(initial, spacing)
    emb.paths  # noqa: B018
    t4 = time.perf_counter()
    sec.update(remesh=t1 - t0, quadriflow=t2 - t1, embed=t3 - t2, resample=t4 - t3)
    return BunnyCase(mesh, initial, emb, spacing, sec)


def dense_bunny(faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The bundled bunny (56k faces) subdivided twice (midpoints) and decimated to about
    ``faces`` faces, in the bundled file's coordinates: the large surfaces of
    ``bench_render.py`` and ``bench_scale.py``.

    Returns
    -------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
    """
    import pymeshlab

    from layoutopt.surface.shapes import bundled_bunny_path

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(bundled_bunny_path())
    # every edge split (the default splits only edges over 1% of the diagonal)
    ms.meshing_surface_subdivision_midpoint(iterations=2, threshold=pymeshlab.PercentageValue(0.0))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=faces, preservetopology=True, qualitythr=0.5
    )
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def time_factorization(emb: Embedding, ov, repeats: int) -> tuple[dict, dict]:
    """The floor: SuperLU of the interior Laplacian the energy factors, and solves with it.

    Parameters
    ----------
    emb : Embedding
    ov : Overlay
        ``build_overlay(emb)``, valid.
    repeats : int

    Returns
    -------
    times : dict
        ``factorize``, ``solve`` (u and v together) and ``adjoint`` (transposed solve) timings.
    system : dict
        Size of the system: ``n``, ``nnz`` and the factor's ``fill`` (nonzeros of L + U).
    """
    import torch

    from layoutopt.energy.geometry import face_geometry
    from layoutopt.energy.patch_system import PatchSystem
    from layoutopt.overlay.positions import overlay_positions

    d = torch.zeros((emb.layout.num_nodes, 2), dtype=torch.float64)
    X = overlay_positions(emb, ov, d)
    system = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, len(X), emb.layout.num_patches)
    geo = face_geometry(X, ov.F)
    values = system.laplacian_values(geo.cot).detach().numpy()
    pattern = system.pattern
    fact, lu = timed(lambda: pattern.factorize(values), repeats)
    rhs = np.random.default_rng(0).normal(size=(pattern.n, 2))
    solve, _ = timed(lambda: lu.solve(rhs), repeats)
    adjoint, _ = timed(lambda: lu.solve(rhs, trans="T"), repeats)
    size = {"n": pattern.n, "nnz": pattern.nnz, "fill": int(lu.L.nnz + lu.U.nnz)}
    return {"factorize": fact, "solve": solve, "adjoint": adjoint}, size


def describe(emb: Embedding) -> dict:
    """Sizes of an embedding: mesh faces, patches, nodes, segments, path crossings."""
    lay = emb.layout
    return {
        "mesh_faces": emb.mesh.num_faces,
        "mesh_vertices": emb.mesh.num_vertices,
        "patches": lay.num_patches,
        "arcs": lay.num_arcs,
        "nodes": lay.num_nodes,
        "corners": int(np.count_nonzero(lay.is_corner)),
        "segments": int(len(lay.segments)),
        "crossings": int(len(emb.paths.edges)),
    }


def timed(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[dict, object]:
    """Median, min and max wall time of ``fn()`` over ``repeats`` runs after ``warmup`` runs.

    Returns
    -------
    stats : dict
        ``median``, ``min``, ``max`` (seconds) and ``repeats``.
    out : object
        The result of the last call.
    """
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return summarize(times), out


def summarize(times: list[float]) -> dict:
    """Median, min and max of a list of durations (seconds)."""
    a = np.asarray(times, dtype=np.float64)
    return {
        "median": float(np.median(a)),
        "min": float(a.min()),
        "max": float(a.max()),
        "repeats": len(a),
    }


def set_threads(n: int | None) -> int:
    """Set torch's intra-op threads (``None`` keeps torch's default); return the count in use.

    The objective's tensors are small (tens of thousands of entries), so torch's OpenMP threads
    gain little; on a machine whose cores are busy with other processes they lose a lot (a
    thread that waits for a descheduled partner), which is why the scripts default to one.
    """
    import torch

    if n is not None:
        torch.set_num_threads(int(n))
    return torch.get_num_threads()


def machine() -> dict:
    """What the figures were measured on (the machine is shared: load average included)."""
    import torch

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "load_average": list(os.getloadavg()),
    }


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically, creating the folder."""
    atomic_write_json(path, data, allow_nan=True)


def table(rows: list[tuple], header: tuple) -> str:
    """Plain-text table with left-aligned first column and right-aligned others."""
    cells = [tuple(str(c) for c in header)] + [tuple(str(c) for c in r) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def fmt(r: tuple) -> str:
        return "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))
        )

    lines = [fmt(cells[0]), "  ".join("-" * w for w in widths)]
    return "\n".join(lines + [fmt(r) for r in cells[1:]])
