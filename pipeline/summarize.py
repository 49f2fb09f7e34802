"""Rule ``summary``: one JSON (and a printed table) over all shapes: counts, energy before and
after, iterations, and seconds per iteration split into embedding, evaluation and backpropagation."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from layoutopt.errors import EmbeddingError
from layoutopt.files import atomic_write_json
from layoutopt.optimize.history import summarize_history
from pipeline import run_script


def summarize(shapes: list[str], checks: list[Path], histories: list[Path]) -> dict:
    """One row per shape from its ``check.json`` and ``history.json`` (lists in shape order).

    ``check.json`` is ``layoutopt check`` of the start the optimizer used (``initial.json``: the
    projection, or its repair), so its energy and terms are those of the actual start.

    Raises
    ------
    EmbeddingError
        A check of an invalid start (which ``optimize`` would not have started from).
    """
    rows = {}
    for shape, check_path, history_path in zip(shapes, checks, histories, strict=True):
        check = json.loads(Path(check_path).read_text())
        history = json.loads(Path(history_path).read_text())
        records = history["records"]
        s = summarize_history(records)
        initial = check["embedding"]
        if not initial["valid"]:
            raise EmbeddingError(f"{check_path}: the start is invalid: {initial['reason']}")
        result = history["header"]["result"]  # the optimizer's result: its best iterate
        rows[shape] = {
            "faces": check["surface"]["faces"],
            "patches": check["layout"]["patches"],
            "distortion_initial": initial["terms"]["dist"],
            "distortion_final": result["terms"]["dist"],
            "energy_initial": initial["energy"],
            "energy_final": result["energy"],
            "result_iteration": result["iteration"],
            "iterations": s["iterations"],
            "rejected_steps": s.get("rejected", 0),
            "seconds_per_iteration": s.get("wall_mean", 0.0),
            "share": {k: v / 100.0 for k, v in s.get("shares", {}).items()},
            "threads": history["header"]["threads"],
        }
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="+", required=True)
    p.add_argument("--checks", nargs="+", required=True, type=Path, help="check.json per shape")
    p.add_argument("--histories", nargs="+", required=True, type=Path, help="history per shape")
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    rows = {}

    def body() -> None:
        rows.update(summarize(a.shapes, a.checks, a.histories))
        atomic_write_json(a.out, rows)

    if run_script("summarize", body):
        return 2
    print(
        f"{'shape':<12}{'faces':>7}{'patches':>8}{'dist before':>13}{'dist after':>12}{'iters':>6}{'s/iter':>8}"
    )
    for name, r in rows.items():
        print(
            f"{name:<12}{r['faces']:>7}{r['patches']:>8}{r['distortion_initial']:>13.5g}"
            f"{r['distortion_final']:>12.5g}{r['iterations']:>6}{r['seconds_per_iteration']:>8.3f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
