"""HTML of the pipeline's report: the markdown tables of ``report.md`` as HTML tables, the
"what ran" table, and standalone pages (Snakemake's HTML report shows ``.html`` results inline;
the landing page includes :func:`landing_html` through ``report/workflow.rst``).

Only the standard library: the tables are the pipe tables :mod:`evaluation.tables` writes
(a header row, a ``---`` row, cells without pipes in them), so a full markdown parser is not
needed.
"""

from __future__ import annotations

import html
import re
from collections.abc import Mapping, Sequence

#: Styles of the tables, inlined so a page needs nothing from the network.
STYLE = """
<style>
.lo-report { font: 14px/1.45 system-ui, sans-serif; color: #111; }
.lo-report .lo-scroll { overflow-x: auto; max-width: 100%; margin: 0.4em 0 1.2em; }
.lo-report table { border-collapse: collapse; width: auto; margin: 0; font-size: 12px; }
.lo-report th, .lo-report td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
.lo-report th { background: #eee; vertical-align: bottom; }
.lo-report td:first-child, .lo-report th:first-child { text-align: left; }
.lo-report h2 { font-size: 1.25em; margin: 1em 0 0.3em; }
.lo-report h3 { font-size: 1.1em; margin: 0.8em 0 0.2em; }
.prose.max-w-lg { max-width: 48rem; }
</style>
"""


def table_html(markdown: str) -> str:
    """An HTML table from a markdown pipe table (``**bold**`` cells kept bold).

    Examples
    --------
    >>> table_html("| a |\\n| --- |\\n| **1** |")  # doctest: +ELLIPSIS
    '<div class="lo-scroll"><table><thead><tr><th>a</th></tr></thead><tbody><tr><td><b>1</b>...'
    """
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in markdown.strip().splitlines()
    ]
    head, body = rows[0], rows[2:]
    return (
        '<div class="lo-scroll"><table><thead><tr>'
        + "".join(f"<th>{_cell(c)}</th>" for c in head)
        + "</tr></thead><tbody>"
        + "".join("<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in r) + "</tr>" for r in body)
        + "</tbody></table></div>"
    )


def run_table_html(run: Mapping[str, Mapping], summary: Mapping[str, Mapping]) -> str:
    """What ran, one row per shape: its source, the remeshing target, the layout method, the
    iterations asked for and run, the threads (``run``: the configuration per shape;
    ``summary``: ``summary.json``'s rows)."""
    head = ["shape", "source", "faces", "layout", "iterations (asked / run)", "coarse faces"]
    head.append("threads")
    rows = []
    for shape, spec in run.items():
        lay = spec.get("layout", {})
        method = lay.get("method", "auto")
        extra = ", ".join(f"{k} {v}" for k, v in lay.items() if k in ("patches", "k", "path"))
        s = summary.get(shape, {})
        rows.append(
            [
                shape,
                spec["source"],
                f"{s.get('faces', spec.get('faces', '')):,}",
                f"{method} ({extra})" if extra else method,
                f"{spec.get('iterations', 'default')} / {s.get('iterations', '-')}",
                str(spec.get("coarse_faces", "-")),
                str(s.get("threads", "-")),
            ]
        )
    return _table(head, rows)


def versions_html(versions: Mapping[str, str]) -> str:
    """The package versions of the run as a one-row-per-package table."""
    return _table(["package", "version"], [[k, v] for k, v in versions.items()])


def landing_html(
    run: Mapping[str, Mapping],
    summary: Mapping[str, Mapping],
    versions: Mapping[str, str],
    quality: Sequence[tuple[str, str, str]],
    runtime: str,
    pairs: str | None,
) -> str:
    """The report's landing page (an HTML fragment): what ran, the quality table of every shape
    (``quality``: per shape its name, one sentence and its markdown table), the runtime table
    and the pairs table (markdown)."""
    parts = [STYLE, '<div class="lo-report">', "<h2>What ran</h2>", run_table_html(run, summary)]
    parts += ["<h3>Versions</h3>", versions_html(versions)]
    parts += ["<h2>Quad quality</h2>", _QUALITY_NOTE]
    for shape, sentence, md in quality:
        parts += [f"<h3>{html.escape(shape)}</h3>", f"<p>{html.escape(sentence)}</p>"]
        parts.append(table_html(md))
    parts += ["<h2>Runtime</h2>", _RUNTIME_NOTE, table_html(runtime)]
    if pairs:
        parts += ["<h2>Co-segmentation pairs</h2>", table_html(pairs)]
    parts += [_PICTURES_NOTE, "</div>"]
    return "\n".join(parts)


def page_html(title: str, body: str) -> str:
    """A standalone HTML page (a report result shown inline)."""
    return (
        f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f'{STYLE}</head><body><div class="lo-report"><h2>{html.escape(title)}</h2>{body}'
        "</div></body></html>\n"
    )


_QUALITY_NOTE = (
    "<p>Per quad mesh: scaled Jacobian (SJ; 1 is a square, 0 or below a degenerate or inverted "
    "quad), interior angles in degrees, aspect ratio, irregular vertices by valence, and "
    "Hausdorff / RMS distances to the surface relative to its bounding-box diagonal. "
    "<b>ours</b>: from the optimized layout; <b>ours (quantized)</b>: the same chord integers "
    "after the quantized stage (the embedding optimized again towards square grid cells); "
    "<b>laplacian</b> and <b>unoptimized</b>: the "
    "Laplacian-smoothed and the initial layout at our chord integers; <b>quadriflow</b>: "
    "QuadriFlow at our quad count.</p>"
)
_RUNTIME_NOTE = (
    "<p>The columns of the paper's Table 1: total minutes of the optimization, seconds per "
    "iteration and the shares of embedding, evaluation and backpropagation.</p>"
)
_PICTURES_NOTE = (
    "<p>The pictures are under the numbered categories on the left (layouts, optimization, "
    "quad meshes, evaluation, correspondence); each shape's 3-D viewer is under "
    "<i>6. interactive views</i> (open it, then drag to turn the model).</p>"
)


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    return table_html(
        "\n".join(
            "| " + " | ".join(str(c).replace("|", "/") for c in r) + " |"
            for r in [head, ["---"] * len(head), *rows]
        )
    )


def _cell(text: str) -> str:
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(text))
