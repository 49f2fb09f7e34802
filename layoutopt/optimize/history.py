"""Summaries of an optimization history (the records of :meth:`Optimizer.step`).

One summary serves the command line, the pipeline's tables, the demonstrations and the
benchmarks: energies, acceptance and backtracking, why candidates were rejected, and the time per
iteration with the paper's Table 1 split into embedding, evaluation and backpropagation.
"""

from __future__ import annotations

import re
from collections import Counter

import numpy as np

PARTS = ("embed", "eval", "backprop")


def summarize_history(history: list[dict], skip: int = 0) -> dict:
    """Summary of the records ``history[skip:]``.

    Parameters
    ----------
    history : list of dict
        Records of :meth:`~layoutopt.optimize.optimizer.Optimizer.step`.
    skip : int
        Leading records left out (warm-up iterations of a benchmark).

    Returns
    -------
    dict
        ``iterations``, ``energy_first`` / ``energy_last`` (of the records), ``energy_min``,
        ``accepted``, ``rejected`` (iterations without an accepted step), ``retries``,
        ``rejection_reasons`` (reasons with their numbers replaced by ``#``, most frequent
        first), ``resampled_at``, ``wall_median`` / ``wall_mean`` / ``wall_total`` (seconds per
        iteration), ``parts_median`` and ``parts_mean`` (seconds of each part per iteration),
        ``shares`` (each part's percentage of the total wall time).

    Examples
    --------
    >>> s = summarize_history(opt.history)
    >>> s["wall_median"], s["shares"]["backprop"]
    """
    recs = history[skip:]
    if not recs:
        return {"iterations": 0}
    wall = np.array([r["seconds"]["total"] for r in recs])
    parts = {k: np.array([r["seconds"][k] for r in recs]) for k in PARTS}
    total = float(wall.sum())
    reasons = Counter(
        re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "#", x) for r in recs for x in r["rejections"]
    )
    return {
        "iterations": len(recs),
        "energy_first": recs[0]["energy"],
        "energy_last": recs[-1]["energy"],
        "energy_min": float(min(r["energy"] for r in recs)),
        "accepted": int(sum(r["accepted"] for r in recs)),
        "rejected": int(sum(not r["accepted"] for r in recs)),
        "retries": int(sum(r["retries"] for r in recs)),
        "rejection_reasons": dict(reasons.most_common()),
        "resampled_at": [r["iteration"] for r in recs if r["resampled"]],
        "wall_median": float(np.median(wall)),
        "wall_mean": float(wall.mean()),
        "wall_total": total,
        "parts_median": {k: float(np.median(v)) for k, v in parts.items()},
        "parts_mean": {k: float(v.mean()) for k, v in parts.items()},
        "shares": {k: 100.0 * float(v.sum()) / total if total else 0.0 for k, v in parts.items()},
    }
