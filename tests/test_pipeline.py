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
    "quads_quantized",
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


def snakemake(
    *args: str, cwd: Path = ROOT, check: bool = True, timeout: float = 900
) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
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
        ({"optimize": {"w_align": float("inf")}}, "optimize.w_align: inf is greater than the maximum of 1000"),
        ({"shapes": {"ball": {"source": "builtin:sphere", "layout": {"method": "cube", "k": 1000}}}}, "shapes.ball.layout.k: 1000 is greater than the maximum of 100"),
        ({"shapes": {"ball": {"source": "builtin:nosuchshape"}}}, "shapes.ball: source: unknown built-in shape 'nosuchshape'; choose one of sphere, rounded_cube, torus, genus2, bunny, hemisphere, tube, noisy_sphere, noisy_rounded_cube, noisy_torus, noisy_genus2, noisy_bunny, noisy_hemisphere, noisy_tube"),
        ({"shapes": {"ball": {"source": "builtin:sphere"}, "box": {"source": "builtin:torus"}}}, "pairs.ball_box: ball has genus 0 and box genus 1; a layout can only be carried between surfaces of the same genus"),
        ({"results": ""}, "results: '' should be non-empty"),
    ],
    ids=["unknown-key", "wrong-type", "missing-mesh", "file-without-path", "out-of-range", "infinite-weight", "k-too-large", "unknown-builtin", "genus-pair", "empty-results"],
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


@pytest.mark.slow
def test_run_then_rerun_is_a_no_op(workdir, local_run):
    summary = json.loads((local_run / "summary.json").read_text())
    assert summary["ball"]["iterations"] == 3 and summary["ball"]["patches"] == 6
    report = (local_run / "report.md").read_text()
    for method, row in (("ours", "ours"), ("quantized", "ours (quantized)"),
                        ("laplacian", "laplacian"), ("unoptimized", "unoptimized"),
                        ("quadriflow", "quadriflow")):  # fmt: skip
        assert f"| {row} |" in report
        ev = json.loads((local_run / "ball" / "evaluate" / f"{method}.json").read_text())
        assert ev["quads"] > 0 and -1 <= ev["sj_min"] <= 1
    assert "Embed. (%)" in report  # the runtime table
    per_rule = report.split("## Runtime per rule", 1)[1]
    for rule in STAGES - {"report"}:  # every job left a benchmark record
        assert f"| {rule} | " in per_rule, rule
    assert "| ball_box | ball | box |" in report  # the co-segmentation pair
    pair = local_run / "pairs" / "ball_box"
    for name in ("maps.npz", "segmentation.png", "labels_a.npy", "labels_b.npy"):
        assert (pair / name).is_file(), name
    again = snakemake("--cores", "2", "--configfile", "tiny.yaml", cwd=workdir)
    assert "Nothing to be done" in again.stdout + again.stderr


@pytest.mark.slow
def test_deleting_one_output_reruns_only_what_depends_on_it(workdir, local_run):
    (local_run / "ball" / "evaluate" / "laplacian.json").unlink()
    proc = snakemake("-n", "--quiet", "rules", "--configfile", "tiny.yaml", cwd=workdir)
    rows = [line.split() for line in proc.stdout.splitlines()]
    jobs = {r[0]: r[1] for r in rows if len(r) == 2 and r[1].isdigit() and r[0] != "total"}
    assert jobs == {"evaluate": "1", "report": "1", "all": "1"}, proc.stdout


@pytest.mark.slow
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


#: File names no shell may interpret: a command substitution, quotes, `$`, `;`, spaces and
#: non-ASCII letters.
HOSTILE_NAMES = ("m$(touch INJECTED).obj", 'ünï côdé\'s; "x".obj')


@pytest.mark.slow
def test_a_folder_of_meshes_with_hostile_paths_runs_around_its_broken_file(tmp_path):
    """A ``shapes_from`` folder of three meshes, one of them not a manifold mesh, under paths
    with every character a shell would interpret, and a cage file given for them."""
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage
    from layoutopt.layout.init.procedural import cube_cage
    from layoutopt.surface import shapes

    base = tmp_path / "dä$ta; 'q' \"w\""
    scans = base / "scans $(touch INJECTED)"
    scans.mkdir(parents=True)
    V, F = shapes.icosphere(3)
    for name in HOSTILE_NAMES:
        write_mesh(scans / name, V, F)
    (scans / "broken.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 2 5\n"
    )
    Vc, polys = cube_cage(k=1, fit_to=V)
    save_cage(base / "cage $HOME.obj", Vc, polys)
    results = base / "résultats; $(touch INJECTED)"
    cfg = {
        "results": str(results),
        "optimize": {"iterations": 2},
        "quads": {"quads": 100, "quadriflow": False},
        "shapes_from": {
            "glob": str(scans / "*.obj"),
            "layout": {"method": "file", "path": str(base / "cage $HOME.obj")},
        },
    }
    (tmp_path / "batch.yaml").write_text(yaml.safe_dump(cfg, allow_unicode=True))
    # a guard against a hung run, not a timing: 29 jobs, about 12 minutes at a load of 16
    proc = snakemake(
        "--cores",
        "2",
        "--keep-going",
        "--configfile",
        "batch.yaml",
        cwd=tmp_path,
        check=False,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not list(tmp_path.rglob("INJECTED")) and not (ROOT / "INJECTED").exists()
    good = {"m__touch_INJECTED_", "_n__c_d__s___x_"}
    summary = json.loads((results / "summary.json").read_text())
    assert set(summary) == good
    for name in good:
        # the summary's start is the one optimize used
        check = json.loads((results / name / "check.json").read_text())
        assert check["embedding"]["valid"]
        assert summary[name]["distortion_initial"] == check["embedding"]["terms"]["dist"]
    report = (results / "report.md").read_text()
    assert "## Failed shapes" in report
    assert "| broken | " in report and "edge (0, 1) is non-manifold: it has 3 faces |" in report
    # every rule's jobs left a runtime record, and the report's table names each rule
    rules = set(STAGES) - {"report", "correspond", "quadriflow"}
    assert {p.name for p in (results / "benchmarks").iterdir()} == rules | {"report"}
    table = report.split("## Runtime per rule", 1)[1]
    for rule in rules:
        assert f"| {rule} | " in table, rule


def one_shape_config(results: Path) -> dict:
    """The tiny configuration's sphere alone: every per-shape stage, no pair, no QuadriFlow."""
    cfg = tiny_config(results)
    cfg["shapes"] = {"ball": cfg["shapes"]["ball"]}
    cfg["quads"]["quadriflow"] = False
    del cfg["pairs"]
    return cfg


def incomplete_files(results: Path) -> list[str]:
    """The files under ``results`` that are not whole: hidden or temporary entries (staging
    folders, ``*.tmp``, a lock), JSON that does not parse, a manifest's file whose SHA-256 is not
    the listed one, an OBJ without faces, a PNG without its end chunk. Logs are written as a job
    goes and are not results."""
    from layoutopt.errors import LayoutoptError
    from layoutopt.files import MANIFEST_FILES, verify_result
    from layoutopt.io import read_obj_polygons

    bad = []
    for path in sorted(results.rglob("*")):
        rel = path.relative_to(results)
        if rel.parts[-2:-1] == ("logs",) and path.suffix == ".log":
            continue
        if any(part.startswith(".") for part in rel.parts) or path.suffix == ".tmp":
            bad.append(f"{rel}: left behind")
        elif path.is_dir():
            continue
        elif path.suffix == ".json":
            try:
                data = json.loads(path.read_text())
                # a manifest's table of hashes (status.json lists names only: not a manifest)
                if isinstance(data, dict) and isinstance(data.get(MANIFEST_FILES), dict):
                    verify_result(path, data, list(data[MANIFEST_FILES]), LayoutoptError)
            except (ValueError, LayoutoptError) as exc:
                bad.append(f"{rel}: {exc}")
        elif path.suffix == ".obj":
            try:
                assert len(read_obj_polygons(path)[1]) > 0
            except Exception as exc:  # noqa: BLE001 - any failure to read is an incomplete file
                bad.append(f"{rel}: {exc!r}")
        elif path.suffix == ".png" and not path.read_bytes().endswith(b"IEND\xaeB`\x82"):
            bad.append(f"{rel}: a truncated PNG")
    return bad


@pytest.mark.slow
def test_sigterm_at_random_times_of_a_run_leaves_whole_files_and_a_rerun_completes(tmp_path):
    """SIGTERM to the process group of a ``snakemake`` run (what SLURM and a terminal's job
    control send) at two random moments: every result file is complete or absent, and the
    third run completes (issue 24, class 2)."""
    import random
    import signal
    import time

    for name in ("config", "pipeline", "envs", "report", "evaluation"):
        (tmp_path / name).symlink_to(ROOT / name)
    results = tmp_path / "results"
    (tmp_path / "one.yaml").write_text(yaml.safe_dump(one_shape_config(results)))
    command = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile")]
    command += ["--cores", "2", "--configfile", "one.yaml", "--rerun-incomplete"]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    rng = random.Random(24)
    # A whole run takes a minute or more (a dozen jobs, each importing torch): the first kill
    # lands in it; the run that resumes it has less to do and may end before the second.
    interrupted = []
    for delay in (rng.uniform(3.0, 40.0), rng.uniform(3.0, 40.0)):
        proc = subprocess.Popen(command, cwd=tmp_path, env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(delay)
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:  # the run and all its jobs are gone already
            pass
        _, err = proc.communicate(timeout=300)  # a guard against a hung shutdown, not a timing
        # Exit 0: the run was done (but perhaps for its exit) when the signal came.
        interrupted.append(proc.returncode != 0)
        assert incomplete_files(results) == [], f"after a SIGTERM at {delay:.1f} s"
    assert interrupted[0], "the first SIGTERM, mid-run, did not stop the run"
    proc = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=3600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert incomplete_files(results) == []
    assert json.loads((results / "summary.json").read_text())["ball"]["patches"] == 6
    assert (results / "report.md").exists()
