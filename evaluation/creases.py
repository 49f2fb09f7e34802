"""Sharp features end to end on one model (issue 22): ours with crease constraints against
QuadriFlow with its preserve-sharp flag on, at the same quad count, both at the commands'
defaults (features on: every command detects the creases above the feature angle).

Steps, each a ``layoutopt`` command (``python -m layoutopt.cli``) run in ``OUT/``:

1. ``pipeline/prepare_mesh.py``: the source remeshed to about ``--faces`` faces (``mesh.obj``);
2. ``layout --method auto`` (``layout.json``; its cage follows the creases);
3. ``optimize`` with the pipeline's settings (``--iterations`` on a ``--coarse-faces`` remesh,
   then ``--refine-iterations`` on the mesh; ``optimized/``, whose pictures draw the creases;
   crease constraints on);
4. ``quads --quads`` (``quads_ours.obj``);
5. ``baseline quadriflow --like`` ours: QuadriFlow at our quad count, preserve-sharp on since
   the surface has creases (``quads_quadriflow_sharp.obj``);
6. ``evaluate --json`` of both: crease coverage, folded quads, quads straddling a crease and the
   quality columns of ``docs/evaluation.md``.

A step whose output exists already is skipped (rerun from a step by deleting its output).
Prints a markdown table and writes ``OUT/creases.json``; CPU seconds per step are the children's
(``resource.getrusage``), with the load average beside them.

Usage::

    python -m evaluation.creases --out DIR [--source ../shared/data/meshes/fandisk.obj]
        [--faces 6000] [--quads 3000] [--iterations 150] [--coarse-faces 2000]
        [--refine-iterations 60] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

#: ``evaluate`` summary keys shown, with their column headings.
COLUMNS = (
    ("quads", "quads"),
    ("feature_coverage", "coverage"),
    ("folded_30", "folded > 30"),
    ("folded_60", "folded > 60"),
    ("straddling", "straddling"),
    ("sj_min", "SJ min"),
    ("sj_p1", "SJ 1%"),
    ("sj_mean", "SJ mean"),
    ("max_angle_max", "max angle"),
    ("aspect_mean", "aspect"),
    ("inverted", "inv."),
    ("rms", "RMS"),
    ("hausdorff", "Hausdorff"),
)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str], log: Path) -> float:
    """Run ``cmd``, its output appended to ``log``; returns its CPU seconds."""
    t = _cpu()
    with log.open("a") as fh:
        fh.write("$ " + " ".join(cmd) + "\n")
        fh.flush()
        done = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT)
    if done.returncode:
        sys.exit(f"failed ({done.returncode}): {' '.join(cmd)}; see {log}")
    return _cpu() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--source", default="../shared/data/meshes/fandisk.obj")
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--quads", type=int, default=3000)
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--coarse-faces", type=int, default=2000)
    ap.add_argument("--refine-iterations", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "log.txt"
    cli = [sys.executable, "-m", "layoutopt.cli"]
    mesh = out / "mesh.obj"
    cpu = {}
    steps = [
        (
            "mesh",
            [sys.executable, "pipeline/prepare_mesh.py", "--source", args.source]
            + ["--faces", str(args.faces), "--out", str(mesh)],
        ),
        (
            "layout",
            cli
            + ["layout", "--mesh", str(mesh), "--out", str(out / "layout.json")]
            + ["--method", "auto", "--seed", str(args.seed)],
        ),
        (
            "optimize",
            cli
            + ["optimize", "--mesh", str(mesh), "--layout", str(out / "layout.json")]
            + ["--out", str(out / "optimized"), "--quiet"]
            + ["--iterations", str(args.iterations), "--coarse-faces", str(args.coarse_faces)]
            + ["--refine-iterations", str(args.refine_iterations)],
        ),
        (
            "quads",
            cli
            + ["quads", "--mesh", str(mesh), "--quiet"]
            + ["--embedding", str(out / "optimized" / "optimized.json")]
            + ["--out", str(out / "quads_ours.obj"), "--quads", str(args.quads)],
        ),
        (
            "quadriflow",
            cli
            + ["baseline", "quadriflow", "--mesh", str(mesh)]
            + [
                "--like",
                str(out / "quads_ours.obj"),
                "--out",
                str(out / "quads_quadriflow_sharp.obj"),
            ]
            + ["--seed", str(args.seed)],
        ),
    ]
    done_when = {
        "mesh": mesh,
        "layout": out / "layout.json",
        "optimize": out / "optimized" / "optimized.json",
        "quads": out / "quads_ours.obj",
        "quadriflow": out / "quads_quadriflow_sharp.obj",
    }
    for name, cmd in steps:
        if not done_when[name].exists():
            cpu[name] = _run(cmd, log)
    rows = {}
    for method in ("ours", "quadriflow_sharp"):
        cmd = cli + ["evaluate", "--mesh", str(mesh), "--quads", str(out / f"quads_{method}.obj")]
        done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, check=True)
        rows[method] = json.loads(done.stdout)
    load = os.getloadavg()
    result = {"args": vars(args), "cpu_seconds": cpu, "load": load, "rows": rows}
    (out / "creases.json").write_text(json.dumps(result, indent=1, default=float))
    print("| method | " + " | ".join(h for _, h in COLUMNS) + " |")
    print("| --- " * (len(COLUMNS) + 1) + "|")
    for method, s in rows.items():
        cells = [_cell(s[k]) for k, _ in COLUMNS]
        print(f"| {method} | " + " | ".join(cells) + " |")
    print(
        "CPU s: "
        + ", ".join(f"{k} {v:.1f}" for k, v in cpu.items())
        + f"; load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}"
    )
    return 0


def _cell(x) -> str:
    if isinstance(x, float) and not isinstance(x, bool):
        return f"{x:.4g}" if np.isfinite(x) else str(x)
    return str(x)


if __name__ == "__main__":
    raise SystemExit(main())
