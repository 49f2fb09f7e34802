"""Rule ``report``: the tables of the run, per shape the quad quality of ours / Laplacian /
unoptimized / QuadriFlow, the runtime breakdown in the columns of the paper's Table 1, and per
co-segmentation pair its alignment and optimization; as ``report.md`` (for a terminal), as HTML
pages Snakemake's report shows inline (``quality.html``, ``runtime.html``, ``pairs.html``) and
as the landing page's fragment (``landing.html``: what ran, versions and the tables), which
``report/workflow.rst`` includes. The runtime tables add the pipeline's time per rule (from the
jobs' benchmark records), and the shapes of a ``shapes_from`` folder that were left out are
listed with the reason."""

from __future__ import annotations

import argparse
import json
import platform
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from layoutopt.files import atomic_write_text
from layoutopt.io import read_json
from pipeline import run_script
from pipeline.plots import label
from pipeline.report_html import landing_html, page_html, table_html
from pipeline.runtimes import rule_runtime_markdown, rule_runtimes
from pipeline.tables import quality_markdown, runtime_markdown, runtime_row

#: Packages whose versions the landing page lists.
PACKAGES = ("layoutopt", "numpy", "scipy", "torch", "numba", "pymeshlab", "pyvista", "snakemake")


@dataclass
class Tables:
    """The report's tables: per shape ``(name, sentence, quality markdown)``, the runtime
    markdown, the pairs markdown (None without pairs), the time per rule (None without
    benchmark records) and the shapes left out (name -> why)."""

    quality: list[tuple[str, str, str]]
    runtime: str
    pairs: str | None
    rules: str | None = None
    failed: dict[str, str] | None = None
    collections: str | None = None


def tables(
    shapes: list[str],
    summary: Path,
    evaluations: list[Path],
    histories: list[Path],
    pairs: list[Path] = (),
    benchmarks: Path | None = None,
    failed: dict[str, str] | None = None,
    collections: list[Path] = (),
) -> Tables:
    """The tables; ``evaluations`` holds the same number of files per shape, in order;
    ``pairs`` the ``summary.json`` of each pair's ``correspond`` folder; ``benchmarks`` the
    folder of the jobs' benchmark records; ``failed`` shape -> why it was left out;
    ``collections`` the ``summary.json`` of each collection's folder."""
    rows = read_json(summary, "summary")
    per_shape = len(evaluations) // len(shapes)
    quality, runtime = [], []
    for i, shape in enumerate(shapes):
        files = evaluations[i * per_shape : (i + 1) * per_shape]
        summaries = {label(Path(f).stem): read_json(f, "evaluation") for f in files}
        r = rows[shape]
        sentence = (
            f"{r['faces']:,} faces, {r['patches']} patches; distortion "
            f"{r['distortion_initial']:.5g} -> {r['distortion_final']:.5g} in "
            f"{r['iterations']} iterations ({r['seconds_per_iteration']:.3f} s per iteration)."
        )
        quality.append((shape, sentence, quality_markdown(summaries)))
        runtime.append(runtime_row(shape, histories[i], r["faces"], r["patches"]))
    rules = None
    if benchmarks is not None:
        jobs = {*shapes, *(Path(f).parent.name for f in [*pairs, *collections]), "all"}
        rules = rule_runtime_markdown(rule_runtimes(benchmarks, jobs, exclude={"report"}))
    return Tables(
        quality,
        runtime_markdown(runtime),
        pairs_markdown(pairs) if pairs else None,
        rules,
        failed or None,
        collections_markdown(collections) if collections else None,
    )


#: What the time-per-rule table adds up.
RULES_NOTE = (
    "Wall time of each rule's jobs, summed (jobs that ran side by side overlap, so the total "
    "exceeds the run's wall time); the report's own job is not counted."
)


def failed_markdown(failed: dict[str, str]) -> str:
    """The shapes left out, with the reason."""
    rows = [f"| {name} | {why} |" for name, why in failed.items()]
    return "\n".join(["| shape | reason |", "| --- | --- |", *rows])


def report_markdown(t: Tables) -> str:
    """``report.md``: every table in plain markdown."""
    lines = ["# layoutopt pipeline report", ""]
    for shape, sentence, md in t.quality:
        lines += [f"## {shape}", "", sentence, "", md, ""]
    lines += ["## Runtime (the columns of the paper's Table 1)", "", t.runtime, ""]
    if t.rules:
        lines += ["## Runtime per rule", "", RULES_NOTE, "", t.rules, ""]
    if t.pairs:
        lines += ["## Co-segmentation pairs", "", t.pairs, ""]
    if t.collections:
        lines += ["## Compatible quad meshes", "", COLLECTIONS_NOTE, "", t.collections, ""]
    if t.failed:
        lines += ["## Failed shapes", "", failed_markdown(t.failed), ""]
    return "\n".join(lines)


def pairs_markdown(pairs: list[Path]) -> str:
    """One row per co-segmentation pair (the folder's name is the pair's), with its compatible
    quad meshes and, where the two surfaces share their faces, the quad vertices' error."""
    lines = [
        "| pair | a | b | alignment | alignment error | iterations (a, b) | parts | compatible "
        "quads | quad vertices vs truth (mean / p95 / max) | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for f in pairs:
        s = read_json(f, "correspondence summary")
        al = s["alignment"]
        truth = (s.get("truth") or {}).get("quad_vertices")
        lines.append(
            f"| {Path(f).parent.name} | {Path(s['mesh_a']).parent.name} | "
            f"{Path(s['mesh_b']).parent.name} | {al['method']} | {al['error']:.4g} | "
            f"{s['iterations'][0]}, {s['iterations'][1]} | {s['segments']} | "
            f"{quads_cell(s.get('quads'))} | {truth_cell(truth)} | "
            f"{'; '.join(s['notes']) or '-'} |"
        )
    return "\n".join(lines)


#: What the collections table shows.
COLLECTIONS_NOTE = (
    "One layout on a reference and several shapes, quads with one set of chord integers on "
    "all: quad vertex i is the same point on every shape. Inverted: Verdict's scaled Jacobian "
    "<= 0; flipped: the quad's normal against the surface's."
)


def quads_cell(q: dict | None) -> str:
    """``quads, identical connectivity, inverted / flipped per surface`` of a summary's
    ``quads`` entry."""
    if not q:
        return "-"
    same = "identical" if q["identical_connectivity"] else "DIFFERENT"
    checks = q["checks"].values()
    ok = all(c["closed"] and c["manifold"] for c in checks)
    bad = ", ".join(f"{c['inverted']}/{c['flipped']}" for c in checks)
    return (
        f"{q['num_quads']} quads, {same} connectivity, "
        f"{'closed manifold' if ok else 'NOT closed manifold'}, inverted/flipped {bad}"
    )


def truth_cell(t: dict | None) -> str:
    return "-" if not t else f"{t['mean']:.4f} / {t['p95']:.4f} / {t['max']:.4f}"


def collections_markdown(collections: list[Path]) -> str:
    """One row per collection of compatible quad meshes (the folder's name is its name)."""
    lines = [
        "| collection | reference | shapes | compatible quads | quad vertices vs truth "
        "(mean / p95 / max) | notes |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for f in collections:
        s = read_json(f, "collection summary")
        shapes = {n: Path(m).parent.name for n, m in zip(s["names"][1:], s["mesh_b"])}
        truth = "; ".join(
            f"{shapes[n]}: {truth_cell(t['quad_vertices'])}" for n, t in s["truth"].items()
        )
        lines.append(
            f"| {Path(f).parent.name} | {Path(s['mesh_a']).parent.name} | "
            f"{', '.join(Path(m).parent.name for m in s['mesh_b'])} | {quads_cell(s['quads'])} | "
            f"{truth or '-'} | {'; '.join(s['notes']) or '-'} |"
        )
    return "\n".join(lines)


def versions() -> dict[str, str]:
    """Python's and :data:`PACKAGES`' installed versions."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def write_report(t: Tables, run: dict, summary: Path, out: Path, html_dir: Path) -> None:
    """``out`` (markdown) and, in ``html_dir``, ``landing.html``, ``quality.html``,
    ``runtime.html`` and ``pairs.html``."""
    quality = "".join(
        f"<h3>{shape}</h3><p>{sentence}</p>{table_html(md)}" for shape, sentence, md in t.quality
    )
    if t.failed:
        quality += f"<h3>Failed shapes</h3>{table_html(failed_markdown(t.failed))}"
    runtime = table_html(t.runtime)
    if t.rules:
        runtime += f"<h3>Runtime per rule</h3><p>{RULES_NOTE}</p>{table_html(t.rules)}"
    pages = {
        "quality.html": page_html("Quad quality per shape", quality),
        "runtime.html": page_html("Runtime (the columns of the paper's Table 1)", runtime),
        "pairs.html": page_html(
            "Co-segmentation pairs",
            (table_html(t.pairs) if t.pairs else "<p>No pairs in this run.</p>")
            + (
                f"<h3>Compatible quad meshes</h3><p>{COLLECTIONS_NOTE}</p>"
                f"{table_html(t.collections)}"
                if t.collections
                else ""
            ),
        ),
        "landing.html": landing_html(
            run, read_json(summary, "summary"), versions(), t.quality, t.runtime, t.pairs
        ),
    }
    for name, text in pages.items():
        atomic_write_text(html_dir / name, text)
    atomic_write_text(out, report_markdown(t) + "\n")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="+", required=True)
    p.add_argument("--summary", required=True, type=Path)
    p.add_argument("--evaluations", nargs="+", required=True, type=Path)
    p.add_argument("--histories", nargs="+", required=True, type=Path)
    p.add_argument("--pairs", action="append", default=[], type=Path, help="a pair's summary.json")
    p.add_argument(
        "--collections", action="append", default=[], type=Path, help="a collection's summary.json"
    )
    p.add_argument("--benchmarks", type=Path, help="folder of the jobs' benchmark records")
    p.add_argument("--failed", action="append", default=[], help="NAME=REASON of a shape left out")
    p.add_argument("--run", default="{}", help="JSON: per shape its source, faces, layout, ...")
    p.add_argument("--out", required=True, type=Path, help="report.md")
    p.add_argument("--html-dir", required=True, type=Path, help="folder of the HTML pages")
    a = p.parse_args(argv)
    failed = dict(f.split("=", 1) for f in a.failed)

    def body() -> None:
        t = tables(
            a.shapes,
            a.summary,
            a.evaluations,
            a.histories,
            a.pairs,
            a.benchmarks,
            failed,
            a.collections,
        )
        write_report(t, json.loads(a.run), a.summary, a.out, a.html_dir)

    return run_script("report", body)


if __name__ == "__main__":
    sys.exit(main())
