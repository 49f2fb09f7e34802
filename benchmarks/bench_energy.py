"""Time one evaluation of the objective on the bunny, part by part, against a factorization floor.

Case (:func:`common.bunny_case`): pymeshlab's bunny remeshed to about ``--faces`` faces and
normalized, a QuadriFlow layout of about ``--patches`` quads embedded with geodesic paths and
resampled once at ``--spacing`` (the optimizer's spacing, so arcs carry samples as they do during
the optimization). Parts, each the median of ``--repeats`` runs after one warm-up run (which also
compiles or loads the numba kernels):

(a) ``paths``: :meth:`Embedding.moved` by small random tangent deltas (``--step``): the trace of
    every node and the geodesic update of every segment; ``trace`` alone is shown below it;
(b) ``overlay``: :func:`layoutopt.overlay.build` from the paths;
(c) ``energy``: the forward pass of :meth:`Objective.evaluate`: differentiable overlay positions,
    :class:`PatchSystem` (built per evaluation, as the objective does), harmonic map and energy;
    its three pieces are shown below it;
(d) ``gradient``: backpropagation to the node displacements;
(e) ``factorize``: one SuperLU factorization of the same block-diagonal interior Laplacian
    (:meth:`SparsePattern.factorize` on the values the energy builds), the natural floor of an
    evaluation (the natural floor of an iteration); the forward and adjoint solves with that factor are shown too.

``Objective.evaluate`` end to end (overlay + energy + gradient, its own timers) is measured as a
cross-check. The target is overlay + energy + gradient under 0.2 s.

Usage::

    python benchmarks/bench_energy.py [--faces 6000] [--patches 150] [--spacing 0.03]
        [--repeats 15] [--step 1e-3] [--seed 0] [--threads 1]
        [--out benchmarks/results/bench_energy.json]

``--threads`` sets torch's intra-op threads (default 1, see :func:`common.set_threads`; 0 keeps
torch's default, one per core).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import common
import numpy as np
import torch

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.trace import trace_many
from layoutopt.energy.distortion import patch_distortion
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.overlay import overlay as overlay_mod
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.positions import overlay_positions

#: Overlay + energy + gradient of one evaluation should take less than this (seconds).
TARGET_SECONDS = 0.2


def random_deltas(rng: np.random.Generator, n: int, step: float) -> np.ndarray:
    """``(n, 2)`` tangent moves of random direction and length uniform in ``[0, step]``."""
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    r = step * rng.uniform(0.0, 1.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def time_energy_and_gradient(emb: Embedding, ov, weights: ObjectiveWeights, repeats: int) -> dict:
    """Forward pieces and backward of the distortion energy, as :meth:`Objective.evaluate` runs them.

    Returns per piece a :func:`common.summarize` dict: ``positions``, ``patch_system``,
    ``distortion`` (harmonic map + energy), ``energy`` (their sum) and ``gradient``; and the last
    energy value.
    """
    w = weights
    parts: dict[str, list[float]] = {
        k: [] for k in ("positions", "patch_system", "distortion", "energy", "gradient")
    }
    energy = float("nan")
    for i in range(repeats + 1):  # the first run is a warm-up
        t0 = time.perf_counter()
        d = torch.zeros((emb.layout.num_nodes, 2), dtype=torch.float64, requires_grad=True)
        X = overlay_positions(emb, ov, d)
        t1 = time.perf_counter()
        system = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, len(X), emb.layout.num_patches)
        t2 = time.perf_counter()
        e, _ = patch_distortion(system, X, w.w_iso, w.w_area, w.min_side)
        total = w.w_dist * e
        t3 = time.perf_counter()
        total.backward()
        _ = d.grad.numpy().copy()
        t4 = time.perf_counter()
        energy = float(total.item())
        if i == 0:
            continue
        parts["positions"].append(t1 - t0)
        parts["patch_system"].append(t2 - t1)
        parts["distortion"].append(t3 - t2)
        parts["energy"].append(t3 - t0)
        parts["gradient"].append(t4 - t3)
    out = {k: common.summarize(v) for k, v in parts.items()}
    out["value"] = energy
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=6000, help="target face count of the bunny")
    ap.add_argument("--patches", type=int, default=150, help="target QuadriFlow patch count")
    ap.add_argument("--spacing", type=float, default=0.03, help="arc sample spacing")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--step", type=float, default=1e-3, help="largest node move for (a)")
    ap.add_argument("--seed", type=int, default=0, help="QuadriFlow and move seed")
    ap.add_argument(
        "--threads", type=int, default=1, help="torch threads (0: keep torch's default)"
    )
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_energy.json")
    args = ap.parse_args()
    threads = common.set_threads(args.threads or None)

    case = common.bunny_case(args.faces, args.patches, args.spacing, args.seed)
    emb, mesh = case.embedding, case.mesh
    weights = ObjectiveWeights()
    rng = np.random.default_rng(args.seed)
    n = emb.layout.num_nodes
    deltas = [random_deltas(rng, n, args.step) for _ in range(args.repeats + 1)]

    # (a) paths: trace + geodesic update, from the same state each time (as every iteration does).
    it = iter(deltas)
    paths_t, moved = common.timed(lambda: emb.moved(next(it)), args.repeats)
    it = iter(deltas)
    trace_t, _ = common.timed(lambda: trace_many(mesh, emb.nodes, next(it)), args.repeats)

    # (b) overlay of the resampled state.
    p = emb.paths

    def build():
        return overlay_mod.build(mesh, emb.layout, emb.nodes, p.offsets, p.edges, p.t)

    overlay_t, ov = common.timed(build, args.repeats)
    if not ov.is_valid:
        raise SystemExit(f"the benchmark embedding is invalid: {ov.reason}")
    moved_valid = build_overlay(moved).is_valid

    # (c), (d) forward and backward.
    eg = time_energy_and_gradient(emb, ov, weights, args.repeats)

    # (e) the floor.
    floor, system_size = common.time_factorization(emb, ov, args.repeats)

    # Cross-check: the objective end to end on fresh embeddings (overlay not cached).
    obj = Objective(mesh, weights)
    sec: dict[str, list[float]] = {"embed": [], "eval": [], "backprop": [], "total": []}
    for i in range(args.repeats + 1):
        ev = obj.evaluate(Embedding(mesh, emb.layout, emb.nodes, paths=p))
        if i:
            for k in ("embed", "eval", "backprop"):
                sec[k].append(ev.seconds[k])
            sec["total"].append(sum(ev.seconds.values()))
    objective_t = {k: common.summarize(v) for k, v in sec.items()}

    med = {
        "paths": paths_t["median"],
        "trace": trace_t["median"],
        "overlay": overlay_t["median"],
        "energy": eg["energy"]["median"],
        "positions": eg["positions"]["median"],
        "patch_system": eg["patch_system"]["median"],
        "distortion": eg["distortion"]["median"],
        "gradient": eg["gradient"]["median"],
        "factorize": floor["factorize"]["median"],
        "solve": floor["solve"]["median"],
        "adjoint": floor["adjoint"]["median"],
    }
    f0 = med["factorize"]
    oeg = med["overlay"] + med["energy"] + med["gradient"]
    result = {
        "case": "bunny, QuadriFlow layout, geodesic paths, resampled once",
        "size": {
            **common.describe(emb),
            "overlay_vertices": ov.num_vertices,
            "overlay_faces": ov.num_faces,
            "system": system_size,
        },
        "overlay_stats": ov.stats,
        "energy": eg["value"],
        "moved_valid": bool(moved_valid),
        "step": args.step,
        "spacing": args.spacing,
        "setup_seconds": case.setup_seconds,
        "seconds": {
            "paths": paths_t,
            "trace": trace_t,
            "overlay": overlay_t,
            **{k: eg[k] for k in ("energy", "positions", "patch_system", "distortion")},
            "gradient": eg["gradient"],
            **floor,
        },
        "objective_evaluate": objective_t,
        "overlay_energy_gradient": oeg,
        "target": TARGET_SECONDS,
        "meets_target": bool(oeg < TARGET_SECONDS),
        "ratio_to_factorization": {k: v / f0 for k, v in med.items()}
        | {"overlay_energy_gradient": oeg / f0},
        "torch_threads": threads,
        "machine": common.machine(),
    }
    common.write_json(args.out, result)

    s = result["size"]
    print(
        f"bunny: {s['mesh_faces']} faces, {s['patches']} patches, {s['nodes']} nodes, "
        f"{s['segments']} segments, {s['crossings']} crossings -> overlay {s['overlay_faces']} "
        f"faces; interior system n = {system_size['n']}, nnz = {system_size['nnz']}, "
        f"LU fill = {system_size['fill']}"
    )
    rows = []
    labels = [
        ("(a) paths: trace + geodesic update", "paths"),
        ("      trace alone", "trace"),
        ("(b) overlay build", "overlay"),
        ("(c) energy forward", "energy"),
        ("      overlay positions", "positions"),
        ("      PatchSystem build", "patch_system"),
        ("      harmonic map + energy", "distortion"),
        ("(d) backpropagation", "gradient"),
        ("(e) factorization (floor)", "factorize"),
        ("      solve u, v", "solve"),
        ("      adjoint solve", "adjoint"),
    ]
    for label, key in labels:
        t = result["seconds"][key]
        rows.append(
            (label, f"{t['median'] * 1e3:.2f}", f"{t['min'] * 1e3:.2f}", f"{med[key] / f0:.1f}")
        )
    rows.append(("overlay + energy + gradient", f"{oeg * 1e3:.2f}", "", f"{oeg / f0:.1f}"))
    print(common.table(rows, ("part", "median ms", "min ms", "x floor")))
    ot = objective_t
    print(
        f"Objective.evaluate end to end: median {ot['total']['median'] * 1e3:.2f} ms "
        f"(embed {ot['embed']['median'] * 1e3:.2f}, eval {ot['eval']['median'] * 1e3:.2f}, "
        f"backprop {ot['backprop']['median'] * 1e3:.2f})"
    )
    verdict = "meets" if oeg < TARGET_SECONDS else "MISSES"
    print(
        f"overlay + energy + gradient = {oeg:.3f} s: {verdict} the {TARGET_SECONDS} s target "
        f"({oeg / f0:.1f} x one factorization); energy {eg['value']:.6g}; "
        f"load average {result['machine']['load_average'][0]:.2f} on "
        f"{result['machine']['cpus']} cores, {threads} torch thread(s)"
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
