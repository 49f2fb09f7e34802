"""Automatic initial layouts (:func:`layoutopt.layout.init.auto.auto_layout`): seconds per layout,
patch counts, deviations, validity and, optionally, what the optimizer makes of them.

Meshes: pymeshlab's bundled bunny remeshed to ``--bunny-faces`` (6,000) faces, and from
``../shared/data/meshes/`` (read in place; missing files are skipped) spot, kitten_lowres (genus
1), bob (genus 1), bob_small (genus 1, 500 faces) and hand (fingers). Each layout runs with the
embedding check of the command line (:func:`layoutopt.start.validate.cage_conflicts`), so its
time includes the repairs a failed check asks for; reported per mesh: the median wall and CPU
seconds of ``--repeats`` runs and their split (QuadriFlow, simplification, checks), the patch
count, the deviation (largest surface-to-cage distance over the bounding-box diagonal), the
irregular corners by valence, the collapses by kind, repairs, and whether the initial embedding
of the result is valid.

``--exact`` also runs each layout once with the exact ``cage_deviation`` of the whole cage as
every candidate's test (``exact_deviation=True``) and times one exact evaluation on the fine
mesh, to compare with the local bound the method uses. ``--optimize N`` runs the optimizer
(default :class:`~layoutopt.optimize.optimizer.OptimizerConfig`) for ``N`` iterations from each
layout and records the energy before and after, the largest patch's share of it, and
before/after pictures in ``<out folder>/auto_layouts/``.

Usage::

    python benchmarks/bench_init.py [--meshes bunny,spot,...] [--patches 150] [--max-deviation 0.05]
        [--repeats 3] [--exact] [--optimize 0] [--out benchmarks/results/bench_init.json]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from common import RESULTS, machine, summarize, table, write_json

from layoutopt.layout.cage import cage_deviation
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.quadriflow import quadriflow_quads
from layoutopt.start.validate import cage_conflicts
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.shapes import builtin

#: Shared meshes, by the name used on the command line.
SHARED = {
    "spot": "spot.obj",
    "kitten": "kitten_lowres.obj",
    "bob": "bob.obj",
    "bob_small": "bob_small.ply",
    "hand": "hand.obj",
}
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "meshes"


def surfaces(names: list[str], bunny_faces: int) -> dict[str, TriMesh]:
    """The meshes asked for, in their files' coordinates; missing shared files are skipped."""
    out = {}
    for name in names:
        if name == "bunny":
            out[name] = TriMesh(*builtin("bunny", faces=bunny_faces), name="bunny")
        elif (DATA / SHARED[name]).exists():
            out[name] = load_mesh(DATA / SHARED[name], normalize=False)
        else:
            print(f"skipping {name}: {DATA / SHARED[name]} not found")
    return out


def layout_runs(mesh: TriMesh, repeats: int, **kwargs) -> tuple[object, dict]:
    """``repeats`` auto layouts with the embedding check; the last result and the timings."""
    target = mesh.normalized()
    wall, cpu, parts = [], [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        lay = auto_layout(
            mesh.V,
            mesh.F,
            check=lambda Vc, polys: cage_conflicts(target, Vc, polys, transform=True),
            name=mesh.name,
            **kwargs,
        )
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        parts.append(lay.counts["seconds"])
    split = {k: float(np.median([p[k] for p in parts])) for k in parts[0]}
    return lay, {"wall": summarize(wall), "cpu": summarize(cpu), "split": split}


def exact_comparison(mesh: TriMesh, lay, **kwargs) -> dict:
    """One run with the exact deviation test, and the median time of one exact evaluation on a
    QuadriFlow mesh of about the fine mesh's size."""
    t0 = time.perf_counter()
    exact = auto_layout(mesh.V, mesh.F, exact_deviation=True, name=mesh.name, **kwargs)
    seconds = time.perf_counter() - t0
    Xq, polys = quadriflow_quads(mesh, lay.counts["fine_quads"], kwargs["seed"], mesh.name)
    times = []
    for _ in range(5):
        t = time.perf_counter()
        cage_deviation(mesh.V, mesh.F, Xq, polys)
        times.append(time.perf_counter() - t)
    return {
        "seconds": seconds,
        "patches": exact.num_patches,
        "deviation": exact.deviation,
        "irregular": sum(exact.irregular_valence.values()),
        "one_exact_evaluation_on_fine_mesh": float(np.median(times)),
        "fine_quads": len(polys),
    }


def optimize(name: str, mesh: TriMesh, lay, iterations: int, pictures: Path) -> dict:
    """Optimize from the layout; energies, largest patch share, pictures."""
    from layoutopt.embedding.embedding import embed_cage
    from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
    from layoutopt.optimize.run import render

    target = mesh.normalized()
    _, emb = embed_cage(target, lay.Vc, lay.polygons, transform=True)
    opt = Optimizer(emb, OptimizerConfig(iterations=iterations))
    before = opt.last.evaluation
    pictures.mkdir(parents=True, exist_ok=True)
    render(opt.last.embedding, pictures / f"{name}_before.png", before.overlay)
    t0 = time.perf_counter()
    opt.run()
    seconds = time.perf_counter() - t0
    after = opt.result.evaluation
    render(opt.result.embedding, pictures / f"{name}_after.png", after.overlay)

    def share(ev) -> tuple[float, float]:
        e = np.sort(np.asarray(ev.stats["energy_per_patch"]))
        return float(e[-1] / e.sum()), float(e[-2:].sum() / e.sum())

    return {
        "iterations": len(opt.history),
        "seconds": seconds,
        "energy_before": before.energy,
        "energy_after": after.energy,
        "largest_patch_share_before": share(before)[0],
        "largest_patch_share_after": share(after)[0],
        "two_largest_share_after": share(after)[1],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="bunny," + ",".join(SHARED))
    ap.add_argument("--bunny-faces", type=int, default=6000)
    ap.add_argument("--patches", type=int, default=None, help="default: auto_layout's (150)")
    ap.add_argument("--max-deviation", type=float, default=None, help="default: 0.05")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--exact", action="store_true", help="compare with the exact deviation test")
    ap.add_argument("--optimize", type=int, default=0, help="optimizer iterations (0: none)")
    ap.add_argument("--out", default=str(RESULTS / "bench_init.json"))
    args = ap.parse_args()

    info = machine()
    threads = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}
    print(f"threads {threads}, load average {' '.join(f'{x:.2f}' for x in info['load_average'])}")
    kwargs = {"patches": args.patches, "max_deviation": args.max_deviation, "seed": args.seed}
    meshes = surfaces(args.meshes.split(","), args.bunny_faces)
    # One layout first: numba compiles (or loads) its kernels once per process.
    first = next(iter(meshes.values()))
    auto_layout(first.V, first.F, name="warm-up", **kwargs)
    cases, rows = {}, []
    for name, mesh in meshes.items():
        lay, timing = layout_runs(mesh, args.repeats, **kwargs)
        valid = cage_conflicts(mesh.normalized(), lay.Vc, lay.polygons, True) is None
        c = lay.counts
        case = {
            "faces": mesh.num_faces,
            "genus": mesh.genus,
            "patches": lay.num_patches,
            "deviation": lay.deviation,
            "reached": lay.reached,
            "irregular_valence": lay.irregular_valence,
            "valid_embedding": valid,
            "counts": c,
            "timing": timing,
        }
        if args.exact:
            case["exact"] = exact_comparison(mesh, lay, **kwargs)
        if args.optimize:
            case["optimize"] = optimize(
                name, mesh, lay, args.optimize, Path(args.out).parent / "auto_layouts"
            )
        cases[name] = case
        hist = " ".join(f"{k}:{v}" for k, v in lay.irregular_valence.items())
        s = timing["split"]
        rows.append(
            (
                name,
                mesh.num_faces,
                mesh.genus,
                c["fine_quads"],
                lay.num_patches,
                f"{lay.deviation:.4f}",
                hist,
                c["polychord_collapses"],
                c["diagonal_collapses"],
                c["repairs"],
                "yes" if valid else "NO",
                f"{timing['wall']['median']:.2f}",
                f"{timing['cpu']['median']:.2f}",
                f"{s['quadriflow']:.2f}/{s['simplify']:.2f}/{s['check']:.2f}",
            )
        )
        print(f"{name}: {lay.num_patches} patches, deviation {lay.deviation:.4f}", flush=True)
    print()
    print(
        table(
            rows,
            (
                "mesh",
                "faces",
                "genus",
                "fine",
                "patches",
                "deviation",
                "irregular",
                "chord",
                "diag",
                "repairs",
                "valid",
                "wall s",
                "cpu s",
                "qflow/simplify/check",
            ),
        )
    )
    if args.exact:
        print("\nexact deviation test per candidate against the local bound:")
        for name, case in cases.items():
            e = case["exact"]
            print(
                f"  {name}: exact {e['seconds']:.1f} s, {e['patches']} patches, deviation "
                f"{e['deviation']:.4f} | local {case['timing']['wall']['median']:.1f} s, "
                f"{case['patches']} patches, deviation {case['deviation']:.4f} | one exact "
                f"evaluation on the {e['fine_quads']}-quad fine mesh "
                f"{1000 * e['one_exact_evaluation_on_fine_mesh']:.1f} ms; largest bound gap "
                f"{case['counts']['bound_gap']:.2e}"
            )
    if args.optimize:
        print(f"\noptimization, {args.optimize} iterations, default configuration:")
        for name, case in cases.items():
            o = case["optimize"]
            print(
                f"  {name}: energy {o['energy_before']:.4f} -> {o['energy_after']:.4f} in "
                f"{o['iterations']} iterations ({o['seconds']:.0f} s); largest patch's share "
                f"{o['largest_patch_share_before']:.3f} -> {o['largest_patch_share_after']:.3f}, "
                f"two largest {o['two_largest_share_after']:.3f}"
            )
    write_json(
        Path(args.out),
        {"machine": info, "threads": threads, "arguments": vars(args), "cases": cases},
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
