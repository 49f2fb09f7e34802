"""Where the pipeline's time went: the Snakemake ``benchmark:`` records of its jobs, per rule.

Every rule writes one record per job to ``<results>/benchmarks/<rule>/<job>.tsv`` (``<job>`` is
the shape, the pair, ``<shape>/<method>`` or ``all``), Snakemake's tab-separated table with the
job's wall seconds (``s``), peak resident memory in MB (``max_rss``) and CPU seconds
(``cpu_time``).
"""

from __future__ import annotations

import csv
from collections.abc import Collection
from pathlib import Path

from layoutopt.errors import LayoutoptError


def read_record(path: Path) -> dict:
    """The last row of one benchmark TSV (a rerun with ``--repeat`` appends rows), as floats.

    Raises
    ------
    LayoutoptError
        A file without a data row or without the ``s`` column.
    """
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    if not rows or "s" not in rows[-1]:
        raise LayoutoptError(f"{path}: not a Snakemake benchmark record")
    out = {}
    for key, value in rows[-1].items():
        try:
            out[key] = float(value)
        except (TypeError, ValueError):
            continue  # h:m:s and the NA Snakemake writes for what it could not measure
    return out


def rule_runtimes(folder: str | Path, jobs: Collection[str], exclude: Collection[str] = ()):
    """One row per rule from the records under ``folder``, slowest rule first.

    Parameters
    ----------
    folder : str or Path
        ``<results>/benchmarks``.
    jobs : collection of str
        The shapes and pairs of this run (and ``all`` for the once-per-run rules): records of
        other names (shapes no longer configured) are left out.
    exclude : collection of str
        Rules left out (the report's own, which runs while the table is written).

    Returns
    -------
    list of dict
        ``rule``, ``jobs`` (count), ``minutes`` (summed wall time), ``share`` (percent of the
        summed wall time of all rules), ``slowest`` (job name), ``slowest_s``, ``peak_mb``.
    """
    folder = Path(folder)
    rows = []
    for rule_dir in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        if rule_dir.name in exclude:
            continue
        records = {
            str(p.relative_to(rule_dir).with_suffix("")): read_record(p)
            for p in sorted(rule_dir.rglob("*.tsv"))
            if p.relative_to(rule_dir).parts[0].removesuffix(".tsv") in jobs
        }
        if not records:
            continue
        slowest = max(records, key=lambda j: records[j]["s"])
        rows.append(
            {
                "rule": rule_dir.name,
                "jobs": len(records),
                "minutes": sum(r["s"] for r in records.values()) / 60.0,
                "slowest": slowest,
                "slowest_s": records[slowest]["s"],
                "peak_mb": max(r.get("max_rss", 0.0) for r in records.values()),
            }
        )
    total = sum(r["minutes"] for r in rows)
    for r in rows:
        r["share"] = 100.0 * r["minutes"] / total if total > 0 else 0.0
    return sorted(rows, key=lambda r: -r["minutes"])


def rule_runtime_markdown(rows: list[dict]) -> str:
    """The rows of :func:`rule_runtimes` as a markdown table with a total row."""
    lines = [
        "| rule | jobs | minutes | share (%) | slowest job | its seconds | peak memory (MB) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['rule']} | {r['jobs']} | {r['minutes']:.2f} | {r['share']:.1f} | "
            f"{r['slowest']} | {r['slowest_s']:.1f} | {r['peak_mb']:.0f} |"
        )
    total = sum(r["minutes"] for r in rows)
    jobs = sum(r["jobs"] for r in rows)
    lines.append(f"| **total** | {jobs} | {total:.2f} | 100.0 | | | |")
    return "\n".join(lines)
