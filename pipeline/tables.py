"""Tables of the pipeline's report and of the evaluation scripts (which import them from here):
the runtime table in the columns of the paper's Table 1 (Section 7.7), built from optimization
histories, and the quad-quality comparison of Section 7.5.

Both come as rows of plain values (for JSON) and as markdown.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from layoutopt.files import atomic_write_json, atomic_write_text
from layoutopt.io import read_json
from layoutopt.optimize.history import summarize_history

#: Table 1's columns: (key, header).
RUNTIME_COLUMNS = (
    ("model", "Model"),
    ("faces", "#Faces"),
    ("patches", "#Patches"),
    ("iterations", "Iterations"),
    ("total_min", "Total (min)"),
    ("s_per_iter", "(s)/Iter."),
    ("embed_pct", "Embed. (%)"),
    ("eval_pct", "Eval. (%)"),
    ("backprop_pct", "BP (%)"),
)

#: Quality columns: (key, header, format).
QUALITY_COLUMNS = (
    ("quads", "quads", "d"),
    ("sj_min", "SJ min", ".3f"),
    ("sj_p1", "SJ 1%", ".3f"),
    ("sj_mean", "SJ mean", ".3f"),
    ("inverted", "inverted", "d"),
    ("min_angle_min", "min angle", ".1f"),
    ("max_angle_max", "max angle", ".1f"),
    ("max_angle_mean", "mean max angle", ".1f"),
    ("max_angle_over_135", "> 135 deg", ".2%"),
    ("max_angle_over_150", "> 150 deg", ".2%"),
    ("aspect_mean", "aspect mean", ".3f"),
    ("irregular_valence", "irregular (valence: count)", "valence"),
    ("hausdorff_q2s", "H quads->surf", ".4f"),
    ("hausdorff_s2q", "H surf->quads", ".4f"),
    ("hausdorff", "H sym", ".4f"),
    ("rms_q2s", "RMS quads->surf", ".5f"),
    ("rms_s2q", "RMS surf->quads", ".5f"),
    ("rms", "RMS sym", ".5f"),
)

#: Sharp-feature columns (:func:`~layoutopt.quads.features.feature_summary`), shown for a surface
#: with creases: the share of the crease length a quad edge follows, the largest distance from a
#: crease to the quad edges (in mean quad edges), the quads a crease runs through, and the quads
#: folded across a diagonal.
FEATURE_COLUMNS = (
    ("feature_coverage", "crease coverage", ".1%"),
    ("feature_distance_max", "crease dist max", ".2f"),
    ("straddling", "straddling", "d"),
    ("folded_30", "folded > 30 deg", "d"),
    ("folded_60", "folded > 60 deg", "d"),
)


def runtime_row(model: str, history: str | Path | Mapping, faces: int, patches: int) -> dict:
    """One row of the runtime table from a run's ``history.json`` (or its parsed content).

    Parameters
    ----------
    model : str
    history : str, Path or dict
        ``{"header": ..., "records": [...]}`` as :func:`~layoutopt.optimize.run.optimize_run`
        writes it.
    faces, patches : int
        Surface faces and layout patches of the run.

    Returns
    -------
    dict
        The :data:`RUNTIME_COLUMNS` keys, plus ``threads`` from the history's header.
        ``s_per_iter`` is the total wall time over the iterations; the shares are each part's
        percentage of the total (Table 1's convention: they need not sum to 100).
    """
    data = history if isinstance(history, Mapping) else read_json(history, "history")
    s = summarize_history(data["records"])
    return {
        "model": model,
        "faces": int(faces),
        "patches": int(patches),
        "iterations": s["iterations"],
        "total_min": s["wall_total"] / 60.0,
        "s_per_iter": s["wall_total"] / max(s["iterations"], 1),
        "embed_pct": s["shares"]["embed"],
        "eval_pct": s["shares"]["eval"],
        "backprop_pct": s["shares"]["backprop"],
        "threads": data.get("header", {}).get("threads"),
    }


def runtime_markdown(rows: Sequence[Mapping]) -> str:
    """The runtime rows as a markdown table, with Table 1's average row of the shares."""
    lines = _header([h for _, h in RUNTIME_COLUMNS])
    lines += [
        "| " + " | ".join(_runtime_cell(k, r[k]) for k, _ in RUNTIME_COLUMNS) + " |" for r in rows
    ]
    if rows:
        shares = ("embed_pct", "eval_pct", "backprop_pct")
        avg = [f"{sum(r[k] for r in rows) / len(rows):.1f}" for k in shares]
        cells = ["**Average**"] + [""] * (len(RUNTIME_COLUMNS) - 1 - len(shares)) + avg
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _runtime_cell(key: str, value) -> str:
    digits = {"total_min": 2, "s_per_iter": 3}
    if key in digits:
        return f"{value:.{digits[key]}f}"
    if key.endswith("_pct"):
        return f"{value:.1f}"
    return f"{value:,}" if isinstance(value, int) else str(value)


def quality_markdown(summaries: Mapping[str, Mapping], columns=None) -> str:
    """One row per method of :func:`~layoutopt.quads.quality.quality_summary` values.

    Distances are relative to the surface's bounding-box diagonal; shares are of the quads.
    ``columns`` defaults to :data:`QUALITY_COLUMNS`, and :data:`FEATURE_COLUMNS` too when a
    summary measured a crease coverage (the surface has sharp features).
    """
    if columns is None:
        creased = any(s.get("feature_coverage") is not None for s in summaries.values())
        columns = QUALITY_COLUMNS + (FEATURE_COLUMNS if creased else ())
    lines = _header(["method", *(h for _, h, _ in columns)])
    for name, s in summaries.items():
        cells = [name]
        for key, _, f in columns:
            v = s.get(key)
            if v is None:
                cells.append("")
            elif f == "valence":
                cells.append(" ".join(f"{k}:{c}" for k, c in v.items()))
            else:
                cells.append(format(v, f))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_runtime_table(rows: Sequence[Mapping], out: str | Path) -> tuple[Path, Path]:
    """``out.md`` (markdown) and ``out.json`` (the rows) of the runtime table."""
    out = Path(out)
    md, js = out.with_suffix(".md"), out.with_suffix(".json")
    atomic_write_text(md, runtime_markdown(rows) + "\n")
    atomic_write_json(js, {"columns": [k for k, _ in RUNTIME_COLUMNS], "rows": list(rows)})
    return md, js


def _header(names: Sequence[str]) -> list[str]:
    return ["| " + " | ".join(names) + " |", "|" + "|".join(" --- " for _ in names) + "|"]
