"""Optimizer demonstrations (paper Sections 7.1 and 7.7): JSON summaries and before/after pictures.

Three demonstrations, each run by the :class:`~layoutopt.optimize.optimizer.Optimizer` with the default
:class:`~layoutopt.optimize.optimizer.OptimizerConfig` (``w_align = 0`` unless noted):

a. :func:`sphere_cube_demo`: a cube layout (one patch per cube side, a few samples per arc) on a
   sphere from a strongly perturbed start. The optimum of the distortion energy on a sphere is the
   cube inscribed in it, up to rotation: the 8 corners are matched to the cube's vertices by the
   layout's combinatorics (corner ``i`` of the layout is vertex ``i`` of the cage that
   :func:`~layoutopt.layout.init.cube_cage` built; resampling keeps the corners first, in order), the best
   rotation is fitted (Kabsch, on the corner directions from the sphere's centre) and the largest
   angle between a corner and its rotated cube vertex is reported before and after. The run has
   no early stop; the iteration at which the optimizer's own convergence test (``patience``) would
   have stopped it is recorded, with the deviation there. ``sphere`` uses the default resampling
   spacing (set from the layout: three segments on the median arc), ``sphere_coarse`` a fixed
   spacing of :data:`COARSE_SPACING`: with dense samples (five or more segments per arc) the arcs
   can lengthen by wiggling, which the energy rewards on a sphere (the rectangle's sides are the
   arcs' lengths and a spherical patch mapped onto a rectangle with geodesic side lengths is
   compressed), so the corners need not go to the cube there.
b. :func:`rounded_cube_demo`: ``3 x 3`` patches per side of a cube layout on a rounded cube from a
   perturbed start: the energy drops and no patch collapses (smallest patch area over the mean,
   from the overlay's ``patch_of_face`` and 3D face areas, before and after).
c. :func:`bunny_demo`: a QuadriFlow layout of about 150 patches on the bunny remeshed to about
   6,000 faces (paper, Table 1): energy before and after, iterations, seconds per iteration with
   the embed / eval / backprop breakdown; optionally with ``w_align = 0.1``.

Every run keeps a compact per-iteration history (energy, step, accepted, retries, nodes, flipped
faces and the largest single-face energy term, where overlay slivers show up) for diagnosis.

Usage::

    python -m evaluation.demos --out DIR [--quick] [--align] [--no-pictures] [--progress]
        [--only sphere,sphere_coarse,rounded_cube,bunny,bunny_align] [--threads 1]

``--quick`` runs tiny versions (small meshes, a few iterations; used by the smoke test);
``--align`` adds ``bunny_align`` (``w_align = 0.1``) to the default selection.
``--threads`` sets torch's intra-op threads (default 1: the objective's tensors are small and
extra threads only add synchronization; 0 keeps torch's default).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from evaluation.cases import bunny_embedding, normalized_mesh, valid_start
from evaluation.metrics import cube_deviation, patch_area_summary, top_patches
from layoutopt.embedding.embedding import Embedding
from layoutopt.energy.objective import ObjectiveWeights
from layoutopt.files import atomic_write_json
from layoutopt.layout.init import cube_cage
from layoutopt.optimize.history import summarize_history
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.run import render
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.remesh import isotropic_remesh
from layoutopt.surface.shapes import icosphere, rounded_cube

#: Largest corner deviation (degrees) at which demo (a) counts as converged to the cube.
CUBE_TOLERANCE_DEG = 2.0

#: Sample spacing of the second run of demo (a): two samples per arc on the unit-area sphere.
COARSE_SPACING = 0.12

#: Camera of the bunny pictures: front left, y up (the bundled bunny's frame, normalized).
BUNNY_CAMERA = [(0.6, 0.45, 1.35), (0.04, 0.07, -0.04), (0.0, 1.0, 0.0)]


def run_optimizer(
    emb: Embedding,
    config: OptimizerConfig,
    stop_at_convergence: bool = True,
    watch=None,
    progress: bool = False,
) -> tuple[Optimizer, dict]:
    """Run the optimizer and summarize the run.

    Parameters
    ----------
    emb : Embedding
        Valid initial embedding.
    config : OptimizerConfig
        ``config.iterations`` is the iteration cap.
    stop_at_convergence : bool
        Stop when :attr:`Optimizer.converged` (the default test); else run all iterations (the
        iteration at which the test first fires is recorded either way).
    watch : callable, optional
        ``watch(embedding) -> float`` recorded per iteration (e.g. the corner deviation).
    progress : bool
        Print one line every 25 iterations.

    Returns
    -------
    Optimizer, dict
        The optimizer (its ``embedding`` is the last accepted iterate) and a summary:
        :func:`~layoutopt.optimize.history.summarize_history`, the energies before and after,
        where the convergence test fired, energy spikes, flipped faces, the patches with the
        largest energy, and the per-iteration ``watch`` values.
    """
    t0 = time.perf_counter()
    opt = Optimizer(emb, config)
    init_s = time.perf_counter() - t0
    e0 = opt.last.evaluation.energy
    watched: list[float] = []

    def each(rec: dict) -> None:
        if watch is not None:
            watched.append(watch(opt.last.embedding))
        if progress and rec["iteration"] % 25 == 0:
            print(
                f"  it {rec['iteration']:4d}  E {rec['energy']:.6g}  step {rec['step']:.2e}  "
                f"nodes {rec['nodes']}  flipped {rec['flipped_faces']}",
                flush=True,
            )

    history = opt.run(callback=each, until_converged=stop_at_convergence)
    energies = np.array([r["energy"] for r in history]) if history else np.array([e0])
    # A spike: an accepted iterate whose energy is more than twice the best one before it.
    best_before = np.minimum.accumulate(np.r_[e0, energies[:-1]])
    fired = [r["iteration"] for r in history if r["stall"] >= config.patience]
    summary = summarize_history(history)
    summary.update(
        energy_before=e0,
        energy_after=opt.last.evaluation.energy,
        energy_min=float(min(e0, energies.min())),
        terms_after=dict(opt.last.evaluation.terms),
        converged=bool(opt.converged),
        convergence_test_fired_at=fired[0] if fired else None,
        energy_spikes=int(np.count_nonzero(energies > 2.0 * best_before)),
        max_flipped_faces=int(max((r["flipped_faces"] for r in history), default=0)),
        flipped_faces_after=int(opt.last.evaluation.stats.get("flipped_faces", 0)),
        tiny_steps=int(sum(r["step"] < 1e-6 for r in history)),
        top_patches=top_patches(opt.last.evaluation),
        nodes_before=emb.layout.num_nodes,
        nodes_after=opt.last.embedding.layout.num_nodes,
        seconds_init=init_s,
        watch=watched,
        energies=energies.tolist(),
    )
    return opt, summary


def _render(emb: Embedding, path: Path, **kwargs) -> str:
    return render(emb, path, **kwargs).name


def _header(summary: dict) -> str:
    return (
        f"E {summary['energy_before']:.6g} -> {summary['energy_after']:.6g} in "
        f"{summary['iterations']} iterations ({summary['rejected']} rejected, "
        f"{summary['retries']} retries, {summary['energy_spikes']} energy spikes), "
        f"{summary['wall_median']:.3f} s/it"
    )


# ---------------------------------------------------------------------------- demonstrations
def sphere_cube_demo(
    out: Path | None,
    subdivisions: int = 4,
    samples_per_arc: int = 2,
    perturb: float = 0.35,
    iterations: int = 300,
    seed: int = 0,
    tolerance_deg: float = CUBE_TOLERANCE_DEG,
    sample_spacing: float | None = None,
    pictures: bool = True,
    progress: bool = False,
    tag: str = "sphere_cube",
) -> dict:
    """Demo (a): a perturbed cube layout on a sphere should end at the inscribed cube.

    Parameters
    ----------
    out : Path or None
        Folder for the pictures (none written when ``None`` or ``pictures`` is false).
    subdivisions : int
        Icosphere subdivisions (4: 5,120 faces).
    samples_per_arc : int
        Samples per arc of the initial cage (the optimizer resamples at its spacing later).
    perturb : float
        :func:`~layoutopt.layout.init.perturb_cage` amount (corner moves relative to the arc chord).
    iterations : int
        Iterations run (no early stop, see the module docstring).
    seed : int
        First perturbation seed tried.
    tolerance_deg : float
        Largest corner deviation that counts as "at the cube".
    sample_spacing : float or None
        Resampling spacing of the optimizer (``None``: the default, set from the layout).
    pictures, progress : bool
    tag : str
        Prefix of the picture names.

    Returns
    -------
    dict
        Setup, the run summary, and the corner deviations ``before``, ``at_convergence_test``,
        ``after`` and ``at_min_energy`` (each with ``max_deg``), and ``within_tolerance``.
    """
    mesh = normalized_mesh(*icosphere(subdivisions), name="sphere")
    Vc, polys = cube_cage(k=1, samples_per_arc=samples_per_arc, fit_to=mesh.V)
    emb, used_seed = valid_start(mesh, Vc, polys, perturb, seed)
    corners = np.flatnonzero(emb.layout.is_corner)
    dirs = Vc[corners] / np.linalg.norm(Vc[corners], axis=1, keepdims=True)
    before = cube_deviation(emb, dirs)
    cfg = OptimizerConfig(iterations=iterations, weights=ObjectiveWeights(w_align=0.0))
    if sample_spacing is not None:
        cfg.sample_spacing = sample_spacing
    opt, run = run_optimizer(
        emb,
        cfg,
        stop_at_convergence=False,
        watch=lambda e: cube_deviation(e, dirs)["max_deg"],
        progress=progress,
    )
    after = cube_deviation(opt.last.embedding, dirs)
    watched, energies = run["watch"], run["energies"]
    at_test = None
    if run["convergence_test_fired_at"] is not None:
        at_test = watched[run["convergence_test_fired_at"]]
    i_min = int(np.argmin(energies)) if watched else 0
    result = {
        "setup": {
            "mesh_faces": mesh.num_faces,
            "samples_per_arc": samples_per_arc,
            "perturb": perturb,
            "seed": used_seed,
            "tolerance_deg": tolerance_deg,
            "sample_spacing": cfg.sample_spacing,
            "config": "OptimizerConfig defaults, no early stop"
            + ("" if sample_spacing is None else f", sample_spacing={sample_spacing}"),
        },
        "deviation_before": before,
        "deviation_after": after,
        "deviation_max_deg_at_convergence_test": at_test,
        "deviation_max_deg_at_min_energy": watched[i_min] if watched else before["max_deg"],
        "min_energy_iteration": i_min,
        "within_tolerance": bool(after["max_deg"] <= tolerance_deg),
        "run": run,
    }
    if pictures and out is not None:
        result["pictures"] = [
            _render(emb, Path(out) / f"{tag}_before.png"),
            _render(opt.last.embedding, Path(out) / f"{tag}_after.png"),
        ]
    return result


def rounded_cube_demo(
    out: Path | None,
    faces: int | None = 6000,
    subdivisions: int = 20,
    k: int = 3,
    perturb: float = 0.2,
    iterations: int = 200,
    seed: int = 0,
    pictures: bool = True,
    progress: bool = False,
) -> dict:
    """Demo (b): ``k x k`` patches per side on a rounded cube; the energy drops, no patch collapses.

    Parameters
    ----------
    out : Path or None
        Folder for the pictures.
    faces : int or None
        Isotropic remeshing target (``None``: keep the generator's ``12 subdivisions^2`` faces).
    subdivisions : int
        :func:`~layoutopt.surface.shapes.rounded_cube` grid cells per cube edge.
    k : int
        Patches per cube edge.
    perturb : float
        :func:`~layoutopt.layout.init.perturb_cage` amount of the start (0: the projected cage).
    iterations : int
        Iteration cap; the optimizer's convergence test may stop earlier.
    seed : int
        First perturbation seed tried.
    pictures, progress : bool

    Returns
    -------
    dict
        Setup, the run summary, patch areas before and after, ``no_collapse`` and
        ``energy_dropped``.
    """
    V, F = rounded_cube(subdivisions=subdivisions)
    if faces is not None:
        V, F = isotropic_remesh(V, F, target_faces=faces, name="rounded_cube")
    mesh = normalized_mesh(V, F, "rounded_cube")
    Vc, polys = cube_cage(k=k, fit_to=mesh.V)
    emb, used_seed = valid_start(mesh, Vc, polys, perturb, seed)
    areas_before = patch_area_summary(build_overlay(emb))
    cfg = OptimizerConfig(iterations=iterations, weights=ObjectiveWeights(w_align=0.0))
    opt, run = run_optimizer(emb, cfg, progress=progress)
    areas_after = patch_area_summary(opt.last.evaluation.overlay)
    result = {
        "setup": {
            "mesh_faces": mesh.num_faces,
            "k": k,
            "patches": emb.layout.num_patches,
            "perturb": perturb,
            "seed": used_seed,
            "config": "OptimizerConfig defaults",
        },
        "patch_area_before": areas_before,
        "patch_area_after": areas_after,
        # A collapsing patch would shrink towards zero area; a tenth of the mean is far from it.
        "no_collapse": bool(areas_after["min_over_mean"] > 0.1),
        "energy_dropped": bool(run["energy_after"] < run["energy_before"]),
        "run": run,
    }
    if pictures and out is not None:
        result["pictures"] = [
            _render(emb, Path(out) / "rounded_cube_before.png"),
            _render(opt.last.embedding, Path(out) / "rounded_cube_after.png"),
        ]
    return result


def bunny_demo(
    out: Path | None,
    faces: int = 6000,
    patches: int = 150,
    iterations: int = 200,
    w_align: float = 0.0,
    seed: int = 0,
    pictures: bool = True,
    progress: bool = False,
    tag: str = "bunny",
) -> dict:
    """Demo (c): a QuadriFlow layout on the bunny (paper, Table 1's bunny case).

    Parameters
    ----------
    out : Path or None
        Folder for the pictures (``<tag>_before.png``, ``<tag>_after.png``).
    faces, patches : int
        Remeshing target and QuadriFlow patch target.
    iterations : int
        Iteration cap; the optimizer's convergence test may stop earlier.
    w_align : float
        Weight of the alignment term (0: distortion only).
    seed : int
        QuadriFlow seed.
    pictures, progress : bool
    tag : str
        Prefix of the picture names.

    Returns
    -------
    dict
        Setup (faces, patches, setup seconds) and the run summary.
    """
    t0 = time.perf_counter()
    emb = bunny_embedding(faces, patches, seed)
    mesh = emb.mesh
    setup_s = time.perf_counter() - t0
    cfg = OptimizerConfig(iterations=iterations, weights=ObjectiveWeights(w_align=w_align))
    opt, run = run_optimizer(emb, cfg, progress=progress)
    result = {
        "setup": {
            "mesh_faces": mesh.num_faces,
            "patches": emb.layout.num_patches,
            "corners": int(np.count_nonzero(emb.layout.is_corner)),
            "w_align": w_align,
            "seed": seed,
            "setup_seconds": setup_s,
            "config": "OptimizerConfig defaults" + (f", w_align={w_align}" if w_align else ""),
        },
        "energy_dropped": bool(run["energy_after"] < run["energy_before"]),
        "run": run,
    }
    if pictures and out is not None:
        result["pictures"] = [
            _render(emb, Path(out) / f"{tag}_before.png", camera=BUNNY_CAMERA),
            _render(opt.last.embedding, Path(out) / f"{tag}_after.png", camera=BUNNY_CAMERA),
        ]
    return result


# ---------------------------------------------------------------------------- command line
#: Parameters of the full and the ``--quick`` runs, per demonstration.
FULL = {
    "sphere": {"subdivisions": 4, "iterations": 300},
    "sphere_coarse": {
        "subdivisions": 4,
        "iterations": 300,
        "sample_spacing": COARSE_SPACING,
        "tag": "sphere_cube_coarse",
    },
    "rounded_cube": {"faces": 6000, "subdivisions": 20, "k": 3, "iterations": 200},
    "bunny": {"faces": 6000, "patches": 150, "iterations": 200},
    "bunny_align": {
        "faces": 6000,
        "patches": 150,
        "iterations": 200,
        "w_align": 0.1,
        "tag": "bunny_align",
    },
}
QUICK = {
    "sphere": {"subdivisions": 2, "iterations": 8},
    "sphere_coarse": {
        "subdivisions": 2,
        "iterations": 8,
        "sample_spacing": COARSE_SPACING,
        "tag": "sphere_cube_coarse",
    },
    "rounded_cube": {"faces": None, "subdivisions": 6, "k": 2, "iterations": 6},
    "bunny": {"faces": 1500, "patches": 30, "iterations": 4},
    "bunny_align": {
        "faces": 1500,
        "patches": 30,
        "iterations": 4,
        "w_align": 0.1,
        "tag": "bunny_align",
    },
}

#: Which function runs each demonstration.
DEMOS = {
    "sphere": sphere_cube_demo,
    "sphere_coarse": sphere_cube_demo,
    "rounded_cube": rounded_cube_demo,
    "bunny": bunny_demo,
    "bunny_align": bunny_demo,
}

#: Demonstrations run by default (``bunny_align`` with ``--align``).
DEFAULT_DEMOS = ("sphere", "sphere_coarse", "rounded_cube", "bunny")


def run_demos(
    out: Path,
    quick: bool = False,
    only: tuple[str, ...] = DEFAULT_DEMOS,
    pictures: bool = True,
    progress: bool = False,
) -> dict:
    """Run the selected demonstrations, write ``demos.json`` into ``out`` and return the results.

    Parameters
    ----------
    out : Path
        Output folder (created).
    quick : bool
        Tiny versions (:data:`QUICK` instead of :data:`FULL`).
    only : tuple of str
        Names from :data:`DEMOS`, run in this order.
    pictures, progress : bool

    Returns
    -------
    dict
        ``{name: result}`` plus ``quick`` and ``load_average``; ``demos.json`` is rewritten after
        every demonstration, so a long run leaves partial results behind.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    unknown = [n for n in only if n not in DEMOS]
    if unknown:
        raise ValueError(f"unknown demo(s) {unknown}; choose from {list(DEMOS)}")
    params = QUICK if quick else FULL
    results: dict = {"quick": quick}
    for name in only:
        t0 = time.perf_counter()
        if progress:
            print(f"[{name}]", flush=True)
        r = DEMOS[name](out, **params[name], pictures=pictures, progress=progress)
        r["wall_seconds"] = time.perf_counter() - t0
        results[name] = r
        atomic_write_json(out / "demos.json", results, allow_nan=True)
    results["load_average"] = list(os.getloadavg())
    atomic_write_json(out / "demos.json", results, allow_nan=True)
    return results


def report(results: dict) -> str:
    """A few lines per demonstration (what the JSON holds in full)."""
    lines = []
    for key in ("sphere", "sphere_coarse"):
        if key not in results:
            continue
        r = results[key]
        fired = r["run"]["convergence_test_fired_at"]
        at = r["deviation_max_deg_at_convergence_test"]
        at_s = "never fired" if at is None else f"fired at it {fired}, {at:.2f} deg there"
        lines.append(f"(a) {key} (spacing {r['setup']['sample_spacing']}): {_header(r['run'])}")
        lines.append(
            f"    corner deviation max {r['deviation_before']['max_deg']:.2f} -> "
            f"{r['deviation_after']['max_deg']:.2f} deg (mean "
            f"{r['deviation_after']['mean_deg']:.2f}); within {r['setup']['tolerance_deg']} deg: "
            f"{r['within_tolerance']}; convergence test {at_s}; at min energy "
            f"(it {r['min_energy_iteration']}): {r['deviation_max_deg_at_min_energy']:.2f} deg"
        )
    if "rounded_cube" in results:
        r = results["rounded_cube"]
        b, a = r["patch_area_before"], r["patch_area_after"]
        lines.append(f"(b) rounded cube {r['setup']['patches']} patches: {_header(r['run'])}")
        lines.append(
            f"    min/mean patch area {b['min_over_mean']:.3f} -> {a['min_over_mean']:.3f}; "
            f"no collapse: {r['no_collapse']}; energy dropped: {r['energy_dropped']}"
        )
    for key in ("bunny", "bunny_align"):
        if key not in results:
            continue
        r = results[key]
        run = r["run"]
        p, s = run["parts_median"], run["shares"]
        lines.append(
            f"(c) {key} {r['setup']['mesh_faces']} faces, {r['setup']['patches']} patches, "
            f"w_align {r['setup']['w_align']}: {_header(run)}"
        )
        lines.append(
            f"    median embed / eval / backprop {p['embed']:.3f} / {p['eval']:.3f} / "
            f"{p['backprop']:.3f} s; shares {s['embed']:.1f} / {s['eval']:.1f} / "
            f"{s['backprop']:.1f} %; steps below 1e-6: {run['tiny_steps']}"
        )
        top = ", ".join(
            f"patch {t['patch']}: {100 * t['share']:.1f}% of E, area {t['area_over_mean']:.1f}x mean"
            for t in run["top_patches"][:2]
        )
        lines.append(f"    largest patch energies: {top}")
        if run["rejection_reasons"]:
            reason, count = next(iter(run["rejection_reasons"].items()))
            n = sum(run["rejection_reasons"].values())
            lines.append(f"    {n} rejected candidates; most often ({count}x): {reason}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    """Command line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for demos.json and PNGs")
    ap.add_argument("--quick", action="store_true", help="tiny versions (smoke test)")
    ap.add_argument(
        "--only", default=",".join(DEFAULT_DEMOS), help=f"comma-separated, from {list(DEMOS)}"
    )
    ap.add_argument("--align", action="store_true", help="also run the bunny with w_align=0.1")
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    ap.add_argument("--progress", action="store_true", help="print every 25 iterations")
    args = ap.parse_args(argv)
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    only = tuple(s.strip() for s in args.only.split(",") if s.strip())
    if args.align and "bunny_align" not in only:
        only += ("bunny_align",)
    results = run_demos(
        args.out, quick=args.quick, only=only, pictures=not args.no_pictures, progress=args.progress
    )
    print(report(results))
    print(f"wrote {args.out / 'demos.json'}")
    return results


if __name__ == "__main__":
    main()
