"""The Snakemake pipeline on a tiny configuration: every stage is in the DAG, a bad configuration
fails in one line, a second run is a no-op, and the same workflow runs through a cluster
executor (the cluster-generic plugin with a submit command that runs jobs locally)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]

#: The rules of the workflow, each of which a full run must execute.
STAGES = {
    "mesh",
    "layout",
    "check",
    "render_initial",
    "optimize",
    "quads",
    "baseline_laplacian",
    "quads_same_grids",
    "quadriflow",
    "evaluate",
    "correspond",
    "figures",
    "summary",
    "report",
}


def tiny_config(results: Path) -> dict:
    return {
        "results": str(results),
        "optimize": {"iterations": 3},
        "quads": {"quads": 150},
        "shapes": {
            "ball": {
                "source": "builtin:sphere",
                "faces": 800,
                "layout": {"method": "cube", "k": 1},
            },
            "box": {
                "source": "builtin:rounded_cube",
                "faces": 800,
                "layout": {"method": "cube", "k": 1},
                "quads": {"quadriflow": False},
            },
        },
        "pairs": {"ball_box": {"a": "ball", "b": "box", "k": 3, "iterations": 3}},
    }


def snakemake(*args: str, cwd: Path = ROOT, check: bool = True) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A working folder with the tiny config and links to what the Snakefile reads."""
    d = tmp_path_factory.mktemp("pipeline")
    for name in ("config", "pipeline", "envs", "report", "evaluation"):
        (d / name).symlink_to(ROOT / name)
    (d / "tiny.yaml").write_text(yaml.safe_dump(tiny_config(d / "results")))
    return d


def test_dry_run_lists_every_stage(workdir):
    out = snakemake("-n", "--quiet", "rules", "--configfile", "tiny.yaml", cwd=workdir).stdout
    listed = {line.split()[0] for line in out.splitlines() if line.strip()} & (STAGES | {"all"})
    assert listed == STAGES | {"all"}, out


@pytest.mark.parametrize(
    "change, message",
    [
        ({"shapes": {"ball": {"source": "builtin:sphere", "facez": 3}}}, "shapes.ball: Additional properties are not allowed ('facez' was unexpected)"),
        ({"shapes": {"ball": {"source": "builtin:sphere", "faces": "many"}}}, "shapes.ball.faces: 'many' is not of type 'integer'"),
        ({"shapes": {"ball": {"source": "missing.obj"}}}, "shapes.ball: file not found: missing.obj"),
        ({"shapes": {"ball": {"source": "builtin:sphere", "layout": {"method": "file"}}}}, "shapes.ball: layout method 'file' needs a 'path'"),
        ({"optimize": {"iterations": 0}}, "optimize.iterations: 0 is less than the minimum of 1"),
    ],
    ids=["unknown-key", "wrong-type", "missing-mesh", "file-without-path", "out-of-range"],
)  # fmt: skip
def test_a_bad_config_fails_in_one_line(workdir, change, message):
    cfg = {**tiny_config(workdir / "results"), **change}
    (workdir / "bad.yaml").write_text(yaml.safe_dump(cfg))
    proc = snakemake("-n", "--configfile", "bad.yaml", cwd=workdir, check=False)
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [f"config: {message}"]


@pytest.fixture(scope="module")
def local_run(workdir) -> Path:
    """The tiny workflow run once with the local executor; its results folder."""
    snakemake("--cores", "2", "--configfile", "tiny.yaml", cwd=workdir)
    return workdir / "results"


def test_run_then_rerun_is_a_no_op(workdir, local_run):
    summary = json.loads((local_run / "summary.json").read_text())
    assert summary["ball"]["iterations"] == 3 and summary["ball"]["patches"] == 6
    report = (local_run / "report.md").read_text()
    for method in ("ours", "laplacian", "unoptimized", "quadriflow"):
        assert f"| {method} |" in report
        ev = json.loads((local_run / "ball" / "evaluate" / f"{method}.json").read_text())
        assert ev["quads"] > 0 and -1 <= ev["sj_min"] <= 1
    assert "Embed. (%)" in report  # the runtime table
    assert "| ball_box | ball | box |" in report  # the co-segmentation pair
    pair = local_run / "pairs" / "ball_box"
    for name in ("maps.npz", "segmentation.png", "labels_a.npy", "labels_b.npy"):
        assert (pair / name).is_file(), name
    again = snakemake("--cores", "2", "--configfile", "tiny.yaml", cwd=workdir)
    assert "Nothing to be done" in again.stdout + again.stderr


def test_deleting_one_output_reruns_only_what_depends_on_it(workdir, local_run):
    (local_run / "ball" / "evaluate" / "laplacian.json").unlink()
    proc = snakemake("-n", "--quiet", "rules", "--configfile", "tiny.yaml", cwd=workdir)
    rows = [line.split() for line in proc.stdout.splitlines()]
    jobs = {r[0]: r[1] for r in rows if len(r) == 2 and r[1].isdigit() and r[0] != "total"}
    assert jobs == {"evaluate": "1", "report": "1", "all": "1"}, proc.stdout


def test_the_cluster_executor_runs_the_same_workflow(local_run, tmp_path):
    cfg = tiny_config(tmp_path / "results")
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(cfg))
    for name in ("config", "pipeline", "envs", "profiles", "report", "evaluation"):
        (tmp_path / name).symlink_to(ROOT / name)
    # up to the optimization's summary: the executor, not the later stages, is under test here
    summary = str(tmp_path / "results" / "summary.json")
    # the target goes first: --configfile takes every following word as a file name
    snakemake(
        summary, "--profile", "profiles/local-cluster", "--configfile", "tiny.yaml", cwd=tmp_path
    )
    local = json.loads((local_run / "summary.json").read_text())["ball"]
    cluster = json.loads((tmp_path / "results" / "summary.json").read_text())["ball"]
    # the same numbers through another executor (threads pinned, files only)
    for key in ("distortion_initial", "distortion_final", "energy_final", "iterations"):
        assert cluster[key] == local[key], key


def test_snakemake_lint_passes():
    proc = snakemake("--lint", check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_paper_config_runs_what_exists_and_names_what_it_skips(tmp_path):
    cfg = yaml.safe_load((ROOT / "config" / "paper.yaml").read_text())
    # one shape whose mesh is surely missing, beside the shared meshes of the paper's models
    cfg["shapes"]["absent"] = {"source": str(tmp_path / "absent.obj")}
    (tmp_path / "paper.yaml").write_text(yaml.safe_dump(cfg))
    proc = snakemake("-n", "--quiet", "rules", "--configfile", str(tmp_path / "paper.yaml"))
    present = [n for n, s in cfg["shapes"].items() if (ROOT / s["source"]).is_file()]
    rows = [line.split() for line in proc.stdout.splitlines()]
    counts = {r[0]: r[1] for r in rows if len(r) == 2 and r[1].isdigit()}
    assert counts.get("optimize", "0") == str(len(present))
    for name in set(cfg["shapes"]) - set(present):
        assert f"skipping shape {name}: file not found" in proc.stderr
