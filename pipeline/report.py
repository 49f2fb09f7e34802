"""Rule ``report``: ``results/report.md``, the tables of the run in plain markdown: per shape the
quad quality of ours / Laplacian / unoptimized / QuadriFlow, the runtime breakdown in the
columns of the paper's Table 1, and per co-segmentation pair its alignment and optimization.
(``snakemake --report`` makes the HTML report with the figures.)"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evaluation.tables import quality_markdown, runtime_markdown, runtime_row
from layoutopt.io import atomic_write_text, read_json
from pipeline import run_script


def report(
    shapes: list[str],
    summary: Path,
    evaluations: list[Path],
    histories: list[Path],
    pairs: list[Path] = (),
) -> str:
    """The markdown report; ``evaluations`` holds ``len(METHODS)`` files per shape, in order;
    ``pairs`` the ``summary.json`` of each pair's ``correspond`` folder."""
    rows = read_json(summary, "summary")
    per_shape = len(evaluations) // len(shapes)
    lines = ["# layoutopt pipeline report", ""]
    runtime = []
    for i, shape in enumerate(shapes):
        files = evaluations[i * per_shape : (i + 1) * per_shape]
        summaries = {Path(f).stem: read_json(f, "evaluation") for f in files}
        r = rows[shape]
        lines += [
            f"## {shape}",
            "",
            f"{r['faces']:,} faces, {r['patches']} patches; distortion "
            f"{r['distortion_initial']:.5g} -> {r['distortion_final']:.5g} in "
            f"{r['iterations']} iterations ({r['seconds_per_iteration']:.3f} s per iteration).",
            "",
            quality_markdown(summaries),
            "",
        ]
        runtime.append(runtime_row(shape, histories[i], r["faces"], r["patches"]))
    lines += ["## Runtime (the columns of the paper's Table 1)", "", runtime_markdown(runtime), ""]
    if pairs:
        lines += pairs_markdown(pairs)
    return "\n".join(lines)


def pairs_markdown(pairs: list[Path]) -> list[str]:
    """One row per co-segmentation pair (the folder's name is the pair's)."""
    lines = [
        "## Co-segmentation pairs",
        "",
        "| pair | a | b | alignment | alignment error | iterations (a, b) | parts | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for f in pairs:
        s = read_json(f, "correspondence summary")
        al = s["alignment"]
        lines.append(
            f"| {Path(f).parent.name} | {Path(s['mesh_a']).parent.name} | "
            f"{Path(s['mesh_b']).parent.name} | {al['method']} | {al['error']:.4g} | "
            f"{s['iterations'][0]}, {s['iterations'][1]} | {s['segments']} | "
            f"{'; '.join(s['notes']) or '-'} |"
        )
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="+", required=True)
    p.add_argument("--summary", required=True, type=Path)
    p.add_argument("--evaluations", nargs="+", required=True, type=Path)
    p.add_argument("--histories", nargs="+", required=True, type=Path)
    p.add_argument("--pairs", action="append", default=[], type=Path, help="a pair's summary.json")
    p.add_argument("--out", required=True, type=Path)
    a = p.parse_args(argv)
    return run_script(
        "report",
        lambda: atomic_write_text(
            a.out, report(a.shapes, a.summary, a.evaluations, a.histories, a.pairs) + "\n"
        ),
    )


if __name__ == "__main__":
    sys.exit(main())
