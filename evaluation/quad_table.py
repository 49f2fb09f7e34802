"""Seven models at equal quad count: local-chord layouts against QuadriFlow (issue 21).

For each model :func:`table_model` runs the pipeline's commands, one stage at a time:

1. the isotropic remesh of :func:`evaluation.compare.remeshed` (``OUT/<model>/mesh.obj``, the
   genus checked against :data:`evaluation.compare.MODELS`);
2. ``layoutopt layout --method auto --local-chords`` (``layout.json``: the automatic layout with
   T-junctions, see docs/evaluation.md, "Local chords");
3. ``layoutopt optimize`` with the pipeline's settings (:data:`PIPELINE`, the bunny's entry of
   config/default.yaml: 150 iterations on a 2,000-face remesh, 60 on the mesh) into
   ``optimized/``;
4. ``layoutopt quads --quads N`` for every count of ``counts`` (``quads_<N>.obj``: the count
   item of the issue) and ``--quads N --quantize`` at the table's count
   (``quads_<N>_quantized.obj``), and that mesh relaxed on the surface by :data:`RELAX` rounds
   (``quads --relax``, same grids: ``quads_<N>_relaxed.obj``; docs/evaluation.md, "Relaxing the
   quad mesh");
5. QuadriFlow within 2% of our count at N (:func:`~layoutopt.quads.baselines.quadriflow_at_count`,
   ``quadriflow_<N>.obj``);
6. ``layoutopt evaluate --json`` of the four table meshes (``<mesh>.eval.json``).

A stage whose output exists is not rerun (a stopped run continues where it was); each stage's
CPU time (user and system, of this process and its children) and wall time go to
``<stage>.cpu.json`` beside it. Per model ``table.json`` and ``table.md``; with several models
``OUT/table7.json`` and ``OUT/table7.md``.

Usage::

    python -m evaluation.quad_table --out DIR [--models bunny,fandisk,...] [--quads 3000]
        [--counts 1500,3000,6000] [--faces 6000] [--meshes ../shared/data/meshes]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from evaluation.compare import MODELS, SHARED_MESHES, remeshed, source_path
from layoutopt.files import atomic_write_json, atomic_write_text
from layoutopt.io import read_json, read_obj_polygons, write_obj
from layoutopt.quads.baselines import quadriflow_at_count
from layoutopt.quads.quantize import quantized_path
from layoutopt.quads.sizes import QUAD_COUNT_TOLERANCE
from layoutopt.surface.mesh import load_mesh

#: The table's models, in the order they are run.
TABLE_MODELS = ("bunny", "fandisk", "rocker_arm", "fertility", "spot", "bob", "kitten")

#: The pipeline's layout and optimization settings (config/default.yaml, the bunny's entry).
PIPELINE = {"patches": 150, "seed": 0, "iterations": 150, "coarse_faces": 2000, "refine": 60}

#: Sharp features off in ``layout`` and ``optimize``: the table weighs the typical quad against
#: plain QuadriFlow; with features on (the default, fandisk's creases) the peer is QuadriFlow
#: preserve-sharp, docs/evaluation.md "Sharp features". The table's rows were measured so.
FEATURES = ("--no-features",)

#: Columns of the table: summary key, header, format, whether higher is better.
COLUMNS = (
    ("quads", "quads", ",d", None),
    ("sj_min", "SJ min", ".3f", True),
    ("sj_p1", "SJ 1%", ".3f", True),
    ("sj_mean", "SJ mean", ".3f", True),
    ("max_angle_max", "max angle", ".1f", False),
    ("aspect_mean", "aspect", ".2f", False),
    ("inverted", "inv.", "d", False),
    ("rms", "RMS", ".5f", False),
    ("hausdorff", "Hausdorff", ".4f", False),
)

#: Rounds of the relaxed row: the recommendation of docs/evaluation.md, "Relaxing the quad mesh"
#: (aspect still falls at 20 and 30 rounds but SJ 1% no longer rises).
RELAX = 10

#: The issue's bounds against QuadriFlow: aspect mean within this of its, RMS at most this times.
ASPECT_WITHIN = 0.05
RMS_RATIO = 1.2


def timed(cpu_file: Path, product: Path, make: Callable[[], None]) -> dict | None:
    """Make ``product`` unless it exists; the CPU and wall seconds go to ``cpu_file``.

    Returns
    -------
    dict or None
        ``user``, ``system`` (this process and its children) and ``wall`` seconds, read back
        when the product was there already (``None`` when no time was recorded for it).
    """
    if product.exists():
        return json.loads(cpu_file.read_text()) if cpu_file.exists() else None
    t0, w0 = os.times(), time.perf_counter()
    make()
    t1 = os.times()
    cpu = {
        "user": round(t1.user - t0.user + t1.children_user - t0.children_user, 2),
        "system": round(t1.system - t0.system + t1.children_system - t0.children_system, 2),
        "wall": round(time.perf_counter() - w0, 2),
    }
    atomic_write_json(cpu_file, cpu)
    return cpu


def cli(log: Path, *argv: str) -> None:
    """``layoutopt ARGV`` at one thread, its output into ``log``; a failure raises."""
    with open(log, "w") as f:
        cmd = [sys.executable, "-m", "layoutopt.cli", *argv, "--threads", "1"]
        if subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode:
            raise RuntimeError(f"{' '.join(argv[:1])} failed: see {log}")


def quad_count(path: Path) -> int:
    """Number of faces of an OBJ quad mesh."""
    return len(read_obj_polygons(path)[1])


def evaluated(mesh: Path, quads: Path) -> dict:
    """``layoutopt evaluate --json`` of ``quads`` (cached in ``<quads stem>.eval.json``)."""
    out = quads.with_suffix(".eval.json")

    def run() -> None:
        log = quads.with_suffix(".eval.log")
        cli(log, "evaluate", "--mesh", str(mesh), "--quads", str(quads), "--json", "--no-features")
        text = log.read_text()
        atomic_write_json(out, json.loads(text[text.index("{") :]))

    timed(quads.with_suffix(".eval.cpu.json"), out, run)
    return read_json(out, "evaluation")


def table_model(
    name: str, out: Path, quads: int, counts: Sequence[int], faces: int, meshes: Path
) -> dict:
    """Run the stages of the module docstring for one model; write ``table.json/.md``.

    Returns
    -------
    dict
        ``model``, ``faces``, ``quads`` (the table's count), ``summaries`` (``ours``,
        ``ours + quantized``, the relaxed row, ``QuadriFlow (2%)``: :func:`layoutopt.cli.evaluate`
        summaries),
        ``checks`` (the issue's bounds per ours method), ``counts`` (per requested N: landed
        count, within 2%, the command's notice), ``quadriflow`` (its runs) and ``cpu`` (per
        stage, see :func:`timed`).
    """
    out.mkdir(parents=True, exist_ok=True)
    mesh = out / "mesh.obj"
    layout = out / "layout.json"
    emb = out / "optimized" / "optimized.json"
    cpu = {}
    cpu["mesh"] = timed(
        out / "mesh.cpu.json",
        mesh,
        lambda: remeshed(source_path(name, meshes), faces, MODELS[name]["genus"], mesh),
    )
    p = PIPELINE
    cpu["layout"] = timed(
        out / "layout.cpu.json",
        layout,
        lambda: cli(
            out / "layout.log",
            *("layout", "--mesh", str(mesh), "--method", "auto", "--local-chords", *FEATURES),
            *("--patches", str(p["patches"]), "--seed", str(p["seed"]), "--out", str(layout)),
        ),
    )
    cpu["optimize"] = timed(
        out / "optimize.cpu.json",
        emb,
        lambda: cli(
            out / "optimize.log",
            *("optimize", "--mesh", str(mesh), "--layout", str(layout), "--out", str(emb.parent)),
            *("--iterations", str(p["iterations"]), "--coarse-faces", str(p["coarse_faces"])),
            *("--refine-iterations", str(p["refine"]), "--quiet", "--no-pictures", *FEATURES),
        ),
    )

    def extract(n: int, quantize: bool) -> Path:
        stem = f"quads_{n}" + ("_quantized" if quantize else "")
        path = out / f"{stem}.obj"
        argv = ["quads", "--mesh", str(mesh), "--embedding", str(emb), "--out", str(path)]
        argv += ["--quads", str(n), "--quiet"] + (["--quantize"] if quantize else [])
        cpu[stem] = timed(out / f"{stem}.cpu.json", path, lambda: cli(out / f"{stem}.log", *argv))
        return path

    count_rows = {}
    for n in sorted({*counts, quads}):
        path = extract(n, False)
        landed = quad_count(path)
        log = path.with_suffix(".log").read_text().splitlines()
        notice = [ln for ln in log if ln.startswith("layoutopt quads:") and "nearest" in ln]
        count_rows[n] = {
            "quads": landed,
            "relative_error": abs(landed - n) / n,
            "within": abs(landed - n) <= QUAD_COUNT_TOLERANCE * n,
            "notice": notice,
        }
    files = {"ours": out / f"quads_{quads}.obj", "ours + quantized": extract(quads, True)}
    relaxed = out / f"quads_{quads}_relaxed.obj"
    quantized = files["ours + quantized"]
    argv = ["quads", "--mesh", str(mesh), "--embedding", str(quantized_path(quantized))]
    argv += ["--same-grids-as", str(quantized), "--relax", str(RELAX), "--out", str(relaxed)]
    cpu[relaxed.stem] = timed(
        out / f"{relaxed.stem}.cpu.json",
        relaxed,
        lambda: cli(out / f"{relaxed.stem}.log", *argv, "--quiet"),
    )
    files[f"ours + quantized + relaxed ({RELAX})"] = relaxed

    qf = out / f"quadriflow_{quads}.obj"
    target = quad_count(files["ours"])

    def quadriflow() -> None:
        m = load_mesh(mesh)
        Vq, Qq, info = quadriflow_at_count(m, target, tolerance=QUAD_COUNT_TOLERANCE)
        atomic_write_json(qf.with_suffix(".json"), info)
        write_obj(qf, m.transform.invert(Vq), Qq)

    cpu["quadriflow"] = timed(out / f"quadriflow_{quads}.cpu.json", qf, quadriflow)
    files["QuadriFlow (2%)"] = qf
    summaries = {k: evaluated(mesh, f) for k, f in files.items()}
    cpu["evaluate"] = [read_json(f.with_suffix(".eval.cpu.json"), "cpu") for f in files.values()]
    result = {
        "model": name,
        "faces": int(len(read_obj_polygons(mesh)[1])),
        "quads": quads,
        "summaries": summaries,
        "checks": {m: checks(summaries[m], summaries["QuadriFlow (2%)"]) for m in list(files)[:3]},
        "counts": count_rows,
        "quadriflow": read_json(qf.with_suffix(".json"), "QuadriFlow report"),
        "cpu": cpu,
    }
    atomic_write_json(out / "table.json", result)
    atomic_write_text(out / "table.md", quality_table([result]) + "\n")
    return result


def checks(ours: dict, qf: dict) -> dict:
    """The issue's bounds of ``ours`` against QuadriFlow's summary ``qf``: name -> bool."""
    return {
        "count": abs(ours["quads"] - qf["quads"]) <= QUAD_COUNT_TOLERANCE * ours["quads"],
        "sj_min": ours["sj_min"] >= qf["sj_min"],
        "sj_p1": ours["sj_p1"] >= qf["sj_p1"],
        "sj_mean": ours["sj_mean"] >= qf["sj_mean"],
        "max_angle": ours["max_angle_max"] <= qf["max_angle_max"],
        "no_inverted": ours["inverted"] == 0,
        "aspect": abs(ours["aspect_mean"] - qf["aspect_mean"]) <= ASPECT_WITHIN,
        "rms": ours["rms"] <= RMS_RATIO * qf["rms"],
    }


def quality_table(results: Sequence[dict]) -> str:
    """One markdown table, a row per method and model; bold: the best of the rows in each column."""
    lines = [
        "| model | method | " + " | ".join(h for _, h, _, _ in COLUMNS) + " |",
        "|" + " --- |" * (len(COLUMNS) + 2),
    ]
    for r in results:
        rows = r["summaries"]
        best = {}
        for key, _, _, higher in COLUMNS:
            if higher is not None:
                vals = [s[key] for s in rows.values()]
                best[key] = max(vals) if higher else min(vals)
        for method, s in rows.items():
            cells = [
                f"**{s[k]:{f}}**" if k in best and s[k] == best[k] else f"{s[k]:{f}}"
                for k, _, f, _ in COLUMNS
            ]
            lines.append(f"| {r['model']} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def counts_table(results: Sequence[dict]) -> str:
    """Landed counts per requested N (bold: outside 2%), and the notices of the misses."""
    ns = sorted({int(n) for r in results for n in r["counts"]})
    lines = ["| model | " + " | ".join(f"{n:,}" for n in ns) + " |", "|" + " --- |" * (len(ns) + 1)]
    notes = []
    for r in results:
        cells = []
        for n in ns:
            c = r["counts"].get(n) or r["counts"].get(str(n))
            cells.append(f"{c['quads']:,}" if c["within"] else f"**{c['quads']:,}**")
            notes += [f"{r['model']}, {n:,}: {line}" for line in c["notice"]]
        lines.append(f"| {r['model']} | " + " | ".join(cells) + " |")
    return "\n".join(lines + ([""] + [f"- {n}" for n in notes] if notes else []))


def cpu_table(results: Sequence[dict]) -> str:
    """CPU seconds (user + system) per stage and model."""

    def sec(c: dict | None) -> str:
        return "" if c is None else f"{c['user'] + c['system']:.1f}"

    stages = [k for k in results[0]["cpu"] if k != "evaluate"]
    lines = [
        "| model | " + " | ".join(stages) + f" | evaluate ({len(results[0]['cpu']['evaluate'])}) |",
        "|" + " --- |" * (len(stages) + 2),
    ]
    for r in results:
        ev = sum(c["user"] + c["system"] for c in r["cpu"]["evaluate"])
        cells = [sec(r["cpu"].get(k)) for k in stages]
        lines.append(f"| {r['model']} | " + " | ".join(cells) + f" | {ev:.1f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--models", default=",".join(TABLE_MODELS))
    ap.add_argument("--quads", type=int, default=3000, help="the table's quad count")
    ap.add_argument("--counts", default="1500,3000,6000", help="counts of the count check")
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--meshes", type=Path, default=SHARED_MESHES)
    args = ap.parse_args(argv)
    counts = [int(n) for n in args.counts.split(",")]
    results = []
    for name in args.models.split(","):
        if name not in MODELS:
            print(
                f"quad_table: unknown model {name!r} (known: {', '.join(MODELS)})", file=sys.stderr
            )
            return 2
        r = table_model(name, args.out / name, args.quads, counts, args.faces, args.meshes)
        print(quality_table([r]), "\n", flush=True)
        results.append(r)
    if len(results) > 1:
        atomic_write_json(args.out / "table7.json", results)
        text = "\n\n".join([quality_table(results), counts_table(results), cpu_table(results)])
        atomic_write_text(args.out / "table7.md", text + "\n")
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
