"""Quad meshes from optimized layouts against the baselines (paper, Section 7.5, Figure 14).

For one model :func:`compare_model` runs the whole comparison:

1. isotropic remesh of the source mesh to about ``faces`` faces (its genus checked), written to
   ``OUT/mesh.obj`` (the source is read in place, never copied);
2. a coarse quad layout from a *layout source*: the automatic layout with about ``patches``
   patches (``--layout auto``, the default: :func:`auto_layout_source`), QuadriFlow
   (``"quadriflow"``), a cage OBJ or embedding JSON file, or any callable
   ``mesh -> (Vc, polys)``, written to ``OUT/layout.obj``;
3. the optimization (:func:`~layoutopt.optimize.run.optimize_run`, default
   :class:`~layoutopt.optimize.optimizer.OptimizerConfig`) into ``OUT/optimized/``;
4. chord integers for about ``quads`` quads on the optimized embedding, and the same integers
   (:func:`~layoutopt.quads.baselines.same_sizes`) for the Laplacian-smoothed initial embedding
   (:func:`~layoutopt.quads.baselines.laplacian_smoothed`) and the unoptimized one; the three
   extractions, and QuadriFlow at the optimized mesh's quad count
   (:func:`~layoutopt.quads.baselines.quadriflow_at_count`), written as ``OUT/quads_<method>.obj``;
5. Verdict's measures and the summary of each (:mod:`layoutopt.quads.quality`), the patch
   corner angles of the three embeddings and, for every method, where its inverted quads are:
   in patches with a reflex (> 180 degrees) or a sharp (< :data:`SHARP` degrees) corner;
6. the Laplacian baseline at other round counts (:data:`ROUNDS_SWEEP`), to show how much the
   comparison depends on the one fixed count, and the optimization retraced with the quality
   measured along the way (:func:`trajectory`);
7. the runtime row (Table 1's columns) from ``history.json``, figures
   (:mod:`pipeline.plots`), ``OUT/comparison.json`` and ``OUT/comparison.md``.

Usage::

    python -m evaluation.compare --out DIR [--models bunny,spot,bob,kitten] [--faces 6000]
        [--patches 150] [--quads 3500] [--layout auto|quadriflow|FILE] [--rounds 10]
        [--iterations N] [--figures docs/figures] [--meshes ../shared/data/meshes]

Several models also give ``DIR/tables.md`` and ``DIR/runtime.md/.json``. The shared meshes are
read from ``--meshes`` (default ``../shared/data/meshes`` beside the repository); a missing one
is skipped with a notice.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.errors import EmbeddingError, LayoutoptError, MeshError
from layoutopt.files import atomic_write_json, atomic_write_text
from layoutopt.io import read_json, write_mesh, write_obj
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.run import optimize_run
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.baselines import (
    LAPLACIAN_ROUNDS,
    laplacian_smoothed,
    quadriflow_at_count,
    same_sizes,
)
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.quality import patch_corner_angles, quad_quality, quality_summary
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count
from layoutopt.start.validate import cage_conflicts
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.remesh import isotropic_remesh, topology
from layoutopt.surface.shapes import bundled_bunny_path
from pipeline.plots import quad_panels, quality_figure, view_camera
from pipeline.tables import quality_markdown, runtime_markdown, runtime_row, write_runtime_table

#: The shared meshes, beside the repository (read in place).
SHARED_MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"

#: Models of the report (and of :mod:`evaluation.quad_table`): source (a file name in the shared folder, or ``None`` for pymeshlab's
#: bunny), expected genus, and the view direction of the renders (the meshes are y-up).
MODELS = {
    "bunny": {"file": None, "genus": 0, "view": (0.3, 0.25, 1.0)},
    "spot": {"file": "spot.obj", "genus": 0, "view": (1.0, 0.35, 0.6)},
    "bob": {"file": "bob.obj", "genus": 1, "view": (0.8, 0.45, 1.0)},
    "kitten": {"file": "kitten_lowres.obj", "genus": 1, "view": (1.0, 0.3, 0.7)},
    "fandisk": {"file": "fandisk.obj", "genus": 0, "view": (1.0, 0.5, 0.8)},
    "rocker_arm": {"file": "rocker_arm.obj", "genus": 1, "view": (0.4, 1.0, 0.5)},
    "fertility": {"file": "fertility.off", "genus": 4, "view": (0.2, 0.2, 1.0)},
}

#: The compared methods, in table order.
METHODS = ("ours", "laplacian", "unoptimized", "quadriflow")

#: A patch corner below this angle (degrees) is *sharp*: its corner quad degenerates.
SHARP = 30.0

#: QuadriFlow seeds :func:`make_layout` tries for a validly embedded layout.
LAYOUT_TRIES = 5

#: Iterations at which :func:`trajectory` measures the optimization.
TRAJECTORY_AT = (10, 20, 40, 80, 120, 160, 200, 300)

#: Round counts of the Laplacian sweep.
ROUNDS_SWEEP = (1, 2, 5, 20)

LayoutSource = str | Path | Callable[[TriMesh], tuple[np.ndarray, list[list[int]]]]


def source_path(name: str, meshes: Path = SHARED_MESHES) -> Path:
    """The source mesh file of a model of :data:`MODELS`."""
    f = MODELS[name]["file"]
    return Path(bundled_bunny_path()) if f is None else Path(meshes) / f


def remeshed(source: Path, faces: int, genus: int | None, out: Path) -> Path:
    """Remesh ``source`` to about ``faces`` faces and write ``out``; check the genus."""
    mesh = load_mesh(source, normalize=False)
    V, F = isotropic_remesh(mesh.V, mesh.F, target_faces=faces, name=source.name)
    g = topology(V, F)["genus"]
    if genus is not None and g != genus:
        raise MeshError(f"{source}: remeshed surface has genus {g}, expected {genus}")
    write_mesh(out, V, F)
    return out


def auto_layout_source(patches: int, seed: int) -> Callable[[TriMesh], tuple[np.ndarray, list]]:
    """The automatic layout method (:func:`~layoutopt.layout.init.auto.auto_layout`) as a layout
    source: about ``patches`` patches, simplification rerun where the embedding would fail."""

    def auto(mesh: TriMesh) -> tuple[np.ndarray, list[list[int]]]:
        lay = auto_layout(
            mesh.V,
            mesh.F,
            patches=patches,
            seed=seed,
            check=lambda Vc, polys: cage_conflicts(mesh, Vc, polys, transform=False),
            name="layout",
        )
        return lay.Vc, lay.polygons

    return auto


def make_layout(
    mesh: TriMesh,
    source: LayoutSource,
    patches: int,
    out: Path,
    seed: int,
    tries: int = LAYOUT_TRIES,
) -> tuple[Path, dict]:
    """The layout file the optimization starts from (see the module docstring, step 2).

    A made layout (QuadriFlow or a callable) must embed validly by closest-point projection; a
    QuadriFlow cage whose projected arcs cross is replaced by the next seed's, up to ``tries``.

    Returns
    -------
    Path, dict
        The layout file and what made it (``source``; ``seed`` and ``rejected`` seeds with
        their reasons for QuadriFlow).
    """
    if isinstance(source, str | Path) and source != "quadriflow":
        return Path(source), {"source": str(source)}
    info = {"source": getattr(source, "__name__", "quadriflow"), "rejected": {}}
    for s in range(seed, seed + (1 if callable(source) else tries)):
        if callable(source):
            Vc, polys = source(mesh)
        else:
            Vc, polys = quadriflow_cage(mesh.V, mesh.F, patches, seed=s, name="layout")
        Vc = np.asarray(Vc, dtype=np.float64)
        ov = build_overlay(embed_cage(mesh, Vc, polys, transform=False)[1])
        if ov.is_valid:
            save_cage(out, mesh.transform.invert(Vc), polys)
            return out, {**info, "seed": s}
        info["rejected"][s] = ov.reason
    raise EmbeddingError(f"no valid initial embedding from {info['source']}: {info['rejected']}")


def corner_report(emb: Embedding, Q: np.ndarray, quad_patch: np.ndarray, sj: np.ndarray) -> dict:
    """Patch corner angles of an embedding, and how its quad mesh's inverted quads relate to them.

    ``Q`` is the extracted mesh (its first ``emb.layout.num_corners`` vertices are the layout's
    corners), ``quad_patch`` each quad's patch, ``sj`` its scaled Jacobians.

    Returns
    -------
    dict
        ``angles`` (the (P, 4) array), ``reflex`` (corners over 180 degrees), ``sharp`` (under
        :data:`SHARP`), ``angle_min`` / ``angle_max`` / ``angle_p1`` / ``angle_p99``,
        ``bad_patches`` (patches with a reflex or sharp corner), ``inverted``,
        ``inverted_in_bad_patches``, ``inverted_at_corners`` (inverted quads with a layout corner
        as a vertex), ``patches_with_inverted`` and, per patch with inverted
        quads, its corner angles (``inverted_patch_corners``).
    """
    A = patch_corner_angles(emb)
    bad = np.flatnonzero(((A > 180) | (A < SHARP)).any(axis=1))
    inv = sj <= 0
    inv_patches = np.unique(quad_patch[inv])
    return {
        "angles": A,
        "reflex": int((A > 180).sum()),
        "sharp": int((A < SHARP).sum()),
        "angle_min": float(np.nanmin(A)),
        "angle_max": float(np.nanmax(A)),
        "angle_p1": float(np.nanpercentile(A, 1)),
        "angle_p99": float(np.nanpercentile(A, 99)),
        "bad_patches": bad.tolist(),
        "inverted": int(inv.sum()),
        "inverted_in_bad_patches": int(np.isin(quad_patch[inv], bad).sum()),
        "inverted_at_corners": int((Q[inv] < emb.layout.num_corners).any(axis=1).sum()),
        "patches_with_inverted": len(inv_patches),
        "inverted_patch_corners": {int(p): np.round(A[p], 1).tolist() for p in inv_patches},
    }


def trajectory(
    initial: Embedding, config: OptimizerConfig, sizes, at: tuple[int, ...] = TRAJECTORY_AT
) -> list[dict]:
    """Quad quality and patch corners along an optimization run, at the iterations ``at``.

    A second run of the optimizer from ``initial`` with ``config`` (deterministic at a fixed
    thread count, so it retraces the run of :func:`compare_model`; its final energy is recorded
    to check that). At each iteration of ``at`` (and at the end) the embedding is extracted with
    the chord integers ``sizes`` (:func:`~layoutopt.quads.baselines.same_sizes`).

    Returns
    -------
    list of dict
        ``iteration``, ``energy``, ``sj_min``, ``sj_p1``, ``inverted``, ``max_angle_max``,
        ``reflex`` / ``sharp`` (patch corners over 180 / under :data:`SHARP` degrees),
        ``angle_min``, ``angle_max``; ``error`` instead when the extraction failed.
    """
    opt = Optimizer(initial, config)
    rows: list[dict] = []

    def snapshot() -> None:
        emb = opt.last.embedding
        row = {"iteration": opt.schedule.iteration, "energy": float(opt.last.evaluation.energy)}
        try:
            qe = extract_quads(emb, same_sizes(sizes, emb.layout))
        except LayoutoptError as exc:
            rows.append({**row, "error": str(exc)})
            return
        q = quad_quality(qe.V, qe.Q)
        sj, amax = q.scaled_jacobian, q.max_angle
        A = patch_corner_angles(emb)
        rows.append(
            {
                **row,
                "sj_min": float(sj.min()),
                "sj_p1": float(np.percentile(sj, 1)),
                "inverted": int((sj <= 0).sum()),
                "max_angle_max": float(amax.max()),
                "reflex": int((A > 180).sum()),
                "sharp": int((A < SHARP).sum()),
                "angle_min": float(np.nanmin(A)),
                "angle_max": float(np.nanmax(A)),
            }
        )

    snapshot()
    opt.run(callback=lambda rec: snapshot() if opt.schedule.iteration in at else None)
    if rows[-1]["iteration"] != opt.schedule.iteration:
        snapshot()
    return rows


def compare_model(
    name: str,
    source: Path,
    out: Path,
    faces: int = 6000,
    patches: int = 150,
    quads: int = 3500,
    layout: LayoutSource = "quadriflow",
    config: OptimizerConfig | None = None,
    rounds: int = LAPLACIAN_ROUNDS,
    genus: int | None = None,
    view=(0.3, 0.25, 1.0),
    figures: Path | None = None,
    seed: int = 0,
) -> dict:
    """Run the comparison for one model (module docstring) and write its files into ``out``.

    Parameters
    ----------
    name : str
        Model name (tables, figure names).
    source : Path
        Source triangle mesh (read in place).
    out : Path
        Results folder.
    faces, patches, quads : int
        Remeshing target, QuadriFlow layout patches, target quad count of the extraction.
    layout : "quadriflow", path or callable
        The layout source (module docstring, step 2).
    config : OptimizerConfig, optional
        Default configuration when omitted.
    rounds : int
        Laplacian smoothing rounds of the baseline.
    genus : int, optional
        Expected genus of the remeshed surface.
    view : (3,) floats
        Render direction.
    figures : Path, optional
        Folder of the figures (default ``out``).
    seed : int
        QuadriFlow seed.

    Returns
    -------
    dict
        What ``comparison.json`` holds: ``summaries`` per method, ``corners`` per embedding
        method, ``laplacian`` (smoothing report), ``sweep``, ``quadriflow`` (its runs),
        ``runtime`` (Table 1 row), ``chords``, ``seconds`` and the file names.

    Examples
    --------
    >>> r = compare_model("bunny", Path(bundled_bunny_path()), Path("out/bunny"))
    >>> r["summaries"]["ours"]["sj_min"], r["summaries"]["laplacian"]["sj_min"]
    """
    out = Path(out)
    figures = out if figures is None else Path(figures)
    out.mkdir(parents=True, exist_ok=True)
    sec = {}
    t = time.perf_counter()
    mesh_path = remeshed(Path(source), faces, genus, out / "mesh.obj")
    mesh = load_mesh(mesh_path)
    layout_path, layout_info = make_layout(mesh, layout, patches, out / "layout.obj", seed)
    sec["setup"] = time.perf_counter() - t

    t = time.perf_counter()
    cfg = config or OptimizerConfig()
    opt = optimize_run(
        mesh_path, layout_path, out / "optimized", cfg, progress=False, pictures=False
    )
    sec["optimize"] = time.perf_counter() - t
    ours = opt.result.embedding
    initial = Embedding.load(out / "optimized" / "initial.json", mesh)

    t = time.perf_counter()
    sizes = sizes_for_quad_count(ours.layout, embedded_arc_lengths(ours), quads)
    smooth = laplacian_smoothed(initial, rounds=rounds)
    smooth.embedding.save(out / "laplacian.json")
    embeddings = {"ours": ours, "laplacian": smooth.embedding, "unoptimized": initial}
    V_, Q_, patch_of = {}, {}, {}
    for method, emb in embeddings.items():
        qe = extract_quads(emb, same_sizes(sizes, emb.layout))
        qe.save(out / f"quads_{method}.obj")
        V_[method], Q_[method], patch_of[method] = qe.V, qe.Q, qe.quad_patch
    # preserve-sharp when ours ran with crease constraints (the surface has creases): the fair peer
    sharp = bool(opt.run_info.get("creases"))
    Vq, Qq, qf_info = quadriflow_at_count(mesh, len(Q_["ours"]), seed=seed, sharp=sharp)
    write_obj(out / "quads_quadriflow.obj", mesh.transform.invert(Vq), Qq)
    V_["quadriflow"], Q_["quadriflow"] = Vq, Qq
    sec["meshes"] = time.perf_counter() - t

    t = time.perf_counter()
    surface = (mesh.V, mesh.F)
    qual = {m: quad_quality(V_[m], Q_[m]) for m in METHODS}
    summaries = {m: quality_summary(V_[m], Q_[m], surface, quality=qual[m]) for m in METHODS}
    corners = {
        m: corner_report(embeddings[m], Q_[m], patch_of[m], qual[m].scaled_jacobian)
        for m in embeddings
    }
    sweep = {}
    for r in sorted({0, *ROUNDS_SWEEP, rounds}):
        sm = laplacian_smoothed(initial, rounds=r)
        qe = extract_quads(sm.embedding, same_sizes(sizes, sm.embedding.layout))
        s = quality_summary(qe.V, qe.Q)
        A = patch_corner_angles(sm.embedding)
        sweep[r] = {
            "rounds_done": sm.rounds,
            "stopped": sm.stopped,
            **{k: s[k] for k in ("sj_min", "sj_p1", "sj_mean", "inverted", "max_angle_max")},
            "max_angle_over_150": s["max_angle_over_150"],
            "reflex": int((A > 180).sum()),
            "sharp": int((A < SHARP).sum()),
        }
    sec["metrics"] = time.perf_counter() - t
    t = time.perf_counter()
    path = trajectory(initial, cfg, sizes)
    sec["trajectory"] = time.perf_counter() - t

    history = read_json(out / "optimized" / "history.json", "history")
    runtime = runtime_row(name, history, mesh.num_faces, ours.layout.num_patches)
    energy = [r["energy"] for r in history["records"]]
    t = time.perf_counter()
    fig_q = quality_figure(
        qual,
        figures / f"{name}_quality.png",
        corner_angles={m: c["angles"] for m, c in corners.items()},
        energy=energy,
        title=f"{name}: {mesh.num_faces} faces, {ours.layout.num_patches} patches, "
        f"{len(Q_['ours'])} quads",
    )
    fig_r = quad_panels(
        {m: (mesh.transform.invert(V_[m]), Q_[m], qual[m]) for m in METHODS},
        figures / f"{name}_quads.png",
        camera=view_camera(mesh.transform.invert(mesh.V), view),
    )
    sec["figures"] = time.perf_counter() - t

    result = {
        "model": name,
        "source": str(source),
        "faces": mesh.num_faces,
        "genus": mesh.genus,
        "layout": {
            **layout_info,
            "patches": ours.layout.num_patches,
            "corners": ours.layout.num_corners,
        },
        "config": dataclasses.asdict(cfg),
        "optimizer": {
            "iterations": runtime["iterations"],
            "energy_first": energy[0] if energy else None,
            "energy_last": energy[-1] if energy else None,
            # the optimizer's result: its lowest-energy accepted iterate
            "energy_result": history["header"]["result"]["energy"],
            "result_iteration": history["header"]["result"]["iteration"],
            "converged": runtime["iterations"] < cfg.iterations,
        },
        "chords": {"num_chords": sizes.num_chords, "quads": sizes.num_quads},
        "summaries": summaries,
        "corners": {m: {k: v for k, v in c.items() if k != "angles"} for m, c in corners.items()},
        "laplacian": smooth.report(),
        "sweep": sweep,
        "trajectory": path,
        "quadriflow": qf_info,
        "runtime": runtime,
        "seconds": sec,
        "figures": [str(fig_q), str(fig_r)],
    }
    atomic_write_json(out / "comparison.json", result, allow_nan=True)
    atomic_write_text(out / "comparison.md", model_markdown(result) + "\n")
    return result


def model_markdown(result: dict) -> str:
    """The tables of one model: quality per method, the corner analysis, the Laplacian sweep."""
    name = result["model"]
    lines = [
        f"### {name}",
        "",
        f"{result['faces']:,} faces, genus {result['genus']}, layout "
        f"{result['layout']['source']}"
        + (f" (seed {result['layout']['seed']})" if "seed" in result["layout"] else "")
        + f" with {result['layout']['patches']} patches; "
        f"{result['optimizer']['iterations']} iterations, energy "
        f"{result['optimizer']['energy_first']:.4g} -> {result['optimizer']['energy_result']:.4g} "
        f"(the result: iteration {result['optimizer']['result_iteration']}; last "
        f"{result['optimizer']['energy_last']:.4g}); "
        f"{result['chords']['num_chords']} chords. QuadriFlow: {result['quadriflow']['quads']} "
        f"quads ({100 * result['quadriflow']['relative_error']:.1f}% off, "
        f"{len(result['quadriflow']['runs'])} runs).",
        "",
        quality_markdown(result["summaries"]),
        "",
        "Patch corners (degrees) and where the inverted quads are:",
        "",
        "| method | corner min | 1% | 99% | max | corners > 180 | corners < 30 | inverted | "
        "in patches with such a corner | touching a layout corner | patches with inverted quads |",
        "|" + " --- |" * 11,
    ]
    for m, c in result["corners"].items():
        lines.append(
            f"| {m} | {c['angle_min']:.1f} | {c['angle_p1']:.1f} | {c['angle_p99']:.1f} | "
            f"{c['angle_max']:.1f} | {c['reflex']} | {c['sharp']} | {c['inverted']} | "
            f"{c['inverted_in_bad_patches']} | {c['inverted_at_corners']} | "
            f"{c['patches_with_inverted']} |"
        )
    lines += [
        "",
        "Laplacian baseline by smoothing rounds (same chord integers):",
        "",
        "| rounds | done | SJ min | SJ 1% | inverted | max angle | > 150 deg | corners > 180 | "
        "corners < 30 |",
        "|" + " --- |" * 9,
    ]
    for r, s in result["sweep"].items():
        lines.append(
            f"| {r} | {s['rounds_done']} | {s['sj_min']:.3f} | {s['sj_p1']:.3f} | "
            f"{s['inverted']} | {s['max_angle_max']:.1f} | {s['max_angle_over_150']:.2%} | "
            f"{s['reflex']} | {s['sharp']} |"
        )
    lines += [
        "",
        "Along the optimization (same chord integers):",
        "",
        "| iteration | energy | SJ min | SJ 1% | inverted | max angle | corners > 180 | "
        "corners < 30 | corner min | corner max |",
        "|" + " --- |" * 10,
    ]
    for s in result["trajectory"]:
        if "error" in s:
            lines.append(f"| {s['iteration']} | {s['energy']:.4g} | {s['error']} |" + " |" * 7)
            continue
        lines.append(
            f"| {s['iteration']} | {s['energy']:.4g} | {s['sj_min']:.3f} | {s['sj_p1']:.3f} | "
            f"{s['inverted']} | {s['max_angle_max']:.1f} | {s['reflex']} | {s['sharp']} | "
            f"{s['angle_min']:.1f} | {s['angle_max']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--models", default="bunny,spot,bob,kitten")
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--quads", type=int, default=3500)
    ap.add_argument(
        "--layout", default="auto", help="'auto' (default), 'quadriflow' or a layout file"
    )
    ap.add_argument("--rounds", type=int, default=LAPLACIAN_ROUNDS)
    ap.add_argument("--iterations", type=int, help="optimizer iterations (default: the config's)")
    ap.add_argument("--figures", type=Path, help="figure folder (default: each model's folder)")
    ap.add_argument("--meshes", type=Path, default=SHARED_MESHES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--w-corner", type=float, default=None, help="corner-angle weight (default: the config's)"
    )
    ap.add_argument(
        "--corner-tolerance",
        type=float,
        default=None,
        help="relative corner-angle deviation left free (default: the config's)",
    )
    args = ap.parse_args(argv)

    from layoutopt.threads import set_threads

    set_threads(1)
    cfg = OptimizerConfig()
    if args.iterations is not None:
        cfg = dataclasses.replace(cfg, iterations=args.iterations)
    for key in ("w_corner", "corner_tolerance"):
        if getattr(args, key) is not None:
            cfg = dataclasses.replace(
                cfg, weights=dataclasses.replace(cfg.weights, **{key: getattr(args, key)})
            )
    results = []
    for name in args.models.split(","):
        src = source_path(name, args.meshes)
        if not src.is_file():
            print(f"{name}: {src} not found; skipped", file=sys.stderr)
            continue
        spec = MODELS[name]
        r = compare_model(
            name,
            src,
            args.out / name,
            faces=args.faces,
            patches=args.patches,
            quads=args.quads,
            layout=(
                auto_layout_source(args.patches, args.seed)
                if args.layout == "auto"
                else args.layout
            ),
            config=cfg,
            rounds=args.rounds,
            genus=spec["genus"],
            view=spec["view"],
            figures=args.figures,
            seed=args.seed,
        )
        print(model_markdown(r), "\n", flush=True)
        results.append(r)
    if results:
        rows = [r["runtime"] for r in results]
        write_runtime_table(rows, args.out / "runtime")
        tables = "\n\n".join(model_markdown(r) for r in results)
        atomic_write_text(args.out / "tables.md", tables + "\n\n" + runtime_markdown(rows) + "\n")
        print(runtime_markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
